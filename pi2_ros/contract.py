"""The learner/executor contract: pi2_msgs messages <-> core objects, in one place, with validation.

Every message that crosses the wire is built here from core objects (:mod:`pi2_ros.core`) and turned back
into them here, and every check of what arrives (contract version, sizes, finite numbers) lives here too,
so the nodes only move data. A check that fails raises :class:`ContractError`, whose text names the
message, the field and what is wrong: an executor answers with a refused result carrying that text, the
learner refuses the result and reissues the roll-out. The contract is documented in msg_defs/README.md.
"""

from __future__ import annotations

import array
import functools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pi2_msgs import msg
from pi2_ros.core.dmp import DMP, DMPConfig
from pi2_ros.core.exploration import compress_noise, expand_basis_noise, expand_noise
from pi2_ros.core.task import RolloutRequest, RolloutResult, Task

__all__ = [
    "CONTRACT_VERSION",
    "MAX_BASES",
    "MAX_DOFS",
    "MAX_STEPS",
    "ContractError",
    "DmpDefinitions",
    "RequestContext",
    "accept_request",
    "accept_requests",
    "batch_bounds",
    "batch_requests",
    "check_matches_task",
    "check_version",
    "dmp_bounds",
    "dmp_from_msg",
    "dmp_to_msg",
    "max_result_bytes",
    "refused_result",
    "request_batch",
    "request_bounds",
    "request_from_msg",
    "request_to_msg",
    "result_bounds",
    "result_from_msg",
    "result_to_msg",
    "status_bounds",
]

#: The contract version this build speaks; every message carries it and a mismatch is refused.
CONTRACT_VERSION: int = msg.RolloutRequest.CONTRACT_VERSION

# What a receiver accepts at most. Each is checked on the message as it arrived, before anything is
# allocated for it (a DMP's bases, the expanded noise, a task), so a message claiming 10^12 DOFs costs its
# receiver a comparison. Generous for every task here (the dog: 12 DOFs, 481 steps; the arm: 50 x 10 bases).
MAX_DOFS = 1_000
MAX_BASES = 1_000
MAX_PARAMETERS = 100_000  # n_dofs * n_bases
MAX_STEPS = 100_000  # samples of one roll-out
MAX_NOISE_VALUES = 10_000_000  # n_steps * n_dofs * n_bases: the expanded noise of one roll-out (80 MB)
MAX_NAME = 256  # characters of an id, a task, host or measurement name
MAX_TEXT = 4_096  # characters of a result's message
MAX_TASK_PARAMS = 65_536  # characters of a request's task_params JSON
MAX_LIST = 256  # tasks of an executor, measurements of a result
MAX_BATCH = 100_000  # requests or results in one batch

_STATUS_TO_MSG = {"ok": msg.RolloutResult.STATUS_OK, "failed": msg.RolloutResult.STATUS_FAILED,
                  "refused": msg.RolloutResult.STATUS_REFUSED}
_STATUS_FROM_MSG = {v: k for k, v in _STATUS_TO_MSG.items()}


class ContractError(ValueError):
    """A message that breaks the contract; the text names the message, the field and the problem."""


@dataclass(frozen=True)
class RequestContext:
    """What a roll-out request carries besides the core :class:`RolloutRequest`.

    Attributes:
        task: task name (a registered task, :mod:`pi2_ros.tasks`).
        task_params: the task's parameters (JSON object).
        dmp: the DMP to integrate; start, goal: (n_dofs,) its start and goal.
        executor_id: the executor meant to run it ("" = any).
        attempt: 0 for the first issue, +1 per reissue.
        return_trajectory: whether the result should carry the joint trajectory.
        nonce: the learner start's nonce, which results are signed over (:mod:`pi2_ros.signing`).
    """

    task: str
    task_params: dict[str, Any]
    dmp: DMP
    start: np.ndarray
    goal: np.ndarray
    executor_id: str = ""
    attempt: int = 0
    return_trajectory: bool = False
    nonce: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def _f64(values: Any) -> array.array:
    """A float64[] field value. The generated setters check a numpy array element by element in Python;
    an array.array of the right type code is taken as it is (about 10x faster for large messages)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).reshape(-1).tobytes())
    return out


def _u32(values: Any) -> array.array:
    out = array.array("I")
    out.frombytes(np.ascontiguousarray(values, dtype=np.uint32).reshape(-1).tobytes())
    return out


def check_version(message: Any) -> None:
    """Refuse a message of another contract version (names both versions)."""
    version = int(message.contract_version)
    if version != CONTRACT_VERSION:
        raise ContractError(
            f"{type(message).__name__}: contract version {version} is not supported; this build speaks "
            f"contract version {CONTRACT_VERSION} (see msg_defs/README.md)"
        )


def _check_name(where: str, field: str, value: str, limit: int = MAX_NAME) -> None:
    if len(value) > limit:
        raise ContractError(f"{where}: {field} has {len(value)} characters, at most {limit} are accepted")


def _check_length(where: str, field: str, length: int, expected: int | None, limit: int) -> None:
    if length > limit:
        raise ContractError(f"{where}: {field} has {length} values, at most {limit} are accepted")
    if expected is not None and length != expected:
        raise ContractError(f"{where}: {field} has {length} values, expected {expected}")


def dmp_bounds(m: msg.DmpDefinition, where: str = "DmpDefinition") -> int:
    """Check a DmpDefinition's sizes against the bounds, allocating nothing; returns its sample count N.

    Raises:
        ContractError: a size beyond its bound (MAX_DOFS, MAX_BASES, MAX_PARAMETERS, MAX_STEPS), a duration or
            dt that is not finite and positive, or arrays whose lengths are not n_dofs.
    """
    n_dofs, n_bases = int(m.n_dofs), int(m.n_bases)
    for name, value, limit in (("n_dofs", n_dofs, MAX_DOFS), ("n_bases", n_bases, MAX_BASES),
                               ("n_dofs * n_bases", n_dofs * n_bases, MAX_PARAMETERS)):
        if value > limit:
            raise ContractError(f"{where}: {name} = {value} is beyond the bound {limit}")
    duration, dt = float(m.duration), float(m.dt)
    if not (math.isfinite(duration) and math.isfinite(dt) and duration > 0 and dt > 0):
        raise ContractError(f"{where}: duration ({duration}) and dt ({dt}) must be finite and > 0")
    steps = duration / dt
    if not steps < MAX_STEPS:
        raise ContractError(f"{where}: duration / dt = {steps:.6g} samples is beyond the bound {MAX_STEPS}")
    for name in ("start", "goal", "fit_amplitude"):
        _check_length(where, name, len(getattr(m, name)), n_dofs, MAX_DOFS)
    return round(steps) + 1


def request_bounds(m: msg.RolloutRequest) -> None:
    """Check a (complete) RolloutRequest against the bounds before anything is built from it: string sizes,
    the DMP definition (:func:`dmp_bounds`), theta and noise array lengths, the expanded noise's size.

    Raises:
        ContractError: naming the field, its size and the bound.
    """
    where = "RolloutRequest"
    for name in ("run_id", "nonce", "executor_id", "task", "signature"):
        _check_name(where, name, getattr(m, name))
    where = f"RolloutRequest (run {m.run_id!r}, update {m.update}, roll-out {m.rollout})"
    _check_name(where, "task_params", m.task_params, MAX_TASK_PARAMS)
    n_steps = dmp_bounds(m.dmp, f"{where}: DmpDefinition")
    n_dofs, n_bases = int(m.dmp.n_dofs), int(m.dmp.n_bases)
    _check_length(where, "theta", len(m.theta), None, MAX_PARAMETERS)
    if n_steps * n_dofs * n_bases > MAX_NOISE_VALUES:
        raise ContractError(f"{where}: n_steps * n_dofs * n_bases = {n_steps * n_dofs * n_bases} noise "
                            f"values is beyond the bound {MAX_NOISE_VALUES}")
    segments = len(m.noise_start_steps)
    _check_length(where, "noise_start_steps", segments, None, n_steps)
    _check_length(where, "noise_basis", len(m.noise_basis), None, n_steps)
    _check_length(where, "noise", len(m.noise), None, segments * n_dofs * n_bases)


def batch_bounds(batch: msg.RolloutRequestBatch) -> None:
    """Check a RolloutRequestBatch's own sizes (its requests are checked one by one, once filled in)."""
    _check_length("RolloutRequestBatch", "requests", len(batch.requests), None, MAX_BATCH)
    _check_length("RolloutRequestBatch", "theta", len(batch.theta), None, MAX_PARAMETERS)
    _check_name("RolloutRequestBatch", "signature", batch.signature)


def status_bounds(m: msg.ExecutorStatus) -> None:
    """Check an ExecutorStatus's sizes and values (ids, tasks, heartbeat period)."""
    where = "ExecutorStatus"
    for name in ("executor_id", "kind", "host", "key_id", "signature"):
        _check_name(where, name, getattr(m, name))
    _check_length(where, "tasks", len(m.tasks), None, MAX_LIST)
    for name in m.tasks:
        _check_name(where, "a task name", name)
    period = float(m.heartbeat_period)
    if not (math.isfinite(period) and 0 < period <= 3600):
        raise ContractError(f"{where}: heartbeat_period must be in (0, 3600] s, got {period}")


def max_result_bytes(n_steps: int, n_dofs: int) -> int:
    """The largest serialized RolloutResult that can be valid for roll-outs of ``n_steps`` samples and
    ``n_dofs`` DOFs (state costs, a trajectory, every string and list at its bound): anything longer is
    refused before it is deserialized."""
    strings = 5 * (MAX_NAME + 8) + MAX_TEXT + 8
    return 8 * n_steps * (1 + n_dofs) + MAX_LIST * (MAX_NAME + 16) + strings + 256


def _finite(name: str, values: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values.reshape(-1)))[0])
        value = values.reshape(-1)[bad]
        raise ContractError(f"{name} holds a non-finite value ({value}) at flat index {bad}")
    return values


def dmp_to_msg(dmp: DMP, start: np.ndarray, goal: np.ndarray) -> msg.DmpDefinition:
    """The DMP definition an executor needs to integrate ``dmp`` from ``start`` to ``goal``."""
    cfg = dmp.config
    return msg.DmpDefinition(
        n_dofs=cfg.n_dofs,
        n_bases=cfg.n_bases,
        duration=float(cfg.duration),
        dt=float(cfg.dt),
        start=_f64(start),
        goal=_f64(goal),
        fit_amplitude=_f64(dmp.fit_amplitude),
        alpha_z=float(cfg.alpha_z),
        beta_z=float(cfg.beta),
        alpha_x=float(cfg.alpha_phase),
        tau=float(cfg.time_constant),
        amplitude_scaling=bool(cfg.amplitude_scaling),
    )


def _dmp_key(m: msg.DmpDefinition) -> tuple[Any, ...]:
    return (int(m.n_dofs), int(m.n_bases), float(m.duration), float(m.dt), float(m.alpha_z), float(m.beta_z),
            float(m.alpha_x), float(m.tau), bool(m.amplitude_scaling),
            *(np.asarray(getattr(m, k), dtype=float).tobytes() for k in ("start", "goal", "fit_amplitude")))


def dmp_from_msg(m: msg.DmpDefinition) -> tuple[DMP, np.ndarray, np.ndarray]:
    """Rebuild (dmp, start, goal) from a DmpDefinition, checking bounds, sizes and values.

    Raises:
        ContractError: what is wrong with the definition.
    """
    dmp_bounds(m)
    return _dmp_from_msg(m)


class DmpDefinitions:
    """The DMP definitions one endpoint has converted, kept by value so that each is converted once.

    Every request of a run carries the same DMP definition: an executor would otherwise rebuild and check
    the DMP per roll-out (its bases cost more than a small arm's integration), and a learner convert its
    arrays per request. One object per endpoint (the learner's executor pool, an executor's request
    endpoint), passed to :func:`request_to_msg`, :func:`request_from_msg` and :func:`accept_request`; at most
    ``size`` definitions of each kind are kept (the oldest goes first).
    """

    def __init__(self, size: int = 16) -> None:
        self.size = size
        self._built: dict[tuple[Any, ...], tuple[DMP, np.ndarray, np.ndarray]] = {}
        self._matched: dict[tuple[str, str], tuple[Task, DMP, np.ndarray, np.ndarray]] = {}
        self._sent: tuple[DMP, bytes, bytes, msg.DmpDefinition] | None = None

    def _keep(self, table: dict, key: Any, value: Any) -> None:
        if key not in table and len(table) >= self.size:
            del table[next(iter(table))]
        table[key] = value

    def from_msg(self, m: msg.DmpDefinition) -> tuple[DMP, np.ndarray, np.ndarray]:
        """:func:`dmp_from_msg`; equal definitions give the same (read-only) objects."""
        dmp_bounds(m)
        key = _dmp_key(m)
        found = self._built.get(key)
        if found is None:
            found = _dmp_from_msg(m)
            self._keep(self._built, key, found)
        return found

    def to_msg(self, context: RequestContext) -> msg.DmpDefinition:
        """The context's DmpDefinition, its arrays converted once per definition; each message gets its own
        copy (a caller may change one message without touching the others)."""
        start = np.asarray(context.start, dtype=float).tobytes()
        goal = np.asarray(context.goal, dtype=float).tobytes()
        sent = self._sent
        if sent is None or sent[0] is not context.dmp or sent[1] != start or sent[2] != goal:
            built = dmp_to_msg(context.dmp, context.start, context.goal)
            sent = self._sent = (context.dmp, start, goal, built)
        return _copy_dmp_msg(sent[3])

    def check_matches_task(self, task: Task, context: RequestContext) -> None:
        """:func:`check_matches_task`, once per (task name, task parameters), task and definition: the
        context's DMP, start and goal are the objects :meth:`from_msg` keeps for an equal definition, so
        holding them tells a definition already checked without reading the message again."""
        key = (context.task, json.dumps(context.task_params, sort_keys=True))
        checked = (task, context.dmp, context.start, context.goal)
        found = self._matched.get(key)
        if found is not None and all(a is b for a, b in zip(found, checked, strict=True)):
            return
        check_matches_task(task, context)
        self._keep(self._matched, key, checked)


def _copy_dmp_msg(m: msg.DmpDefinition) -> msg.DmpDefinition:
    return msg.DmpDefinition(
        n_dofs=m.n_dofs, n_bases=m.n_bases, duration=m.duration, dt=m.dt, start=array.array("d", m.start),
        goal=array.array("d", m.goal), fit_amplitude=array.array("d", m.fit_amplitude), alpha_z=m.alpha_z,
        beta_z=m.beta_z, alpha_x=m.alpha_x, tau=m.tau, amplitude_scaling=m.amplitude_scaling,
    )


def _dmp_from_msg(m: msg.DmpDefinition) -> tuple[DMP, np.ndarray, np.ndarray]:
    n_dofs, n_bases = int(m.n_dofs), int(m.n_bases)
    if n_dofs < 1 or n_bases < 1:
        raise ContractError(f"DmpDefinition: n_dofs ({n_dofs}) and n_bases ({n_bases}) must be >= 1")
    arrays = {}
    for name in ("start", "goal", "fit_amplitude"):
        values = np.asarray(getattr(m, name), dtype=float)
        if values.shape != (n_dofs,):
            raise ContractError(f"DmpDefinition.{name} has {values.size} values, expected n_dofs = {n_dofs}")
        arrays[name] = values
    _finite("DmpDefinition.start", arrays["start"])
    _finite("DmpDefinition.goal", arrays["goal"])
    for name in ("duration", "dt", "alpha_z", "beta_z", "alpha_x", "tau"):
        value = float(getattr(m, name))
        if not (math.isfinite(value) and value > 0):
            raise ContractError(f"DmpDefinition.{name} must be finite and > 0, got {value}")
    try:
        config = DMPConfig(
            n_dofs=n_dofs, n_bases=n_bases, duration=float(m.duration), dt=float(m.dt),
            alpha_z=float(m.alpha_z), beta_z=float(m.beta_z), alpha_x=float(m.alpha_x), tau=float(m.tau),
            amplitude_scaling=bool(m.amplitude_scaling),
        )
        dmp = DMP(config, fit_amplitude=arrays["fit_amplitude"])
    except ValueError as exc:
        raise ContractError(f"DmpDefinition: {exc}") from exc
    for values in (arrays["start"], arrays["goal"], dmp.fit_amplitude):
        values.setflags(write=False)  # shared by every request with this definition
    return dmp, arrays["start"], arrays["goal"]


def _basis_form(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The noise block (S, n_dofs, n_bases) as the message carries it: (S * n_dofs values, S basis indices)
    when each segment's noise sits on one basis function shared by every DOF (the paper's most-active-basis
    noise; a segment without noise counts as basis 0), else (the whole block flat, no indices)."""
    if values.shape[0] == 0 or values.shape[2] == 1:
        return values.reshape(-1), np.zeros(0, dtype=np.int64)
    used = np.any(values, axis=1)  # (S, n_bases)
    if np.any(np.count_nonzero(used, axis=1) > 1):
        return values.reshape(-1), np.zeros(0, dtype=np.int64)
    basis = np.argmax(used, axis=1)
    return values[np.arange(values.shape[0]), :, basis].reshape(-1), basis


def _request_msg(request: RolloutRequest, context: RequestContext, theta: array.array,
                 dmp: msg.DmpDefinition, task_params: str | None = None) -> msg.RolloutRequest:
    eps = np.asarray(request.eps, dtype=float)
    if request.evaluation or not np.any(eps):
        starts, values = np.zeros(0, dtype=np.int64), np.zeros((0, *np.shape(request.theta)))
    else:
        starts, values = compress_noise(eps)
    flat, basis = _basis_form(values)
    return msg.RolloutRequest(
        contract_version=CONTRACT_VERSION,
        run_id=request.run_id,
        nonce=context.nonce,
        update=int(request.update),
        rollout=int(request.index),
        evaluation=bool(request.evaluation),
        attempt=int(context.attempt),
        executor_id=context.executor_id,
        task=context.task,
        task_params=json.dumps(context.task_params, sort_keys=True) if task_params is None else task_params,
        has_seed=request.seed is not None,
        seed=int(request.seed) if request.seed is not None else 0,
        dmp=dmp,
        theta=theta,
        noise_start_steps=_u32(starts),
        noise=_f64(flat),
        noise_basis=_u32(basis),
        return_trajectory=bool(context.return_trajectory),
    )


def _definition_msg(context: RequestContext, definitions: DmpDefinitions | None) -> msg.DmpDefinition:
    """The context's DmpDefinition message, from the sender's ``definitions`` if it has them."""
    if definitions is None:
        return dmp_to_msg(context.dmp, context.start, context.goal)
    return definitions.to_msg(context)


def request_to_msg(request: RolloutRequest, context: RequestContext,
                   definitions: DmpDefinitions | None = None) -> msg.RolloutRequest:
    """Build the RolloutRequest message for ``request``: theta flat, noise in piecewise-constant form.
    ``definitions``: the sender's converted DMP definitions (none: the definition is converted anew)."""
    return _request_msg(request, context, _f64(request.theta), _definition_msg(context, definitions))


def _with(m: msg.RolloutRequest, **fields: Any) -> msg.RolloutRequest:
    """A shallow copy of ``m`` with ``fields`` replaced (the arrays it keeps are shared, not copied)."""
    cls = type(m)
    out = cls.__new__(cls)
    for slot in cls.__slots__:  # what copy.copy does for a slotted message, without its generic detour
        setattr(out, slot, getattr(m, slot))
    for name, value in fields.items():  # into the slot: the property would copy an array.array
        setattr(out, f"_{name}", value)
    return out


def _own_definition(a: RequestContext, b: RequestContext, b_msg: msg.DmpDefinition) -> msg.DmpDefinition:
    """``a``'s DmpDefinition message where it differs from ``b``'s (whose message is ``b_msg``), else an empty
    one (the batch carries it)."""
    if a.dmp is b.dmp:
        same = ((a.start is b.start or np.array_equal(a.start, b.start))
                and (a.goal is b.goal or np.array_equal(a.goal, b.goal)))
        return msg.DmpDefinition() if same else dmp_to_msg(a.dmp, a.start, a.goal)
    own = dmp_to_msg(a.dmp, a.start, a.goal)
    return msg.DmpDefinition() if own == b_msg else own


def request_batch(items: Sequence[tuple[RolloutRequest, RequestContext]],
                  definitions: DmpDefinitions | None = None) -> msg.RolloutRequestBatch:
    """One RolloutRequestBatch of (request, context) pairs. The first request's theta and DMP definition go
    into the batch, once, and every request that has the same (all of them, when they come from one
    update of PI2) carries them empty: a 50-DOF request shrinks from 11 KB to 6 KB. Each request is what
    :func:`request_to_msg` gives, less what the batch carries for it (:func:`batch_requests` puts it back).
    ``definitions``: as for :func:`request_to_msg`."""
    if not items:
        return msg.RolloutRequestBatch(contract_version=CONTRACT_VERSION)
    first, first_context = items[0]
    theta = np.asarray(first.theta, dtype=float)
    dmp = _definition_msg(first_context, definitions)
    params = json.dumps(first_context.task_params, sort_keys=True)
    packed = []
    for request, context in items:
        own_theta = request.theta is not first.theta and not np.array_equal(request.theta, theta)
        packed.append(_request_msg(
            request, context, _f64(request.theta) if own_theta else array.array("d"),
            _own_definition(context, first_context, dmp),
            params if context.task_params is first_context.task_params else None))
    return msg.RolloutRequestBatch(contract_version=CONTRACT_VERSION, theta=_f64(theta), dmp=dmp,
                                   requests=packed)


def batch_requests(batch: msg.RolloutRequestBatch) -> list[msg.RolloutRequest]:
    """The complete requests of a batch (the inverse of :func:`request_batch`; ``batch`` is left as it is):
    a request with an empty theta takes the batch's, one whose dmp has n_dofs = 0 takes the batch's. A
    request left without either is refused by :func:`request_from_msg`, with the reason."""
    out = []
    for r in batch.requests:
        shared: dict[str, Any] = {}
        if len(r.theta) == 0 and len(batch.theta):
            shared["theta"] = batch.theta
        if r.dmp.n_dofs == 0 and batch.dmp.n_dofs:
            shared["dmp"] = batch.dmp
        out.append(_with(r, **shared) if shared else r)
    return out


class _Shared:
    """What the requests of one batch share, converted once: :func:`batch_requests` gives every request of a
    batch the batch's theta and DMP definition (the same objects), and one update's requests have the same
    task and task parameters. Keyed by the identity of objects the caller's requests hold for the whole call
    (so an id is never reused within it), or by value (the strings)."""

    def __init__(self) -> None:
        self.dmp: dict[int, tuple[Any, tuple[DMP, np.ndarray, np.ndarray]]] = {}
        self.theta: dict[int, tuple[Any, np.ndarray]] = {}
        self.params: dict[str, dict[str, Any]] = {}
        self.tasks: dict[tuple[str, str, int], Task] = {}


def request_from_msg(m: msg.RolloutRequest,
                     definitions: DmpDefinitions | None = None) -> tuple[RolloutRequest, RequestContext]:
    """Validate a RolloutRequest message and turn it into core objects. ``definitions``: the receiver's
    converted DMP definitions (none: the definition is rebuilt and checked anew).

    Raises:
        ContractError: wrong contract version, sizes that do not match the DMP definition, non-finite
            parameters or noise, malformed noise segments, task parameters that are not a JSON object.
    """
    return _request_from_msg(m, definitions, None)


def _request_from_msg(m: msg.RolloutRequest, definitions: DmpDefinitions | None,
                      shared: _Shared | None) -> tuple[RolloutRequest, RequestContext]:
    check_version(m)
    request_bounds(m)
    where = f"RolloutRequest (run {m.run_id!r}, update {m.update}, roll-out {m.rollout})"
    dmp_seen = shared.dmp.get(id(m.dmp)) if shared is not None else None
    if dmp_seen is not None and dmp_seen[0] is m.dmp:
        dmp, start, goal = dmp_seen[1]
    else:
        try:
            dmp, start, goal = dmp_from_msg(m.dmp) if definitions is None else definitions.from_msg(m.dmp)
        except ContractError as exc:
            raise ContractError(f"{where}: {exc}") from exc
        if shared is not None:
            shared.dmp[id(m.dmp)] = (m.dmp, (dmp, start, goal))
    n_dofs, n_bases, n_steps = dmp.config.n_dofs, dmp.config.n_bases, dmp.config.n_steps
    theta_seen = shared.theta.get(id(m.theta)) if shared is not None else None
    if theta_seen is not None and theta_seen[0] is m.theta and theta_seen[1].shape == (n_dofs, n_bases):
        theta = theta_seen[1]
    else:
        theta = np.asarray(m.theta, dtype=float)
        if theta.size != n_dofs * n_bases:
            raise ContractError(
                f"{where}: theta has {theta.size} values, expected n_dofs * n_bases = {n_dofs} * {n_bases}"
            )
        theta = _finite(f"{where}: theta", theta.reshape(n_dofs, n_bases))
        if shared is not None:
            theta.setflags(write=False)  # one array for every request of the batch
            shared.theta[id(m.theta)] = (m.theta, theta)
    starts = np.asarray(m.noise_start_steps, dtype=np.int64)
    values = np.asarray(m.noise, dtype=float)
    basis = np.asarray(m.noise_basis, dtype=np.int64)
    if basis.size:
        if basis.size != starts.size:
            raise ContractError(f"{where}: noise_basis has {basis.size} entries for {starts.size} segments")
        if np.any(basis >= n_bases):
            raise ContractError(f"{where}: noise_basis must be < n_bases = {n_bases}, got {basis.max()}")
        if values.size != starts.size * n_dofs:
            raise ContractError(f"{where}: noise has {values.size} values, expected {starts.size} segments "
                                f"* n_dofs = {starts.size * n_dofs} (basis form)")
        values = _finite(f"{where}: noise", values.reshape(starts.size, n_dofs))
        expand = functools.partial(expand_basis_noise, starts, basis, values, n_steps, n_bases)
    else:
        size = starts.size * n_dofs * n_bases
        if values.size != size:
            raise ContractError(
                f"{where}: noise has {values.size} values, expected {starts.size} segments * n_dofs * "
                f"n_bases = {size}"
            )
        values = values.reshape(starts.size, n_dofs, n_bases)
        if starts.size:
            _finite(f"{where}: noise", values)
        expand = functools.partial(expand_noise, starts, values, n_steps)
    if starts.size == 0:
        eps = np.zeros((n_steps, n_dofs, n_bases))
    else:
        try:
            eps = expand()
        except ValueError as exc:
            raise ContractError(f"{where}: noise_start_steps: {exc}") from exc
    params = shared.params.get(m.task_params) if shared is not None else None
    if params is None:
        params = _task_params(where, m.task_params)
        if shared is not None:
            shared.params[m.task_params] = params
    request = RolloutRequest(
        run_id=m.run_id, update=int(m.update), index=int(m.rollout), theta=theta, eps=eps,
        seed=int(m.seed) if m.has_seed else None, evaluation=bool(m.evaluation),
    )
    context = RequestContext(
        task=m.task, task_params=params, dmp=dmp, start=start, goal=goal, executor_id=m.executor_id,
        attempt=int(m.attempt), return_trajectory=bool(m.return_trajectory), nonce=m.nonce,
    )
    return request, context


def _task_params(where: str, text: str) -> dict[str, Any]:
    try:
        params = json.loads(text) if text else {}
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ContractError(f"{where}: task_params is not JSON: {exc}") from exc
    if not isinstance(params, dict):
        raise ContractError(f"{where}: task_params must be a JSON object, got {type(params).__name__}")
    return params


def check_matches_task(task: Task, context: RequestContext) -> None:
    """The request's DMP must be the one the executor's task integrates and scores, or its costs would mean
    nothing. Resolved values are compared (a task's config may leave beta_z/alpha_x/tau to their defaults).

    Raises:
        ContractError: the first field that differs.
    """
    a, b = dmp_to_msg(task.dmp(), task.start, task.goal), dmp_to_msg(context.dmp, context.start, context.goal)
    for name in ("n_dofs", "n_bases", "duration", "dt", "alpha_z", "beta_z", "alpha_x", "tau"):
        if getattr(a, name) != getattr(b, name):
            raise ContractError(
                f"request's DMP has {name} = {getattr(b, name)}, task {context.task!r} has {getattr(a, name)}"
            )
    if a.amplitude_scaling != b.amplitude_scaling:
        raise ContractError(f"request's DMP amplitude_scaling differs from task {context.task!r}'s")
    for name in ("start", "goal", "fit_amplitude"):
        if not np.array_equal(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)), equal_nan=True):
            raise ContractError(f"request's DMP {name} differs from task {context.task!r}'s")


def accept_request(
    m: msg.RolloutRequest, tasks: Sequence[str], task_for: Callable[[str, dict[str, Any]], Task],
    definitions: DmpDefinitions | None = None,
) -> tuple[RolloutRequest, RequestContext, Task]:
    """What every executor does with a request meant for it: validate it (:func:`request_from_msg`), check
    it names one of ``tasks``, build or reuse its task with ``task_for(name, params)`` and check the request's
    DMP is that task's. ``definitions``: the executor's converted DMP definitions, which also remember the
    (task, definition) pairs already checked.

    Raises:
        ContractError: anything wrong, with the reason an executor answers in its refused result.
    """
    return _accept(m, tasks, task_for, definitions, None)


def accept_requests(
    ms: Sequence[msg.RolloutRequest], tasks: Sequence[str], task_for: Callable[[str, dict[str, Any]], Task],
    definitions: DmpDefinitions | None = None,
) -> list[tuple[RolloutRequest, RequestContext, Task] | Exception]:
    """:func:`accept_request` for each of a batch's requests (as :func:`batch_requests` gives them), what
    they share (the batch's theta and DMP definition, the task) converted and checked once: per request,
    the accepted (request, context, task), or the exception that refuses it (a ContractError, or whatever
    building its task raised, e.g. MemoryError), so that one bad request is refused alone."""
    shared = _Shared()
    out: list[tuple[RolloutRequest, RequestContext, Task] | Exception] = []
    for m in ms:
        try:
            out.append(_accept(m, tasks, task_for, definitions, shared))
        except Exception as exc:
            out.append(exc)
    return out


def _accept(m: msg.RolloutRequest, tasks: Sequence[str], task_for: Callable[[str, dict[str, Any]], Task],
            definitions: DmpDefinitions | None, shared: _Shared | None,
            ) -> tuple[RolloutRequest, RequestContext, Task]:
    request, context = _request_from_msg(m, definitions, shared)
    if context.task not in tasks:
        raise ContractError(f"unknown task {context.task!r}: this executor runs {list(tasks)}")
    key = (context.task, m.task_params, id(context.dmp))
    task = shared.tasks.get(key) if shared is not None else None
    if task is None:
        try:
            task = task_for(context.task, context.task_params)
        except ValueError as exc:
            raise ContractError(str(exc)) from exc
        if definitions is None:
            check_matches_task(task, context)
        else:
            definitions.check_matches_task(task, context)
        if shared is not None:  # the context's dmp is held by shared.dmp: its id stays its own
            shared.tasks[key] = task
    return request, context, task


def result_to_msg(
    result: RolloutResult, executor_id: str, attempt: int = 0, execution_time: float = 0.0
) -> msg.RolloutResult:
    """Build the RolloutResult message for ``result`` (a refused request has status "refused")."""
    names = sorted(result.measurements)
    trajectory = np.zeros((0, 0)) if result.trajectory is None else np.asarray(result.trajectory, dtype=float)
    if trajectory.size:
        trajectory = trajectory.reshape(len(trajectory), -1)  # (N, n_dofs); a 1-DOF task may give (N,)
    return msg.RolloutResult(
        contract_version=CONTRACT_VERSION,
        run_id=result.run_id,
        update=int(result.update),
        rollout=int(result.index),
        attempt=int(attempt),
        executor_id=executor_id,
        status=_STATUS_TO_MSG[result.status],
        message=result.message,
        state_costs=_f64(result.state_costs),
        terminal_cost=float(result.terminal_cost),
        measurement_names=names,
        measurement_values=_f64([result.measurements[k] for k in names]),
        trajectory_dofs=int(trajectory.shape[1]) if trajectory.size else 0,
        trajectory=_f64(trajectory.reshape(-1)),
        execution_time=float(execution_time),
    )


def refused_result(m: msg.RolloutRequest, executor_id: str, reason: str) -> msg.RolloutResult:
    """The answer to a request that cannot be executed: same ids, status REFUSED, the reason (ids and reason
    cut to their bounds: a request refused for an oversized id is answered within the bounds)."""
    return msg.RolloutResult(
        contract_version=CONTRACT_VERSION, run_id=m.run_id[:MAX_NAME], update=m.update, rollout=m.rollout,
        attempt=m.attempt, executor_id=executor_id, status=msg.RolloutResult.STATUS_REFUSED,
        message=reason[:MAX_TEXT],
    )


def result_bounds(m: msg.RolloutResult, n_steps: int) -> None:
    """Check a RolloutResult's sizes: strings, measurements, and arrays of at most one value per sample
    (state costs) and MAX_DOFS per sample (trajectory)."""
    where = "RolloutResult"
    for name in ("run_id", "executor_id", "signature"):
        _check_name(where, name, getattr(m, name))
    where = f"RolloutResult from {m.executor_id!r} (update {m.update}, roll-out {m.rollout})"
    _check_name(where, "message", m.message, MAX_TEXT)
    _check_length(where, "state_costs", len(m.state_costs), None, n_steps)
    _check_length(where, "measurement_names", len(m.measurement_names), None, MAX_LIST)
    _check_length(where, "measurement_values", len(m.measurement_values), None, MAX_LIST)
    for name in m.measurement_names:
        _check_name(where, "a measurement name", name)
    trajectory = len(m.trajectory)
    _check_length(where, "trajectory", trajectory, None, n_steps * MAX_DOFS)
    if trajectory % n_steps:
        raise ContractError(f"{where}: trajectory has {trajectory} values, not a multiple of the {n_steps} "
                            "samples")


def result_from_msg(m: msg.RolloutResult, n_steps: int) -> RolloutResult:
    """Validate a RolloutResult message and turn it into a core :class:`RolloutResult`.

    A result whose status is not OK comes back as a failed/refused core result (its message kept). An OK
    result must carry ``n_steps`` finite state costs and a finite terminal cost.

    Raises:
        ContractError: wrong contract version, unknown status, wrong number of state costs, NaN/inf costs,
            measurement names and values of different lengths.
    """
    check_version(m)
    result_bounds(m, n_steps)
    where = f"RolloutResult from {m.executor_id!r} (update {m.update}, roll-out {m.rollout})"
    if m.status not in _STATUS_FROM_MSG:
        raise ContractError(f"{where}: unknown status {m.status}")
    ids = {"run_id": m.run_id, "update": int(m.update), "index": int(m.rollout)}
    if m.status != msg.RolloutResult.STATUS_OK:
        return RolloutResult(**ids, status=_STATUS_FROM_MSG[m.status], message=m.message)
    q = np.asarray(m.state_costs, dtype=float)
    if q.size != n_steps:
        raise ContractError(f"{where}: {q.size} state costs, expected one per time step ({n_steps})")
    _finite(f"{where}: state_costs", q)
    if not math.isfinite(m.terminal_cost):
        raise ContractError(f"{where}: terminal_cost is {m.terminal_cost}")
    if len(m.measurement_names) != len(m.measurement_values):
        raise ContractError(
            f"{where}: {len(m.measurement_names)} measurement names but {len(m.measurement_values)} values"
        )
    trajectory = np.asarray(m.trajectory, dtype=float)
    if trajectory.size and trajectory.size != n_steps * int(m.trajectory_dofs):
        raise ContractError(f"{where}: trajectory has {trajectory.size} values, expected one row of "
                            f"trajectory_dofs = {m.trajectory_dofs} per time step ({n_steps})")
    return RolloutResult(
        **ids, status="ok", message=m.message, state_costs=q, terminal_cost=float(m.terminal_cost),
        measurements=dict(zip(m.measurement_names, map(float, m.measurement_values), strict=True)),
        trajectory=trajectory.reshape(n_steps, int(m.trajectory_dofs)) if trajectory.size else None,
    )
