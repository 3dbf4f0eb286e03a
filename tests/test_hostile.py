"""A rogue node on the run's ROS domain, one row of the attack table per test (docs/security.md).

The rogue does what any node on the domain can do without the run key: see every request, publish anything
on every topic, under any name. Beside it a real run (learner + one arm executor, separate processes) must
end with the curve of the run without it -- the in-process curve, which a run over ROS equals bit for bit
(test_training_ros.py) -- every process stays up, and the rogue's messages are refused with the reason.
"""

from __future__ import annotations

import array
import functools
import json
import os
import signal
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rosnodes import Watcher, wait_learner  # noqa: E402
from rosprocs import node_argv, start_executor, start_learner, start_test_node  # noqa: E402
from test_training_ros import RUN as BASE_RUN  # noqa: E402
from test_training_ros import in_process_curve  # noqa: E402

from pi2_msgs import msg  # noqa: E402
from pi2_ros.contract import CONTRACT_VERSION, batch_requests  # noqa: E402
from pi2_ros.heartbeat import Heartbeat  # noqa: E402
from pi2_ros.processes import NodeProcess  # noqa: E402
from pi2_ros.signing import load_key  # noqa: E402
from pi2_ros.topics import (  # noqa: E402
    LATCHED_QOS,
    REQUEST_BATCHES,
    REQUESTS,
    RESULT_BATCHES,
    RESULTS,
    RUN_INFO,
    STATUS,
    STATUS_QOS,
    UPDATES,
    WORK_QOS,
)

RUN = {**BASE_RUN, "run_id": "hostile"}
REAL = "arm_real"


@functools.cache
def reference() -> list[float]:
    """The noiseless costs after each update of RUN without any rogue (shared by every test here)."""
    return in_process_curve(**RUN)[0][1:]


def _n_steps(r: msg.RolloutRequest) -> int:
    return round(r.dmp.duration / r.dmp.dt) + 1


class Rogue:
    """An rclpy node without the run key: answers every request it sees with ``answer(request)`` (a list of
    result messages, sent one by one and as one batch), sends the same for the first update's roll-outs
    blindly every 0.2 s from the start (so the learner has refused some before training begins: the
    test waits for that), and announces ``announce`` as an executor."""

    def __init__(self, watcher: Watcher, answer: Callable[[msg.RolloutRequest], list] | None = None,
                 announce: str = "", on_request: Callable[[msg.RolloutRequest], None] | None = None,
                 blind: range = range(-1, 10)) -> None:
        node = watcher.node
        self.answer = answer
        self.on_request = on_request
        self.seen: list[msg.RolloutRequest] = []
        self.sent = 0
        if answer is not None:
            blind = [msg.RolloutRequest(run_id=RUN["run_id"], update=0, rollout=i, executor_id=REAL,
                                        dmp=msg.DmpDefinition(duration=0.5, dt=0.01)) for i in blind]
            node.create_timer(0.2, lambda: self._answer(blind))
        self.requests_sub = node.create_subscription(msg.RolloutRequestBatch, REQUEST_BATCHES, self._on_batch,
                                                     WORK_QOS)
        self.results = node.create_publisher(msg.RolloutResult, RESULTS, WORK_QOS)
        self.batches = node.create_publisher(msg.RolloutResultBatch, RESULT_BATCHES, WORK_QOS)
        self.status = node.create_publisher(msg.ExecutorStatus, STATUS, STATUS_QOS)
        if announce:
            node.create_timer(0.1, lambda: self.status.publish(msg.ExecutorStatus(
                contract_version=CONTRACT_VERSION, executor_id=announce, tasks=["viapoint"],
                kind="simulation", heartbeat_period=0.1, stamp=node.get_clock().now().to_msg(),
                key_id="forged", signature="0" * 64)))

    def _on_batch(self, batch: msg.RolloutRequestBatch) -> None:
        requests = [r for r in batch_requests(batch) if r.run_id == RUN["run_id"]]
        self.seen += requests
        for r in requests:
            if self.on_request is not None:
                self.on_request(r)
        if self.answer is not None:
            self._answer(requests)

    def _answer(self, requests: list[msg.RolloutRequest]) -> None:
        answers = [a for r in requests for a in self.answer(r)]
        for a in answers:
            self.results.publish(a)
        if answers:
            self.batches.publish(msg.RolloutResultBatch(results=answers))
        self.sent += 2 * len(answers)


def _result(r: msg.RolloutRequest, executor_id: str, **fields) -> msg.RolloutResult:
    base = dict(contract_version=CONTRACT_VERSION, run_id=r.run_id, update=r.update, rollout=r.rollout,
                attempt=r.attempt, executor_id=executor_id, status=msg.RolloutResult.STATUS_OK,
                state_costs=np.ones(_n_steps(r)), terminal_cost=0.0, signature="ab" * 32)
    return msg.RolloutResult(**{**base, **fields})


def run_beside(tmp_path, watcher: Watcher, procs: list, rogue: Rogue | None, refused: tuple[str, ...] = (),
               executors=(REAL,), **params) -> str:
    """Run RUN with ``rogue`` on the domain from the start; the executors start once the learner's log says
    each of ``refused``. Checks the curve and that every process stays up; returns the learner's log."""
    learner = start_learner(tmp_path, **{"min_executors": len(executors), **RUN, **params})
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 60, "the learner", procs)
    if rogue is not None:
        watcher.spin_until(lambda: rogue.requests_sub.get_publisher_count() >= 1, 60,
                           "the learner's requests", procs)
    watcher.spin_until(lambda: all(text in learner.output() for text in refused), 60, f"the learner to say "
                       f"{refused}", procs)
    started = [start_executor(tmp_path, e) for e in executors]
    procs += started
    assert wait_learner(watcher, learner, procs) == 0, learner.output()
    watcher.spin_until(lambda: len(watcher.updates) >= RUN["n_updates"], 60, "every update", procs)
    assert [u.noiseless_cost for u in watcher.updates] == reference(), learner.output()
    for p in started:
        assert p.alive(), p.output()
    return learner.output()


def test_forged_results_with_the_runs_id_count_for_nothing_and_are_not_recorded(tmp_path, watcher, procs):
    # plausible costs, under a rogue id and under the real executor's id, each alone and in a batch
    rogue = Rogue(watcher, lambda r: [_result(r, "rogue"), _result(r, r.executor_id, signature="")],
                  announce="rogue")
    bag = tmp_path / "bag"
    out = run_beside(tmp_path, watcher, procs, rogue, ("ignored results not signed with this run's key",
                     "ignored heartbeats not signed with this run's key"), bag=str(bag))
    assert rogue.seen, "the rogue never saw a request: the test proves nothing"
    assert "'rogue' says it holds key 'forged'" in out
    assert {r.executor_id for r in watcher.requests if r.run_id == RUN["run_id"]} == {REAL}
    # the bag holds what the learner verified, nothing of the rogue's: replay --rerun reproduces every cost
    from pi2_ros.recording.run import load_run
    from pi2_ros.replay import rerun

    recorded = load_run(bag)
    assert recorded.results and {m.executor_id for m in recorded.results} == {REAL}
    key = load_key()
    nonces = {r.nonce for r in recorded.requests}
    assert len(nonces) == 1 and all(key.verify(m, *nonces) for m in recorded.results)
    same, total = rerun(str(bag), out=open(os.devnull, "w"))
    assert same == total > 0


def test_nan_other_version_and_failed_results_under_the_real_executors_id_change_nothing(tmp_path, watcher,
                                                                                        procs):
    kinds = [{}, {"contract_version": 99},
             {"status": msg.RolloutResult.STATUS_FAILED, "message": "rogue says failed"}]
    answers = iter(range(10**9))

    def answer(r: msg.RolloutRequest) -> list:
        i = next(answers) % 3
        fields = {**kinds[i]}
        if i == 0:
            fields["state_costs"] = np.full(_n_steps(r), np.nan)
        return [_result(r, r.executor_id, **fields)]

    rogue = Rogue(watcher, answer)
    out = run_beside(tmp_path, watcher, procs, rogue, ("ignored results of another contract version",
                                                       "ignored results not signed with this run's key"))
    assert rogue.seen
    assert "reissuing" not in out, "a forged result must never make the learner reissue"


def test_heartbeats_of_a_rogue_executor_that_never_answers_give_it_no_work(tmp_path, watcher, procs):
    rogue = Rogue(watcher, announce="rogue_silent")
    out = run_beside(tmp_path, watcher, procs, rogue, ("ignored heartbeats not signed with this run's key",))
    assert all(r.executor_id == REAL for r in watcher.requests if r.run_id == RUN["run_id"])
    assert "reissuing" not in out


def test_an_executor_that_announces_itself_but_never_answers_is_excluded(tmp_path, watcher, procs):
    # a node with the run key (a real executor whose roll-outs hang): signed heartbeats, no answers
    node = watcher.node
    heartbeat = Heartbeat(node, lambda: msg.ExecutorStatus(
        contract_version=CONTRACT_VERSION, executor_id="hung", tasks=["viapoint"], kind="simulation"), 0.1,
        load_key())
    silent = node.create_subscription(msg.RolloutRequestBatch, REQUEST_BATCHES, lambda m: None, WORK_QOS)
    try:
        out = run_beside(tmp_path, watcher, procs, None, min_executors=2, rollout_timeout=1.0)
    finally:
        heartbeat.close()
        node.destroy_subscription(silent)
    assert "waiting for executors for task 'viapoint': 1 of 2" in out or "0 of 2" in out, out
    assert "executor hung announces itself but left a roll-out unanswered (no result within 1.0 s): " \
        "excluded" in out
    to_hung = {r.update for r in watcher.requests if r.executor_id == "hung"}
    assert len(to_hung) == 1, f"roll-outs were sent to the excluded executor in updates {sorted(to_hung)}"


def test_a_batch_longer_than_the_heartbeat_timeout_does_not_get_its_executor_declared_dead(tmp_path, watcher,
                                                                                            procs):
    # 0.4 s of busy Python per roll-out: every batch (3 to 6 roll-outs) outlasts the 1 s heartbeat timeout
    params = {**RUN, "n_updates": 3}
    learner = start_learner(tmp_path, **params, min_executors=1)
    procs.append(learner)
    watcher.spin_until(lambda: watcher.matched(UPDATES), 60, "the learner", procs)
    slow = start_test_node(tmp_path, "slow", "slow_executor.py", "slow", "0.4")
    procs.append(slow)
    assert wait_learner(watcher, learner, procs) == 0, learner.output()
    out = learner.output()
    assert "considered dead" not in out and "reissuing" not in out, out
    assert "0 reissued" in out, out
    watcher.spin_until(lambda: len(watcher.updates) >= 3, 60, "every update", procs)
    assert [u.noiseless_cost for u in watcher.updates] == in_process_curve(**params)[0][1:]


def test_requests_for_10_to_the_12_dofs_are_refused_by_every_executor_which_keep_serving(tmp_path, watcher,
                                                                                        procs):
    pub = watcher.node.create_publisher(msg.RolloutRequest, REQUESTS, WORK_QOS)
    batch_pub = watcher.node.create_publisher(msg.RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)

    def answered() -> bool:
        """The real executor has refused both kinds of the rogue's requests (the huge DMP and an unsigned)."""
        texts = {m.rollout: m.message for m in watcher.results if m.run_id == "rogue-run"}
        return -7 in texts and any("not signed" in t for t in texts.values())

    def attack(r: msg.RolloutRequest) -> None:
        """Until the executor has answered: a batch and a single request to it and to any executor. Once is
        not enough: the executor may get the learner's requests before discovery has matched it with these
        publishers, and the rogue's are then lost."""
        if answered():
            return
        for target in (r.executor_id, ""):
            huge = msg.RolloutRequest(**{k: getattr(r, k) for k in r.get_fields_and_field_types()})
            huge.run_id, huge.executor_id, huge.signature = "rogue-run", target, ""
            huge.task_params = json.dumps({"n_dofs": 10**12})
            batch_pub.publish(msg.RolloutRequestBatch(requests=[huge]))
            big_dmp = msg.RolloutRequest(**{k: getattr(huge, k) for k in r.get_fields_and_field_types()})
            big_dmp.dmp = msg.DmpDefinition(n_dofs=4_000_000_000, n_bases=4_000_000_000, duration=1e300,
                                            dt=1e-300)
            big_dmp.rollout = -7
            pub.publish(big_dmp)

    rogue = Rogue(watcher, on_request=attack)
    run_beside(tmp_path, watcher, procs, rogue)
    # A short run can end before that matching; the executor still serves: attack until it has answered.
    assert rogue.seen, "the rogue never saw a request: the test proves nothing"
    watcher.spin_until(lambda: attack(rogue.seen[-1]) or answered(), 30, "the executor's refusals", procs)
    refusals = [m for m in watcher.results if m.run_id == "rogue-run"]
    assert {m.executor_id for m in refusals} == {REAL}
    assert all(m.status == msg.RolloutResult.STATUS_REFUSED for m in refusals)
    reasons = {m.rollout: m.message for m in refusals}
    assert "n_dofs = 4000000000 is beyond the bound 1000" in reasons[-7]
    assert any("not signed with this executor's run key" in text for text in reasons.values())


def test_a_request_for_10_to_the_12_dofs_from_a_key_holder_is_refused_too(tmp_path, watcher):
    # Every executor kind refuses it with the reason (nothing of that size is allocated) and keeps serving.
    from pi2_ros.contract import RequestContext, request_to_msg
    from pi2_ros.core.task import RolloutRequest as CoreRequest
    from pi2_ros.tasks import make_task

    key = load_key()
    kinds = {"arm_big": ("arm_sim", "viapoint"), "dog_big": ("dog_sim", "dog"),
             "hw_big": ("hardware_executor", "viapoint")}
    started = [NodeProcess(eid, node_argv(entry, ["-p", f"executor_id:={eid}"]),
                           log_path=tmp_path / f"{eid}.log") for eid, (entry, _) in kinds.items()]
    task = make_task("viapoint", {"n_dofs": 2})

    def request(eid: str, index: int, params: dict) -> msg.RolloutRequest:
        ctx = RequestContext(task=kinds[eid][1], task_params=params, dmp=task.dmp(), start=task.start,
                             goal=task.goal, executor_id=eid, nonce="x")
        core = CoreRequest("big", 0, index, task.initial_theta(), np.zeros((task.dmp_config.n_steps, 2, 10)))
        return key.sign(request_to_msg(core, ctx))

    try:
        pub = watcher.node.create_publisher(msg.RolloutRequest, REQUESTS, WORK_QOS)
        for eid in kinds:
            watcher.exchange(lambda e=eid: pub.publish(request(e, 0, {"n_dofs": 10**12})),
                             lambda e=eid: any(r.executor_id == e and r.rollout == 0
                                               for r in watcher.results),
                             90, f"{eid}'s answer", started)
        answers = {r.executor_id: r for r in watcher.results if r.rollout == 0}
        for eid, r in answers.items():
            assert r.status == msg.RolloutResult.STATUS_REFUSED, (eid, r.message)
        # the arm: the task's own allocation fails (MemoryError), answered as a refusal; the robot serves one
        # task and builds nothing for other parameters; the dog's task has no such parameter
        assert "Unable to allocate" in answers["arm_big"].message, answers["arm_big"].message
        assert "not {\"n_dofs\": 1000000000000}" in answers["hw_big"].message, answers["hw_big"].message
        assert "bad parameters" in answers["dog_big"].message, answers["dog_big"].message
        # ... and the arm executor still serves a valid request
        pub.publish(request("arm_big", 1, {"n_dofs": 2}))
        watcher.spin_until(lambda: any(r.rollout == 1 for r in watcher.results), 30, "a valid answer",
                           started)
        (ok,) = [r for r in watcher.results if r.rollout == 1]
        assert ok.status == msg.RolloutResult.STATUS_OK, ok.message
        for p in started:
            assert p.alive(), p.output()
    finally:
        for p in started:
            p.stop()


def test_huge_results_are_refused_before_they_are_read(tmp_path, watcher, procs):
    # 400 KB per result where a valid one has at most 77 KB here (contract.max_result_bytes), batches alike
    costs = array.array("d", bytes(8 * 50_000))
    rogue = Rogue(watcher, lambda r: [_result(r, r.executor_id, state_costs=costs)], blind=range(-1, 2))
    run_beside(tmp_path, watcher, procs, rogue, ("ignored results beyond the size bound",
                                                 "ignored result batches beyond the size bound"))
    assert rogue.seen


def test_a_second_run_with_the_same_run_id_refuses_to_start(tmp_path, watcher, procs):
    infos: list[msg.RunInfo] = []
    watcher.node.create_subscription(msg.RunInfo, RUN_INFO, infos.append, LATCHED_QOS)
    first = start_learner(tmp_path, name="first", **RUN, min_executors=1)
    procs.append(first)
    watcher.spin_until(lambda: infos, 60, "the first run's RunInfo", procs)
    second = start_learner(tmp_path, name="second", **RUN, min_executors=1)
    procs.append(second)
    assert second.wait(120) == 1, second.output()
    assert "not starting: another live run on this ROS domain has run id 'hostile'" in second.output()
    procs.append(start_executor(tmp_path, REAL))
    assert wait_learner(watcher, first, procs) == 0, first.output()
    assert [u.noiseless_cost for u in watcher.updates] == reference()


def test_executors_started_by_pi2_train_end_when_it_is_killed(tmp_path, after_sigkill):
    """SIGKILL of ``pi2 train`` leaves no chance to stop anything: its processes must end by themselves."""
    log_dir = tmp_path / "logs"
    train = NodeProcess("train", [str(os.path.join(sys.prefix, "bin", "pi2")), "train", "--executors", "2",
                                  "--dofs", "2", "--updates", "100000", "--log-dir", str(log_dir)],
                        log_path=tmp_path / "train.log", end_with_parent=False)
    try:
        assert train.wait_for_output("update 3/", 120), train.output()
        children = _children_of(train.pid)
        assert len(children) == 3, (children, train.output())  # 2 executors + the learner
        os.kill(train.pid, signal.SIGKILL)
        train.wait(10)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and any(_alive(pid) for pid in children):
            time.sleep(0.1)
        assert not [pid for pid in children if _alive(pid)], "processes of pi2 train outlived it"
    finally:
        train.kill()


def _children_of(pid: int) -> list[int]:
    found = []
    for stat in os.listdir("/proc"):
        if stat.isdigit():
            try:
                fields = open(f"/proc/{stat}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(stat))
    return found


def _alive(pid: int) -> bool:
    try:
        state = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
