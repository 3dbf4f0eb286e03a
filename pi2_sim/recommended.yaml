# Recommended learner settings for the tasks of pi2_sim, by task, updater and DOF count.
#
# Read by the tasks' registrations (pi2_sim/tasks.py) and applied by pi2_ros.config.resolve() under the
# user's own settings: whatever a user sets (a node parameter, a params file, a `pi2 train` option) wins.
#
# Format (pi2_ros/recommended.py):
#   <task name>:
#     <updater name, or "*" for every updater>:
#       <DOF count, or "*" for every DOF count>: {<setting>: <value>, ...}
# Settings are the learner's parameter names (`ros2 run pi2_ros learner --help`): sigma (noise std in theta
# units: one number for every DOF or one per DOF), floor, schedule, decay, exploration, coupling, n_updates,
# n_rollouts, n_reuse, n_new; and algorithm_params, the updater's keyword parameters, where sigma_factor
# means: the updater's own initial std = sigma_factor x the run's sigma.
# Look-up of (task, updater, d): "*"/"*", then "*"/d, then updater/"*", then updater/d; later ones win,
# algorithm_params merged key by key. Between two listed DOF counts numbers are interpolated geometrically
# (linear in log d and log value); beyond them the nearest listed count holds.
#
# Where the values come from: every row of an updater is the setting the benchmark protocol's tuning chose
# (docs/benchmarks.md; the grids and every score in docs/benchmarks/tuned.json), written here by
# `pi2 bench tune --task <task> --recommended pi2_sim/recommended.yaml`, which replaces the tuned rows and
# keeps everything else. The "*" rows hold for what no tuning covered: the task's exploration scale (arm:
# 20 / 15 / 10 theta units at 2 / 10 / 50 DOF; dog: 1000 on thigh and calf, 100 on the hips, mirrored legs,
# annealed by 0.85 per update).

viapoint:
  '*':
    '*': {schedule: linear}
    2: {sigma: 20.0, floor: 0.1}
    10: {sigma: 15.0, floor: 0.1}
    50: {sigma: 10.0, floor: 0.1}
  pi2:
    2:
      exploration: gaussian_episodic
      sigma: [9.333333, 18.666667]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {}
    10:
      exploration: most_active
      sigma: [10.5, 10.5, 10.5, 10.5, 10.5, 10.5, 10.5, 10.5, 10.5, 10.5]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {}
    50:
      exploration: gaussian_episodic
      sigma: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0,
        5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0,
        5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {}
  reinforce:
    2:
      exploration: gaussian_episodic
      sigma: [5.0, 5.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.9}
    10:
      exploration: gaussian_episodic
      sigma: [3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.3}
    50:
      exploration: gaussian_episodic
      sigma: [2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.09}
  gpomdp:
    2:
      exploration: gaussian_episodic
      sigma: [5.0, 5.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.9}
    10:
      exploration: gaussian_episodic
      sigma: [3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.3}
    50:
      exploration: gaussian_episodic
      sigma: [2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.09}
  enac:
    2:
      exploration: gaussian_episodic
      sigma: [5.0, 5.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.16}
    10:
      exploration: gaussian_episodic
      sigma: [3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75, 3.75]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.053}
    50:
      exploration: gaussian_episodic
      sigma: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.0033}
  pi2_cma:
    2:
      exploration: most_active
      sigma: [13.333333, 26.666667]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {cov_rate: 0.01, decay: 0.97}
    10:
      exploration: most_active
      sigma: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {cov_rate: 0.01, decay: 0.97}
    50:
      exploration: most_active
      sigma: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 100
      algorithm_params: {cov_rate: 0.01, decay: 0.97}
  pibb:
    2:
      exploration: most_active
      sigma: [80.0, 80.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {cov_rate: 0.01, decay: 0.97}
    10:
      exploration: most_active
      sigma: [7.894737, 15.789474, 15.789474, 15.789474, 15.789474, 15.789474, 15.789474, 15.789474, 15.789474,
        15.789474]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {cov_rate: 0.01, decay: 1.0}
    50:
      exploration: most_active
      sigma: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
        10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {cov_rate: 0.01, decay: 0.97}
  cmaes:
    2:
      exploration: most_active
      sigma: [97.333333, 194.666667]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
    10:
      exploration: most_active
      sigma: [12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
    50:
      exploration: most_active
      sigma: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3,
        0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3,
        0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
  cmaes_sep:
    2:
      exploration: most_active
      sigma: [32.0, 64.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
    10:
      exploration: most_active
      sigma: [12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15, 12.15]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
    50:
      exploration: most_active
      sigma: [0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9,
        0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9,
        0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 51
      algorithm_params: {}
  reinforce_kc:
    2:
      exploration: gaussian_episodic
      sigma: [20.0, 20.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 2.7}
    10:
      exploration: gaussian_episodic
      sigma: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0, 15.0]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.9}
    50:
      exploration: gaussian_episodic
      sigma: [2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5,
        2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5, 2.5]
      schedule: linear
      decay: 0.99
      floor: 0.1
      n_reuse: 0
      n_updates: 51
      algorithm_params: {learning_rate: 0.27}
dog:
  '*':
    '*':
      n_updates: 19
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      coupling: mirror
      schedule: exponential
      decay: 0.85
      floor: 0.0
  reinforce:
    '*':
      exploration: gaussian_episodic
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      schedule: exponential
      decay: 0.85
      floor: 0.0
      n_reuse: 0
      n_updates: 10
      algorithm_params: {learning_rate: 0.1}
  gpomdp:
    '*':
      exploration: gaussian_episodic
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      schedule: exponential
      decay: 0.85
      floor: 0.0
      n_reuse: 0
      n_updates: 10
      algorithm_params: {learning_rate: 0.1}
  enac:
    '*':
      exploration: gaussian_episodic
      algorithm_params: {learning_rate: 0.023999999999999997}
  pi2_cma:
    '*':
      exploration: most_active
      sigma: [50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 5
      n_updates: 19
      algorithm_params: {cov_rate: 0.01, decay: 0.9}
  pibb:
    '*':
      exploration: most_active
      sigma: [50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 10
      algorithm_params: {cov_rate: 0.01, decay: 1.0}
  cmaes:
    '*':
      exploration: most_active
      sigma: [50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 10
      algorithm_params: {}
  cmaes_sep:
    '*':
      exploration: most_active
      sigma: [50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0, 50.0, 500.0, 500.0]
      schedule: linear
      decay: 0.99
      floor: 0.5
      n_reuse: 0
      n_updates: 10
      algorithm_params: {}
  pi2:
    '*':
      exploration: most_active
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      schedule: exponential
      decay: 0.85
      floor: 0.0
      n_reuse: 5
      n_updates: 19
      algorithm_params: {}
  reinforce_kc:
    '*':
      exploration: gaussian_episodic
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      schedule: exponential
      decay: 0.85
      floor: 0.0
      n_reuse: 0
      n_updates: 10
      algorithm_params: {learning_rate: 0.1}
