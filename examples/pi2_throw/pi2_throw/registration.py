"""The throw's registration: what setup.py names in the ``pi2.tasks`` entry points."""

from pi2_ros.recommended import load_recommended
from pi2_ros.tasks import TaskSpec


def _recommended(updater: str, n_dofs: int) -> dict:
    return load_recommended("pi2_throw", "recommended.yaml", "throw")(updater, n_dofs)


THROW = TaskSpec(
    factory="pi2_throw.task:ThrowTask",  # imported when the task is first built
    description="planar two-link arm throwing a ball to a target (numpy)",
    parameters={"target_x": "where the ball must land [m from the shoulder] (5.0)",
                "release_time": "when the hand lets go [s] (0.2)"},
    recommended=_recommended,
)
