"""Run keys and signatures: what a signature covers, what a key file must be."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from pi2_msgs.msg import ExecutorStatus, RolloutRequestBatch, RolloutResult
from pi2_ros.contract import RequestContext, request_batch
from pi2_ros.core.task import RolloutRequest
from pi2_ros.signing import KeyFileError, RunKey, create_key_file, default_key_path, load_key
from pi2_ros.tasks import make_task


def _result() -> RolloutResult:
    return RolloutResult(run_id="r", update=3, rollout=1, attempt=0, executor_id="arm_a",
                         state_costs=[1.0, 2.0], terminal_cost=0.5, measurement_names=["err"],
                         measurement_values=[0.1])


def _batch() -> RolloutRequestBatch:
    task = make_task("viapoint", {"n_dofs": 2})
    n = task.dmp_config.n_steps
    ctx = RequestContext(task="viapoint", task_params={"n_dofs": 2}, dmp=task.dmp(), start=task.start,
                         goal=task.goal, executor_id="arm_a", nonce="abc")
    eps = np.zeros((n, 2, 10))
    eps[:, 0, 3] = 0.5
    return request_batch([(RolloutRequest("r", 0, i, task.initial_theta(), eps), ctx) for i in range(3)])


def test_a_signature_verifies_with_its_key_only_and_in_its_context():
    key, other = RunKey.generate(), RunKey.generate()
    m = key.sign(_result(), "nonce1")
    assert len(m.signature) == 64
    assert key.verify(m, "nonce1")
    assert not key.verify(m, "nonce2"), "a result for another learner start must not verify"
    assert not other.verify(m, "nonce1")
    assert key.key_id != other.key_id and len(key.key_id) == 8


@pytest.mark.parametrize(("field", "value"), [
    ("run_id", "s"), ("update", 4), ("rollout", 2), ("attempt", 1), ("executor_id", "rogue"), ("status", 1),
    ("message", "x"), ("state_costs", [1.0, 2.5]), ("terminal_cost", 0.25), ("measurement_names", ["e"]),
    ("measurement_values", [0.2]), ("trajectory", [0.0]), ("execution_time", 1.0), ("contract_version", 99),
])
def test_changing_any_field_of_a_result_breaks_its_signature(field, value):
    key = RunKey.generate()
    m = key.sign(_result(), "n")
    setattr(m, field, value)
    assert not key.verify(m, "n"), field


def test_a_batch_signature_covers_every_request_in_it():
    key = RunKey.generate()
    batch = key.sign(_batch())
    assert key.verify(batch)
    for change in (lambda b: setattr(b.requests[1], "seed", 7),
                   lambda b: b.requests[2].noise.__setitem__(0, 0.25),
                   lambda b: setattr(b.requests[0], "nonce", "abd"),
                   lambda b: b.theta.__setitem__(3, 1.0),
                   lambda b: setattr(b.dmp, "dt", 0.02),
                   lambda b: b.requests.append(b.requests[0])):
        tampered = _batch()
        tampered.signature = batch.signature
        assert key.verify(tampered)
        change(tampered)
        assert not key.verify(tampered)


def test_a_signature_is_not_valid_for_another_message_type():
    key = RunKey.generate()
    status = key.sign(ExecutorStatus())
    result = RolloutResult()
    result.signature = status.signature
    assert key.verify(status) and not key.verify(result)


def test_malformed_signatures_do_not_verify():
    key = RunKey.generate()
    m = _result()
    for signature in ("", "00", "é" * 64, "g" * 64, "0" * 65):
        m.signature = signature
        assert not key.verify(m)


def test_key_files(tmp_path, monkeypatch):
    path = create_key_file(tmp_path / "k" / "run.key")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    key = load_key(path)
    assert load_key(path).key_id == key.key_id
    with pytest.raises(FileExistsError):
        create_key_file(path)  # never replaces a key in use
    with pytest.raises(KeyFileError, match="No such file"):
        load_key(tmp_path / "missing.key")  # a named key file is never created by loading it
    os.chmod(path, 0o644)
    with pytest.raises(KeyFileError, match=r"open to other users.*chmod 600"):
        load_key(path)
    bad = tmp_path / "bad.key"
    bad.write_text("not hex\n")
    os.chmod(bad, 0o600)
    with pytest.raises(KeyFileError, match="64 hex digits"):
        load_key(bad)
    # the default key: created on first use under ROS_HOME, the same one afterwards
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "roshome"))
    assert not default_key_path().exists()
    first = load_key("")
    assert default_key_path() == tmp_path / "roshome" / "pi2" / "run.key"
    assert load_key("").key_id == first.key_id
