# Use this prefix as a ROS 2 user uses a colcon install: `source <prefix>/setup.bash`.
#
# It puts the prefix on AMENT_PREFIX_PATH (ros2 run, ros2 pkg, ros2 interface find the packages pi2_ros,
# pi2_sim and pi2_msgs), CMAKE_PREFIX_PATH, PATH (pi2, the console scripts), LD_LIBRARY_PATH (the ROS
# libraries and the pi2_msgs typesupport: another interpreter, ros2cli's say, can then load the messages)
# and PYTHONPATH (the same interpreter's imports: pi2_msgs for `ros2 topic echo`), and keeps ROS traffic on
# this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is already set. Sourcing it twice adds nothing twice.

_pi2_prefix=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

_pi2_prepend() {  # NAME VALUE: put VALUE first on the path variable NAME, unless it is on it already
    case ":${!1}:" in
        *":$2:"*) ;;
        *) export "$1=$2${!1:+:${!1}}" ;;
    esac
}

_pi2_prepend AMENT_PREFIX_PATH "$_pi2_prefix"
_pi2_prepend CMAKE_PREFIX_PATH "$_pi2_prefix"
_pi2_prepend PATH "$_pi2_prefix/bin"
for _pi2_dir in "$_pi2_prefix"/lib/python3*/site-packages/ros_*.libs; do
    if [ -d "$_pi2_dir" ]; then _pi2_prepend LD_LIBRARY_PATH "$_pi2_dir"; fi
done
_pi2_prepend LD_LIBRARY_PATH "$_pi2_prefix/lib"
for _pi2_dir in "$_pi2_prefix"/lib/python3*/site-packages; do
    if [ -d "$_pi2_dir" ]; then _pi2_prepend PYTHONPATH "$_pi2_dir"; fi
done
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_VERSION=2 ROS_PYTHON_VERSION=3 ROS_DISTRO=jazzy

unset -f _pi2_prepend
unset _pi2_prefix _pi2_dir
