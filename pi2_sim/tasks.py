"""pi2_sim's task registrations: the via-point arm and the robot dog, as any package registers its tasks.

setup.py names these in the ``pi2.tasks`` entry-point group (see :mod:`pi2_ros.tasks`); their recommended
learner settings are the data file ``recommended.yaml`` beside this module.
"""

from __future__ import annotations

from pi2_ros.recommended import load_recommended
from pi2_ros.tasks import TaskSpec

__all__ = ["DOG", "VIAPOINT"]


def _recommended(task: str):
    def settings(updater: str, n_dofs: int) -> dict:
        return load_recommended("pi2_sim", "recommended.yaml", task)(updater, n_dofs)

    return settings


VIAPOINT = TaskSpec(
    factory="pi2_sim.viapoint:ViaPointTask",
    description="planar d-link arm through a via-point (paper IV.A; numpy kinematics)",
    parameters={
        "n_dofs": "links d (default 10)", "n_bases": "basis functions per DOF (10)",
        "duration": "movement [s] (0.5)", "dt": "time step [s] (0.01)",
        "via_time": "when the via-point is scored [s] (0.3)", "via_point": "G, (x, y) ([0.5, 0.5])",
    },
    recommended=_recommended("viapoint"),
    render="pi2_sim.arm_plot:movement_pictures",
)

DOG = TaskSpec(
    factory="pi2_sim.dog:DogTask",
    description="12-DOF robot dog jumping a gap (paper IV.B; pybullet)",
    parameters={
        "n_bases": "basis functions per DOF (50)", "fit_method": "positions, lwr or lstsq (positions)",
        "goal_x": "x of the nose goal [m]", "nodes": "the designed jump's JumpNodes fields",
    },
    recommended=_recommended("dog"),
    render="pi2_sim.render:movement_pictures",
)
