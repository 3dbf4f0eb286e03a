"""`pi2 report`: learning curves of several bags on one figure, a summary table, and the movements."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from test_recording import sample_messages, write_bag

from pi2_msgs.msg import PolicyUpdate, RunInfo
from pi2_ros.config import RunConfig
from pi2_ros.contract import CONTRACT_VERSION, RequestContext, request_to_msg, result_to_msg
from pi2_ros.core.task import RolloutRequest, run_rollout
from pi2_ros.tasks import make_task
from pi2_ros.topics import REQUESTS, RESULTS, RUN_INFO, UPDATES

PNG = b"\x89PNG\r\n\x1a\n"


def dog_bag(path):
    """A one-update dog run: RunInfo, the initial evaluation (a real pybullet roll-out), one update."""
    task = make_task("dog", {})
    cfg = task.dmp_config
    config = RunConfig(task="dog", task_params={}, seed=1)
    config.learner.run_id = "dog-test"
    ctx = RequestContext(task="dog", task_params={}, dmp=task.dmp(), start=task.start, goal=task.goal)
    theta = task.initial_theta()
    req = RolloutRequest("dog-test", 0, -1, theta, np.zeros((cfg.n_steps, cfg.n_dofs, cfg.n_bases)),
                         evaluation=True)
    try:
        res = run_rollout(task, req)
    finally:
        task.close()
    cost = float(np.sum(res.state_costs) + res.terminal_cost)
    write_bag(path, [
        (RUN_INFO, RunInfo(contract_version=CONTRACT_VERSION, run_id="dog-test", task="dog", algorithm="pi2",
                           seed=1, config_yaml=config.to_yaml(), versions_yaml="contract: 1\n")),
        (REQUESTS, request_to_msg(req, ctx)),
        (RESULTS, result_to_msg(res, "ex0")),
        (UPDATES, PolicyUpdate(contract_version=CONTRACT_VERSION, run_id="dog-test", update=0,
                               algorithm="pi2", n_dofs=cfg.n_dofs, n_bases=cfg.n_bases,
                               theta=(theta + 0.01).reshape(-1), rollout_costs=[cost, cost * 1.1],
                               noiseless_cost=cost * 0.9)),
    ])


def test_report_compares_bags_and_draws_the_movements(tmp_path, capsys):
    from pi2_ros.cli import main

    write_bag(tmp_path / "arm_a", sample_messages(4))
    write_bag(tmp_path / "arm_b", sample_messages(2))
    dog_bag(tmp_path / "dog_a")
    out = tmp_path / "report"
    assert main(["report", str(tmp_path / "arm_a"), str(tmp_path / "arm_b"), str(tmp_path / "dog_a"),
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    curve = out / "learning_curve.png"
    assert curve.read_bytes()[:8] == PNG and curve.stat().st_size > 10_000
    for name in ("arm_a", "arm_b"):
        assert (out / f"movement_{name}.png").read_bytes()[:8] == PNG
    summary = (out / "summary.md").read_text()
    assert summary == printed.split("pi2 report: wrote")[0]
    rows = [line for line in summary.splitlines() if line.startswith("| arm_") or line.startswith("| dog_")]
    assert len(rows) == 3
    assert "| arm_a | rec-test | viapoint | pi2 | 7 | 4 |" in summary
    assert "| dog_a | dog-test | dog | pi2 | 1 | 1 |" in summary
    final = rows[0].split(" | ")[8]
    assert float(final) == 7.0  # the last update's noiseless cost (10 - 3)
    # the dog, drawn by its own render hook: initial and learned rows
    assert (out / "movement_dog_a.png").read_bytes()[:8] == PNG


def test_report_without_movements_is_just_curves_and_table(tmp_path, capsys):
    from pi2_ros.cli import main

    write_bag(tmp_path / "arm", sample_messages(2))
    assert main(["report", str(tmp_path / "arm"), "--out", str(tmp_path / "r"), "--no-movement"]) == 0
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["learning_curve.png", "summary.md"]
    capsys.readouterr()
