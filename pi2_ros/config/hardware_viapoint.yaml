# Example parameters for `ros2 run pi2_ros hardware_executor --ros-args --params-file hardware_viapoint.yaml`:
# the 2-DOF via-point arm (task "viapoint", task_params {"n_dofs": 2}) on a robot behind a ros2_control
# JointTrajectoryController named joint_trajectory_controller. The same file configures the test robot
# (`ros2 run pi2_ros fake_robot --ros-args --params-file ...`). See docs/hardware.md for every parameter.
#
# The via-point roll-out moves joint2 by pi/2 in 0.5 s (peak about 5.7 rad/s, joint1 about 2.8 rad/s), so
# the velocity limits below are those of this toy task. On a real arm, set YOUR robot's limits here and
# slow the task down instead (e.g. task_params {"n_dofs": 2, "duration": 2.0}), never the other way round.

hardware_executor:
  ros__parameters:
    task: viapoint
    task_params: '{"n_dofs": 2}'        # JSON; requests for any other parameters are refused
    # DMP DOF i drives joint_names[i]; the controller's `joints` must include all of them.
    joint_names: ["joint1", "joint2"]
    position_min: [-0.5, -0.5]          # rad
    position_max: [1.5, 2.2]            # rad; the via-point goal is [pi/4, pi/2]
    velocity_max: [4.0, 8.0]            # rad/s
    trajectory_topic: /joint_trajectory_controller/joint_trajectory
    joint_states_topic: /joint_states
    control_rate: 100.0                 # Hz; 1 / dt of the task: the commanded trajectory is the simulated one
    send_velocities: true               # cubic-spline interpolation in the controller
    start_delay: 0.1                    # s: trajectory header.stamp = now + 0.1 s
    settle_time: 0.1                    # s recorded after the last point
    joint_state_timeout: 0.5            # s
    tracking_tolerance: 0.2             # rad; 0 disables the check
    return_velocity: 0.5                # rad/s peak speed of the return-to-start move
    return_min_duration: 1.0            # s
    return_max_distance: 1.8            # rad; further away from the start: refused, move the robot by hand
    start_tolerance: 0.01               # rad
    start_velocity_tolerance: 0.05      # rad/s
    start_timeout: 5.0                  # s
    confirm_each_rollout: false         # true: type 'go CODE' at the executor's console before each roll-out
    confirm_timeout: 30.0               # s
    abort_topic: /pi2/abort             # plus /hardware_executor/abort and 'abort' at the console
    armed_on_start: false               # the operator types 'arm CODE' at the executor's console
    hold_time: 0.05                     # s

fake_robot:
  ros__parameters:
    joint_names: ["joint1", "joint2"]
    initial_positions: [0.0, 0.0]
    rate: 250.0                         # Hz
    lag: 0.0                            # s, first-order lag; 0: perfect tracking
    tracking_error: 0.0                 # rad, amplitude of a deterministic sinusoid
    tracking_error_frequency: 1.0       # Hz
    trajectory_topic: /joint_trajectory_controller/joint_trajectory
    joint_states_topic: /joint_states
    publish_velocities: true
    allow_nonzero_velocity_at_trajectory_end: false   # as Jazzy's JointTrajectoryController
