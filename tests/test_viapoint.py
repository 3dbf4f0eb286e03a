"""The via-point arm: kinematics, goal, cost terms of eq. (24)."""

import numpy as np
import pytest

from pi2_sim.viapoint import ViaPointTask, end_effector, goal_angles, joint_positions


@pytest.mark.parametrize("d", [2, 10, 50])
def test_start_and_goal_geometry(d):
    assert end_effector(np.zeros(d)) == pytest.approx([1.0, 0.0])
    tip = end_effector(goal_angles(d))
    assert tip[0] == pytest.approx(0.0, abs=1e-12)  # the semicircle's tip touches the y axis
    pts = joint_positions(goal_angles(d))
    assert pts.shape == (d + 1, 2)
    assert pts[0] == pytest.approx([0, 0])
    assert pts[-1] == pytest.approx(tip)
    # Links have length 1/d.
    assert np.allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1), 1.0 / d)


def test_kinematics_batch_shapes():
    a = np.random.default_rng(0).standard_normal((7, 4, 3))
    assert end_effector(a).shape == (7, 4, 2)
    assert joint_positions(a).shape == (7, 4, 4, 2)
    assert np.allclose(joint_positions(a)[..., -1, :], end_effector(a))


def test_initial_policy_follows_min_jerk_to_goal():
    task = ViaPointTask(n_dofs=10)
    tr = task.simulate(np.broadcast_to(task.initial_theta(), (51, 10, 10)))
    assert np.abs(tr.y[-1] - task.goal).max() < 0.05 * np.pi / 10
    assert np.abs(tr.y - task.demonstration).max() < 0.05 * np.pi / 10


def test_cost_terms_and_weights():
    task = ViaPointTask(n_dofs=3)
    assert task.joint_weights == pytest.approx(np.array([3, 2, 1]) / 6)
    assert task.control_weights() == pytest.approx(np.array([3, 2, 1]) / 6 * 0.01)
    tr = task.simulate(np.broadcast_to(task.initial_theta(), (51, 3, 10)))
    terms = task.cost(tr)
    assert terms.state_costs.shape == (51,)
    assert terms.terminal_cost == 0.0
    err = np.sum((np.array([0.5, 0.5]) - end_effector(tr.y[30])) ** 2)
    assert terms.measurements["via_cost"] == pytest.approx(1e8 * err * 0.01)
    acc = 0.1 * (tr.ydd**2) @ task.joint_weights * 0.01
    assert terms.state_costs[30] == pytest.approx(acc[30] + 1e8 * err * 0.01)
    assert np.delete(terms.state_costs, 30) == pytest.approx(np.delete(acc, 30))


def test_breakdown_sums_and_per_step_scale():
    task = ViaPointTask(n_dofs=10)
    b = task.cost_breakdown(task.initial_theta())
    assert b["total"] == pytest.approx(b["via"] + b["acceleration"] + b["control"])
    raw = ViaPointTask(n_dofs=10, scale_by_dt=False).cost_breakdown(task.initial_theta())
    assert raw["total"] == pytest.approx(100 * b["total"])


def test_bad_config():
    with pytest.raises(ValueError, match="acc_term"):
        ViaPointTask(acc_term="jerk")
    with pytest.raises(ValueError, match="via_time"):
        ViaPointTask(via_time=2.0)


def test_bench_reads_the_tuned_settings_and_reports_with_intervals(tmp_path):
    import argparse
    import json

    from pi2_ros.bench import protocol
    from pi2_ros.bench import viapoint as bench

    tuned = tmp_path / "tuned.json"
    chosen = {a: {"chosen": protocol.grid("viapoint", a, 2)[0]} for a in ("pi2", "pibb")}
    tuned.write_text(json.dumps({"viapoint": {"results": {"2": chosen}}}))
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    out = tmp_path / "r.json"
    argv = ["--algo", "pi2", "pibb", "--dofs", "2", "--seeds", "2", "--tuned", str(tuned), "--json", str(out),
            "--out", str(tmp_path), "--workers", "1", "--quiet"]
    assert bench.run(parser.parse_args(argv)) == 0
    data = json.loads(out.read_text())
    entries = {e["algo"]: e for e in data["entries"]}
    assert set(entries) == {"pi2", "pibb"} and entries["pi2"]["seeds"] == [0, 1]
    assert entries["pi2"]["rollouts"] == 505 and entries["pibb"]["rollouts"] == 510
    f = entries["pi2"]["final"]
    assert f["low_95"] <= f["mean"] <= f["high_95"] and f["n"] == 2
    assert entries["pi2"]["setting"] == chosen["pi2"]["chosen"]
    (c,) = data["comparisons"]
    assert c["verdict"] in ("pi2 lower", "pibb lower", "no difference measured")
    assert set(data["speed"]["2"]["per_algo"]) == {"pi2", "pibb"}
    assert (tmp_path / "viapoint_learning_curves_2dof.png").stat().st_size > 0
    assert (tmp_path / "viapoint_paths_2dof.png").stat().st_size > 0
    # entries run separately and merged compare as if run together
    for i, e in enumerate(data["entries"]):
        (tmp_path / f"part{i}.json").write_text(json.dumps({**data, "entries": [e]}))
    merged = tmp_path / "merged.json"
    parts = [str(tmp_path / "part0.json"), str(tmp_path / "part1.json")]
    assert bench.run(parser.parse_args(["--merge", *parts, "--json", str(merged)])) == 0
    assert json.loads(merged.read_text())["comparisons"] == data["comparisons"]
    assert bench.run(parser.parse_args(["--merge", parts[0], parts[0]])) == 2  # the same entry twice
    # reporting on a tuning seed, an unknown updater, a missing settings file: refused with a message
    assert bench.run(parser.parse_args(["--algo", "pi2", "--dofs", "2", "--seeds", "2", "--first-seed", "100",
                                        "--tuned", str(tuned)])) == 2
    assert bench.run(parser.parse_args(["--algo", "nope", "--tuned", str(tuned)])) == 2
    assert bench.run(parser.parse_args(["--tuned", str(tmp_path / "none.json")])) == 2


def test_vectorised_executor_gives_the_serial_executors_results_bit_for_bit():
    from pi2_ros.core.executors import SerialExecutor, VectorisedExecutor
    from pi2_ros.core.task import RolloutRequest

    task = ViaPointTask(n_dofs=3)
    rng = np.random.default_rng(0)
    theta = task.initial_theta()
    n = task.dmp_config.n_steps
    shape = (n, *theta.shape)
    requests = [RolloutRequest("r", 0, k, theta, 10 * rng.standard_normal(shape)) for k in range(4)]
    requests.append(RolloutRequest("r", 0, 4, theta, np.zeros((n, *theta.shape)), evaluation=True))
    serial = SerialExecutor(task).execute(requests)
    vectorised = VectorisedExecutor(task).execute(requests)
    for a, b in zip(serial, vectorised, strict=True):
        assert (a.index, a.status) == (b.index, b.status)
        np.testing.assert_array_equal(a.state_costs, b.state_costs)
        assert a.measurements == b.measurements and a.terminal_cost == b.terminal_cost
    bad = [*requests[:2], RolloutRequest("r", 0, 2, theta, np.full((n, *theta.shape), np.nan))]
    results = VectorisedExecutor(task).execute(bad)  # one bad roll-out fails alone
    assert [r.status for r in results] == ["ok", "ok", "failed"]


def test_batch_executor_runs_a_batch_in_one_pass_only_where_that_gives_the_same_results():
    from pi2_ros.core.executors import SerialExecutor, VectorisedExecutor, batch_executor, vectorises

    class Seeded(ViaPointTask):
        def reset(self, seed=None):  # randomness of its own: reset before each roll-out, one at a time
            self.last_seed = seed

    arm = ViaPointTask(n_dofs=2)
    assert vectorises(arm) and isinstance(batch_executor(arm), VectorisedExecutor)
    # a trajectory is kept only one roll-out at a time; a seeded task is reset per roll-out
    assert isinstance(batch_executor(arm, keep_trajectory=True), SerialExecutor)
    seeded = Seeded(n_dofs=2)
    assert not vectorises(seeded) and isinstance(batch_executor(seeded), SerialExecutor)
