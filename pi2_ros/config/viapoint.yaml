# Learner parameters for the 10-link via-point arm (paper IV.A):
#   ros2 run pi2_ros learner --ros-args --params-file THIS_FILE
# Only what differs from the resolved run is here: every parameter left out gets the task's recommended
# setting for the updater and DOF count (pi2_sim/recommended.yaml), else the generic default
# (`ros2 run pi2_ros learner --help` lists both). Why the recommended values: docs/core.md, docs/updaters.md.
pi2_learner:
  ros__parameters:
    task: viapoint
    task_params: '{"n_dofs": 10}'   # JSON; also n_bases, duration, dt, via_time, ... (pi2_sim/viapoint.py)
    rollout_timeout: 10.0           # an arm roll-out takes about a millisecond
