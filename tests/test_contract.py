"""The message contract in process: requests built once per run's DMP, checked against the executor's task."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pi2_ros.contract import ContractError, DmpDefinitions, RequestContext, accept_request, request_to_msg
from pi2_ros.core.task import RolloutRequest
from pi2_ros.tasks import TaskCache, make_task


def _request(task, index=0, definitions=None, **changes):
    n, d, b = task.dmp_config.n_steps, task.dmp_config.n_dofs, task.dmp_config.n_bases
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": d}, dmp=task.dmp(), start=task.start,
                         goal=task.goal)
    m = request_to_msg(RolloutRequest("run", 0, index, task.initial_theta(), np.zeros((n, d, b))), ctx,
                       definitions)
    for name, value in changes.items():
        setattr(m.dmp, name, value)
    return m


def test_equal_dmp_definitions_are_rebuilt_once_per_endpoint_and_shared_read_only():
    task = make_task("viapoint", {"n_dofs": 3})
    sender = DmpDefinitions()
    a, b = _request(task, 0, sender), _request(task, 1, sender)
    assert a.dmp == b.dmp and a.dmp is not b.dmp  # converted once per run, but each message owns its copy
    a.dmp.goal[0] += 1.0
    assert a.dmp != b.dmp
    a = _request(task, 0, sender)
    receiver = DmpDefinitions()
    dmp_a, start_a, _ = receiver.from_msg(a.dmp)
    dmp_b, start_b, _ = receiver.from_msg(b.dmp)
    assert dmp_a is dmp_b and start_a is start_b
    assert DmpDefinitions().from_msg(a.dmp)[0] is not dmp_a  # another endpoint builds its own
    with pytest.raises(ValueError, match="read-only"):
        start_a[0] = 1.0


def test_an_endpoint_keeps_at_most_size_definitions_oldest_out_first():
    tasks = [make_task("viapoint", {"n_dofs": d}) for d in (2, 3, 4)]
    kept = DmpDefinitions(size=2)
    first, second, third = (kept.from_msg(_request(t).dmp)[0] for t in tasks)
    assert kept.from_msg(_request(tasks[2]).dmp)[0] is third
    assert kept.from_msg(_request(tasks[1]).dmp)[0] is second
    assert kept.from_msg(_request(tasks[0]).dmp)[0] is not first  # pushed out by the third, built again


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [("fit_amplitude", [9.0, 9.0, 9.0], "fit_amplitude differs"), ("goal", [0.1, 0.2, 0.3], "goal differs"),
     ("tau", 0.7, "tau"), ("start", [np.nan, 0.0, 0.0], "start holds a non-finite value")],
)
def test_a_bad_definition_is_refused_after_good_ones_were_cached(field, value, reason):
    task = make_task("viapoint", {"n_dofs": 3})
    tasks, definitions = TaskCache(), DmpDefinitions()
    for k in range(3):  # fill the caches with the good definition
        accept_request(_request(task, k), ["viapoint"], tasks, definitions)
    with pytest.raises(ContractError, match=reason):
        accept_request(_request(task, 3, **{field: value}), ["viapoint"], tasks, definitions)
    accept_request(_request(task, 4), ["viapoint"], tasks, definitions)  # and the good one still passes


@pytest.mark.parametrize(("kind", "basis_form"), [("most_active", True), ("gaussian", False)])
def test_noise_travels_in_basis_form_when_one_basis_per_segment_and_comes_back_bit_for_bit(kind, basis_form):
    from pi2_ros.contract import request_from_msg
    from pi2_ros.core.exploration import ExplorationConfig, make_exploration

    task = make_task("viapoint", {"n_dofs": 4})
    eps = make_exploration(ExplorationConfig(kind=kind, sigma=3.0), task.activations(), 4).sample(
        np.random.default_rng(2), 1, 0)[0]
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 4}, dmp=task.dmp(), start=task.start,
                         goal=task.goal)
    m = request_to_msg(RolloutRequest("run", 0, 0, task.initial_theta(), eps), ctx)
    assert (len(m.noise_basis) > 0) is basis_form
    if basis_form:  # one basis per segment, shared by the 4 DOFs: 4 of every 40 values, one index per segment
        assert len(m.noise) == len(m.noise_start_steps) * 4
        assert len(m.noise_basis) == len(m.noise_start_steps)
    back, _ = request_from_msg(m)
    assert np.array_equal(back.eps, eps)


@given(st.integers(1, 4), st.integers(1, 5), st.integers(0, 2**32 - 1),
       st.sampled_from(["one", "zero", "two"]))
@settings(max_examples=60, deadline=None)
def test_any_noise_block_comes_back_bit_for_bit(n_dofs, n_bases, seed, pattern):
    """Whatever the noise looks like (one basis per segment, segments without noise, two bases in one
    segment, which needs the full block), the executor gets the learner's eps exactly."""
    from pi2_ros.contract import request_from_msg
    from pi2_ros.core.dmp import DMP, DMPConfig

    rng = np.random.default_rng(seed)
    dmp = DMP(DMPConfig(n_dofs=n_dofs, n_bases=n_bases, duration=0.1, dt=0.01))
    n_steps = dmp.config.n_steps
    starts = np.unique(np.concatenate([[0], rng.integers(1, n_steps, 3)]))
    values = np.zeros((starts.size, n_dofs, n_bases))
    for s in range(starts.size):
        values[s, :, rng.integers(n_bases)] = rng.standard_normal(n_dofs)
    if pattern == "zero":
        values[rng.integers(starts.size)] = 0.0
    elif pattern == "two":
        values[0] = rng.standard_normal((n_dofs, n_bases))
    from pi2_ros.core.exploration import expand_noise

    eps = expand_noise(starts, values, n_steps)
    ctx = RequestContext(task="viapoint", task_params={}, dmp=dmp, start=np.zeros(n_dofs),
                         goal=np.ones(n_dofs))
    m = request_to_msg(RolloutRequest("run", 0, 0, np.zeros((n_dofs, n_bases)), eps), ctx)
    back, _ = request_from_msg(m)
    assert np.array_equal(back.eps, eps)


@pytest.mark.parametrize(
    ("change", "reason"),
    [(lambda m: m.noise_basis.pop(), "noise_basis has 9 entries for 10 segments"),
     (lambda m: m.noise_basis.__setitem__(-1, 10), "noise_basis must be < n_bases = 10, got 10"),
     (lambda m: m.noise.pop(), r"noise has 39 values, expected 10 segments \* n_dofs = 40 \(basis form\)"),
     (lambda m: m.noise.__setitem__(3, float("nan")), "noise holds a non-finite value")],
)
def test_malformed_basis_form_noise_is_refused_naming_the_field(change, reason):
    from pi2_ros.contract import request_from_msg
    from pi2_ros.core.exploration import ExplorationConfig, make_exploration

    task = make_task("viapoint", {"n_dofs": 4})
    eps = make_exploration(ExplorationConfig(sigma=3.0), task.activations(), 4).sample(
        np.random.default_rng(2), 1, 0)[0]
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 4}, dmp=task.dmp(), start=task.start,
                         goal=task.goal)
    m = request_to_msg(RolloutRequest("run", 0, 0, task.initial_theta(), eps), ctx)
    change(m)
    with pytest.raises(ContractError, match=reason):
        request_from_msg(m)


def test_a_batch_carries_theta_and_dmp_once_and_gives_every_request_back_whole():
    from rclpy.serialization import deserialize_message, serialize_message

    from pi2_msgs.msg import RolloutRequestBatch
    from pi2_ros.contract import batch_requests, request_batch, request_from_msg
    from pi2_ros.core.exploration import ExplorationConfig, make_exploration

    task = make_task("viapoint", {"n_dofs": 5})
    eps = make_exploration(ExplorationConfig(kind="most_active", sigma=3.0), task.activations(), 5).sample(
        np.random.default_rng(4), 5, 0)
    theta = task.initial_theta()
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 5}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="e", nonce="n")
    other_ctx = RequestContext(**{**ctx.__dict__, "goal": ctx.goal + 0.1})  # another definition
    items = [(RolloutRequest("run", 0, k, theta, eps[k]), ctx) for k in range(3)]
    items.append((RolloutRequest("run", 0, 3, theta + 1.0, eps[3]), ctx))  # other parameters: its own
    items.append((RolloutRequest("run", 0, 4, theta, eps[4]), other_ctx))  # another DMP: its own
    singles = [request_to_msg(r, c) for r, c in items]
    batch = request_batch(items, DmpDefinitions())
    assert list(batch.theta) == list(singles[0].theta) and batch.dmp == singles[0].dmp
    assert [len(r.theta) for r in batch.requests] == [0, 0, 0, 50, 0]
    assert [r.dmp.n_dofs for r in batch.requests] == [0, 0, 0, 0, 5]
    raw = serialize_message(batch)
    assert len(raw) < sum(len(serialize_message(m)) for m in singles) * 0.75
    received = deserialize_message(raw, RolloutRequestBatch)
    back = batch_requests(received)
    assert back == singles  # each request as request_to_msg gives it alone
    assert received == deserialize_message(raw, RolloutRequestBatch)  # and the batch as it arrived
    for got, (request, _) in zip(back, items, strict=True):
        core, _ = request_from_msg(got)
        assert np.array_equal(core.theta, request.theta) and np.array_equal(core.eps, request.eps)


def test_a_batched_request_without_theta_anywhere_is_refused_naming_it():
    from pi2_msgs.msg import RolloutRequestBatch
    from pi2_ros.contract import batch_requests, request_from_msg

    task = make_task("viapoint", {"n_dofs": 2})
    m = _request(task, 0)
    m.theta = []
    (r,) = batch_requests(RolloutRequestBatch(requests=[m]))
    with pytest.raises(ContractError, match="theta has 0 values, expected n_dofs \\* n_bases = 2 \\* 10"):
        request_from_msg(r)


def test_a_trajectory_travels_with_its_columns_and_a_wrong_size_is_refused():
    from pi2_ros.contract import ContractError, result_from_msg, result_to_msg
    from pi2_ros.core.task import RolloutResult

    n_steps = 4
    traj = np.arange(n_steps * 3, dtype=float).reshape(n_steps, 3)
    result = RolloutResult("r", 0, 1, "ok", state_costs=np.ones(n_steps), terminal_cost=0.5, trajectory=traj)
    m = result_to_msg(result, "ex")
    assert m.trajectory_dofs == 3
    assert np.array_equal(result_from_msg(m, n_steps).trajectory, traj)
    m.trajectory_dofs = 2
    with pytest.raises(ContractError, match="12 values, expected one row of trajectory_dofs = 2"):
        result_from_msg(m, n_steps)
    without = result_to_msg(RolloutResult("r", 0, 1, "ok", state_costs=np.ones(n_steps)), "ex")
    assert without.trajectory_dofs == 0 and len(without.trajectory) == 0


def test_a_batch_is_accepted_as_its_requests_one_by_one_with_a_bad_one_refused_alone():
    """accept_requests converts what a batch's requests share once; each answer is accept_request's."""
    from rclpy.serialization import deserialize_message, serialize_message

    from pi2_msgs.msg import RolloutRequestBatch
    from pi2_ros.contract import accept_requests, batch_requests, request_batch

    task = make_task("viapoint", {"n_dofs": 3})
    n, d, b = task.dmp_config.n_steps, 3, task.dmp_config.n_bases
    rng = np.random.default_rng(0)
    theta = task.initial_theta()
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 3}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="e", nonce="n")
    items = [(RolloutRequest("run", 0, k, theta, rng.normal(size=(n, d, b))), ctx) for k in range(4)]
    sent = deserialize_message(serialize_message(request_batch(items)), RolloutRequestBatch)
    sent.requests[2].task = "dog"  # not served here: refused alone
    sent.requests[3].noise[0] = np.inf  # its own noise: refused alone
    ms = batch_requests(sent)
    got = accept_requests(ms, ["viapoint"], TaskCache(), DmpDefinitions())
    alone = []
    for m in ms:
        try:
            alone.append(accept_request(m, ["viapoint"], TaskCache(), DmpDefinitions()))
        except ContractError as exc:
            alone.append(exc)
    assert [type(g) for g in got] == [tuple, tuple, ContractError, ContractError]
    for g, a in zip(got, alone, strict=True):
        if isinstance(a, Exception):
            assert str(g) == str(a)
            continue
        (request, context, t), (request_a, context_a, t_a) = g, a
        assert np.array_equal(request.theta, request_a.theta) and np.array_equal(request.eps, request_a.eps)
        assert context.task_params == context_a.task_params and type(t) is type(t_a)
    assert "unknown task 'dog'" in str(got[2]) and "noise holds a non-finite value" in str(got[3])
    assert got[0][0].theta is got[1][0].theta  # the batch's theta converted once, shared read-only
    with pytest.raises(ValueError, match="read-only"):
        got[0][0].theta[0, 0] = 1.0


def test_a_bad_theta_the_batch_shares_refuses_every_request_that_takes_it():
    from pi2_msgs.msg import RolloutRequestBatch
    from pi2_ros.contract import accept_requests, batch_requests, request_batch

    task = make_task("viapoint", {"n_dofs": 2})
    n, b = task.dmp_config.n_steps, task.dmp_config.n_bases
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal)
    items = [(RolloutRequest("run", 0, k, task.initial_theta(), np.zeros((n, 2, b))), ctx) for k in range(3)]
    batch = request_batch(items)
    batch.theta[5] = np.nan
    got = accept_requests(batch_requests(RolloutRequestBatch(**{
        k: getattr(batch, k) for k in ("contract_version", "theta", "dmp", "requests")})),
        ["viapoint"], TaskCache())
    assert all(isinstance(g, ContractError) and "theta holds a non-finite value" in str(g) for g in got)
