"""The comparison protocol (pi2_ros.bench.protocol, tune) and the paired statistics it reports with."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pi2_ros.bench import protocol
from pi2_ros.bench.paired import NO_DIFFERENCE, mean_interval, paired_difference, t975
from pi2_ros.core.updaters import UPDATERS


def test_tuning_seeds_are_disjoint_from_the_evaluation_seeds():
    for task, seeds in protocol.TUNING_SEEDS.items():
        assert not set(seeds) & set(protocol.EVALUATION_SEEDS), task
        protocol.check_seeds(task, list(protocol.EVALUATION_SEEDS))
        with pytest.raises(ValueError, match="tuning seeds"):
            protocol.check_seeds(task, [0, seeds[0]])


@pytest.mark.parametrize("n_dofs", [2, 10, 50])
def test_every_updater_gets_the_same_number_of_settings_and_the_same_budget(n_dofs):
    from pi2_sim.viapoint import ViaPointTask

    task = ViaPointTask(n_dofs=n_dofs)
    for shape in protocol.SHAPES:
        assert protocol.task_scale("viapoint", task, shape).mean() == pytest.approx(
            {2: 20.0, 10: 15.0, 50: 10.0}[n_dofs])
    for algo in UPDATERS:
        settings = protocol.grid("viapoint", algo, n_dofs)
        assert len(settings) == protocol.GRID_SIZE["viapoint"], algo
        assert len({json.dumps(s, sort_keys=True) for s in settings}) == len(settings), algo  # all distinct
        for s in settings:
            cfg = protocol.run_config("viapoint", {"n_dofs": n_dofs}, algo, s, 0, task)
            scale = protocol.task_scale("viapoint", task, s["shape"])
            lc = cfg.learner
            rollouts = lc.n_rollouts + (lc.n_updates - 1) * (lc.n_rollouts - lc.n_reuse)
            # never fewer roll-outs than the PI2 protocol's 505, and less than one more update beyond it
            assert protocol.BUDGET["viapoint"] <= rollouts < protocol.BUDGET["viapoint"] + lc.n_rollouts
            assert cfg.exploration.n_updates == lc.n_updates
            if algo in protocol.GRADIENT:
                assert cfg.exploration.kind == "gaussian_episodic" and lc.n_reuse == 0
            if algo in protocol.OWN_EXPLORATION:
                assert cfg.algorithm_params["n_steps"] == 51
                np.testing.assert_allclose(cfg.algorithm_params["sigma"], s["sigma_factor"] * scale)
            if not UPDATERS[algo].accepts_reuse:
                assert lc.n_reuse == 0
    runs = {protocol.runs_per_updater(t) for t in ("viapoint", "dog")}
    assert runs == {12 + 4 * 2, 4 + 2 * 1}


def test_ablations_are_their_updater_with_one_change_on_the_same_grid_and_only_run_when_named():
    from pi2_ros.tasks import make_task

    task = make_task("viapoint", {"n_dofs": 2})
    assert protocol.updater_names(["all"]) == protocol.updater_names(list(UPDATERS))  # no ablation in "all"
    for name, (base, changes) in protocol.VARIANTS.items():
        assert name not in UPDATERS and base in UPDATERS
        for mine, theirs in zip(protocol.grid("viapoint", name, 2), protocol.grid("viapoint", base, 2),
                                strict=True):
            assert mine == {**theirs, "params": {**theirs["params"], **changes}}
            cfg = protocol.run_config("viapoint", {"n_dofs": 2}, name, mine, 0, task)
            assert cfg.algorithm == base and cfg.algorithm_params == mine["params"]
    assert protocol.updater_names(["reinforce_trust", "reinforce"]) == ["reinforce", "reinforce_trust"]
    with pytest.raises(ValueError, match="ablations"):
        protocol.updater_names(["reinforce_typo"])


def test_successive_halving_runs_every_setting_once_and_the_finalists_on_every_seed():
    from pi2_ros.bench.tune import tune_one

    seeds = protocol.TUNING_SEEDS["viapoint"]
    calls = []

    def fake_run(jobs):  # final cost = grid index + seed offset, so setting 2 is best on every seed
        calls.extend(jobs)
        cost = dict(enumerate([5.0, 3.0, 1.0, 4.0, 2.5, 9.0, 2.0, 8.0, 7.0, 6.0, 9.5, 11.0]))
        return [{"failed": None, "curve": [100.0, cost[j["index"]] + 0.1 * (j["seed"] - seeds[0])]}
                if not (j["index"] == 6 and j["seed"] != seeds[0]) else {"failed": "diverged", "curve": None}
                for j in jobs]

    entry = tune_one("viapoint", "pi2", 2, fake_run)
    assert len(calls) == protocol.runs_per_updater("viapoint")
    assert entry["finalists"] == [1, 2, 4, 6]  # the four lowest on the first seed, in grid order
    for i, row in enumerate(entry["grid"]):
        assert row["seeds"] == (list(seeds) if i in entry["finalists"] else [seeds[0]])
    assert entry["grid"][6]["mean"] is None and entry["grid"][6]["failed"] == ["diverged"] * 2
    assert entry["chosen_index"] == 2 and entry["chosen"] == protocol.grid("viapoint", "pi2", 2)[2]
    assert protocol.choose({0: [1.0, math.nan], 3: [2.0, 2.0]}) == 3  # a failed run counts as +inf


def test_tuning_some_updaters_keeps_the_others_entries_and_writes_the_recommended_rows(tmp_path, monkeypatch):
    import argparse
    import json

    import yaml

    from pi2_ros.bench import tune, viapoint

    def fake_run_jobs(jobs, workers=2, quiet=False):  # setting k ends at cost 10 + k: the first is chosen
        return [{"failed": None, "curve": [100.0, 10.0 + j["index"]]} for j in jobs]

    monkeypatch.setattr(viapoint, "run_jobs", fake_run_jobs)
    parser = argparse.ArgumentParser()
    tune.add_arguments(parser)
    settings, rec = tmp_path / "tuned.json", tmp_path / "recommended.yaml"
    rec.write_text("# kept\nviapoint:\n  '*':\n    '*': {schedule: linear}\n  enac:\n    50: {sigma: 10.0}\n")
    for algo in ("pi2", "enac"):
        argv = ["--algo", algo, "--dofs", "50", "--json", str(settings), "--recommended", str(rec), "--quiet"]
        assert tune.run(parser.parse_args(argv)) == 0
    section = json.loads(settings.read_text())["viapoint"]
    assert set(section["results"]["50"]) == {"pi2", "enac"}  # the second invocation kept the first's entry
    assert [i["updaters"] for i in section["protocol"]["invocations"]] == [["pi2"], ["enac"]]
    assert section["protocol"]["updaters"] == ["pi2", "enac"]
    written = yaml.safe_load(rec.read_text())["viapoint"]
    assert written["*"] == {"*": {"schedule": "linear"}} and rec.read_text().startswith("# kept\n")
    chosen = protocol.grid("viapoint", "enac", 50)[0]
    assert written["enac"][50]["algorithm_params"] == chosen["params"]  # the untuned row was replaced
    assert written["pi2"][50]["n_updates"] == 100


def test_t_quantiles_and_the_interval_of_a_mean():
    assert t975(9) == pytest.approx(2.2622, abs=1e-4)
    assert t975(4) == pytest.approx(2.7764, abs=1e-4)
    assert t975(60) == pytest.approx(2.0003, abs=2e-4)
    assert t975(1000) == pytest.approx(1.9623, abs=2e-4)
    m = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    assert m["mean"] == 3.0 and m["std"] == pytest.approx(np.sqrt(2.5))
    assert m["high_95"] - 3.0 == pytest.approx(2.7764 * np.sqrt(2.5) / np.sqrt(5), rel=1e-4)
    with pytest.raises(ValueError):
        mean_interval([1.0])


def test_paired_difference_states_an_order_only_where_the_interval_excludes_zero():
    rng = np.random.default_rng(0)
    base = rng.normal(100.0, 10.0, 10)  # seed-to-seed spread shared by both methods
    clearly = paired_difference(base + 5.0 + rng.normal(0, 0.5, 10), base, ("a", "b"))
    assert clearly["verdict"] == "b lower" and clearly["low_95"] > 0
    assert clearly["boot_low_95"] > 0 and clearly["pairs"] == 10
    assert paired_difference(base - 5.0, base + rng.normal(0, 0.5, 10), ("a", "b"))["verdict"] == "a lower"
    noise = paired_difference(base + np.tile([3.0, -3.0], 5), base, ("a", "b"))  # differences of mean 0
    assert noise["low_95"] < 0 < noise["high_95"] and noise["verdict"] == NO_DIFFERENCE
    assert paired_difference(base, base + 1.0) == paired_difference(base, base + 1.0)  # seeded bootstrap
    with pytest.raises(ValueError, match="equally long"):
        paired_difference([1.0, 2.0], [1.0])


def test_speed_counts_the_rollouts_to_the_threshold_and_the_runs_that_never_reach_it():
    from pi2_ros.bench.viapoint import speed

    rollouts = [0, 10, 20, 30]
    fast = {"algo": "a", "curve_rollouts": rollouts, "curves": [[9, 4, 2, 1.0], [9, 3, 1.5, 1.0]],
            "final": {"mean": 1.0}}
    slow = {"algo": "b", "curve_rollouts": rollouts, "curves": [[9, 8, 6, 2.0], [9, 5, 1.04, 1.0]],
            "final": {"mean": 1.5}}
    s = speed([fast, slow])
    assert s["threshold"] == pytest.approx(1.05) and s["best_algo"] == "a"
    assert s["per_algo"]["a"]["rollouts"] == [30, 30]
    assert s["per_algo"]["b"]["rollouts"] == [None, 20] and s["per_algo"]["b"]["reached"] == 1


def test_the_optimum_search_scores_with_the_tasks_own_cost_and_descends(tmp_path):
    """``pi2 bench optimum`` evaluates CMA-ES's population in one batch: its best cost must be the task's own
    noiseless cost of the best theta (cost_breakdown), and below theta0's."""
    import subprocess
    import sys

    from pi2_ros.bench.optimum import find_minimum

    run = find_minimum(2, 0.5, seed=1, max_evals=2000)
    assert run["cost"] == pytest.approx(run["terms"]["total"], rel=1e-12)
    assert run["terms"]["total"] == pytest.approx(
        run["terms"]["via"] + run["terms"]["acceleration"] + run["terms"]["control"], rel=1e-12)
    assert run["cost"] < 0.5 * run["initial_cost"]
    assert run["evaluations"] <= 2000 + 20  # stops within one population of the limit
    assert not run["converged"]  # 2000 evaluations do not reach cma's tolerances at 2 DOF (~16000 do)
    out = tmp_path / "optimum.json"
    done = subprocess.run([sys.executable, "-m", "pi2_ros.cli", "bench", "optimum", "--dofs", "2",
                           "--sigma0", "0.5", "0.2", "--max-evals", "600", "--json", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    figures = json.loads(out.read_text())["optimum"]["2"]
    assert len(figures["runs"]) == 2 and figures["cost"] == min(r["cost"] for r in figures["runs"])
    assert not figures["converged"] and "2 DOF: upper bound of the minimum (not converged)" in done.stdout
