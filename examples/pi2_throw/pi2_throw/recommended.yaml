# Recommended learner settings for the throw (format: pi2_ros/recommended.py). Whatever the user sets wins.
throw:
  "*":
    "*": {sigma: 100.0, schedule: linear, floor: 0.2, n_updates: 30}
