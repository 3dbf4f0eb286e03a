"""`pi2 train --resume`: a run continued from its bag gives the uninterrupted run's curve, bit for bit."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rosprocs import start_executor, start_learner, start_test_node
from test_recover import KILLED

from pi2_ros.config import RunConfig, build_learner
from pi2_ros.contract import RequestContext, request_to_msg, result_to_msg
from pi2_ros.core.executors import SerialExecutor
from pi2_ros.recording.resume import ResumeExecutor, ResumeMismatch, default_bag
from pi2_ros.recording.run import load_run
from pi2_ros.tasks import make_task


class Capture:
    """Executor that runs in process and keeps each (request msg, result msg), as a bag would."""

    def __init__(self, task, params):
        self.inner = SerialExecutor(task)
        self.ctx = RequestContext(task="viapoint", task_params=params, dmp=task.dmp(), start=task.start,
                                  goal=task.goal, executor_id="ex0")
        self.seen: dict[tuple[int, int], tuple[object, object]] = {}

    def execute(self, requests):
        results = self.inner.execute(requests)
        for req, res in zip(requests, results, strict=True):
            self.seen[(req.update, req.index)] = (request_to_msg(req, self.ctx), result_to_msg(res, "ex0"))
        return results


def _config(seed: int = 3, n_updates: int = 8) -> RunConfig:
    cfg = RunConfig(task="viapoint", task_params={"n_dofs": 3}, seed=seed)
    cfg.learner.n_updates = n_updates
    cfg.exploration.sigma = 5.0
    return cfg


def test_resume_executor_replays_then_hands_over_and_the_curve_is_unchanged():
    params = {"n_dofs": 3}
    task = make_task("viapoint", params)
    full = Capture(task, params)
    learner = build_learner(_config(), task, full)
    curve = learner.learn()
    # what a bag killed during update 4 holds: everything before, and two roll-outs of update 4
    kept = {k: v for k, v in full.seen.items() if k[0] < 4 or (k[0] == 4 and 0 <= k[1] < 2) or k == (4, -1)}
    resume = ResumeExecutor(kept, task.dmp_config.n_steps, live=SerialExecutor(task))
    resumed = build_learner(_config(), task, resume)
    assert resumed.learn() == curve  # bit for bit
    np.testing.assert_array_equal(resumed.theta, learner.theta)
    assert resume.replayed == len(kept)
    assert resume.handover == (4, 2)
    assert resume.live_rollouts == len(full.seen) - len(kept)


def test_resume_refuses_a_learner_that_is_not_the_recorded_one():
    params = {"n_dofs": 3}
    task = make_task("viapoint", params)
    full = Capture(task, params)
    build_learner(_config(seed=3, n_updates=2), task, full).learn()
    replay = ResumeExecutor(full.seen, task.dmp_config.n_steps)
    other = build_learner(_config(seed=4, n_updates=2), task, replay)
    with pytest.raises(ResumeMismatch, match="differs from the recorded request"):
        other.learn()


def _learner(tmp_path: Path, name: str, **params: object):
    return start_learner(tmp_path, name, **KILLED, n_updates=8, **params)


def test_resumed_run_over_ros_equals_the_uninterrupted_run(after_sigkill, procs, tmp_path, capsys):
    from pi2_ros.cli import main

    ex0 = start_executor(tmp_path, "ex0")
    procs.append(ex0)
    full = _learner(tmp_path, "full", bag=tmp_path / "full")
    procs.append(full)
    assert full.wait(60) == 0, full.output()
    ex0.stop()
    # served alone by an executor that takes 0.2 s a roll-out (about 1.2 s an update, the same results), the
    # killed run is still running when the kill lands however late the test reads "update 3/"
    slow = start_test_node(tmp_path, "slow", "slow_executor.py", "slow", "0.2")
    procs.append(slow)
    killed = _learner(tmp_path, "killed", bag=tmp_path / "killed")
    procs.append(killed)
    assert killed.wait_for_output("update 3/", 60), killed.output()
    killed.kill()
    slow.stop()
    assert main(["bag", "recover", str(tmp_path / "killed")]) == 0
    procs.append(start_executor(tmp_path, "ex1"))
    resumed = _learner(tmp_path, "resumed", bag=tmp_path / "resumed", resume_from=tmp_path / "killed")
    procs.append(resumed)
    assert resumed.wait(60) == 0, resumed.output()
    assert "resuming run killed from" in resumed.output()
    a, k, b = load_run(tmp_path / "full"), load_run(tmp_path / "killed"), load_run(tmp_path / "resumed")
    assert 3 <= len(k.updates) < 8
    assert len(a.updates) == len(b.updates) == 8
    for ua, ub in zip(a.updates, b.updates, strict=True):
        assert ua.update == ub.update
        assert ua.theta.tobytes() == ub.theta.tobytes()
        assert ua.rollout_costs.tobytes() == ub.rollout_costs.tobytes()
        assert np.float64(ua.noiseless_cost).tobytes() == np.float64(ub.noiseless_cost).tobytes()
    assert b.config.to_dict() == k.config.to_dict()
    assert b.custom_data["pi2.resumed_from"] == str(tmp_path / "killed")
    # the new bag holds the whole run: every roll-out of the uninterrupted run, with the same costs
    acc_a, acc_b = a.accepted(), b.accepted()
    assert acc_a.keys() == acc_b.keys()
    for key, (_, res) in acc_a.items():
        assert res.state_costs.tobytes() == acc_b[key][1].state_costs.tobytes()


def test_train_resume_names_a_bad_bag(tmp_path):
    from pi2_ros import train

    parser = argparse.ArgumentParser()
    train.add_arguments(parser)
    args = parser.parse_args(["--resume", str(tmp_path / "missing")])
    with pytest.raises(SystemExit, match=r"--resume: .*missing: no such bag"):
        train.run(args)
    (tmp_path / "x").mkdir()
    assert default_bag(tmp_path / "x") == tmp_path / "x-resumed"
    (tmp_path / "x-resumed").mkdir()
    assert default_bag(tmp_path / "x") == tmp_path / "x-resumed-2"
