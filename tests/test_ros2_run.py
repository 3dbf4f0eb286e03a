"""Each `ros2 run` target resolves on the venv's ament prefix and answers --help in a clean environment."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from pi2_ros.processes import python_command, ros2_run_path

TARGETS = [
    ("pi2_ros", "learner"),
    ("pi2_ros", "executor"),
    ("pi2_ros", "hardware_executor"),
    ("pi2_ros", "fake_robot"),
    ("pi2_sim", "arm_sim"),
    ("pi2_sim", "dog_sim"),
]


@pytest.mark.parametrize(("package", "executable"), TARGETS)
def test_ros2_run_target_resolves_and_answers_help(package, executable):
    prefix = Path(sys.prefix)
    # What `ros2 run` does: find the package in the ament index of a prefix, run <prefix>/lib/<pkg>/<exe>.
    assert (prefix / "share/ament_index/resource_index/packages" / package).is_file()
    assert (prefix / "share" / package / "package.xml").is_file()
    exe = ros2_run_path(package, executable)
    assert exe == prefix / "lib" / package / executable
    out = subprocess.run(
        [str(exe), "--help"], env={"AMENT_PREFIX_PATH": str(prefix)}, capture_output=True, text=True,
        timeout=60, cwd="/",
    )
    assert out.returncode == 0, out.stderr
    assert f"ros2 run {package} {executable}" in out.stdout
    assert "parameters:" in out.stdout


def test_pi2_msgs_is_an_installed_interface_package():
    prefix = Path(sys.prefix)
    assert (prefix / "share/ament_index/resource_index/packages/pi2_msgs").is_file()
    assert (prefix / "share/pi2_msgs/msg/RolloutRequest.msg").is_file()


def test_unknown_package_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    with pytest.raises(FileNotFoundError, match="package 'no_such_pkg' not found"):
        ros2_run_path("no_such_pkg", "x")
    with pytest.raises(FileNotFoundError, match="has no executable 'nope'"):
        ros2_run_path("pi2_ros", "nope")


def test_child_python_commands_import_the_installed_package_not_one_in_the_working_directory(tmp_path):
    shadow = tmp_path / "pi2_ros"
    shadow.mkdir()
    (shadow / "__init__.py").write_text('raise ImportError("the working directory\'s pi2_ros")\n')
    import pi2_ros

    argv = python_command("import sys, pi2_ros; print(pi2_ros.__file__, sys.argv[1:])", "a", "b")
    out = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == pi2_ros.__file__
    assert out.stdout.strip().endswith("['a', 'b']")


def test_pi2_command_help():
    out = subprocess.run([str(Path(sys.prefix) / "bin" / "pi2"), "--help"], capture_output=True, text=True,
                         timeout=60, env={**os.environ})
    assert out.returncode == 0, out.stderr
    assert "bench" in out.stdout


SYSTEM_PYTHON = Path("/usr/bin/python3")
# A parent that is another interpreter of the ROS wheels (ros2cli in a venv of its own does this): its
# bootstrap left _ROS_WHEELS_BOOTSTRAP_COMPLETE=1 and its own library path, which the node inherits.
FOREIGN_PARENT = "import subprocess, sys; sys.exit(subprocess.call(sys.argv[1:]))"


@pytest.mark.timeout(300)
@pytest.mark.skipif(not SYSTEM_PYTHON.exists() or SYSTEM_PYTHON.resolve() == Path(sys.executable).resolve(),
                    reason="needs a Python other than the venv's")
def test_nodes_started_by_another_venvs_interpreter_load_pi2_msgs_and_train(tmp_path):
    from pi2_ros.processes import NodeProcess

    # the other venv: the same ROS libraries (here: links to this prefix's), but not pi2_msgs'
    prefix = Path(sys.prefix)
    foreign = tmp_path / "other-venv" / "lib"
    foreign.mkdir(parents=True)
    for lib in (prefix / "lib").glob("*.so*"):
        if not lib.name.startswith("libpi2_msgs"):
            (foreign / lib.name).symlink_to(lib)
    ros_libs = sorted(str(d) for d in (prefix / "lib").glob("python3*/site-packages/ros_*.libs"))
    env = {"_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1",
           "LD_LIBRARY_PATH": os.pathsep.join([str(foreign), *ros_libs])}
    # what failed before the lib/<pkg>/ executables set the library path: the console script itself
    console = prefix / "bin" / "pi2-ros-learner"
    direct = subprocess.run([str(SYSTEM_PYTHON), "-c", FOREIGN_PARENT, str(console),
                             "--ros-args", "-p", "executor_wait:=0.0", "-p", "n_updates:=1"],
                            env={**os.environ, **env}, capture_output=True, text=True, timeout=120)
    assert direct.returncode != 0 and "libpi2_msgs" in direct.stderr, direct.stderr[-2000:]

    def start(name: str, package: str, exe: str, *ros_args: str) -> NodeProcess:
        argv = [str(SYSTEM_PYTHON), "-c", FOREIGN_PARENT, str(ros2_run_path(package, exe)), "--ros-args",
                *ros_args]
        return NodeProcess(name, argv, log_path=tmp_path / f"{name}.log", env=env)

    procs = [start("arm", "pi2_sim", "arm_sim", "-p", "executor_id:=foreign_arm")]
    try:
        learner = start("learner", "pi2_ros", "learner", "-p", "n_updates:=2", "-p", "executor_wait:=120.0")
        procs.append(learner)
        assert learner.wait(240) == 0, learner.output() + procs[0].output()
        assert "roll-outs per executor {'foreign_arm': " in learner.output()
    finally:
        for p in procs:
            p.stop()


@pytest.mark.timeout(120)
def test_sourcing_the_prefix_setup_in_a_clean_shell_gives_working_nodes(tmp_path):
    from pi2_ros.processes import NodeProcess

    prefix = Path(sys.prefix)
    setup = prefix / "setup.bash"
    assert setup.is_file()
    keep = [f"{k}={os.environ[k]}" for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR") if k in os.environ]
    check = ("from pi2_msgs.msg import RolloutRequest; from rclpy.serialization import serialize_message; "
             "import os; print(len(serialize_message(RolloutRequest())), os.environ['AMENT_PREFIX_PATH'], "
             "os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])")
    script = (f"source {setup} && source {setup} && lib/pi2_ros/learner --help && "
              f"{SYSTEM_PYTHON if SYSTEM_PYTHON.exists() else 'python3'} -c \"{check}\"")
    out = subprocess.run(["env", "-i", *keep, "bash", "-c", script], capture_output=True, text=True,
                         timeout=60, cwd=prefix)
    assert out.returncode == 0, out.stderr
    assert "ros2 run pi2_ros learner" in out.stdout
    assert out.stdout.strip().splitlines()[-1].split()[1:] == [str(prefix), "LOCALHOST"]  # once, not twice
    node = NodeProcess("arm", ["env", "-i", *keep, "bash", "-c",
                               f"source {setup} && exec {prefix}/lib/pi2_sim/arm_sim"],
                       log_path=tmp_path / "arm.log")
    try:  # its ExecutorStatus publisher needs pi2_msgs' typesupport
        assert node.wait_for_output("ready for tasks", 60), node.output()
    finally:
        assert node.stop() == 0, node.output()
