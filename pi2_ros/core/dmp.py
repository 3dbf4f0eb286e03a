"""Multi-DOF discrete Dynamic Movement Primitives (Ijspeert, Nakanishi, Hoffmann, Pastor, Schaal 2013).

Per DOF (all DOFs share one canonical system)::

    tau z' = alpha_z (beta_z (g - y) - z) + f(x)        transformation system
    tau y' = z
    tau x' = -alpha_x x                                 canonical system
    f(x)   = s x sum_m psi_m(x) theta_m / sum_m psi_m(x)

which is the paper's eq. (21), ``tau z' = f_t + g_t^T (theta + eps_t)``, with the basis vector

    [g_t]_m = s psi_m(x_t) x_t / sum_j psi_j(x_t)                                    (eq. 21)

Units of theta (a choice; see docs/core.md): like Schaal's ``dcp.m``, theta is in forcing-term units
(``tau^2 y''``, i.e. rad/s^2 when tau = 1 s) and ``s = (g - y0) / (g_fit - y0_fit)`` is the amplitude
ratio to the demonstration, 1 at fit time.  Theta therefore grows with the demonstrated amplitude, which is
what puts the via-point cost of the paper on its scale (the 0.5 theta^T theta term falls with the number of
links).  If the demonstration did not move a DOF (g_fit == y0_fit) the ratio is undefined; that DOF then uses
s = 1 (no amplitude scaling), so start == goal never divides by zero.  A DOF fitted with a non-zero amplitude
but run with g == y0 gets s = 0: its forcing term and g_t vanish, and PI2 leaves its parameters alone.

Time constant: ``tau = 2 * duration`` by default (Schaal's ``dcp.m`` uses ``tau = 0.5 / T`` as a rate), so the
phase runs from 1 to exp(-alpha_x / 2) ~ 0.016 over the movement and the basis centres
``c_i = exp(-alpha_x t_i / tau)``, t_i evenly spaced over [0, duration], cover all of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "DMP",
    "DMPConfig",
    "DMPTrajectory",
    "min_jerk",
]


@dataclass(frozen=True)
class DMPConfig:
    """Shape of a multi-DOF DMP and its time grid.

    Attributes:
        n_dofs: number of DOFs (one transformation system each).
        n_bases: basis functions per DOF.
        duration: nominal movement duration T [s].
        dt: integration / sampling step [s]; roll-outs have ``n_steps = round(T / dt) + 1`` samples,
            t_i = i dt, i = 0 .. n_steps - 1 (both ends included).
        alpha_z, beta_z, alpha_x: gains; ``beta_z`` defaults to alpha_z / 4 (critical damping),
            ``alpha_x`` to alpha_z / 3 (Schaal's dcp.m).
        tau: time constant [s]; defaults to 2 T (see module docstring).
        amplitude_scaling: multiply f by s = (g - y0) / (g_fit - y0_fit); False means s = 1 always.
    """

    n_dofs: int
    n_bases: int
    duration: float
    dt: float
    alpha_z: float = 25.0
    beta_z: float | None = None
    alpha_x: float | None = None
    tau: float | None = None
    amplitude_scaling: bool = True

    def __post_init__(self) -> None:
        if int(self.n_dofs) != self.n_dofs or self.n_dofs < 1:
            raise ValueError(f"DMPConfig.n_dofs must be a positive integer, got {self.n_dofs!r}")
        if int(self.n_bases) != self.n_bases or self.n_bases < 1:
            raise ValueError(f"DMPConfig.n_bases must be a positive integer, got {self.n_bases!r}")
        for name in ("duration", "dt", "alpha_z"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"DMPConfig.{name} must be finite and > 0, got {value!r}")
        if self.dt > self.duration:
            raise ValueError(f"DMPConfig.dt ({self.dt}) must not exceed duration ({self.duration})")
        for name in ("beta_z", "alpha_x", "tau"):
            value = getattr(self, name)
            if value is not None and (not np.isfinite(value) or value <= 0):
                raise ValueError(f"DMPConfig.{name} must be finite and > 0 (or None), got {value!r}")

    @property
    def n_steps(self) -> int:
        """Number of time samples N of a roll-out (t = 0 and t = duration included)."""
        return round(self.duration / self.dt) + 1

    @property
    def beta(self) -> float:
        return self.alpha_z / 4.0 if self.beta_z is None else float(self.beta_z)

    @property
    def alpha_phase(self) -> float:
        return self.alpha_z / 3.0 if self.alpha_x is None else float(self.alpha_x)

    @property
    def time_constant(self) -> float:
        return 2.0 * self.duration if self.tau is None else float(self.tau)

    def times(self) -> np.ndarray:
        """Sample times t_i = i dt [s], shape (N,)."""
        return np.arange(self.n_steps) * self.dt


@dataclass
class DMPTrajectory:
    """An integrated DMP roll-out, all arrays sampled at t_i = i dt.

    Attributes:
        t: times [s], (N,).
        y, yd, ydd: position, velocity [1/s], acceleration [1/s^2] per DOF, (N, n_dofs).
            ``ydd[i]`` is the acceleration applied between t_i and t_{i+1}.
        forcing: the forcing term f_i (incl. s and x), (N, n_dofs), units of tau^2 y''.
        x: phase, (N,).
    """

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    forcing: np.ndarray
    x: np.ndarray


def min_jerk(
    y0: np.ndarray, goal: np.ndarray, duration: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk (5th-order) spline from rest at ``y0`` to rest at ``goal``.

    Args:
        y0, goal: (n_dofs,) start and end positions.
        duration: T [s]; dt: sampling step [s]. Samples t_i = i dt, i = 0 .. round(T/dt).

    Returns:
        (y, yd, ydd), each (N, n_dofs): position, velocity [1/s], acceleration [1/s^2].
    """
    y0 = np.atleast_1d(np.asarray(y0, dtype=float))
    goal = np.atleast_1d(np.asarray(goal, dtype=float))
    if y0.shape != goal.shape or y0.ndim != 1:
        raise ValueError(f"min_jerk: y0 {y0.shape} and goal {goal.shape} must be equal 1-D shapes")
    if not (np.isfinite(duration) and duration > 0 and np.isfinite(dt) and 0 < dt <= duration):
        raise ValueError(f"min_jerk: need 0 < dt <= duration, got dt={dt!r}, duration={duration!r}")
    n = round(duration / dt) + 1
    s = np.clip(np.arange(n) * dt / duration, 0.0, 1.0)[:, None]
    amp = (goal - y0)[None, :]
    y = y0 + amp * (10 * s**3 - 15 * s**4 + 6 * s**5)
    yd = amp * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    ydd = amp * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return y, yd, ydd


@dataclass
class DMP:
    """A multi-DOF DMP: configuration plus the fit-time amplitude that fixes theta's units.

    ``fit_amplitude`` (n_dofs,) is g_fit - y0_fit of the demonstration theta was fitted to; NaN (or an entry
    ~0) means "no amplitude reference", i.e. s = 1 for that DOF.  theta itself is not stored: a DMP is a
    fixed map theta -> trajectory, which is what PI2 needs (theta changes every update).
    """

    config: DMPConfig
    fit_amplitude: np.ndarray | None = None
    _x: np.ndarray = field(init=False, repr=False)
    _psi: np.ndarray = field(init=False, repr=False)
    _centres: np.ndarray = field(init=False, repr=False)
    _widths: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cfg = self.config
        n_b = cfg.n_bases
        if self.fit_amplitude is None:
            self.fit_amplitude = np.full(cfg.n_dofs, np.nan)
        else:
            self.fit_amplitude = np.asarray(self.fit_amplitude, dtype=float).reshape(-1)
            if self.fit_amplitude.shape != (cfg.n_dofs,):
                raise ValueError(
                    f"DMP.fit_amplitude must have shape ({cfg.n_dofs},), got {self.fit_amplitude.shape}"
                )
        t_c = np.linspace(0.0, cfg.duration, n_b)
        self._centres = np.exp(-cfg.alpha_phase * t_c / cfg.time_constant)
        if n_b > 1:
            # dcp.m: width from the spacing to the next centre, last one repeated; 0.55 sets the overlap.
            d = 1.0 / (0.55 * np.diff(self._centres)) ** 2
            self._widths = np.append(d, d[-1])
        else:
            # A single basis function only needs to be active over the whole phase range.
            self._widths = np.array([1.0])
        self._x = np.exp(-cfg.alpha_phase * cfg.times() / cfg.time_constant)
        self._psi = np.exp(-0.5 * self._widths[None, :] * (self._x[:, None] - self._centres[None, :]) ** 2)

    # --- basis functions -------------------------------------------------------------------------------

    @property
    def centres(self) -> np.ndarray:
        """Basis centres c_m in phase units, (n_bases,)."""
        return self._centres.copy()

    @property
    def widths(self) -> np.ndarray:
        """Basis widths D_m (psi_m = exp(-0.5 D_m (x - c_m)^2)), (n_bases,)."""
        return self._widths.copy()

    def phase(self) -> np.ndarray:
        """Canonical-system phase x(t_i) = exp(-alpha_x t_i / tau), (N,)."""
        return self._x.copy()

    def activations(self) -> np.ndarray:
        """Basis activations psi_m(x(t_i)), (N, n_bases) (the w^m_t of Table I step 4)."""
        return self._psi.copy()

    def normalised_basis(self) -> np.ndarray:
        """psi_m x / sum_j psi_j at every sample, (N, n_bases): g_t without the amplitude factor s."""
        return self._psi * self._x[:, None] / self._psi.sum(axis=1, keepdims=True)

    def amplitude_factor(self, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """s per DOF, (n_dofs,): (g - y0) / (g_fit - y0_fit), or 1 where that ratio is undefined."""
        y0, goal = self._check_endpoints(y0, goal)
        if not self.config.amplitude_scaling:
            return np.ones(self.config.n_dofs)
        ref = self.fit_amplitude
        defined = np.isfinite(ref) & (np.abs(ref) > 1e-12)
        return np.where(defined, (goal - y0) / np.where(defined, ref, 1.0), 1.0)

    def basis_vectors(self, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The basis vectors g_t of eq. (21) for every sample and DOF, (N, n_dofs, n_bases)."""
        s = self.amplitude_factor(y0, goal)
        return self.normalised_basis()[:, None, :] * s[None, :, None]

    # --- integration -----------------------------------------------------------------------------------

    def _checked(self, theta: np.ndarray, y0: np.ndarray, goal: np.ndarray, method: str
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(y0, goal, the basis vectors g_t) for an integration, after checking theta and the endpoints."""
        if not np.all(np.isfinite(theta)):
            raise ValueError(f"DMP.{method}: theta contains NaN or inf")
        y0, goal = self._check_endpoints(y0, goal)
        return y0, goal, self.basis_vectors(y0, goal)

    def _euler(self, forcing: np.ndarray, y0: np.ndarray, goal: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Semi-implicit Euler of the transformation system from rest at ``y0``, for time-major forcing
        (N, ..., n_dofs); returns y, z and z' (each shaped as ``forcing``)."""
        cfg = self.config
        tau, dt, az, bz = cfg.time_constant, cfg.dt, cfg.alpha_z, cfg.beta
        n = forcing.shape[0]
        y = np.empty(forcing.shape)
        z = np.empty(forcing.shape)
        zd = np.empty(forcing.shape)
        y[0], z[0] = y0, 0.0
        for i in range(n):
            zd[i] = (az * (bz * (goal - y[i]) - z[i]) + forcing[i]) / tau
            if i + 1 < n:
                z[i + 1] = z[i] + zd[i] * dt
                y[i + 1] = y[i] + z[i + 1] / tau * dt
        return y, z, zd

    def integrate(self, theta: np.ndarray, y0: np.ndarray, goal: np.ndarray) -> DMPTrajectory:
        """Integrate the DMP from rest at ``y0`` (semi-implicit Euler at the config's dt).

        Args:
            theta: (n_dofs, n_bases) fixed parameters, or (N, n_dofs, n_bases) per-time-step parameters
                theta + eps_t (the stochastic policy of eq. 20/21).
            y0, goal: (n_dofs,) start and goal.

        Returns:
            The trajectory, N = config.n_steps samples.
        """
        cfg = self.config
        n, n_d, n_b = cfg.n_steps, cfg.n_dofs, cfg.n_bases
        theta = np.asarray(theta, dtype=float)
        if theta.shape == (n_d, n_b):
            theta = np.broadcast_to(theta, (n, n_d, n_b))
        elif theta.shape != (n, n_d, n_b):
            raise ValueError(
                f"DMP.integrate: theta must have shape ({n_d}, {n_b}) or ({n}, {n_d}, {n_b}),"
                f" got {theta.shape}"
            )
        y0, goal, g = self._checked(theta, y0, goal, "integrate")
        forcing = np.einsum("ndb,ndb->nd", g, theta)
        y, z, zd = self._euler(forcing, y0, goal)
        tau = cfg.time_constant
        return DMPTrajectory(
            t=cfg.times(), y=y, yd=z / tau, ydd=zd / tau, forcing=forcing, x=self._x.copy()
        )

    def integrate_batch(self, theta: np.ndarray, y0: np.ndarray, goal: np.ndarray) -> DMPTrajectory:
        """:meth:`integrate` for K roll-outs at once, the same arithmetic element by element.

        Args:
            theta: (K, N, n_dofs, n_bases) per-time-step parameters of K roll-outs.
            y0, goal: (n_dofs,) start and goal, shared by the roll-outs.

        Returns:
            One trajectory whose y, yd, ydd and forcing are (K, N, n_dofs) (t and x as :meth:`integrate`).
        """
        cfg = self.config
        n, n_d, n_b = cfg.n_steps, cfg.n_dofs, cfg.n_bases
        theta = np.asarray(theta, dtype=float)
        if theta.ndim != 4 or theta.shape[1:] != (n, n_d, n_b):
            raise ValueError(
                f"DMP.integrate_batch: theta must have shape (K, {n}, {n_d}, {n_b}), got {theta.shape}"
            )
        y0, goal, g = self._checked(theta, y0, goal, "integrate_batch")
        forcing = np.einsum("ndb,kndb->knd", g, theta)
        # time-major (N, K, n_dofs) so that every step works on one contiguous block
        y, z, zd = self._euler(np.ascontiguousarray(forcing.transpose(1, 0, 2)), y0, goal)
        tau = cfg.time_constant

        def batch_major(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a.transpose(1, 0, 2))

        return DMPTrajectory(
            t=cfg.times(), y=batch_major(y), yd=batch_major(z / tau), ydd=batch_major(zd / tau),
            forcing=forcing, x=self._x.copy(),
        )

    # --- learning from demonstration -------------------------------------------------------------------

    def fit(
        self,
        y: np.ndarray,
        yd: np.ndarray | None = None,
        ydd: np.ndarray | None = None,
        method: str = "lwr",
        regularisation: float = 1e-10,
        theta_units: str = "forcing",
    ) -> np.ndarray:
        """Fit theta to a demonstration sampled on this DMP's time grid; sets ``fit_amplitude``.

        The demonstration's required forcing term ``f = tau^2 y'' - alpha_z (beta_z (g - y) - tau y')``
        (g = y[-1], y0 = y[0]) is regressed on ``x psi_m / sum psi`` with s = 1.

        Args:
            y: (N, n_dofs) positions; yd, ydd: velocity / acceleration, same shape (finite differences of
                y when omitted).
            method: "lwr" -- locally weighted regression per basis function, as Schaal's dcp.m
                (w_m = sum psi_m x f / sum psi_m x^2); "lstsq" -- global least squares on g_t.
            regularisation: ridge term keeping the regression defined for inactive bases.
            theta_units: "forcing" (default, dcp.m): s = 1 at fit time, theta grows with the amplitude;
                "normalised": s = g - y0 (the raw factor of eq. 21; ``fit_amplitude`` is set to 1), theta is
                amplitude-free.  DOFs with g_fit == y0_fit keep forcing units (s = 1) either way.

        Returns:
            theta, (n_dofs, n_bases).
        """
        cfg = self.config
        n, n_d = cfg.n_steps, cfg.n_dofs
        y = np.asarray(y, dtype=float)
        if y.ndim == 1 and n_d == 1:
            y = y[:, None]
        if y.shape != (n, n_d):
            raise ValueError(f"DMP.fit: demonstration must have shape ({n}, {n_d}), got {y.shape}")
        yd = np.gradient(y, cfg.dt, axis=0) if yd is None else np.asarray(yd, dtype=float).reshape(n, n_d)
        ydd = np.gradient(yd, cfg.dt, axis=0) if ydd is None else np.asarray(ydd, dtype=float).reshape(n, n_d)
        for name, arr in (("y", y), ("yd", yd), ("ydd", ydd)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"DMP.fit: demonstration {name} contains NaN or inf")
        y0, goal = y[0], y[-1]
        tau, az, bz = cfg.time_constant, cfg.alpha_z, cfg.beta
        f_target = tau**2 * ydd - az * (bz * (goal - y) - tau * yd)
        x = self._x
        if method == "lwr":
            num = np.einsum("nb,n,nd->db", self._psi, x, f_target)
            den = np.einsum("nb,n->b", self._psi, x**2) + regularisation
            # Each basis fits f ~ theta_m x where it is active; the normalised mixture in g_t blends them.
            theta = num / den[None, :]
        elif method == "lstsq":
            a = self.normalised_basis()
            lhs = a.T @ a + regularisation * np.eye(cfg.n_bases)
            theta = np.linalg.solve(lhs, a.T @ f_target).T
        else:
            raise ValueError(f"DMP.fit: method must be 'lwr' or 'lstsq', got {method!r}")
        amp = goal - y0
        if theta_units == "forcing":
            self.fit_amplitude = amp
        elif theta_units == "normalised":
            moving = np.abs(amp) > 1e-12
            theta = np.where(moving[:, None], theta / np.where(moving, amp, 1.0)[:, None], theta)
            self.fit_amplitude = np.where(moving, 1.0, np.nan)
        else:
            raise ValueError(f"DMP.fit: theta_units must be 'forcing' or 'normalised', got {theta_units!r}")
        return np.ascontiguousarray(theta)

    def _check_endpoints(self, y0: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n_d = self.config.n_dofs
        y0 = np.asarray(y0, dtype=float).reshape(-1)
        goal = np.asarray(goal, dtype=float).reshape(-1)
        if y0.shape != (n_d,) or goal.shape != (n_d,):
            raise ValueError(f"DMP: y0 {y0.shape} and goal {goal.shape} must both have shape ({n_d},)")
        if not (np.all(np.isfinite(y0)) and np.all(np.isfinite(goal))):
            raise ValueError("DMP: y0 and goal must be finite")
        return y0, goal
