"""The learner's view of the executors on the ROS graph: a core :class:`~pi2_ros.core.task.Executor`.

``execute(requests)`` spreads a batch over every live executor that runs the task (fewest outstanding
first), publishes one RolloutRequestBatch per executor (the transport's per-message cost is then paid once
per executor, not once per roll-out), and spins the node until every request has one valid result, taken
from result batches and single results alike. Along the way it:

- takes only what :class:`~pi2_ros.acceptance.Acceptance` judges genuine: results signed with the run key
  for this learner start, from the executor the roll-out was sent to, and signed heartbeats; everything else
  is counted and logged, never recorded, never a reason to reissue or fail;
- reissues a roll-out to another executor when its executor answers FAILED or REFUSED or with a result that
  breaks the contract (NaN costs, wrong sizes), when it passes its deadline (``rollout_timeout`` from its
  send, or from its start on a serial executor such as a robot: :mod:`pi2_ros.rollout_deadlines`; the
  executor is then excluded: it announces itself but does not answer), or when its executor stops sending
  heartbeats (dead);
- ignores duplicates and results of requests no longer pending;
- keeps going when an executor dies or a new one joins (new ones get work from the next assignment on).

Executors are known from their signed ExecutorStatus heartbeats; one not heard from for
``heartbeat_timeout`` seconds is dead. Nothing here knows what a task is: the learner never knows where
roll-outs run.
"""

from __future__ import annotations

import functools
import math
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from pi2_msgs.msg import ExecutorStatus, RolloutRequestBatch, RolloutResult, RolloutResultBatch
from pi2_ros.acceptance import Acceptance
from pi2_ros.after_send import AfterSend
from pi2_ros.contract import (
    ContractError,
    DmpDefinitions,
    RequestContext,
    request_batch,
    result_from_msg,
)
from pi2_ros.core.task import RolloutRequest
from pi2_ros.core.task import RolloutResult as CoreResult
from pi2_ros.rollout_deadlines import RolloutDeadlines
from pi2_ros.signing import RunKey, load_key
from pi2_ros.topics import REQUEST_BATCHES, RESULT_BATCHES, RESULTS, STATUS, STATUS_QOS, WORK_QOS

__all__ = ["ExecutorGone", "RosExecutorPool"]


class ExecutorGone(RuntimeError):
    """No live executor for the task within the wait limit, or a roll-out failed on every attempt."""


@dataclass
class _Peer:
    executor_id: str
    tasks: list[str]
    last_seen: float
    outstanding: set[int] = field(default_factory=set)
    ready: bool = True  # False: a serial executor that is disarmed (it refuses every roll-out)


@dataclass
class _Pending:
    request: RolloutRequest
    attempt: int = 0
    executor_id: str = ""
    sent_at: float = 0.0
    tried: list[str] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)


def _key(request: RolloutRequest) -> tuple[str, int, int]:
    """A roll-out's name for its deadline: (run id, update, index)."""
    return (request.run_id, int(request.update), int(request.index))


class RosExecutorPool:
    """Runs batches of roll-outs on the executor nodes in the ROS graph.

    Args:
        node: the learner's node (its default callback group is spun here).
        context: task name/parameters and DMP every request carries (attempt, executor_id and nonce are set
            here).
        key: the run key: requests are signed with it, results and heartbeats must be (default: this host's
            default key, :func:`pi2_ros.signing.load_key`).
        run_id: the run's id, whose results count (default: that of the requests submitted).
        rollout_timeout: seconds before a roll-out is reissued to another executor (from its send; on a
            serial executor from its start there, :mod:`pi2_ros.rollout_deadlines`).
        heartbeat_timeout: seconds without a heartbeat after which an executor counts as dead.
        executor_wait: seconds to wait for a live executor before giving up (ExecutorGone).
        max_attempts: attempts per roll-out before the batch fails (ExecutorGone).
        on_message: called as ``on_message(kind, message, cdr_bytes)`` with every request batch published
            ("request_batch") and every result or result batch received ("result", "result_batch"): the
            recording hook; the bytes are the ones on the wire, serialized once. The calls for received
            results wait for the next send (``after_send``).
        after_send: the calls made right after each send (:class:`~pi2_ros.after_send.AfterSend`), shared
            with whoever else has work that can wait while the executors compute (the learner node's
            publishing of updates); None: the pool's own.
    """

    def __init__(
        self,
        node: Node,
        context: RequestContext,
        key: RunKey | None = None,
        run_id: str | None = None,
        rollout_timeout: float = 30.0,
        heartbeat_timeout: float = 3.0,
        executor_wait: float = 60.0,
        max_attempts: int = 5,
        on_message: Callable[[str, Any, bytes], None] | None = None,
        after_send: AfterSend | None = None,
    ) -> None:
        self.node = node
        self.context = context
        self._definitions = DmpDefinitions(1)  # one run, one DMP definition
        self.rollout_timeout = rollout_timeout
        self.deadlines = RolloutDeadlines(rollout_timeout)
        self.heartbeat_timeout = heartbeat_timeout
        self.executor_wait = executor_wait
        self.max_attempts = max_attempts
        self.on_message = on_message
        self.peers: dict[str, _Peer] = {}
        self.key = key = key if key is not None else load_key()
        self.nonce = secrets.token_hex(8)  # fresh at every start: results for an earlier one do not verify
        cfg = context.dmp.config
        self.acceptance = Acceptance(key, self.nonce, run_id, cfg.n_steps, cfg.n_dofs,
                                     node.get_logger().warning)
        self.excluded: set[str] = set()  # announced themselves, but a roll-out sent to them was not answered
        self._largest_batch = 1
        self._callbacks = 0  # callbacks run so far (to tell when the queue is drained)
        # (kind, message, bytes, the results it holds), as received
        self._inbox: list[tuple[str, Any, bytes, list[RolloutResult]]] = []
        self._pub = node.create_publisher(RolloutRequestBatch, REQUEST_BATCHES, WORK_QOS)
        # Raw subscriptions: the pool deserializes, and the recorder gets the received bytes as they are.
        node.create_subscription(RolloutResult, RESULTS, self._on_result, WORK_QOS, raw=True)
        node.create_subscription(RolloutResultBatch, RESULT_BATCHES, self._on_result_batch, WORK_QOS,
                                 raw=True)
        node.create_subscription(ExecutorStatus, STATUS, self._on_status, STATUS_QOS)
        # A dedicated executor: rclpy.spin_once(node) would add and remove the node on the global executor
        # at every call, which costs more than a small message's whole round trip.
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._warned_slow: set[str] = set()
        self._open = False  # a submitted batch not collected yet
        self.after_send = after_send if after_send is not None else AfterSend()
        self.reissues = 0
        self.served: dict[str, int] = {}  # accepted results per executor

    def _on_result(self, raw: bytes) -> None:
        self._receive("result", raw, RolloutResult, 1)

    def _on_result_batch(self, raw: bytes) -> None:
        self._receive("result_batch", raw, RolloutResultBatch, self._largest_batch + 1)

    def _receive(self, kind: str, raw: bytes, cls: type, results: int) -> None:
        """Queue a received message if its size can be valid (checked before it is deserialized), it
        deserializes, and every result in it is genuine (:meth:`Acceptance.genuine_result`: an executor's
        batch holds nothing else). Only queued messages are ever looked at again or recorded."""
        self._callbacks += 1
        what = "results" if kind == "result" else "result batches"
        if not self.acceptance.raw_size_ok(raw, results, what):
            return
        try:
            m = deserialize_message(raw, cls)
        except Exception as exc:  # bytes that are no such message: nothing to act on
            self.acceptance.ignored.add(f"ignored {what} that do not deserialize", str(exc)[:200])
            return
        inner = [m] if kind == "result" else list(m.results)
        if all(map(self.acceptance.genuine_result, inner)):  # stops at the first that is not
            self._inbox.append((kind, m, raw, inner))


    # --- executors ----------------------------------------------------------------------------------

    def _on_status(self, m: ExecutorStatus) -> None:
        self._callbacks += 1
        if not self.acceptance.genuine_status(m):
            return
        if self.context.task not in m.tasks:
            return
        if m.state == ExecutorStatus.STATE_STOPPING:
            self.peers.pop(m.executor_id, None)
            return
        peer = self.peers.get(m.executor_id)
        if peer is None:
            peer = self.peers[m.executor_id] = _Peer(m.executor_id, list(m.tasks), time.monotonic())
            self.excluded.discard(m.executor_id)  # (re)started: a fresh chance
            self.node.get_logger().info(f"executor {m.executor_id} joined")
        else:
            peer.last_seen = time.monotonic()
        self._follow(m, peer)

    def _follow(self, m: ExecutorStatus, peer: _Peer) -> None:
        """What a serial executor (a robot) reports: its roll-outs' deadlines follow it, and work waits while
        it is disarmed. Told to the user once per executor."""
        log = self.node.get_logger()
        serial, duration = bool(m.serial), float(m.expected_rollout_duration)
        duration = duration if math.isfinite(duration) else 0.0
        if serial and not self.deadlines.serial(m.executor_id):
            log.info(f"executor {m.executor_id} runs one roll-out at a time: each has rollout_timeout "
                     f"{self.rollout_timeout:.1f} s from its start there")
        active = (m.active_run_id, int(m.active_update), int(m.active_rollout)) if m.active_run_id else None
        self.deadlines.status(m.executor_id, time.monotonic(), serial, duration, active,
                              bool(m.awaiting_operator))
        if serial and duration > self.rollout_timeout and m.executor_id not in self._warned_slow:
            self._warned_slow.add(m.executor_id)
            log.warning(f"roll-outs on {m.executor_id} take about {duration:.1f} s, longer than "
                        f"rollout_timeout {self.rollout_timeout:.1f} s: they will time out; raise "
                        "rollout_timeout")
        ready = bool(m.armed) or not serial
        if ready != peer.ready:
            if ready:
                log.info(f"executor {m.executor_id} is armed: it gets roll-outs again")
            else:
                log.warning(f"executor {m.executor_id} is disarmed: its roll-outs wait until its operator "
                            "arms it (at the executor's console)")
        peer.ready = ready

    def live(self) -> list[str]:
        """Ids of the executors heard from within ``heartbeat_timeout``, sorted."""
        now = time.monotonic()
        if any(now - peer.last_seen > self.heartbeat_timeout for peer in self.peers.values()):
            self._drain()  # the learner may have been busy: take the heartbeats waiting first
            now = time.monotonic()
        for peer in list(self.peers.values()):
            if now - peer.last_seen > self.heartbeat_timeout:
                self.node.get_logger().warning(f"executor {peer.executor_id} is silent: considered dead")
                del self.peers[peer.executor_id]
        return sorted(self.peers)

    def available(self) -> list[str]:
        """Live executors that have not been excluded for leaving a roll-out unanswered, sorted."""
        return [e for e in self.live() if e not in self.excluded]

    def wait_for_executors(self, count: int, timeout: float, stop: Callable[[], bool] = lambda: False,
                           report_every: float = 5.0) -> list[str]:
        """Spin until ``count`` executors are live and subscribed, ``stop()`` is true, or ``timeout`` s pass;
        says what it waits for at once and every ``report_every`` s. Returns the live ids."""
        start = time.monotonic()
        deadline, report = start + timeout, start
        while time.monotonic() < deadline and not stop():
            live = self.available()
            if len(live) >= count and self._pub.get_subscription_count() >= count:
                break
            if time.monotonic() >= report:
                report += report_every
                self.node.get_logger().info(
                    f"waiting for executors for task {self.context.task!r}: {len(live)} of {count} live "
                    f"{live}, {time.monotonic() - start:.0f} of {timeout:.0f} s"
                    + (f"; {self.acceptance.ignored.summary()}" if self.acceptance.ignored.counts else ""))
            self._spin(0.05)
        return self.available()

    def _spin(self, timeout: float) -> None:
        self._executor.spin_once(timeout_sec=timeout)

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> None:
        """Spin the learner's node until ``condition()`` holds or ``timeout`` s pass."""
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            self._spin(0.05)

    def _drain(self, limit: int = 1000) -> None:
        """Run the callbacks that are ready now, without waiting (at most ``limit``)."""
        for _ in range(limit):
            before = self._callbacks
            self._executor.spin_once(timeout_sec=0.0)
            if self._callbacks == before:
                return

    def _exclude(self, executor_id: str, reason: str) -> None:
        """Give ``executor_id`` no more roll-outs while others are available, until it answers again."""
        if executor_id in self.excluded or executor_id not in self.peers:
            return
        self.excluded.add(executor_id)
        self.node.get_logger().warning(
            f"executor {executor_id} announces itself but left a roll-out unanswered ({reason}): excluded, "
            "it gets no roll-outs while other executors are available, until it answers")

    def _readmit(self, executor_id: str) -> None:
        if executor_id in self.excluded:
            self.excluded.discard(executor_id)
            self.node.get_logger().info(f"executor {executor_id} answered again: readmitted")


    def close(self) -> None:
        """Release the pool's executor (the node stays)."""
        self._executor.remove_node(self.node)
        self._executor.shutdown()

    # --- batches ------------------------------------------------------------------------------------

    def _assign(self, index: int, pending: _Pending) -> tuple[str, RolloutRequest, RequestContext]:
        """Choose the least busy live executor for ``pending`` (one it has not tried, if any); returns
        (executor id, request, the request's context for that executor)."""
        deadline = time.monotonic() + self.executor_wait
        waiting = False
        while True:
            # an excluded executor rather than none
            live = [e for e in self.available() or self.live() if self.peers[e].ready]
            fresh = [e for e in live if e not in pending.tried] or live
            if fresh:
                break
            if not waiting:
                waiting = True
                self._say_waiting()
            if time.monotonic() > deadline:
                raise ExecutorGone(
                    f"no live executor for task {self.context.task!r} within {self.executor_wait:.0f} s"
                )
            self._spin(0.1)
        target = min(fresh, key=lambda e: (len(self.peers[e].outstanding), e))
        if pending.executor_id in self.peers:
            self.peers[pending.executor_id].outstanding.discard(index)
        pending.executor_id = target
        pending.tried.append(target)
        pending.sent_at = time.monotonic()
        req = pending.request
        self.deadlines.sent(_key(req), target, pending.sent_at)
        self.peers[target].outstanding.add(index)
        ctx = RequestContext(**{**self.context.__dict__, "executor_id": target, "attempt": pending.attempt,
                                "nonce": self.nonce})
        return target, pending.request, ctx

    def _say_waiting(self) -> None:
        """Say what the run waits for when no executor is live (every one gone, or this host cut off)."""
        self.node.get_logger().warning(
            f"waiting up to {self.executor_wait:.0f} s for an executor of task {self.context.task!r}: none "
            f"has sent a heartbeat within {self.heartbeat_timeout:g} s (stopped, or the network is cut); "
            "the run goes on when one is heard from, and fails after that time"
        )

    def _publish(self, assigned: list[tuple[str, RolloutRequest, RequestContext]]) -> list[tuple[Any, bytes]]:
        """Publish the assigned requests as one RolloutRequestBatch per executor (in first-assigned order);
        returns (batch message, bytes) of each."""
        by_target: dict[str, list[tuple[RolloutRequest, RequestContext]]] = {}
        for target, request, context in assigned:
            by_target.setdefault(target, []).append((request, context))
        out = []
        for items in by_target.values():
            batch = self.key.sign(request_batch(items, self._definitions))
            raw = serialize_message(batch)
            self._pub.publish(raw)
            out.append((batch, raw))
        return out

    def _retry(self, index: int, pending: _Pending, reason: str) -> None:
        req = pending.request
        pending.reasons.append(f"attempt {pending.attempt} on {pending.executor_id}: {reason}")
        self.node.get_logger().warning(f"roll-out {req.update}/{req.index}: {reason}; reissuing")
        if pending.attempt + 1 >= self.max_attempts:
            raise ExecutorGone(
                f"roll-out {req.update}/{req.index} failed {self.max_attempts} times: "
                + "; ".join(dict.fromkeys(r.split(": ", 1)[1] for r in pending.reasons))
            )
        pending.attempt += 1
        self.reissues += 1
        for batch, raw in self._publish([self._assign(index, pending)]):
            if self.on_message is not None:
                self.on_message("request_batch", batch, raw)

    def execute(self, requests: list[RolloutRequest]) -> list[CoreResult]:
        """Run ``requests`` on the executors; one valid result per request, in request order."""
        return self.submit(requests)()

    def submit(self, requests: list[RolloutRequest]) -> Callable[[], list[CoreResult]]:
        """Publish ``requests`` now; the returned call spins until each has one valid result (in request
        order), reissuing as needed. One batch at a time: collect it before submitting the next."""
        if self._open:
            raise RuntimeError("submit: the previous batch has not been collected")
        keys = {(r.update, r.index): i for i, r in enumerate(requests)}
        if len(keys) != len(requests):
            raise ValueError("execute: requests of one batch must have distinct (update, index)")
        self._largest_batch = max(self._largest_batch, len(requests))
        if requests:
            self.acceptance.run_id = requests[0].run_id
        pending = {i: _Pending(r) for i, r in enumerate(requests)}
        sent = self._publish([self._assign(i, pending[i]) for i in sorted(pending)])
        # Recorded after the whole batch is out, so that recording never holds back an executor's work.
        if self.on_message is not None:
            for m, raw in sent:
                self.on_message("request_batch", m, raw)
        self._open = True
        self.after_send.run()
        return lambda: self._collect(requests, keys, pending)

    def _collect(self, requests: list[RolloutRequest], keys: dict[tuple[int, int], int],
                 pending: dict[int, _Pending]) -> list[CoreResult]:
        n_steps = self.context.dmp.config.n_steps
        results: list[CoreResult | None] = [None] * len(requests)
        try:
            self._wait(requests, keys, pending, results, n_steps)
        finally:
            self._open = False
            for p in pending.values():
                self.deadlines.done(_key(p.request))
        return [r for r in results if r is not None]

    def _take(self, received: list[RolloutResult], requests: list[RolloutRequest],
              keys: dict[tuple[int, int], int], pending: dict[int, _Pending],
              results: list[CoreResult | None], n_steps: int) -> bool:
        """Accept the received (genuine) result messages that answer a pending request of this batch; returns
        whether any of them answers a roll-out as it was sent (only such messages are recorded)."""
        genuine = False
        for m in received:  # each genuine already (_receive)
            i = keys.get((m.update, m.rollout))
            p = pending.get(i) if i is not None else None
            if p is not None and not (m.attempt < len(p.tried) and p.tried[m.attempt] == m.executor_id):
                self.acceptance.not_sent(m)
                continue
            genuine = True
            self._readmit(m.executor_id)
            if p is None:
                continue  # another batch's, or a duplicate of a finished roll-out
            if m.executor_id == p.executor_id:
                self.deadlines.progress(m.executor_id, time.monotonic())
            current = m.executor_id == p.executor_id and m.attempt == p.attempt
            try:
                result = result_from_msg(m, n_steps)
            except ContractError as exc:
                if current:
                    self._retry(i, p, f"result refused: {exc}")
                continue
            if not result.ok:
                if current:
                    self._retry(i, p, f"{result.status} on {m.executor_id}: {result.message}")
                continue
            results[i] = result
            self.served[m.executor_id] = self.served.get(m.executor_id, 0) + 1
            if p.executor_id in self.peers:
                self.peers[p.executor_id].outstanding.discard(i)
            self.deadlines.done(_key(p.request))
            del pending[i]
        return genuine

    def _wait(self, requests: list[RolloutRequest], keys: dict[tuple[int, int], int],
              pending: dict[int, _Pending], results: list[CoreResult | None], n_steps: int) -> None:
        while pending:
            # A result wakes the spin at once; the timeout only paces the liveness and time-out checks
            # below. Each wake-up costs the learner ~0.5 ms of CPU, which with 2 executors on 2 cores
            # is taken from a roll-out, so wake 10 times a second, not 100.
            self._spin(0.1)
            inbox, self._inbox[:] = list(self._inbox), []
            for kind, received, raw, inner in inbox:
                genuine = self._take(inner, requests, keys, pending, results, n_steps)
                if genuine and self.on_message is not None:
                    # recorded once the next batch is out, while the executors compute (the learner needs
                    # these results first): at most the batch being processed is not on disk yet
                    self.after_send.defer(functools.partial(self.on_message, kind, received, raw))
            live = set(self.live())
            expired = dict(self.deadlines.expired(time.monotonic()))
            for i, p in list(pending.items()):
                if p.executor_id not in live:
                    self._retry(i, p, f"executor {p.executor_id} died")
                elif _key(p.request) in expired:
                    self._exclude(p.executor_id, expired[_key(p.request)])
                    self._retry(i, p, expired[_key(p.request)])
