"""Launch a training run with a full ROS 2 install: `ros2 launch pi2_ros train.launch.py task:=viapoint`.

Starts what `pi2 train` starts (which is what runs where `ros2 launch` is not installable): `executors`
generic executor nodes (`pi2_ros executor`) serving the task, and one learner given only what the launch
arguments set; the learner resolves every other setting from the task's recommendations (pi2_ros.config),
exactly as under `ros2 run` and `pi2 train`.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

# launch argument -> learner parameter; an empty argument is not passed (the learner resolves it)
LEARNER_ARGUMENTS = {"task": "task", "algorithm": "algorithm", "task_params": "task_params",
                     "updates": "n_updates", "seed": "seed", "bag": "bag"}


def _nodes(context):
    task = LaunchConfiguration("task").perform(context)
    count = int(LaunchConfiguration("executors").perform(context))
    params_file = LaunchConfiguration("params_file").perform(context)
    overrides = {"min_executors": count}
    for argument, name in LEARNER_ARGUMENTS.items():
        value = LaunchConfiguration(argument).perform(context)
        if value:
            overrides[name] = int(value) if name in ("n_updates", "seed") else value
    nodes = [
        Node(package="pi2_ros", executable="executor", name=f"executor_{i}",
             parameters=[{"task": task, "executor_id": f"executor_{i}"}], output="screen")
        for i in range(count)
    ]
    nodes.append(Node(package="pi2_ros", executable="learner", name="pi2_learner",
                      parameters=[*([params_file] if params_file else []), overrides], output="screen"))
    return nodes


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("task", default_value="",
                              description="any installed task; empty: the learner's default task, and "
                                          "executors that serve every installed task"),
        DeclareLaunchArgument("executors", default_value="2", description="executor nodes to start"),
        DeclareLaunchArgument("params_file", default_value="", description="learner parameters YAML"),
        DeclareLaunchArgument("algorithm", default_value="", description="updater; empty: the default"),
        DeclareLaunchArgument("task_params", default_value="", description="task parameters JSON"),
        DeclareLaunchArgument("updates", default_value="", description="updates; empty: recommended"),
        DeclareLaunchArgument("seed", default_value="", description="seed; empty: the default"),
        DeclareLaunchArgument("bag", default_value="", description="record the run to this bag folder"),
        OpaqueFunction(function=_nodes),
    ])
