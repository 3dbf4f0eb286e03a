"""The message contract in process: requests built once per run's DMP, checked against the executor's task."""

import numpy as np
import pytest

from pi2_ros.contract import ContractError, RequestContext, accept_request, dmp_from_msg, request_to_msg
from pi2_ros.core.task import RolloutRequest
from pi2_sim.tasks import TaskCache, make_task


def _request(task, index=0, **changes):
    n, d, b = task.dmp_config.n_steps, task.dmp_config.n_dofs, task.dmp_config.n_bases
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": d}, dmp=task.dmp(), start=task.start,
                         goal=task.goal)
    m = request_to_msg(RolloutRequest("run", 0, index, task.initial_theta(), np.zeros((n, d, b))), ctx)
    for name, value in changes.items():
        setattr(m.dmp, name, value)
    return m


def test_equal_dmp_definitions_are_rebuilt_once_and_shared_read_only():
    task = make_task("viapoint", {"n_dofs": 3})
    a, b = _request(task, 0), _request(task, 1)
    assert a.dmp == b.dmp and a.dmp is not b.dmp  # converted once per run, but each message owns its copy
    a.dmp.goal[0] += 1.0
    assert a.dmp != b.dmp
    a = _request(task, 0)
    dmp_a, start_a, _ = dmp_from_msg(a.dmp)
    dmp_b, start_b, _ = dmp_from_msg(b.dmp)
    assert dmp_a is dmp_b and start_a is start_b
    with pytest.raises(ValueError, match="read-only"):
        start_a[0] = 1.0


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [("fit_amplitude", [9.0, 9.0, 9.0], "fit_amplitude differs"), ("goal", [0.1, 0.2, 0.3], "goal differs"),
     ("tau", 0.7, "tau"), ("start", [np.nan, 0.0, 0.0], "start holds a non-finite value")],
)
def test_a_bad_definition_is_refused_after_good_ones_were_cached(field, value, reason):
    task = make_task("viapoint", {"n_dofs": 3})
    tasks = TaskCache()
    for k in range(3):  # fill the caches with the good definition
        accept_request(_request(task, k), ["viapoint"], tasks)
    with pytest.raises(ContractError, match=reason):
        accept_request(_request(task, 3, **{field: value}), ["viapoint"], tasks)
    accept_request(_request(task, 4), ["viapoint"], tasks)  # and the good one still passes
