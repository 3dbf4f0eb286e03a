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
    sigma: [12.0]           # noise std in theta (forcing-term) units; PI2's tuned noise for 10 links
    schedule: linear        # (pi2_sim.viapoint.PI2_NOISE: 2 links [10, 30], 50 links 7; docs/updaters.md)
    floor: 0.5              # linear annealing from sigma to floor x sigma over the run
    min_executors: 1
    rollout_timeout: 10.0
    heartbeat_timeout: 3.0
