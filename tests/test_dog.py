"""The pybullet robot-dog gap jump: determinism, the demonstration and its DMP fit, cost terms, bad input."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest

pytest.importorskip("pybullet")

from pi2_ros.core.task import RolloutRequest, run_rollout
from pi2_sim import dog_demonstration as demo
from pi2_sim import dog_scene as D
from pi2_sim.dog import DogRollout, DogTask


def _noise(task, seed: int, sigma: float = 300.0) -> np.ndarray:
    from pi2_ros.core.exploration import MostActiveBasisExploration

    expl = MostActiveBasisExploration(task.activations(), D.N_DOFS, sigma)
    return expl.sample(np.random.default_rng(seed), 1, 0)[0]


# --- determinism ------------------------------------------------------------------------------------------


def test_identical_inputs_give_bit_identical_costs_across_fresh_tasks(dog_task):
    eps = _noise(dog_task, 3)
    req = RolloutRequest("r", 0, 0, dog_task.initial_theta(), eps)
    first = run_rollout(dog_task, req)
    again = run_rollout(dog_task, req)  # same scene, restored state
    other = DogTask()
    try:
        fresh = run_rollout(other, req)  # a second pybullet client built from scratch
    finally:
        other.close()
    assert first.ok, first.message
    for res in (again, fresh):
        assert res.ok
        assert np.array_equal(res.state_costs, first.state_costs)
        assert res.terminal_cost == first.terminal_cost
        assert res.measurements == first.measurements


# --- scene ------------------------------------------------------------------------------------------------


def test_gap_is_littledogs_scaled_by_mass_cube_root():
    assert D.SCALE == pytest.approx((12.458 / 2.5) ** (1 / 3))
    assert D.GAP_M == pytest.approx(0.24)
    assert D.FAR_EDGE_X - D.NEAR_EDGE_X == pytest.approx(D.GAP_M)
    assert D.GOAL_X > D.FAR_EDGE_X


# --- demonstration ----------------------------------------------------------------------------------------


def test_demonstration_barely_makes_it_front_across_hind_on_near_side(dog_task):
    y, _, _ = demo.demo_trajectory()
    st = dog_task.sim.rollout(demo.hold_to_duration(y))
    front, hind = st.final_feet[:2], st.final_feet[2:]
    assert np.all(front[:, 0] > D.FAR_EDGE_X + 0.1)  # front feet on the far platform
    assert np.all(front[:, 2] > -0.01)
    assert np.all(hind[:, 0] < D.NEAR_EDGE_X)  # hind feet still on the near platform
    assert np.all(hind[:, 2] > -0.01)
    assert D.NEAR_EDGE_X < st.nose[-1, 0] < D.FAR_EDGE_X + 0.1  # the body straddles the gap
    assert st.min_x < D.NEAR_EDGE_X
    assert np.abs(st.rpy[:, 0]).max() < D.ROLL_THRESHOLD
    assert np.abs(st.rpy[:, 2]).max() < D.YAW_THRESHOLD


def test_fitted_dmps_reproduce_the_demonstrations_landing(dog_task):
    theta = dog_task.initial_theta()
    assert theta.shape == (D.N_DOFS, 50)
    traj, plan = dog_task.plan(theta)
    assert np.abs(traj.y - dog_task.demo_y).max() < 0.005  # rad
    assert plan.shape == (D.N_STEPS, D.N_DOFS)
    y, _, _ = demo.demo_trajectory()
    ref = dog_task.sim.rollout(demo.hold_to_duration(y))
    fit = dog_task.simulate(theta).sim
    assert abs(fit.nose[-1, 0] - ref.nose[-1, 0]) < 0.01  # m
    assert np.abs(fit.final_feet[:, 0] - ref.final_feet[:, 0]).max() < 0.02
    assert np.all(fit.final_feet[2:, 0] < D.NEAR_EDGE_X)
    assert np.all(fit.final_feet[:2, 0] > D.FAR_EDGE_X)


def test_forcing_term_fit_alone_misses_the_landing_which_is_why_positions_are_fitted():
    t = DogTask(fit_method="lstsq")
    try:
        traj, _ = t.plan(t.initial_theta())
        assert np.abs(traj.y - t.demo_y).max() > 0.01
    finally:
        t.close()


def test_spline_is_c2_and_passes_through_the_nodes():
    nodes = demo.DEMO_NODES
    times, values = nodes.times(), nodes.joint_nodes()
    y, yd, ydd = demo.spline(times, values, times)
    assert np.allclose(y, values)
    assert np.allclose(yd, 0.0)
    assert np.allclose(ydd, 0.0)
    t = np.linspace(0, 1, 2001)
    y, yd, _ = demo.spline(times, values, t)
    assert np.allclose(np.gradient(y, t, axis=0), yd, atol=0.05)
    # joints from (a, k): standing is a = 0, k = 1.6 -> q = [0, 0.8, -1.6] per leg
    assert np.allclose(values[0], D.STAND_Q)


# --- cost -------------------------------------------------------------------------------------------------


def test_angle_penalties_match_the_paper():
    assert D.angle_penalty(np.array([0.2, -0.3, 0.5, -0.7]), 0.3).tolist() == pytest.approx(
        [0.0, 0.0, 100 * 0.2**2, 100 * 0.4**2]
    )
    assert D.angle_penalty(np.array([0.05, 0.3]), 0.1).tolist() == pytest.approx([0.0, 100 * 0.2**2])


def test_terminal_cost_is_50000_squared_distance_to_goal():
    assert D.terminal_cost(D.GOAL_X) == 0.0
    assert D.terminal_cost(D.GOAL_X - 0.5) == pytest.approx(50000 * 0.25)
    assert D.terminal_cost(0.3, goal_x=1.0) == pytest.approx(50000 * 0.49)


def test_state_costs_on_hand_made_states():
    roll = np.array([0.0, 0.4, -0.5])
    yaw = np.array([0.2, 0.0, -0.1])
    acc = np.array([[1000.0] + [0.0] * 11, [0.0] * 12, [100.0] * 12])
    q, angles, accs = D.state_costs(roll, yaw, acc)
    assert angles == pytest.approx([100 * 0.1**2, 100 * 0.1**2, 100 * 0.2**2])
    assert accs == pytest.approx([1e-6 * 1e6, 0.0, 1e-6 * 12 * 1e4])
    assert q == pytest.approx(angles + accs)


def test_task_cost_on_a_hand_made_rollout(dog_task):
    n = dog_task.dmp_config.n_steps
    m = D.N_STEPS
    rpy = np.zeros((m, 3))
    rpy[10, 0] = 0.5  # roll 0.2 above threshold at control step 11 = DMP sample 11
    rpy[m - 1, 2] = 0.3  # yaw 0.2 above threshold in the hold phase: counted at the last sample
    nose = np.zeros((m, 3))
    nose[-1, 0] = D.GOAL_X - 0.1
    feet = np.array([[1.0, 0, 0], [1.0, 0, 0], [0.7, 0, 0], [0.7, 0, 0]])
    st = D.DogStates(
        t=np.arange(1, m + 1) * D.DT,
        q=np.zeros((m, 12)),
        q_des=np.zeros((m, 12)),
        base_pos=np.zeros((m, 3)),
        rpy=rpy,
        nose=nose,
        min_x=D.FAR_EDGE_X + 0.05,
        min_z=0.0,
        final_feet=feet,
        landing=D.Landing(100, 0.9, 1.0, ("FL_toe", "FR_toe"), 0.7, 0.95, False, False),
    )
    ydd = np.zeros((n, 12))
    ydd[5, 3] = 2000.0
    terms = dog_task.cost(DogRollout(y=np.zeros((n, 12)), ydd=ydd, sim=st))
    assert terms.state_costs.shape == (n,)
    assert terms.state_costs[11] == pytest.approx(100 * 0.2**2)
    assert terms.state_costs[5] == pytest.approx(1e-6 * 2000.0**2)
    assert terms.state_costs[-1] == pytest.approx(100 * 0.2**2)
    assert terms.state_costs.sum() == pytest.approx(4.0 + 4.0 + 4.0)
    assert terms.terminal_cost == pytest.approx(50000 * 0.01)
    assert terms.measurements["across"] == 1.0
    assert terms.measurements["nose_x"] == pytest.approx(D.GOAL_X - 0.1)
    assert terms.measurements["touchdown_x"] == 0.9 and terms.measurements["feet_first"] == 1.0
    # across is judged over the whole landing: a knee first, a tilt past 60 degrees, the trunk touching
    # or anything in the gap makes the same final state not count
    for bad in (dict(touchdown_links=("FL_lower", "FR_toe")), dict(min_up_z=0.3), dict(trunk_contact=True),
                dict(floor_contact=True)):
        st.landing = dataclasses.replace(D.Landing(100, 0.9, 1.0, ("FL_toe", "FR_toe"), 0.7, 0.95, False,
                                                   False), **bad)
        assert dog_task.cost(DogRollout(y=np.zeros((n, 12)), ydd=ydd, sim=st)).measurements["across"] == 0.0


def test_control_cost_weights_are_a2_per_dof(dog_task):
    assert np.array_equal(dog_task.control_weights(), np.full(12, 1e-8))


# --- bad input ----------------------------------------------------------------------------------------------


def test_wrong_shapes_and_nan_raise_clear_value_errors(dog_task):
    n = dog_task.dmp_config.n_steps
    with pytest.raises(ValueError, match="shape"):
        dog_task.simulate(np.zeros((12, 49)))
    with pytest.raises(ValueError, match="shape"):
        dog_task.simulate(np.zeros((n - 1, 12, 50)))
    bad = dog_task.initial_theta()
    bad[3, 7] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        dog_task.simulate(bad)
    with pytest.raises(ValueError, match="shape"):
        dog_task.sim.rollout(np.zeros((10, 11)))
    with pytest.raises(ValueError, match="NaN"):
        dog_task.sim.rollout(np.full((10, 12), np.nan))
    with pytest.raises(ValueError):
        D.state_costs(np.zeros(3), np.zeros(4), np.zeros((3, 12)))
    # through the executor path a bad request is a failed roll-out naming the error, not a crash
    res = run_rollout(dog_task, RolloutRequest("r", 0, 0, bad, np.zeros((n, 12, 50))))
    assert res.status == "failed" and "ValueError" in res.message and "NaN" in res.message


# --- learning loop and benchmark helpers ------------------------------------------------------------------


def test_one_update_with_the_core_learner_and_reuse(dog_task):
    from pi2_ros.bench.dog import trials_to_fraction
    from pi2_ros.config import build_learner, resolve
    from pi2_ros.core.executors import SerialExecutor

    # the dog's recommended settings (mirrored legs), with a smaller noise and budget
    cfg = resolve("dog", "pi2", {"sigma": [100.0, 400.0, 400.0] * 4, "decay": 0.95, "n_updates": 2,
                                 "n_rollouts": 4, "n_reuse": 2})
    learner = build_learner(cfg, dog_task, SerialExecutor(dog_task))
    curve = learner.learn()
    assert len(curve) == 3 and np.all(np.isfinite(curve))
    assert learner.curve_rollouts == [0, 4, 6]
    # mirrored exploration: the left legs' theta stays the right legs' (hip abduction with opposite sign)
    from pi2_sim.dog import MIRROR_SIGN, MIRROR_SOURCE

    theta = learner.theta
    assert not np.array_equal(theta, dog_task.initial_theta())
    assert np.array_equal(theta, theta[list(MIRROR_SOURCE)] * np.array(MIRROR_SIGN)[:, None])
    assert trials_to_fraction(np.array([10.0, 8.0, 3.0, 2.0]), np.array([0, 10, 15, 20]), 2.0) == 15
    assert trials_to_fraction(np.array([10.0, 12.0]), np.array([0, 10]), 10.0) is None


def test_bench_runs_the_tuned_settings_and_reports_the_landing(tmp_path):
    import json

    from pi2_ros.bench import dog as bench
    from pi2_ros.bench import protocol

    tuned = tmp_path / "tuned.json"
    tuned.write_text(json.dumps({"dog": {"results": {"pi2": {"chosen": protocol.grid("dog", "pi2", 0)[0]}}}}))
    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    out = tmp_path / "dog.json"
    argv = ["--algo", "pi2", "--seeds", "2", "--trials", "10", "--workers", "1", "--tuned", str(tuned),
            "--json", str(out), "--quiet"]
    assert bench.run(parser.parse_args(argv)) == 0
    (e,) = json.loads(out.read_text())["mirror"]["entries"]
    assert e["seeds"] == [0, 1] and len(e["curves"]) == 2 and len(e["curves"][0]) == 2  # 1 update of 10
    demo = e["demonstration_landing"]
    assert demo["feet_first"] and not demo["across"] and demo["gain_m"] == 0.0  # the straddle of docs/dog.md
    assert D.FAR_EDGE_X < demo["touchdown_x"] < 0.7 and demo["hind_touchdown_x"] is None
    assert e["final"]["low_95"] <= e["final"]["mean"] <= e["final"]["high_95"]
    assert bench.run(parser.parse_args([*argv, "--first-seed", "100"])) == 2  # a tuning seed: refused


def test_landing_is_robust_to_small_node_changes(dog_task):
    # docs/dog.md: every node parameter moved alone by +-0.02 rad (times +-4 ms) keeps the straddle
    res = demo.node_sensitivity(dog_task.sim, delta=0.02)
    assert len(res) == 2 * len(demo.DEMO_NODES.__dataclass_fields__)
    for r in res:
        assert r["hind_x"] < D.NEAR_EDGE_X, r
        assert 0.45 < r["nose_x"] < 0.62, r
