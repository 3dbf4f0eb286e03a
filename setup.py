"""Installs the two ament_python packages pi2_ros and pi2_sim, the ROS-free core, and the `pi2` command.

One distribution carries both ROS packages, so that a plain `pip install` into a venv that holds the ROS 2
wheels (see docs/setup.md) makes them visible to `ros2 run` exactly as colcon would: the ament resource
index markers, `share/<pkg>/package.xml`, and an executable per node under `lib/<pkg>/`.
"""

from pathlib import Path

from setuptools import find_packages, setup

# ros2 run <pkg> <exe>: each executable under lib/<pkg>/ execs the console script of the same node.
NODES = {
    "pi2_ros": {
        "learner": "pi2_ros.learner_node:main",
        "executor": "pi2_ros.executor_node:main",
        "hardware_executor": "pi2_ros.executors.hardware.node:main",
        "fake_robot": "pi2_ros.fake_robot:main",
    },
    "pi2_sim": {
        "arm_sim": "pi2_sim.executor_node:main_arm",
        "dog_sim": "pi2_sim.executor_node:main_dog",
    },
}


def _console_name(package: str, executable: str) -> str:
    return f"{package}-{executable}".replace("_", "-")


def _data_files() -> list[tuple[str, list[str]]]:
    # pi2 is the colcon unit (./package.xml) that carries the two ROS packages pi2_ros and pi2_sim.
    files = [
        ("share/ament_index/resource_index/packages",
         ["resource/pi2", "resource/pi2_ros", "resource/pi2_sim"]),
        ("share/pi2", ["package.xml"]),
        ("", ["tools/prefix/setup.bash"]),  # <prefix>/setup.bash: source it as a colcon install's
    ]
    for package in NODES:
        files.append((f"share/{package}", [f"{package}/package.xml"]))
        files.append((f"lib/{package}", [f"tools/ros2_run/{package}/{exe}" for exe in NODES[package]]))
        for sub in ("launch", "config", "security"):
            found = sorted(str(p) for p in Path(package, sub).glob("*") if p.is_file())
            if found:
                files.append((f"share/{package}/{sub}", found))
    return files


setup(
    name="pi2",
    version="0.1.0",
    description="PI2 learning of DMP policies on ROS 2 Jazzy: learner and executor nodes, MCAP recording",
    python_requires=">=3.11,<3.12",
    packages=find_packages(include=["pi2_ros", "pi2_ros.*", "pi2_sim", "pi2_sim.*"]),
    package_data={"pi2_ros": ["package.xml", "config/*", "launch/*", "security/*"],
                  "pi2_sim": ["package.xml", "recommended.yaml"]},
    data_files=_data_files(),
    install_requires=["numpy", "pyyaml", "matplotlib", "pybullet", "rosbags", "mcap", "cma"],
    entry_points={
        "console_scripts": ["pi2 = pi2_ros.cli:main"]
        + [f"{_console_name(p, e)} = {target}" for p, exes in NODES.items() for e, target in exes.items()],
        # pi2_sim's tasks, registered as any package registers its own (pi2_ros/tasks.py)
        "pi2.tasks": ["viapoint = pi2_sim.tasks:VIAPOINT", "dog = pi2_sim.tasks:DOG"],
    },
)
