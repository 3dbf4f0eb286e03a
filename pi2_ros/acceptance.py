"""Which messages the learner believes: results and heartbeats, judged before they can change anything.

A result counts only if it provably comes from the executor its request was sent to, for the request it
answers (docs/security.md). Proof: its signature with the run key over its ids, its content and the nonce
of this learner start (:mod:`pi2_ros.signing`), plus the pool's record that this roll-out's attempt was
sent to that executor. Everything else is *ignored*: counted by reason, logged rate-limited, never recorded,
never a reason to reissue a roll-out or fail the run. Only a genuine result can make the pool reissue (the
executor itself said FAILED or REFUSED, or sent costs that break the contract).

Heartbeats count the same way: signed with the run key, and each newer than the last one taken from that
executor (a heartbeat played again does not keep a dead executor alive).
"""

from __future__ import annotations

from collections.abc import Callable

from pi2_msgs.msg import ExecutorStatus, RolloutResult
from pi2_ros.contract import CONTRACT_VERSION, ContractError, max_result_bytes, status_bounds
from pi2_ros.counted_log import CountedLog
from pi2_ros.signing import RunKey

__all__ = ["Acceptance"]


class Acceptance:
    """The learner's judge of what arrives for one run and one start of its learner.

    Args:
        key: the run key. nonce: this learner start's nonce (in every request it sends).
        run_id: the run (None: none yet; the pool sets it when it sends). n_steps, n_dofs: the roll-outs'
            sizes (bounds of a result).
        warn: where the rate-limited lines about ignored messages go.
    """

    def __init__(self, key: RunKey, nonce: str, run_id: str | None, n_steps: int, n_dofs: int,
                 warn: Callable[[str], object]) -> None:
        self.key = key
        self.nonce = nonce
        self.run_id = run_id
        self.result_limit = max_result_bytes(n_steps, n_dofs)
        self.ignored = CountedLog(warn)
        self._stamps: dict[str, tuple[int, int]] = {}

    def raw_size_ok(self, raw: bytes, results: int, what: str) -> bool:
        """Whether ``raw`` (a serialized result or batch of up to ``results`` results) is within the bounds;
        counts it as ignored if not. Checked before the bytes are deserialized."""
        limit = self.result_limit * max(1, results)
        if len(raw) <= limit:
            return True
        self.ignored.add(f"ignored {what} beyond the size bound",
                         f"{len(raw)} bytes, at most {limit} can be valid")
        return False

    def genuine_result(self, m: RolloutResult) -> bool:
        """Whether ``m`` is a result of this run, signed with the run key over this start's nonce (content
        checks and which roll-out it answers come after). Counts it as ignored if not."""
        if m.contract_version != CONTRACT_VERSION:
            self.ignored.add("ignored results of another contract version",
                             f"version {m.contract_version} from {m.executor_id[:64]!r}; this build speaks "
                             f"{CONTRACT_VERSION}")
            return False
        if m.run_id != self.run_id:
            self.ignored.add("ignored results for other runs",
                             f"run {m.run_id[:64]!r} from {m.executor_id[:64]!r}")
            return False
        if not self.key.verify(m, self.nonce):
            self.ignored.add("ignored results not signed with this run's key for this learner start",
                             f"claimed executor {m.executor_id[:64]!r}, roll-out {m.update}/{m.rollout}")
            return False
        return True

    def not_sent(self, m: RolloutResult) -> None:
        """Count a genuine result whose roll-out and attempt were not sent to the executor it names."""
        self.ignored.add("ignored results from an executor the roll-out was not sent to",
                         f"{m.executor_id!r}, roll-out {m.update}/{m.rollout} attempt {m.attempt}")

    def genuine_status(self, m: ExecutorStatus) -> bool:
        """Whether heartbeat ``m`` is of this contract, within the bounds, signed with the run key and newer
        than the last one taken from its executor. Counts it as ignored if not."""
        if m.contract_version != CONTRACT_VERSION:
            self.ignored.add("ignored heartbeats of another contract version",
                             f"version {m.contract_version} from {m.executor_id[:64]!r}; this build speaks "
                             f"{CONTRACT_VERSION}")
            return False
        try:
            status_bounds(m)
        except ContractError as exc:
            self.ignored.add("ignored heartbeats that break the contract", str(exc))
            return False
        if not self.key.verify(m):
            self.ignored.add("ignored heartbeats not signed with this run's key",
                             f"executor {m.executor_id!r} says it holds key {m.key_id!r}; this run's key is "
                             f"{self.key.key_id} (start it with the run's key_file)")
            return False
        stamp = (int(m.stamp.sec), int(m.stamp.nanosec))
        if stamp <= self._stamps.get(m.executor_id, (-1, -1)):
            self.ignored.add("ignored heartbeats older than one already taken (played again)",
                             f"executor {m.executor_id!r}")
            return False
        self._stamps[m.executor_id] = stamp
        return True
