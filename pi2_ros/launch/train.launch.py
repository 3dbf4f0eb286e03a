"""Launch a training run with a full ROS 2 install: `ros2 launch pi2_ros train.launch.py task:=viapoint`.

Starts the same processes as `pi2 train` (which is what runs where `ros2 launch` is not installable):
`executors` executor nodes for the task and one learner with the task's parameter file.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

EXECUTORS = {"viapoint": "arm_sim", "dog": "dog_sim"}


def _nodes(context):
    task = LaunchConfiguration("task").perform(context)
    count = int(LaunchConfiguration("executors").perform(context))
    params_file = LaunchConfiguration("params_file").perform(context) or (
        f"{FindPackageShare('pi2_ros').perform(context)}/config/{task}.yaml"
    )
    overrides = {"min_executors": count}
    bag = LaunchConfiguration("bag").perform(context)
    if bag:
        overrides["bag"] = bag
    nodes = [
        Node(package="pi2_sim", executable=EXECUTORS[task], name=f"{EXECUTORS[task]}_{i}",
             parameters=[{"executor_id": f"{EXECUTORS[task]}_{i}"}], output="screen")
        for i in range(count)
    ]
    nodes.append(Node(package="pi2_ros", executable="learner", name="pi2_learner",
                      parameters=[params_file, overrides], output="screen"))
    return nodes


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("task", default_value="viapoint", description="viapoint or dog"),
        DeclareLaunchArgument("executors", default_value="2", description="executor nodes to start"),
        DeclareLaunchArgument("params_file", default_value="", description="learner parameters YAML"),
        DeclareLaunchArgument("bag", default_value="", description="record the run to this bag folder"),
        OpaqueFunction(function=_nodes),
    ])
