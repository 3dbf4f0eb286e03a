"""pi2_ros.core: PI2 learning of DMP policies as a plain-numpy library (no ROS).

The public face of the library; everything a program needs to learn a skill in process::

    from pi2_ros import core
    learner = core.Learner(task, core.SerialExecutor(task), core.make_updater("pi2"),
                           core.make_exploration(core.ExplorationConfig(sigma=10.0), task.activations(),
                                                 task.dmp_config.n_dofs),
                           core.LearnerConfig(n_updates=100), rng=0)
    curve = learner.learn()

Shapes used throughout: D DOFs, B basis functions per DOF, N time samples, K roll-outs; theta is (D, B),
noise eps is (K, N, D, B). docs/library.md walks through a complete example; docs/core.md documents the
conventions (DMP constants, theta units, the cost of Table I).
"""

from pi2_ros.core.dmp import DMP, DMPConfig, DMPTrajectory, min_jerk
from pi2_ros.core.executors import (
    PoolExecutor,
    SerialExecutor,
    VectorisedExecutor,
    batch_executor,
    submit,
    vectorises,
)
from pi2_ros.core.exploration import (
    CoupledExploration,
    Exploration,
    ExplorationConfig,
    GaussianExploration,
    MostActiveBasisExploration,
    make_exploration,
    make_schedule,
)
from pi2_ros.core.learner import Callback, Learner, LearnerConfig, LearnerState, UpdateInfo
from pi2_ros.core.measured import measured_derivatives, measured_trajectory, resample
from pi2_ros.core.pi2 import PI2Result, Projection, pi2_update, projection_coefficients
from pi2_ros.core.task import (
    CostTerms,
    Executor,
    RolloutRequest,
    RolloutResult,
    Task,
    run_rollout,
    scores_joint_states,
)
from pi2_ros.core.updaters import (
    UPDATERS,
    RolloutBatch,
    Updater,
    UpdateResult,
    make_updater,
    register_updater,
)

__all__ = [
    "DMP",
    "UPDATERS",
    "Callback",
    "CostTerms",
    "CoupledExploration",
    "DMPConfig",
    "DMPTrajectory",
    "Executor",
    "Exploration",
    "ExplorationConfig",
    "GaussianExploration",
    "Learner",
    "LearnerConfig",
    "LearnerState",
    "MostActiveBasisExploration",
    "PI2Result",
    "PoolExecutor",
    "Projection",
    "RolloutBatch",
    "RolloutRequest",
    "RolloutResult",
    "SerialExecutor",
    "Task",
    "UpdateInfo",
    "UpdateResult",
    "Updater",
    "VectorisedExecutor",
    "batch_executor",
    "make_exploration",
    "make_schedule",
    "make_updater",
    "measured_derivatives",
    "measured_trajectory",
    "min_jerk",
    "pi2_update",
    "projection_coefficients",
    "register_updater",
    "resample",
    "run_rollout",
    "scores_joint_states",
    "submit",
    "vectorises",
]
