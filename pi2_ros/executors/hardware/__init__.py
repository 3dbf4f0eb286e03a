"""The hardware executor: roll-outs on a robot behind a ros2_control JointTrajectoryController.

Rooms by job, each tested alone:

- :mod:`.motion`: the commanded trajectory, the joint limits it must keep, the return-to-start move (pure);
- :mod:`.joint_states`: the buffer of measured joint states and whether they are usable (pure);
- :mod:`.safety`: the arming / abort / confirmation state machine (pure);
- :mod:`.rollout`: one roll-out on the robot, step by step, against a small robot interface (no ROS);
- :mod:`.node`: the ROS node that wires them to topics (``ros2 run pi2_ros hardware_executor``).

How a task turns measured joint states into its cost is the task's own
:meth:`~pi2_ros.core.task.Task.cost_from_joint_states`. User guide: docs/hardware.md.
"""
