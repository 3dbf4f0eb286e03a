"""The learner node: runs a PI2 training run over the executors in the ROS graph.

It builds the run from its declared parameters (:func:`pi2_ros.config.resolve`: parameters left unset get
the task's recommended settings for the updater), waits for
``min_executors`` executors, then runs the core learning loop with a :class:`~pi2_ros.executor_pool.
RosExecutorPool` as its executor: roll-out requests out, cost streams back, PI2 updates in the core.
Progress goes to the rclpy log, every update to ``/pi2/policy_updates``; with ``bag`` set every message is
recorded. The node exits when the run is over (0) or failed (1).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import yaml
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import serialize_message

from pi2_msgs.msg import PolicyUpdate, RunInfo
from pi2_ros.after_send import AfterSend
from pi2_ros.config import (
    DEFAULT_ALGORITHM,
    DEFAULT_TASK,
    SETTINGS,
    RunConfig,
    SettingError,
    build_learner,
    resolve,
)
from pi2_ros.contract import CONTRACT_VERSION, RequestContext
from pi2_ros.core.learner import Callback, Learner, UpdateInfo
from pi2_ros.core.updaters import UPDATERS
from pi2_ros.executor_pool import ExecutorGone, RosExecutorPool
from pi2_ros.node_main import run_node
from pi2_ros.parameters import Param, ParameterError, declare_all, set_values
from pi2_ros.run_guard import RunIdGuard
from pi2_ros.signing import KEY_FILE_PARAM, KeyFileError, load_key
from pi2_ros.tasks import make_task, registered
from pi2_ros.topics import (
    LATCHED_QOS,
    REQUEST_BATCHES,
    REQUESTS,
    RESULT_BATCHES,
    RESULTS,
    RUN_INFO,
    UPDATES,
    UPDATES_QOS,
)


def _run_param(name: str, unset: Any, description: str, **limits: Any) -> Param:
    """A run setting: left unset, the run gets :func:`pi2_ros.config.resolve`'s value."""
    shown = {"task": repr(DEFAULT_TASK), "algorithm": repr(DEFAULT_ALGORITHM), "run_id": "a fresh id"}
    return Param(name, unset, description, fallback=shown.get(name, repr(SETTINGS.get(name))), **limits)


# Run settings (first block) are declared unset ("" / -1 / []): a value left unset is the one
# pi2_ros.config.resolve() gives the run (the task's recommendation, else the generic default), not a second
# default table. The node's own settings (second block) have their defaults here.
PARAMS = [
    _run_param("task", "", "task to learn, any installed one",
               choices=tuple(sorted(registered()))),
    _run_param("task_params", "", 'task parameters as a JSON object, e.g. {"n_dofs": 10}'),
    _run_param("algorithm", "", "updater", choices=tuple(sorted(UPDATERS))),
    _run_param("algorithm_params", "", "updater keyword parameters as a JSON object"),
    _run_param("run_id", "", "name of the run; unset: a fresh unique id"),
    _run_param("seed", -1, "seed of the run's random generator (numpy PCG64)", low=0, high=2**62),
    _run_param("n_updates", -1, "parameter updates to run", low=0, high=1_000_000),
    _run_param("n_rollouts", -1, "roll-outs K of the first update (of every update without reuse)",
               low=1, high=100_000),
    _run_param("n_reuse", -1, "best roll-outs kept for the next update (0: none)", low=0, high=100_000),
    _run_param("n_new", -1, "new roll-outs per later update; 0: n_rollouts - n_reuse", low=0, high=100_000),
    _run_param("exploration", "", "noise model", choices=("most_active", "gaussian", "gaussian_episodic")),
    _run_param("sigma", [], "exploration noise std [theta units]: one value for every DOF, or one per DOF",
               low=0.0, high=1e12),
    _run_param("schedule", "", "noise annealing", choices=("constant", "exponential", "linear")),
    _run_param("coupling", "", "exploration coupling of DOFs: a name the task offers (dog: mirror, the left "
               "legs explore as the right ones); unset: every DOF explores on its own"),
    _run_param("decay", -1.0, "per-update noise factor of the exponential schedule", low=0.0, high=1.0),
    _run_param("floor", -1.0, "lowest noise factor of the annealing schedule", low=0.0, high=1.0),
    Param("return_trajectories", SETTINGS["return_trajectories"],
          "ask executors for joint trajectories (recorded with the results)"),
    Param("min_executors", 1, "executors to wait for before starting", low=1, high=10_000),
    Param("executor_wait", 60.0, "seconds to wait for executors before failing", low=0.0, high=86_400.0),
    Param("rollout_timeout", 30.0, "seconds before a roll-out is reissued to another executor",
          low=0.01, high=86_400.0),
    Param("heartbeat_timeout", 3.0, "seconds of executor silence after which it counts as dead",
          low=0.01, high=3600.0),
    Param("max_attempts", 5, "attempts per roll-out before the run fails", low=1, high=1000),
    Param("bag", "", "record every request, result and update to this new rosbag2 (MCAP) folder; empty: off"),
    Param("resume_from", "", "continue the run recorded in this bag (its configuration; recorded results "
          "answer the replayed roll-outs, then the live executors); empty: a new run"),
    KEY_FILE_PARAM,
]


def default_parameters() -> dict[str, Any]:
    """The learner's parameters as declared when none is given, by name."""
    return {p.name: p.default for p in PARAMS}


def _json_object(name: str, text: str) -> dict[str, Any]:
    try:
        value = json.loads(text or "{}")
    except json.JSONDecodeError as exc:
        raise ParameterError(f"parameter '{name}' is not JSON: {exc}") from exc
    if not isinstance(value, dict):
        raise ParameterError(f"parameter '{name}' must be a JSON object, got {text!r}")
    return value


def run_config_from_parameters(p: dict[str, Any]) -> RunConfig:
    """The run the declared parameters describe: those set, resolved (:func:`pi2_ros.config.resolve`).

    Raises:
        ParameterError: a parameter with a bad value, or a run that cannot be resolved (the text says why).
    """
    given = set_values(PARAMS, {k: v for k, v in p.items() if k in SETTINGS})
    for name in ("task_params", "algorithm_params"):
        if name in given:
            given[name] = _json_object(name, given[name])
    try:
        return resolve(p.get("task") or None, p.get("algorithm") or None, given)
    except SettingError as exc:
        raise ParameterError(f"parameter '{exc.setting}': {exc}") from exc


_KIND_TOPICS = {"request": REQUESTS, "result": RESULTS, "request_batch": REQUEST_BATCHES,
                "result_batch": RESULT_BATCHES, "update": UPDATES}


def versions_yaml() -> str:
    """Versions of what computed the run, for the bag's run description."""
    from importlib.metadata import PackageNotFoundError, version

    found = {"contract": CONTRACT_VERSION}
    for dist in ("pi2", "numpy", "pybullet", "rclpy", "rosbags", "mcap"):
        try:
            found[dist] = version(dist)
        except PackageNotFoundError:
            found[dist] = None
    return yaml.safe_dump(found, sort_keys=True)


class _Publish(Callback):
    """Publishes every update on /pi2/policy_updates and logs progress.

    The update is published (and recorded and logged) right after the next roll-outs have been sent, not
    before: the executors are then busy, so publishing costs no training time (the message is built at once,
    its wall_time is when the update ended).
    """

    def __init__(self, node: LearnerNode) -> None:
        self.node = node
        self.started = time.monotonic()  # reset when training starts (after waiting for executors)

    def on_update(self, learner: Learner, info: UpdateInfo) -> None:
        self.node.after_send.run()  # the previous update's, if no roll-outs were sent since
        m, line = self._message(learner, info)
        self.node.after_send.defer(lambda: self._publish(m, line))

    def on_end(self, learner: Learner) -> None:
        self.node.after_send.run()

    def _publish(self, m: PolicyUpdate, line: str) -> None:
        raw = serialize_message(m)
        self.node.updates_pub.publish(raw)
        self.node.on_message("update", m, raw)
        self.node.get_logger().info(line)

    def _message(self, learner: Learner, info: UpdateInfo) -> tuple[PolicyUpdate, str]:
        elapsed = time.monotonic() - self.started
        d, b = info.theta.shape
        m = PolicyUpdate(
            contract_version=CONTRACT_VERSION, run_id=learner.config.run_id, update=info.update,
            algorithm=learner.updater.name, n_dofs=d, n_bases=b, theta=info.theta.reshape(-1),
            rollout_costs=info.batch_costs.astype(float),
            noiseless_cost=float(info.eval_cost) if info.eval_cost is not None else float("nan"),
            exploration_scale=float(learner.exploration.std(info.update).mean()),
            rollouts_total=info.n_rollouts, wall_time=elapsed,
        )
        if info.eval_result is not None:
            names = sorted(info.eval_result.measurements)
            m.measurement_names = names
            m.measurement_values = [float(info.eval_result.measurements[k]) for k in names]
        line = (f"update {info.update + 1}/{learner.config.n_updates}: noiseless cost "
                f"{m.noiseless_cost:.6g}, {info.n_rollouts / max(elapsed, 1e-9):.1f} roll-outs/s")
        return m, line


class LearnerNode(Node):
    """Declares the run's parameters, then :meth:`run` trains and returns the exit code."""

    def __init__(self) -> None:
        super().__init__("pi2_learner")
        self.params = declare_all(self, PARAMS)
        self.config = run_config_from_parameters(self.params)
        self.resume = None
        if self.params["resume_from"]:  # the recorded run's configuration replaces the parameters'
            from pi2_ros.recording.resume import load_resume

            self.resume = load_resume(self.params["resume_from"])
            self.config = self.resume.config
        try:
            self.task = make_task(self.config.task, self.config.task_params)
        except ValueError as exc:
            raise ParameterError(f"parameter 'task_params': {exc}") from exc
        self.recorder = None  # opened in run(): a bag folder is created only for a run that starts
        self.updates_pub = self.create_publisher(PolicyUpdate, UPDATES, UPDATES_QOS)
        self.run_info_pub = self.create_publisher(RunInfo, RUN_INFO, LATCHED_QOS)
        dmp = self.task.dmp()
        context = RequestContext(
            task=self.config.task, task_params=self.config.task_params, dmp=dmp,
            start=self.task.start, goal=self.task.goal, return_trajectory=self.params["return_trajectories"],
        )
        try:
            key = load_key(self.params["key_file"])
        except KeyFileError as exc:
            raise ParameterError(f"parameter 'key_file': {exc}") from exc
        # publishing and recording wait for the next send (pi2_ros.after_send): they cost no training time
        self.after_send = AfterSend()
        self.pool = RosExecutorPool(
            self, context, key, self.config.learner.run_id, rollout_timeout=self.params["rollout_timeout"],
            heartbeat_timeout=self.params["heartbeat_timeout"], executor_wait=self.params["executor_wait"],
            max_attempts=self.params["max_attempts"], on_message=self.on_message, after_send=self.after_send,
        )
        executor = self.pool if self.resume is None else self.resume.executor(
            self.pool, self.on_message, self.task.dmp_config.n_steps)
        self._publish = _Publish(self)
        self.learner = build_learner(self.config, self.task, executor, callbacks=[self._publish])

    def on_message(self, kind: str, m: Any, data: bytes | None = None) -> None:
        """Recording hook: every request sent, result received and update published passes here, with its
        CDR bytes when the caller has them (then nothing is serialized twice)."""
        if self.recorder is not None:
            self.recorder.record(_KIND_TOPICS[kind], m, data)
            if kind not in ("request", "request_batch"):
                self.recorder.end_trial()  # durable now: a crash loses at most the trial in flight

    def close(self) -> None:
        if self.recorder is not None:
            from pi2_ros.recording.recorder import RecordingStopped

            try:
                self.recorder.close()
            except RecordingStopped as exc:  # the disk filled at the very end
                self.get_logger().error(f"training stopped: {exc}")
            self.recorder = None
        self.pool.close()

    def run(self) -> int:
        log = self.get_logger()
        cfg = self.config
        info = RunInfo(
            contract_version=CONTRACT_VERSION, run_id=cfg.learner.run_id, task=cfg.task,
            algorithm=cfg.algorithm, seed=cfg.seed, config_yaml=cfg.to_yaml(), versions_yaml=versions_yaml(),
            stamp=self.get_clock().now().to_msg(),
        )
        from pi2_ros.recording.recorder import BagRecorder, RecordingStopped
        from pi2_ros.recording.resume import ResumeMismatch

        if self.params["bag"]:
            self.recorder = BagRecorder(Path(self.params["bag"]))
            if self.resume is not None:
                self.recorder.custom_data.update(self.resume.custom_data())
            try:
                self.recorder.record(RUN_INFO, info)
                self.recorder.end_trial()
            except RecordingStopped as exc:
                log.error(f"training stopped: {exc}")
                return 1
            log.info(f"recording to {self.params['bag']}")
        guard = RunIdGuard(self, info)
        self.run_info_pub.publish(info)
        wanted = self.params["min_executors"]
        live = self.pool.wait_for_executors(wanted, self.params["executor_wait"], stop=guard.found)
        refusal = guard.check(self.pool.spin_until)
        if refusal is not None:
            log.error(f"not starting: {refusal}")
            return 1
        if self.resume is not None:
            log.info(self.resume.summary())
        if len(live) < wanted:
            log.error(f"only {len(live)} of {wanted} executors for task {cfg.task!r} appeared within "
                      f"{self.params['executor_wait']:.0f} s; is an executor running in ROS_DOMAIN_ID?")
            return 1
        log.info(f"run {cfg.learner.run_id}: task {cfg.task} {cfg.task_params}, {cfg.algorithm}, "
                 f"{cfg.learner.n_updates} updates, executors {live}")
        t0 = self._publish.started = time.monotonic()
        try:
            curve = self.learner.learn()
        except ExecutorGone as exc:
            self.after_send.run()  # the last finished update is published and recorded all the same
            log.error(f"training failed: {exc}")
            return 1
        except RecordingStopped as exc:  # a full disk: the bag ends at the last complete trial
            log.error(f"training stopped: {exc}")
            return 1
        except ResumeMismatch as exc:  # the bag resumed from is not this code's run, or was tampered with
            log.error(f"resuming failed: {exc}")
            return 1
        wall = time.monotonic() - t0
        log.info(
            f"done: {self.learner.update} updates, {self.learner.n_rollouts} roll-outs in {wall:.1f} s; "
            f"noiseless cost {curve[0]:.6g} -> {curve[-1]:.6g}; {self.pool.reissues} reissued; "
            f"roll-outs per executor {dict(sorted(self.pool.served.items()))}"
        )
        if self.pool.acceptance.ignored.counts:
            log.warning(f"ignored along the run: {self.pool.acceptance.ignored.summary()}")
        # Reliable delivery ends with the publisher: let every subscriber acknowledge the last updates first.
        if not self.updates_pub.wait_for_all_acked(Duration(seconds=5.0)):
            log.warning("not every subscriber acknowledged the last policy updates within 5 s")
        return 0


DESCRIPTION = (
    "PI2 learner: publishes DMP parameter samples, collects roll-out costs, applies PI2 updates.\n"
    "A run setting left unset is resolved: the task's recommendation for the updater and DOF count, else "
    "the default shown.")


def main() -> int:
    return run_node(LearnerNode, "pi2_ros learner", DESCRIPTION, PARAMS)
