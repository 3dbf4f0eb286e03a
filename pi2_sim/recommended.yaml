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
# Where the values come from: the noise sweeps and learning-rate sweeps of docs/updaters.md and docs/core.md
# on the via-point arm (default task settings: 10 bases, 0.5 s, dt 0.01, most-active-basis noise), and
# docs/dog.md for the dog. The benchmark protocol's tuning (`pi2 bench ...`, docs/benchmarks.md) writes this
# file's values; keep its layout.

viapoint:
  "*":
    "*": {schedule: linear}
    # the task's exploration scale: the gradient methods explore with it, the covariance-adapting updaters
    # start from sigma_factor times it
    2: {sigma: 20.0, floor: 0.1}
    10: {sigma: 15.0, floor: 0.1}
    50: {sigma: 10.0, floor: 0.1}
  pi2:
    # PI2's tuned noise: with 2 links the second joint, which moves twice as far, explores three times as much
    2: {sigma: [10.0, 30.0], floor: 0.5}
    10: {sigma: 12.0, floor: 0.5}
    50: {sigma: 7.0, floor: 0.5}
  # the gradient methods: noise held over the roll-out on every parameter (their likelihood-ratio estimate
  # needs it, pi2_ros.core.updaters.gradient.check_full_draws)
  reinforce:
    "*": {exploration: gaussian_episodic}
    2: {algorithm_params: {learning_rate: 3.0}}
    10: {algorithm_params: {learning_rate: 0.3}}
    50: {algorithm_params: {learning_rate: 0.1}}
  gpomdp:
    "*": {exploration: gaussian_episodic}
    2: {algorithm_params: {learning_rate: 3.0}}
    10: {algorithm_params: {learning_rate: 0.3}}
    50: {algorithm_params: {learning_rate: 0.1}}
  enac:
    "*": {exploration: gaussian_episodic}
    2: {algorithm_params: {learning_rate: 0.015}}
    10: {algorithm_params: {learning_rate: 0.02}}
    50: {algorithm_params: {learning_rate: 0.1}}
  pi2_cma:
    "*": {n_reuse: 5, algorithm_params: {sigma_factor: 1.0, cov_rate: 0.01, decay: 0.99}}
  pibb:
    "*": {n_reuse: 0, algorithm_params: {sigma_factor: 1.5, cov_rate: 0.01, decay: 0.98}}
  cmaes:
    "*": {algorithm_params: {sigma_factor: 1.0}}
  cmaes_sep:
    "*": {algorithm_params: {sigma_factor: 1.0}}

dog:
  "*":
    # the paper's protocol: 10 roll-outs, then the best 5 kept and 5 new per update: 100 trials = 19 updates.
    # Noise std per DOF, legs FR, FL, RR, RL x (hip, upper, lower): hips explore less; the left legs explore
    # as the right ones, mirrored (a jump straight ahead is symmetric). docs/dog.md.
    "*":
      n_updates: 19
      sigma: [100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0, 100.0, 1000.0, 1000.0]
      coupling: mirror
      schedule: exponential
      decay: 0.85
      floor: 0.0
  # the other updaters: the via-point arm's settings at 12 DOFs (not tuned on the dog)
  reinforce:
    "*": {exploration: gaussian_episodic, algorithm_params: {learning_rate: 0.2648937098446583}}
  gpomdp:
    "*": {exploration: gaussian_episodic, algorithm_params: {learning_rate: 0.2648937098446583}}
  enac:
    "*": {exploration: gaussian_episodic, algorithm_params: {learning_rate: 0.023999999999999997}}
  pi2_cma:
    "*": {n_reuse: 5, algorithm_params: {sigma_factor: 1.0, cov_rate: 0.01, decay: 0.99}}
  pibb:
    "*": {n_reuse: 0, algorithm_params: {sigma_factor: 1.5, cov_rate: 0.01, decay: 0.98}}
  cmaes:
    "*": {algorithm_params: {sigma_factor: 1.0}}
  cmaes_sep:
    "*": {algorithm_params: {sigma_factor: 1.0}}
