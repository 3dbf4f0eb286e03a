"""A recorded training run, read from its bag: configuration, learning curve, roll-out traffic.

:func:`load_run` reads a validated bag (:func:`~pi2_ros.recording.reader.open_bag`) once and keeps what the
tools need: the RunInfo and the :class:`~pi2_ros.config.RunConfig` it carries, the PolicyUpdates in
order, and the accepted result of every roll-out with the request it answered (:meth:`RecordedRun.accepted`
applies the learner's own acceptance rule, so the results are the ones the learning used). The configuration
is checked before any tool builds a task or a learner from it (:func:`check_config`): a registered task, and
sizes within what a run may ask for.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from pi2_ros.recording.reader import Bag, BagError, open_bag

__all__ = ["RecordedRun", "check_config", "load_run"]

REQUESTS = "/pi2/rollout_requests"
RESULTS = "/pi2/rollout_results"
REQUEST_BATCHES = "/pi2/rollout_request_batches"
RESULT_BATCHES = "/pi2/rollout_result_batches"
UPDATES = "/pi2/policy_updates"
# A roll-out's request or result travels alone or in a batch; either way it is one entry of the run's lists.
_BATCHES = {REQUESTS: REQUEST_BATCHES, RESULTS: RESULT_BATCHES}
# What a recorded configuration may ask for (checked before a task or learner is built from it): counts in
# the task parameters (n_dofs, n_bases, ...), any other integer there, list lengths, roll-outs per update,
# updates (a resumed run runs them). Generous for every task here (the dog: 12 DOFs; the arm: 50 x 10 bases).
MAX_COUNT = 1_000
MAX_INTEGER = 100_000
MAX_LIST = 1_000
MAX_ROLLOUTS = 100_000
MAX_UPDATES = 10_000_000


@dataclass
class RecordedRun:
    """What one bag holds about its run.

    Attributes:
        path: the bag folder; topics: topic -> TopicSummary; duration_s, custom_data: from the bag.
        run_info: the RunInfo message; config: the RunConfig it describes; versions: its versions_yaml.
        updates: PolicyUpdate messages in recorded order.
        requests: RolloutRequest messages in recorded order; results: RolloutResult messages in order
            (those of a batch message in their place in it).
    """

    path: Path
    topics: dict[str, Any]
    duration_s: float
    custom_data: dict[str, str]
    run_info: Any
    config: Any
    versions: dict[str, Any]
    updates: list[Any] = field(default_factory=list)
    requests: list[Any] = field(default_factory=list)
    results: list[Any] = field(default_factory=list)

    @property
    def final_cost(self) -> float:
        return float(self.updates[-1].noiseless_cost) if self.updates else math.nan

    def curve(self) -> list[tuple[int, float]]:
        """(update index + 1, noiseless cost after it) per recorded update."""
        return [(int(u.update) + 1, float(u.noiseless_cost)) for u in self.updates]

    def accepted(self) -> dict[tuple[int, int], tuple[Any, Any]]:
        """(update, rollout) -> (request, result) the learner used, in the order they were accepted.

        The learner's pool takes, for each roll-out of its run, the first OK result that passes the
        contract checks; results of other runs, duplicates and failed/refused ones are passed over. The
        request is the recorded one with the same (update, rollout, attempt), sent to the executor that
        answered. (The learner records only results it verified as signed with the run key.)
        """
        from pi2_ros.contract import ContractError, result_from_msg

        run_id = self.run_info.run_id
        sent: dict[tuple[int, int, int], Any] = {}
        for r in self.requests:
            if r.run_id == run_id:
                sent[(int(r.update), int(r.rollout), int(r.attempt))] = r
        n_steps = None
        out: dict[tuple[int, int], tuple[Any, Any]] = {}
        for m in self.results:
            key = (int(m.update), int(m.rollout))
            if m.run_id != run_id or key in out or m.status != m.STATUS_OK:
                continue
            request = sent.get((*key, int(m.attempt)))
            if request is None or request.executor_id not in ("", m.executor_id):
                continue
            if n_steps is None:
                steps = request.dmp.duration / request.dmp.dt if request.dmp.dt > 0 else math.inf
                if not math.isfinite(steps):
                    continue  # no valid request has it; the contract refuses it wherever it is used
                n_steps = round(steps) + 1
            try:
                result_from_msg(m, n_steps)
            except ContractError:
                continue
            out[key] = (request, m)
        return out


def load_run(path: Path | str, topics: tuple[str, ...] = (REQUESTS, RESULTS, UPDATES)) -> RecordedRun:
    """Read the run recorded in the bag at ``path`` (only the messages of ``topics``; asking for the request
    or result topic includes its batch topic).

    Raises:
        BagError: the bag cannot be read, or its RunInfo's configuration is not a valid RunConfig.
    """
    from pi2_ros.config import RunConfig

    with open_bag(path) as bag:
        info = bag.run_info
        try:
            config = RunConfig.from_yaml(info.config_yaml)
        except Exception as exc:  # yaml errors, or a dataclass given what it cannot take
            raise BagError(f"{bag.path}: RunInfo.config_yaml is not a run configuration: "
                           f"{type(exc).__name__}: {exc}") from exc
        if config.task != info.task:
            raise BagError(f"{bag.path}: RunInfo names task {info.task!r}, its configuration {config.task!r}")
        try:
            check_config(config.task, config.to_dict())
        except ValueError as exc:
            raise BagError(f"{bag.path}: RunInfo.config_yaml: {exc}") from exc
        try:
            versions = yaml.safe_load(info.versions_yaml or "") or {}
        except yaml.YAMLError:
            versions = {"unparsed": info.versions_yaml}
        run = RecordedRun(bag.path, dict(bag.topics), bag.duration_s, dict(bag.custom_data), info, config,
                          versions)
        _collect(bag, run, topics)
    return run


def _numbers(value: object, where: str) -> Iterator[tuple[str, object]]:
    """(path, value) of every number and list in a JSON/YAML value, lists and dicts walked."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        yield where, value
        for i, v in enumerate(value):
            yield from _numbers(v, f"{where}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield where, value


def _registered(name: str) -> None:
    """Raise ValueError unless ``name`` is a registered task (looked up by name: it never becomes a path)."""
    from pi2_ros.tasks import task_spec

    task_spec(name)


def check_config(task: str, config: Mapping[str, Any]) -> None:
    """What a recorded run's configuration (``RunConfig.to_dict()``, or any part of it) may ask for, checked
    before a task or a learner is built from it: a registered ``task``; in ``task_params`` every count (a key
    ``n_...``) at most :data:`MAX_COUNT` and every other integer at most :data:`MAX_INTEGER`; anywhere, every
    list at most :data:`MAX_LIST` long, every number finite, roll-outs per update (``n_rollouts``,
    ``n_reuse``, ``n_new``) at most :data:`MAX_ROLLOUTS` and ``n_updates`` at most :data:`MAX_UPDATES`.

    Raises:
        ValueError: naming the entry and the limit.
    """
    _registered(task)
    counts = {"n_rollouts": MAX_ROLLOUTS, "n_reuse": MAX_ROLLOUTS, "n_new": MAX_ROLLOUTS,
              "n_updates": MAX_UPDATES}
    for where, v in _numbers(dict(config), ""):
        key = where.rsplit(".", 1)[-1]
        if isinstance(v, (list, tuple)):
            if len(v) > MAX_LIST:
                raise ValueError(f"{where[1:]} has {len(v)} entries, more than {MAX_LIST}")
        elif not math.isfinite(v):
            raise ValueError(f"{where[1:]} is {v}")
        elif where.startswith(".task_params."):
            limit = MAX_COUNT if key.startswith("n_") else MAX_INTEGER
            if isinstance(v, int) and abs(v) > limit:
                raise ValueError(f"{where[1:]} = {v} is more than {limit}")
        elif key in counts and not (isinstance(v, int) and 0 <= v <= counts[key]):
            raise ValueError(f"{where[1:]} = {v!r} is not an integer from 0 to {counts[key]}")


def _collect(bag: Bag, run: RecordedRun, topics: tuple[str, ...]) -> None:
    from pi2_ros.contract import batch_requests

    lists = {REQUESTS: run.requests, RESULTS: run.results, UPDATES: run.updates,
             REQUEST_BATCHES: run.requests, RESULT_BATCHES: run.results}
    asked = set(topics) | {_BATCHES[t] for t in topics if t in _BATCHES}
    wanted = [t for t in lists if t in asked and t in bag.topics]
    for topic, _, message in bag.messages(wanted):
        if topic == REQUEST_BATCHES:
            run.requests.extend(batch_requests(message))
        elif topic == RESULT_BATCHES:
            run.results.extend(message.results)
        else:
            lists[topic].append(message)
