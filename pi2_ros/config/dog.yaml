# Learner parameters for the robot dog's gap jump (paper IV.B); `pi2 train --task dog` starts from these.
# Why these values: docs/dog.md. The paper's protocol: 10 roll-outs for the first update, then the best 5
# kept (costs recomputed) and 5 new per update: 100 trials = 1 + 18 updates.
pi2_learner:
  ros__parameters:
    task: dog
    task_params: '{}'
    seed: 0
    algorithm: pi2
    n_updates: 19
    n_rollouts: 10
    n_reuse: 5
    exploration: most_active
    # noise std per DOF, legs FR, FL, RR, RL x (hip, upper, lower): hips explore less
    sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
    # left legs explore as the right ones, mirrored: a jump straight ahead is symmetric (docs/dog.md)
    coupling: mirror
    schedule: exponential
    decay: 0.85
    floor: 0.0
    min_executors: 1
    rollout_timeout: 30.0
    heartbeat_timeout: 5.0
