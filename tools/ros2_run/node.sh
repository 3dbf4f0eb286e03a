#!/bin/sh
# What `ros2 run <package> <executable>` runs: <prefix>/lib/<package>/<executable>, this file installed once
# per node. It hands over to the console script of the same node in <prefix>/bin, so that one Python entry
# point serves ros2 run and the shell.
#
# The library path. The ROS wheels' interpreter bootstraps itself: it re-executes with its prefix's library
# folders on LD_LIBRARY_PATH and sets _ROS_WHEELS_BOOTSTRAP_COMPLETE=1, which its children inherit. A node
# started by another venv's interpreter (ros2cli installed apart, say) inherits that venv's variable and
# library path; its own interpreter then skips its bootstrap and the libraries of this prefix, pi2_msgs'
# typesupport among them (they carry no RPATH), are not found. So this prefix's folders go first, before
# whatever was inherited: set here when this prefix is the interpreter's venv (the order is then fixed),
# else left to the interpreter's own bootstrap.
here=$(cd "${0%/*}" && pwd)
prefix=${here%/lib/*}
console="$prefix/bin/$(printf '%s-%s' "${here##*/}" "${0##*/}" | tr _ -)"
libs="$prefix/lib"
if [ -n "$(ls -d "$prefix"/lib/python3*/site-packages/ros_wheels_bootstrapper 2>/dev/null)" ]; then
    for dir in "$prefix"/lib/python3*/site-packages/ros_*.libs; do
        if [ -d "$dir" ]; then libs="$libs:$dir"; fi
    done
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
else
    unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
fi
export LD_LIBRARY_PATH="$libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
exec "$console" "$@"
