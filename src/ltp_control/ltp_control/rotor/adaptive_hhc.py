"""Adaptive HHC: the classical T-matrix controller with an on-line T-matrix estimate.

The quasi-static model of HHC (Johnson 1982) relates the load harmonics z measured over a
revolution to the command harmonics u in effect, z = T u + z0. The adaptive form (Johnson 1982;
Patt, Liu, Chandrasekar, Bernstein, Friedmann 2005) re-estimates T and z0 from every HHC update's
pair (u, z) by recursive least squares with forgetting, and the HHC update then uses the current
T. In closed loop the command converges and stops exciting the estimate, so a small random
perturbation of the commanded harmonics (``excitation_deg`` per coefficient, redrawn at every
update, not fed back into the HHC iteration) keeps (u, z) informative.

Two regression models (Johnson 1982's global and local forms). ``global``: z = T u + z0 with z0
constant over the memory. ``local``: successive pairs differenced,
z_k - z_{k-1} = T (u_k - u_{k-1}) + c, so that a baseline drifting from update to update at a
rate c (a change of flight condition) does not enter the estimate of T; z0 then follows as
z - T u. In a change the global model is biased twice over: the drift of z0 is attributed to T,
and the command follows z0, so u and the drift are correlated (measured: the sweep's adaptive
HHC lost its T-matrix on the return ramp with it).

Bad estimates: a non-finite update, or a covariance whose trace exceeds ``max_covariance`` (the
classical blow-up of exponential forgetting without excitation) keep the last good T; forgetting
is suspended while the covariance is at its bound. Each is counted.

:class:`TMatrixAdaptation` is what :class:`ltp_control.rotor.runtime.HHCLaw` calls once per HHC
update; a controller file of kind ``hhc`` with meta ``adaptive_hhc`` (:meth:`TMatrixAdaptation.to_meta`
layout) gets it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal, Mapping

import numpy as np
from rotor_core.config import config_from_mapping, setting

from ltp_control.hhc import HHCController

TModel = Literal["global", "local"]

META_KEY = "adaptive_hhc"
"""Controller-file meta key of the adaptation settings."""


@dataclass(frozen=True)
class AdaptiveHHCSettings:
    """Settings of the T-matrix estimate (YAML and controller-file layout; degrees at this boundary)."""

    forgetting: float = setting(0.9, gt=0.5, le=1.0, doc="forgetting factor per HHC update")
    model: TModel = setting(
        "global",
        doc="global: z = T u + z0 with a constant baseline; local: differences of successive updates",
    )
    excitation_deg: float = setting(0.1, ge=0, unit="deg", doc="RMS of the random perturbation per command harmonic")
    prior_weight: float = setting(1.0, gt=0, doc="confidence in the initial T-matrix, in updates of unit excitation")
    max_covariance: float = setting(1e8, gt=0, doc="bound on the trace of the estimate's covariance")
    seed: int = setting(0, ge=0, doc="seed of the perturbation")


@dataclass
class AdaptationCounters:
    """What the estimate did (reported with the runtime's counters)."""

    updates: int = 0
    rejected_nonfinite: int = 0
    covariance_bounded: int = 0
    last_problem: str = ""


@dataclass
class TMatrixAdaptation:
    """Recursive least-squares estimate of [T, z0] in z = T u + z0 with forgetting.

    Parameters
    ----------
    T0 : ndarray, shape (nz, nu)
        Initial T-matrix (e.g. from the model the HHC was designed on) [load units per rad].
    settings : AdaptiveHHCSettings
    """

    T0: np.ndarray
    settings: AdaptiveHHCSettings = field(default_factory=AdaptiveHHCSettings)

    def __post_init__(self) -> None:
        T0 = np.asarray(self.T0, dtype=float)
        if T0.ndim != 2 or not np.all(np.isfinite(T0)):
            raise ValueError(f"T0: expected a finite (nz, nu) matrix, got shape {T0.shape}")
        nz, nu = T0.shape
        self.nu = nu
        self.local = self.settings.model == "local"
        self.theta = np.vstack([T0.T, np.zeros((1, nz))])  # (nu + 1, nz): [T'; z0']
        # Covariance in rad^2: a unit of excitation is excitation_deg per coefficient (1 deg without).
        unit = np.radians(self.settings.excitation_deg or 1.0) ** 2
        self.P = np.eye(nu + 1) / (self.settings.prior_weight * unit)
        # The baseline z0 (local: its drift per update) is unknown at first (a prior of zero would
        # make T absorb it): a vague prior, so that the first pair sets it and T keeps T0.
        self.P[nu, nu] = 1e12
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # local: the previous pair
        self._z0 = np.zeros(nz)  # local: z - T u of the last pair
        self.counters = AdaptationCounters()
        self._rng = np.random.default_rng(self.settings.seed)

    @property
    def T(self) -> np.ndarray:
        """Current T-matrix estimate (nz, nu)."""
        return self.theta[: self.nu].T.copy()

    @property
    def z0(self) -> np.ndarray:
        """Current baseline harmonic estimate (nz,)."""
        return (self._z0 if self.local else self.theta[self.nu]).copy()

    def perturbation(self) -> np.ndarray:
        """A fresh random perturbation of the command harmonics [rad], shape (nu,)."""
        return np.radians(self.settings.excitation_deg) * self._rng.standard_normal(self.nu)

    def update(self, u: np.ndarray, z: np.ndarray) -> bool:
        """One RLS step with the applied harmonics u (nu,) [rad] and the measured z (nz,).

        Returns
        -------
        bool
            Whether the estimate changed (False: a bad pair or estimate was refused).
        """
        c, st = self.counters, self.settings
        u, z = np.asarray(u, dtype=float), np.asarray(z, dtype=float)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(z))):
            c.rejected_nonfinite += 1
            c.last_problem = "non-finite harmonics"
            return False
        if self.local:
            last, self._last = self._last, (u.copy(), z.copy())
            if last is None:  # nothing to difference yet: the baseline only
                self._z0 = z - self.T @ u
                return False
            phi, target = np.append(u - last[0], 1.0), z - last[1]
        else:
            phi, target = np.append(u, 1.0), z
        theta, P = self._step(phi, target, st.forgetting)
        if np.trace(P) > st.max_covariance:
            # Without excitation, forgetting inflates P without bound: forget nothing this time.
            c.covariance_bounded += 1
            c.last_problem = f"covariance trace {np.trace(P):.3g} > {st.max_covariance:.3g}: forgetting suspended"
            theta, P = self._step(phi, target, 1.0)
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(P))):
            c.rejected_nonfinite += 1
            c.last_problem = "the estimate is not finite"
            return False
        self.theta, self.P = theta, 0.5 * (P + P.T)
        if self.local:
            self._z0 = z - self.T @ u
        c.updates += 1
        return True

    def _step(self, phi: np.ndarray, z: np.ndarray, forgetting: float) -> tuple[np.ndarray, np.ndarray]:
        Pphi = self.P @ phi
        gain = Pphi / (forgetting + phi @ Pphi)
        return self.theta + np.outer(gain, z - phi @ self.theta), (self.P - np.outer(gain, Pphi)) / forgetting

    def revise(self, hhc: HHCController, u: np.ndarray, z: np.ndarray) -> HHCController:
        """The HHC iteration with the estimate updated by (u, z); its command harmonics carry over."""
        if not self.update(u, z):
            return hhc
        try:
            new = HHCController(self.T, Q=hhc.Q, R=hhc.R, relaxation=hhc.relaxation, u_limit=hhc.u_limit)
        except ValueError as exc:  # T'QT + R lost definiteness
            self.counters.last_problem = f"estimate refused: {exc}"
            return hhc
        new.u = hhc.u.copy()
        return new

    def to_meta(self) -> dict[str, Any]:
        """The settings in the controller file's meta layout."""
        return asdict(self.settings)

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any], T0: np.ndarray) -> "TMatrixAdaptation":
        """From a controller file's ``adaptive_hhc`` meta (checked like any configuration)."""
        return cls(T0, config_from_mapping(AdaptiveHHCSettings, meta, source=f"controller meta {META_KEY!r}"))
