"""The dog task over ROS: two dog_sim executors in parallel serve one learner, same curve as in-process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("pybullet")

from rosnodes import wait_learner
from rosprocs import start_executor, start_learner
from test_training_ros import in_process_curve

import pi2_ros
from pi2_ros.topics import UPDATES

CONFIG_DIR = Path(pi2_ros.__file__).resolve().parent / "config"


@pytest.mark.timeout(600)
def test_dog_learns_over_ros_with_two_dog_executors_like_in_process(tmp_path, watcher, procs):
    params = yaml.safe_load((CONFIG_DIR / "dog.yaml").read_text())["pi2_learner"]["ros__parameters"]
    params.update(n_updates=2, run_id="dog-ros", min_executors=2, rollout_timeout=120.0, executor_wait=120.0)
    learner = start_learner(tmp_path, **params)
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 60, "the learner's update publisher", procs)
    procs += [start_executor(tmp_path, "dog_a", "dog_sim"), start_executor(tmp_path, "dog_b", "dog_sim")]
    assert wait_learner(watcher, learner, procs, timeout=500) == 0, learner.output()
    out = learner.output()
    served = out.split("roll-outs per executor ")[1].splitlines()[0]
    assert "'dog_a'" in served and "'dog_b'" in served, served
    curve, theta = in_process_curve(**{**params, "task_params": json.dumps({})})
    assert [u.noiseless_cost for u in watcher.updates] == curve[1:]
    assert np.array_equal(np.asarray(watcher.updates[-1].theta), theta.reshape(-1))
    assert "nose_x" in watcher.updates[-1].measurement_names
