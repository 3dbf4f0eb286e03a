# Learner parameters for the via-point arm (paper IV.A); `pi2 train --task viapoint` starts from these.
# Why these values: docs/core.md. Run: ros2 run pi2_ros learner --ros-args --params-file THIS_FILE
pi2_learner:
  ros__parameters:
    task: viapoint
    task_params: '{"n_dofs": 10}'   # JSON; also n_bases, duration, dt, via_time, ... (pi2_sim/viapoint.py)
    seed: 0
    algorithm: pi2
    n_updates: 100
    n_rollouts: 10          # K of the first update
    n_reuse: 5              # best roll-outs kept, costs recomputed (then 5 new per update)
    exploration: most_active
    sigma: [15.0]           # noise std in theta (forcing-term) units; 20 / 15 / 10 for 2 / 10 / 50 links
    schedule: linear
    floor: 0.1
    min_executors: 1
    rollout_timeout: 10.0
    heartbeat_timeout: 3.0
