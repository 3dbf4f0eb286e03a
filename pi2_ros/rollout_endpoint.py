"""The executor's end of the roll-out topics: requests come single or batched, results go back alike.

An executor node hands each request message meant for it to its ``handle`` function, which returns the
result message (or None when the result will come later, as on a robot: the node then sends it with
:meth:`RolloutEndpoint.publish`); a node that runs a batch's requests together (a simulation, in one
vectorised pass) gives ``handle_batch`` too, which gets the batch's checked requests at once. A
RolloutRequestBatch is answered with one RolloutResultBatch of the results returned, a single RolloutRequest
with a single RolloutResult. Topics and QoS:
:mod:`pi2_ros.topics`, msg_defs/README.md.

Before ``handle`` sees a request, the endpoint checks it in this order, and answers a failed check with a
refused result saying why (docs/security.md):

1. addressed to another executor: ignored (every executor sees every request);
2. its contract version and its sizes against the contract's bounds (:func:`pi2_ros.contract.request_bounds`),
   before anything is allocated for it;
3. signed with this executor's run key (the batch's signature covers a batched request): only the learner
   that holds the key gives work.

Anything ``handle`` (``handle_batch``) raises is answered as a refusal naming the exception, for the request
(every request of the call), and the executor goes on serving.
Every result and refusal leaves signed with the run key over its request's nonce.

An executor shared by several runs (learners) answers their batches in turn (:mod:`pi2_ros.fair_queue`):
before it starts a batch, it takes every batch already received, and serves the runs round-robin. Only
signed batches with requests for this executor are queued; an unsigned one is refused at once.
"""

from __future__ import annotations

import traceback
from collections import OrderedDict
from collections.abc import Callable

from rclpy.node import Node

from pi2_msgs.msg import RolloutRequest, RolloutRequestBatch, RolloutResult, RolloutResultBatch
from pi2_ros.contract import (
    CONTRACT_VERSION,
    ContractError,
    batch_bounds,
    batch_requests,
    check_version,
    refused_result,
    request_bounds,
)
from pi2_ros.counted_log import CountedLog
from pi2_ros.fair_queue import FairQueue
from pi2_ros.signing import RunKey
from pi2_ros.topics import REQUEST_BATCHES, REQUESTS, RESULT_BATCHES, RESULTS, WORK_QOS

__all__ = ["RolloutEndpoint"]

# Requests answered later (a robot's): their nonces until the result is sent. A robot holds a handful.
_MAX_LATER = 10_000


class RolloutEndpoint:
    """Subscribes ``node`` to both request topics and publishes on both result topics.

    Args:
        node: the executor node.
        handle: request message -> result message, or None (answered later with :meth:`publish`).
        executor_id: this executor's id: requests addressed to another one are not its business.
        key: the run key requests must be signed with, and results are signed with.
        handle_batch: optional, request messages -> their result messages (or None each), in order; used for
            the checked requests of a batch instead of ``handle``.

    Attributes:
        busy: a request is being handled right now (for the executor's heartbeat).
        refused: counts of the requests refused before ``handle``, by reason.
    """

    def __init__(self, node: Node, handle: Callable[[RolloutRequest], RolloutResult | None], executor_id: str,
                 key: RunKey,
                 handle_batch: Callable[[list[RolloutRequest]], list[RolloutResult | None]] | None = None
                 ) -> None:
        self._node = node
        self._handle = handle
        self._handle_batch = handle_batch
        self.executor_id = executor_id
        self._key = key
        self.busy = False
        self.refused = CountedLog(node.get_logger().warning)
        self._later: OrderedDict[tuple[str, int, int, int], str] = OrderedDict()
        self._results = node.create_publisher(RolloutResult, RESULTS, WORK_QOS)
        self._batches = node.create_publisher(RolloutResultBatch, RESULT_BATCHES, WORK_QOS)
        node.create_subscription(RolloutRequest, REQUESTS, self._on_request, WORK_QOS)
        self._batch_sub = node.create_subscription(RolloutRequestBatch, REQUEST_BATCHES, self._on_batch,
                                                   WORK_QOS)
        self._queue: FairQueue[RolloutRequestBatch] = FairQueue()
        self._serve_later = node.create_guard_condition(self._serve_next)

    def _mine(self, m: RolloutRequest) -> bool:
        return not m.executor_id or m.executor_id == self.executor_id

    def _on_request(self, m: RolloutRequest) -> None:
        if not self._mine(m):
            return
        result = self._answer(m, signed=self._key.verify(m))
        if result is not None:
            self._results.publish(result)

    def _on_batch(self, batch: RolloutRequestBatch) -> None:
        self._put(batch)
        self._serve_next()

    def _put(self, batch: RolloutRequestBatch) -> None:
        """Queue ``batch`` in its run's turn if it is within the bounds, has requests for this executor and
        is signed with the run key (checked as sent, before its requests are filled in); refuse it at once
        if it is not signed."""
        try:
            batch_bounds(batch)
        except ContractError as exc:  # too large to answer request by request
            self.refused.add("refused request batches beyond the bounds", str(exc))
            return
        if not any(self._mine(m) for m in batch.requests):
            return
        if self._key.verify(batch):
            self._queue.put(batch.requests[0].run_id, batch)
        else:
            self._answer_batch(batch, signed=False)

    def _take_received(self) -> None:
        """Queue every batch already received (those the executor would call back next), so that the turn
        sees every run's."""
        while True:
            with self._batch_sub.handle:
                taken = self._batch_sub.handle.take_message(self._batch_sub.msg_type, self._batch_sub.raw)
            if taken is None:
                return
            self._put(taken[0])

    def _serve_next(self) -> None:
        """Answer the batch whose run's turn it is; the next one after the executor has spun once more
        (heartbeats and new batches in between)."""
        self._take_received()
        batch = self._queue.get()
        if batch is None:
            return
        self._answer_batch(batch, signed=True)
        if len(self._queue):
            self._serve_later.trigger()

    def _answer_batch(self, batch: RolloutRequestBatch, signed: bool) -> None:
        mine = [m for m in batch_requests(batch) if self._mine(m)]
        if self._handle_batch is None:
            answers = [self._answer(m, signed) for m in mine]
        else:
            answers = self._answer_together(mine, signed)
        results = [r for r in answers if r is not None]
        if results:
            self._batches.publish(RolloutResultBatch(contract_version=CONTRACT_VERSION, results=results))

    def _refuse(self, m: RolloutRequest, reason: str, why: str) -> RolloutResult:
        """A signed refusal of ``m``; ``reason`` (fixed text) is counted, ``why`` is what the answer says."""
        self.refused.add(reason, f"roll-out {m.update}/{m.rollout} of run {m.run_id[:64]!r}: {why[:500]}")
        return self._sign(refused_result(m, self.executor_id, why), m.nonce)

    def _check(self, m: RolloutRequest, signed: bool) -> RolloutResult | None:
        """The refusal of ``m`` if it breaks the contract or is not signed, else None."""
        try:
            check_version(m)
            request_bounds(m)
        except ContractError as exc:
            return self._refuse(m, "refused requests that break the contract", str(exc))
        if not signed:
            return self._refuse(m, "refused requests not signed with this executor's run key",
                                "request not signed with this executor's run key "
                                f"(key id {self._key.key_id})")
        return None

    def _raised(self, ms: list[RolloutRequest], exc: Exception) -> list[RolloutResult | None]:
        # one call's failure, whatever it is, is the answer of the requests it was given
        first = ms[0]
        more = f" and {len(ms) - 1} more" if len(ms) > 1 else ""
        self._node.get_logger().error(
            f"roll-out {first.update}/{first.rollout}{more}: {traceback.format_exc()[-2000:]}")
        return [self._refuse(m, "requests whose handling raised", f"{type(exc).__name__}: {exc}") for m in ms]

    def _finish(self, m: RolloutRequest, result: RolloutResult | None) -> RolloutResult | None:
        """Sign ``handle``'s result; for None, keep the nonce until :meth:`publish` sends the result."""
        if result is None:
            self._later[(m.run_id, m.update, m.rollout, m.attempt)] = m.nonce
            while len(self._later) > _MAX_LATER:
                self._later.popitem(last=False)
            return None
        return self._sign(result, m.nonce)

    def _answer(self, m: RolloutRequest, signed: bool) -> RolloutResult | None:
        refusal = self._check(m, signed)
        if refusal is not None:
            return refusal
        self.busy = True
        try:
            result = self._handle(m)
        except Exception as exc:
            return self._raised([m], exc)[0]
        finally:
            self.busy = False
        return self._finish(m, result)

    def _answer_together(self, ms: list[RolloutRequest], signed: bool) -> list[RolloutResult | None]:
        """:meth:`_answer` for a batch's requests, the checked ones through one ``handle_batch`` call."""
        answers: list[RolloutResult | None] = [self._check(m, signed) for m in ms]
        todo = [i for i, a in enumerate(answers) if a is None]
        if not todo:
            return answers
        run = [ms[i] for i in todo]
        self.busy = True
        try:
            results = self._handle_batch(run)  # type: ignore[misc]  # set: the caller checked
            if len(results) != len(run):
                raise RuntimeError(f"handle_batch returned {len(results)} results for {len(run)} requests")
        except Exception as exc:
            results = self._raised(run, exc)
            for i, r in zip(todo, results, strict=True):
                answers[i] = r
            return answers
        finally:
            self.busy = False
        for i, m, r in zip(todo, run, results, strict=True):
            answers[i] = self._finish(m, r)
        return answers

    def _sign(self, result: RolloutResult, nonce: str) -> RolloutResult:
        return self._key.sign(result, nonce)

    def publish(self, result: RolloutResult) -> None:
        """Send a result that ``handle`` did not return (one that finished later), signed over the nonce of
        the request it answers."""
        nonce = self._later.pop((result.run_id, result.update, result.rollout, result.attempt), "")
        self._results.publish(self._sign(result, nonce))
