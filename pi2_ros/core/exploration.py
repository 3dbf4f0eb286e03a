"""Exploration noise eps_t for PI2 roll-outs, its annealing, and a compact piecewise-constant form.

Noise models (all draw from a ``numpy.random.Generator`` passed in; eps has shape (K, N, n_dofs, n_bases)):

* :class:`GaussianExploration` -- eps_t ~ N(0, sigma^2 I), drawn afresh at every time step (``per_step``) or
  once per roll-out and held (episodic, the form black-box updaters such as PI^BB assume).
* :class:`MostActiveBasisExploration` -- the paper's trick (section IV): per DOF only the currently most
  active basis function gets noise, and the drawn value is held while that basis stays the most active, so
  eps_t has one non-zero component per DOF.  Schaal's MATLAB code calls this ``bases_noise``.

Annealing: the standard deviation is ``sigma * schedule.factor(update)``.

Coupling (:class:`CoupledExploration`, any model): DOF i receives ``sign[i]`` times the noise drawn for DOF
``source[i]`` -- a covariance with perfectly correlated DOFs, e.g. mirror-symmetric legs of a quadruped whose
task (a jump straight ahead) is symmetric, so that exploration does not buy roll and yaw.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ConstantSchedule",
    "CoupledExploration",
    "Exploration",
    "ExplorationConfig",
    "ExponentialSchedule",
    "GaussianExploration",
    "LinearSchedule",
    "MostActiveBasisExploration",
    "Schedule",
    "compress_noise",
    "expand_basis_noise",
    "expand_noise",
    "make_exploration",
    "make_schedule",
]


# --- annealing schedules ------------------------------------------------------------------------------


class Schedule(ABC):
    """Multiplier on the noise standard deviation as a function of the update index (0-based)."""

    @abstractmethod
    def factor(self, update: int) -> float: ...


@dataclass(frozen=True)
class ConstantSchedule(Schedule):
    """No annealing: factor 1."""

    def factor(self, update: int) -> float:
        return 1.0


@dataclass(frozen=True)
class ExponentialSchedule(Schedule):
    """factor = max(floor, decay^update), e.g. decay = 0.99 as in public PI2 code."""

    decay: float = 0.99
    floor: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"ExponentialSchedule.decay must be in (0, 1], got {self.decay!r}")
        if not 0.0 <= self.floor <= 1.0:
            raise ValueError(f"ExponentialSchedule.floor must be in [0, 1], got {self.floor!r}")

    def factor(self, update: int) -> float:
        return max(self.floor, self.decay ** max(update, 0))


@dataclass(frozen=True)
class LinearSchedule(Schedule):
    """factor = max(floor, (n_updates - update) / n_updates) (Schaal's MATLAB example, floor 0.1)."""

    n_updates: int = 100
    floor: float = 0.1

    def __post_init__(self) -> None:
        if self.n_updates < 1:
            raise ValueError(f"LinearSchedule.n_updates must be >= 1, got {self.n_updates!r}")
        if not 0.0 <= self.floor <= 1.0:
            raise ValueError(f"LinearSchedule.floor must be in [0, 1], got {self.floor!r}")

    def factor(self, update: int) -> float:
        return max(self.floor, (self.n_updates - update) / self.n_updates)


def make_schedule(name: str, decay: float = 0.99, floor: float = 0.0, n_updates: int = 100) -> Schedule:
    """Schedule by name: "constant", "exponential" (decay, floor) or "linear" (n_updates, floor)."""
    if name == "constant":
        return ConstantSchedule()
    if name == "exponential":
        return ExponentialSchedule(decay=decay, floor=floor)
    if name == "linear":
        return LinearSchedule(n_updates=n_updates, floor=floor)
    raise ValueError(f"unknown annealing schedule {name!r}; choose constant, exponential or linear")


# --- noise models -------------------------------------------------------------------------------------


def _sigma_vector(sigma: float | np.ndarray, n_dofs: int) -> np.ndarray:
    s = np.asarray(sigma, dtype=float)
    # One value (scalar or a one-element list, as the learner node's sigma parameter) holds for every DOF.
    s = np.full(n_dofs, float(s.reshape(-1)[0])) if s.size == 1 else s.reshape(-1)
    if s.shape != (n_dofs,):
        raise ValueError(f"exploration sigma must be one value or have shape ({n_dofs},), got {s.shape}")
    if not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError(f"exploration sigma must be finite and >= 0, got {s}")
    return s


class Exploration(ABC):
    """A noise model.  ``sample`` is the only method the learner needs."""

    n_steps: int
    n_dofs: int
    n_bases: int

    @abstractmethod
    def sample(self, rng: np.random.Generator, n_rollouts: int, update: int) -> np.ndarray:
        """Noise for ``n_rollouts`` roll-outs of update ``update``, (n_rollouts, N, n_dofs, n_bases)."""

    def std(self, update: int) -> np.ndarray:
        """Current per-DOF standard deviation, (n_dofs,)."""
        return self.sigma * self.schedule.factor(update)  # type: ignore[attr-defined]

    @property
    def coupling(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(source, sign) per DOF when DOFs are coupled (:class:`CoupledExploration`), else None."""
        return None

    def couple(self, eps: np.ndarray) -> np.ndarray:
        """Noise drawn elsewhere (an updater's own proposals) made to obey this model's coupling; as is."""
        return eps

    def state_dict(self) -> dict[str, Any]:
        """Serialisable adaptive state (none for the fixed models here)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027 -- no adaptive state by default
        """Restore what :meth:`state_dict` returned."""


class GaussianExploration(Exploration):
    """Isotropic Gaussian noise with per-DOF std sigma, per time step or held for the whole roll-out."""

    def __init__(
        self,
        n_steps: int,
        n_dofs: int,
        n_bases: int,
        sigma: float | np.ndarray,
        schedule: Schedule | None = None,
        per_step: bool = True,
    ) -> None:
        self.n_steps, self.n_dofs, self.n_bases = int(n_steps), int(n_dofs), int(n_bases)
        self.sigma = _sigma_vector(sigma, self.n_dofs)
        self.schedule = schedule or ConstantSchedule()
        self.per_step = per_step

    def sample(self, rng: np.random.Generator, n_rollouts: int, update: int) -> np.ndarray:
        std = self.std(update)[None, None, :, None]
        if self.per_step:
            shape = (n_rollouts, self.n_steps, self.n_dofs, self.n_bases)
            return rng.standard_normal(shape) * std
        eps = rng.standard_normal((n_rollouts, 1, self.n_dofs, self.n_bases)) * std
        return np.repeat(eps, self.n_steps, axis=1)


class MostActiveBasisExploration(Exploration):
    """Noise only on the most active basis function of each DOF, held while it stays most active.

    Args:
        activations: psi_m(x_t), (N, n_bases) -- the same phase drives every DOF.
        n_dofs: number of DOFs; sigma: scalar or (n_dofs,) std in theta units.
        schedule: annealing; zero_after: sample index from which the noise is zero (Schaal's code stops
            exploring after the nominal duration when roll-outs are recorded beyond it), None = never.
    """

    def __init__(
        self,
        activations: np.ndarray,
        n_dofs: int,
        sigma: float | np.ndarray,
        schedule: Schedule | None = None,
        zero_after: int | None = None,
    ) -> None:
        psi = np.asarray(activations, dtype=float)
        if psi.ndim != 2:
            raise ValueError(f"activations must be (N, n_bases), got shape {psi.shape}")
        self.n_steps, self.n_bases = psi.shape
        self.n_dofs = int(n_dofs)
        self.sigma = _sigma_vector(sigma, self.n_dofs)
        self.schedule = schedule or ConstantSchedule()
        self.active = np.argmax(psi, axis=1)
        changes = np.flatnonzero(np.diff(self.active)) + 1
        self.segment_starts = np.concatenate([[0], changes]).astype(int)
        self.segment_of_step = np.cumsum(np.isin(np.arange(self.n_steps), changes))
        self.zero_after = zero_after

    def sample(self, rng: np.random.Generator, n_rollouts: int, update: int) -> np.ndarray:
        return self.expand(self.segment_values(rng, n_rollouts, update))

    def segment_values(self, rng: np.random.Generator, n_rollouts: int, update: int) -> np.ndarray:
        """The drawn values, one per roll-out, segment and DOF, (n_rollouts, S, n_dofs)."""
        n_seg = len(self.segment_starts)
        return rng.standard_normal((n_rollouts, n_seg, self.n_dofs)) * self.std(update)[None, None, :]

    def expand(self, values: np.ndarray) -> np.ndarray:
        """(K, S, n_dofs) segment values -> the noise (K, N, n_dofs, n_bases), each on its active basis."""
        k = values.shape[0]
        eps = np.zeros((k, self.n_steps, self.n_dofs, self.n_bases))
        # one scattered write of K x N x n_dofs values into zeros: 3x faster than selecting over all
        # K x N x n_dofs x n_bases (the dog's batch is 1.4 M values)
        steps = np.arange(self.n_steps)
        eps[:, steps, :, self.active] = values[:, self.segment_of_step, :].transpose(1, 0, 2)
        if self.zero_after is not None:
            eps[:, self.zero_after :] = 0.0
        return eps


class CoupledExploration(Exploration):
    """Wraps a noise model: DOF i gets ``sign[i] * eps[..., source[i], :]`` of the wrapped model's draw.

    Args:
        base: the noise model that draws (its sigma and schedule apply to the source DOFs).
        source: (n_dofs,) index of the DOF whose noise DOF i takes; ``source[i] == i`` for a free DOF, and a
            source must itself be free (no chains).
        sign: (n_dofs,) +1 or -1 per DOF (e.g. -1 for a mirrored hip abduction axis); None = all +1.
    """

    def __init__(self, base: Exploration, source: list[int] | np.ndarray, sign: list[float] | None = None):
        self.base = base
        self.n_steps, self.n_dofs, self.n_bases = base.n_steps, base.n_dofs, base.n_bases
        src = np.asarray(source).reshape(-1)
        if src.shape != (self.n_dofs,) or not np.issubdtype(src.dtype, np.integer):
            raise ValueError(f"coupled_to must be {self.n_dofs} integer DOF indices, got {list(source)}")
        if np.any(src < 0) or np.any(src >= self.n_dofs) or np.any(src[src] != src):
            raise ValueError(f"coupled_to must name free DOFs in [0, {self.n_dofs}), got {list(src)}")
        sgn = np.ones(self.n_dofs) if sign is None else np.asarray(sign, dtype=float).reshape(-1)
        if sgn.shape != (self.n_dofs,) or not np.all(np.isin(sgn, (-1.0, 1.0))):
            raise ValueError(f"coupling_sign must be {self.n_dofs} values of +1 or -1, got {sign}")
        self.source, self.sign = src, sgn
        self._tied = np.flatnonzero(src != np.arange(self.n_dofs))  # the DOFs that copy another's noise

    def sample(self, rng: np.random.Generator, n_rollouts: int, update: int) -> np.ndarray:
        if isinstance(self.base, MostActiveBasisExploration):
            # tie the (K, S, n_dofs) drawn values, not the expanded noise: the same non-zero values (a
            # mirrored DOF's zeros are then +0 rather than -0, which no sum or parameter can tell apart)
            values = self.base.segment_values(rng, n_rollouts, update)
            values[:, :, self._tied] = values[:, :, self.source[self._tied]] * self.sign[self._tied]
            return self.base.expand(values)
        return self._tie(self.base.sample(rng, n_rollouts, update))

    def _tie(self, eps: np.ndarray) -> np.ndarray:
        # in place, one tied DOF at a time (basic slices): the dog's batch is 10 x 241 x 12 x 50 values
        for d in self._tied:
            np.multiply(eps[:, :, self.source[d], :], self.sign[d], out=eps[:, :, d, :])
        return eps

    @property
    def coupling(self) -> tuple[np.ndarray, np.ndarray]:
        return self.source.copy(), self.sign.copy()

    def couple(self, eps: np.ndarray) -> np.ndarray:
        """(K, N, n_dofs, B) noise with DOF i replaced by sign[i] x DOF source[i]'s (a new array)."""
        return self._tie(np.array(eps, dtype=float))

    def std(self, update: int) -> np.ndarray:
        return self.base.std(update)[self.source]

    def state_dict(self) -> dict[str, Any]:
        return self.base.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.base.load_state_dict(state)


@dataclass
class ExplorationConfig:
    """Typed configuration of an exploration model (see :func:`make_exploration`).

    Attributes:
        kind: "most_active" (paper), "gaussian" (per step) or "gaussian_episodic" (held per roll-out).
        sigma: std in theta units, scalar or one per DOF.
        schedule: "constant", "exponential" or "linear"; decay / floor / n_updates parametrise it.
        coupled_to / coupling_sign: optional :class:`CoupledExploration` (None = every DOF independent).
    """

    kind: str = "most_active"
    sigma: float | list[float] = 1.0
    schedule: str = "exponential"
    decay: float = 0.99
    floor: float = 0.0
    n_updates: int = 100
    coupled_to: list[int] | None = None
    coupling_sign: list[float] | None = None


def make_exploration(config: ExplorationConfig, activations: np.ndarray, n_dofs: int) -> Exploration:
    """Build the noise model for a DMP whose basis activations (N, n_bases) are given."""
    schedule = make_schedule(config.schedule, config.decay, config.floor, config.n_updates)
    psi = np.asarray(activations, dtype=float)
    sigma = np.asarray(config.sigma, dtype=float)
    base: Exploration
    if config.kind == "most_active":
        base = MostActiveBasisExploration(psi, n_dofs, sigma, schedule)
    elif config.kind in ("gaussian", "gaussian_episodic"):
        base = GaussianExploration(
            psi.shape[0], n_dofs, psi.shape[1], sigma, schedule, per_step=config.kind == "gaussian"
        )
    else:
        raise ValueError(
            f"unknown exploration kind {config.kind!r}; choose most_active, gaussian or gaussian_episodic"
        )
    if config.coupled_to is None:
        return base
    return CoupledExploration(base, config.coupled_to, config.coupling_sign)


# --- compact form for messages ------------------------------------------------------------------------


def compress_noise(eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant form of one roll-out's noise.

    Args:
        eps: (N, n_dofs, n_bases).

    Returns:
        (start_steps, values): start_steps (S,) int, strictly increasing, start_steps[0] == 0, the samples at
        which eps changes; values (S, n_dofs, n_bases), eps from that sample on.  Exact (no rounding):
        ``expand_noise(*compress_noise(eps), N)`` returns eps bit for bit.  S = N for per-step Gaussian
        noise; S = number of basis-activity segments for :class:`MostActiveBasisExploration`.
    """
    eps = np.asarray(eps, dtype=float)
    if eps.ndim != 3 or eps.shape[0] < 1:
        raise ValueError(f"compress_noise: eps must be (N >= 1, n_dofs, n_bases), got shape {eps.shape}")
    rows = eps.reshape(eps.shape[0], -1)
    changed = np.empty(eps.shape[0], dtype=bool)
    changed[0] = True
    np.any(rows[1:] != rows[:-1], axis=1, out=changed[1:])
    starts = np.flatnonzero(changed)
    return starts, eps[starts]  # integer indexing returns a new array


def _segment_of_each_step(start_steps: np.ndarray, n_steps: int) -> np.ndarray:
    """(N,) index of the segment each sample belongs to, for (S,) segment starts checked to be integers,
    non-empty, starting at 0, strictly increasing and < n_steps."""
    starts = np.asarray(start_steps).reshape(-1)
    if starts.size == 0 or starts[0] != 0:
        raise ValueError("expand_noise: start_steps must be non-empty and begin at 0")
    if np.any(starts[1:] <= starts[:-1]) or starts[-1] >= n_steps:
        raise ValueError(f"expand_noise: start_steps must be strictly increasing and < n_steps={n_steps}")
    if not np.issubdtype(starts.dtype, np.integer):
        if np.any(starts != np.round(starts)):
            raise ValueError("expand_noise: start_steps must be integers")
        starts = starts.astype(np.int64)
    return np.searchsorted(starts, np.arange(n_steps), side="right") - 1


def expand_noise(start_steps: np.ndarray, values: np.ndarray, n_steps: int) -> np.ndarray:
    """Inverse of :func:`compress_noise`: (S,) start samples and (S, n_dofs, n_bases) values -> (N, ...)."""
    starts = np.asarray(start_steps).reshape(-1)
    values = np.asarray(values, dtype=float)
    if values.ndim != 3 or values.shape[0] != starts.shape[0]:
        raise ValueError(
            f"expand_noise: values must be (S, n_dofs, n_bases) with S = len(start_steps) ="
            f" {starts.shape[0]}, got shape {values.shape}"
        )
    return values[_segment_of_each_step(starts, n_steps)]  # integer indexing returns a new array


def expand_basis_noise(start_steps: np.ndarray, basis: np.ndarray, values: np.ndarray, n_steps: int,
                       n_bases: int) -> np.ndarray:
    """:func:`expand_noise` of noise that sits, in each segment, on one basis function shared by every DOF
    (the paper's most-active-basis noise): (S,) start samples, (S,) basis indices < n_bases and (S, n_dofs)
    values -> (N, n_dofs, n_bases), zero on every other basis function."""
    starts = np.asarray(start_steps).reshape(-1)
    basis = np.asarray(basis).reshape(-1)
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or not values.shape[0] == basis.shape[0] == starts.shape[0]:
        raise ValueError(
            f"expand_basis_noise: basis (S,) and values (S, n_dofs) with S = len(start_steps) ="
            f" {starts.shape[0]}, got shapes {basis.shape} and {values.shape}"
        )
    if basis.size and (basis.min() < 0 or basis.max() >= n_bases):
        raise ValueError(f"expand_basis_noise: basis indices must be in [0, {n_bases})")
    segment = _segment_of_each_step(starts, n_steps)
    eps = np.zeros((n_steps, values.shape[1], n_bases))
    eps[np.arange(n_steps), :, basis[segment]] = values[segment]
    return eps
