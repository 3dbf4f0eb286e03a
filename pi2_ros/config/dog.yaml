# Learner parameters for the robot dog's gap jump (paper IV.B):
#   ros2 run pi2_ros learner --ros-args --params-file THIS_FILE
# Only what differs from the resolved run is here: the dog's recommended settings (pi2_sim/recommended.yaml:
# the paper's 100 trials = 19 updates, noise per joint, mirrored legs) apply to every parameter left out.
# Why these values: docs/dog.md.
pi2_learner:
  ros__parameters:
    task: dog
    heartbeat_timeout: 5.0   # pybullet keeps the dog's executors busier than the arm's: allow longer silences
