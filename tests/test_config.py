"""The run definition: resolve() applies the task's and the updater's recommendations under the user's
settings; the recommendation file's look-up; every registered updater trains from the defaults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pi2_ros.config import SETTINGS, build_learner, resolve
from pi2_ros.core.executors import SerialExecutor
from pi2_ros.core.updaters import UPDATERS
from pi2_ros.recommended import RecommendedSettings
from pi2_ros.tasks import TaskCache, make_task, registered

ARM2 = {"task_params": {"n_dofs": 2}}


def test_the_recommended_settings_are_the_ones_the_benchmark_protocol_chose():
    """pi2 train / the learner node with no settings run what docs/benchmarks reports: every tuned
    (updater, DOF count) of docs/benchmarks/tuned.json, the arm's and the dog's, resolves to the protocol's
    run of that setting."""
    import json
    from pathlib import Path

    from pi2_ros.bench import protocol

    tuned = json.loads((Path(__file__).parents[1] / "docs/benchmarks/tuned.json").read_text())
    cases = [("viapoint", {"n_dofs": int(d)}, algo, entry)
             for d, table in tuned["viapoint"]["results"].items() for algo, entry in table.items()]
    cases += [("dog", {}, algo, entry) for algo, entry in tuned["dog"]["results"].items()]
    tasks = TaskCache()  # one per (task, parameters): the dog's scene setup is not repeated per updater
    for name, params, algo, entry in cases:
        task = tasks(name, params)
        coupling = task.exploration_couplings()["mirror"] if name == "dog" else None  # the dog was tuned so
        cfg = resolve(name, algo, {"task_params": params, "seed": 3, "run_id": "r"})
        ref = protocol.run_config(name, params, algo, entry["chosen"], 3, task, coupling=coupling)
        d = params.get("n_dofs")
        assert cfg.exploration.kind == ref.exploration.kind, (algo, d)
        np.testing.assert_allclose(cfg.exploration.sigma, ref.exploration.sigma, rtol=1e-6)
        assert (cfg.exploration.floor, cfg.exploration.schedule) == (ref.exploration.floor,
                                                                     ref.exploration.schedule)
        assert (cfg.learner.n_updates, cfg.learner.n_reuse) == (ref.learner.n_updates,
                                                                 ref.learner.n_reuse)
        for key, value in ref.algorithm_params.items():
            np.testing.assert_allclose(cfg.algorithm_params[key], value, rtol=1e-6)
        assert (cfg.exploration.coupled_to, cfg.exploration.coupling_sign) == (
            ref.exploration.coupled_to, ref.exploration.coupling_sign), (name, algo)


def test_the_recommended_file_holds_what_the_tuning_chose_for_both_tasks(tmp_path):
    """Writing the committed tuned.json's choices into a copy of pi2_sim/recommended.yaml (what
    `pi2 bench tune --recommended` does) changes no setting of either task and keeps the file's comments."""
    import json
    import shutil
    from pathlib import Path

    import yaml

    from pi2_ros.bench.tune import write_recommended

    repo = Path(__file__).parents[1]
    tuned = json.loads((repo / "docs/benchmarks/tuned.json").read_text())
    copy = tmp_path / "recommended.yaml"
    shutil.copy(repo / "pi2_sim/recommended.yaml", copy)
    for task in ("viapoint", "dog"):
        write_recommended(copy, task, tuned[task])
    committed = (repo / "pi2_sim/recommended.yaml").read_text()
    assert yaml.safe_load(copy.read_text()) == yaml.safe_load(committed)
    header = [line for line in committed.splitlines() if line.startswith("#")]
    assert header and [line for line in copy.read_text().splitlines() if line.startswith("#")] == header


def test_updaters_that_cannot_reuse_get_no_reuse():
    for name in ("reinforce", "gpomdp", "reinforce_kc", "enac", "cmaes"):
        assert not UPDATERS[name].accepts_reuse
        cfg = resolve("viapoint", name, ARM2)
        assert cfg.learner.n_reuse == 0 and cfg.learner.new_per_update == cfg.learner.n_rollouts == 10
    with pytest.raises(ValueError, match="cannot reuse roll-outs: n_reuse must be 0"):
        resolve("viapoint", "cmaes", {"n_reuse": 5})


def test_cmaes_gets_sigma0_from_the_run_sigma_and_the_task_steps():
    cfg = resolve("viapoint", "cmaes")
    n_steps = make_task("viapoint").dmp_config.n_steps
    assert cfg.algorithm_params["n_steps"] == n_steps
    assert cfg.algorithm_params["sigma"] == cfg.exploration.sigma  # sigma_factor 1 x the run's sigma
    assert resolve("viapoint", "cmaes", {"sigma": 4.0}).algorithm_params["sigma"] == 4.0
    assert resolve("viapoint", "pibb", {"sigma": 15.0, "algorithm_params": {"sigma_factor": 2.0}}
                   ).algorithm_params["sigma"] == 30.0
    with pytest.raises(ValueError, match="sigma_factor does not apply"):
        resolve("viapoint", "pi2", {"algorithm_params": {"sigma_factor": 2.0}})


def test_the_users_settings_win_over_the_recommendation():
    cfg = resolve("viapoint", "pi2", {**ARM2, "floor": 0.2, "sigma": [3.0], "schedule": "constant",
                                       "n_updates": 7, "seed": 4, "run_id": "mine"})
    e, learner = cfg.exploration, cfg.learner
    assert (e.floor, e.sigma, e.schedule) == (0.2, 3.0, "constant")
    assert (learner.n_updates, e.n_updates, cfg.seed, learner.run_id) == (7, 7, 4, "mine")
    mine = resolve("viapoint", "reinforce", {"algorithm_params": {"learning_rate": 9.0}})
    assert mine.algorithm_params == {"learning_rate": 9.0}


def test_the_dog_gets_its_protocol_and_mirrored_legs_unless_told_otherwise():
    cfg = resolve("dog", "pi2")
    assert cfg.learner.n_updates == 19 and cfg.exploration.decay == 0.85
    assert cfg.exploration.coupled_to == [0, 1, 2, 0, 1, 2, 6, 7, 8, 6, 7, 8]
    assert resolve("dog", "pi2", {"coupling": ""}).exploration.coupled_to is None
    with pytest.raises(ValueError, match="offers mirror"):
        resolve("dog", "pi2", {"coupling": "twist"})


def test_unknown_names_are_refused_with_what_exists():
    with pytest.raises(ValueError, match=r"installed tasks: .*dog.*viapoint"):
        resolve("no_such_task")
    with pytest.raises(ValueError, match=r"registered: .*cmaes"):
        resolve("viapoint", "no_such_updater")
    with pytest.raises(ValueError, match="unknown run settings \\['sigmaa'\\]"):
        resolve("viapoint", "pi2", {"sigmaa": 1.0})
    with pytest.raises(ValueError, match="bad parameters"):
        resolve("viapoint", "pi2", {"task_params": {"links": 3}})
    with pytest.raises(ValueError, match="n_reuse"):
        resolve("viapoint", "pi2", {"n_reuse": 11})


def test_pi2_sim_registers_its_tasks_through_the_entry_points():
    tasks = registered()
    assert {"viapoint", "dog"} <= set(tasks)
    assert tasks["viapoint"].build({"n_dofs": 3}).dmp_config.n_dofs == 3


def test_between_listed_dof_counts_numbers_are_interpolated_geometrically():
    table = RecommendedSettings({"pi2": {2: {"sigma": [10.0, 30.0], "floor": 0.5}, 10: {"sigma": 12.0},
                                         50: {"sigma": 7.0, "floor": 0.5, "algorithm_params": {"c": 10.0}}}})
    t = math.log(2) / math.log(5)
    assert table("pi2", 20)["sigma"] == pytest.approx(math.exp((1 - t) * math.log(12.0) + t * math.log(7.0)))
    t = math.log(5 / 2) / math.log(10 / 2)  # 2 links: [10, 30], one per joint: their mean stands for both
    assert table("pi2", 5)["sigma"] == [pytest.approx(20.0 ** (1 - t) * 12.0 ** t)]
    assert table("pi2", 1) == table("pi2", 2)  # held beyond the table
    assert table("pi2", 60)["floor"] == pytest.approx(0.5)


def test_recommendation_blocks_merge_in_order():
    table = RecommendedSettings({
        "*": {"*": {"schedule": "linear", "floor": 0.1}, 4: {"sigma": 2.0}},
        "x": {"*": {"floor": 0.3, "algorithm_params": {"a": 1}}, 4: {"algorithm_params": {"b": 2}}},
    })
    assert table("x", 4) == {"schedule": "linear", "floor": 0.3, "sigma": 2.0,
                             "algorithm_params": {"a": 1, "b": 2}}
    assert table("y", 4) == {"schedule": "linear", "floor": 0.1, "sigma": 2.0}
    with pytest.raises(ValueError, match="DOF count"):
        RecommendedSettings({"x": {"two": {}}})


@pytest.mark.parametrize("algo", sorted(UPDATERS))
def test_every_registered_updater_trains_from_the_defaults(algo):
    cfg = resolve("viapoint", algo, {"n_updates": 3})
    task = make_task(cfg.task, cfg.task_params)
    curve = build_learner(cfg, task, SerialExecutor(task)).learn()
    assert len(curve) == 4 and all(math.isfinite(c) for c in curve)


def test_every_setting_has_one_generic_default():
    cfg = resolve("viapoint", "pi2", {"task_params": {"n_dofs": 10}})
    assert cfg.learner.n_rollouts == SETTINGS["n_rollouts"]
    assert cfg.exploration.kind == SETTINGS["exploration"]
