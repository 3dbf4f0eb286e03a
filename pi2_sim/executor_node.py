"""``ros2 run pi2_sim arm_sim`` and ``dog_sim``: the generic executor node fixed to the arm and the dog.

Both are :class:`pi2_ros.executor_node.TaskExecutorNode` (``ros2 run pi2_ros executor -p task:=NAME``) with
the task set, so that the two paper tasks have the short names of earlier releases.
"""

from __future__ import annotations

from pi2_ros.executor_node import PARAMS, TaskExecutorNode
from pi2_ros.node_main import run_node

SHORTCUT_PARAMS = [p for p in PARAMS if p.name != "task"]


def main_arm() -> int:
    return run_node(lambda: TaskExecutorNode("arm_sim", "viapoint"), "pi2_sim arm_sim",
                    "Executor node for the planar multi-DOF via-point arm (numpy kinematics).",
                    SHORTCUT_PARAMS)


def main_dog() -> int:
    return run_node(lambda: TaskExecutorNode("dog_sim", "dog"), "pi2_sim dog_sim",
                    "Executor node for the 12-DOF robot dog jumping a gap (pybullet, DIRECT mode).",
                    SHORTCUT_PARAMS)
