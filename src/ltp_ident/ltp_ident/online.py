"""Online (recursive) periodic identification of a rotor in closed loop.

:class:`OnlineEstimator` takes the loads and applied flap angles of every control step and keeps,
per azimuth step, a recursive least-squares estimate of the symmetric-blade periodic ARX law of
:mod:`ltp_ident.blade_arx`, realized as a periodic state space of known order that the controller
design takes directly (:meth:`OnlineModel.plant`), together with (a) the baseline periodic load,
what the loads would be without flap motion (:meth:`OnlineModel.baseline`), and a per-blade flap
effectiveness (a faulty flap breaks the blade symmetry only through it).

Closed loop. In steady operation the controller's flap motion is periodic, a function of the
azimuth alone, and so indistinguishable from the per-azimuth bias: only the aperiodic part of the
flap motion identifies the plant. That part comes from transients and from a small dither the
controller node adds (white, step to step independent: it excites the whole band up to the
step-rate Nyquist frequency, where the loop acts, and is uncorrelated with the baseline and with
the measurement noise). The estimator measures it, the RMS of the flaps about their periodic mean,
and calls the data uninformative below ``min_excitation_deg``.

Parameterization. The bias c_q is free at every azimuth step (the baseline has all harmonics up
to N/2); the load and flap coefficients vary smoothly with the blade azimuth psi_q (forward flight
brings 1/rev and 2/rev velocity terms), so each is expanded in ``coefficient_harmonics`` H
harmonics, a_q = a_0 + sum_h a_hc cos(h psi_q) + a_hs sin(h psi_q). Every step of every blade then
informs every coefficient, instead of one azimuth step's Nb rows per revolution: measured on the
simulator in closed loop, H = 3 designs as well from 10 revolutions of memory as independent
per-step coefficients from 30.

Recursion (information form). R <- f R + X'X and S <- f S + X'Y once per revolution over the
rows X of that revolution's steps and blades (vectorized), with the forgetting factor f per
revolution (memory 1 / (1 - f) revolutions); the estimate solves (R + rho I) Theta = S by
Cholesky. The ridge rho keeps the covariance (R + rho I)^-1 bounded by 1 / rho when excitation
fades; the accepted model is what carries over a loss of excitation (it is kept, not re-estimated).

Revolution differences. When the flight condition changes, the baseline drifts and the controller
follows it: the slow parts of loads and flaps are correlated through the disturbance, not the
plant, and an equation-error fit takes the drift for load dynamics (measured on the simulator: the
model at mu 0.17 1.3-1.4x further from an open-loop fit there than the mu 0.28 prior it started from).
The law's coefficients repeat every revolution, so the d-th difference of loads and flaps over
revolutions at each azimuth step (x_t - x_(t-N), or x_t - 2 x_(t-N) + x_(t-2N)) obeys the same law
exactly: the periodic part cancels, and the fit's own bias absorbs a drift linear (d = 1) or
quadratic (d = 2) in revolutions. What identifies the law is then the aperiodic flap motion alone.
The loads' own bias (for the baseline, the prediction and the flap effectiveness) is solved, given
the law, from the bias rows of the undifferenced signals with ``bias_forgetting``.

Prior. Dither-level excitation informs the load law far less than an open-loop identification
ensemble; with an :class:`ltp_ident.online_prior.OnlinePrior` of such an ensemble and a weight
``prior_revolutions`` > 0, its information (the bias marginalized out) is added to the normal
equations at every solve, and the loads take its offset and scale.

Baseline. Loads minus the flap response the last good model predicts along the measured flap
history (its deviation law, its own past responses as lags), averaged per blade azimuth with
``baseline_forgetting``: exact for an exact model whatever the flaps do, and it averages the
measurement noise. (The periodic solution of the ARX law with its bias, d = (I - A)^-1 c, is
exact too but amplifies the bias' noise: 170 % of the vibration at 1 % load noise on the
simulator; a periodic mean of the loads minus the response to the flaps' periodic mean is not
exact, since exponential averaging over revolutions does not commute with the dynamics.)

Bad data. A step with non-finite loads or flaps is skipped and restarts the lag history (as does a
gap in the step counter). A revolution whose estimate is non-finite or ill-conditioned, whose
excitation is lost or whose prediction error diverges keeps the last good estimate; each reason is
counted in :class:`EstimatorHealth`, and a burst of them is one event for the log.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg.blas
import scipy.linalg.lapack
from rotor_core.channels import HUB_COMPONENTS
from rotor_core.config import setting
from rotor_core.hub import hub_matrix
from rotor_core.layout import RotorLayout

from ltp_control.model import PeriodicStateSpace

from .online_prior import OnlinePrior, OnlinePriorBank
from .blade_arx import (
    FLAP_UNIT,
    ArxStructure,
    flap_contributions,
    free_run,
    load_dynamics_radius,
    realize,
    regressors,
)


HUB_INDEX = [HUB_COMPONENTS.index(c) for c in ("FZ", "MX", "MY")]
"""The hub loads whose prediction error is reported."""

DIFFERENCE_WEIGHTS = {1: (1.0, -1.0), 2: (1.0, -2.0, 1.0)}
"""Weights of x_t, x_(t-N), x_(t-2N) in the revolution differences (``revolution_differences``)."""


@dataclass(frozen=True)
class OnlineSettings:
    """Settings of the online identification (YAML layout; degrees at this boundary)."""

    components: tuple[str, ...] = setting(("Fz", "Mx", "My"), doc="modelled blade load components, every blade")
    output_lags: int = setting(2, ge=0, unit="steps", doc="past steps of the blade's own loads (na)")
    input_lags: int = setting(6, ge=0, unit="steps", doc="past steps of every flap (nb; lag 0 is always in)")
    lag_samples: int = setting(0, ge=0, doc="last sub-step samples of a past step in the regressor (1..L; 0: all L)")
    cross_lags: int = setting(0, ge=0, unit="steps", doc="past steps of the other blades' loads (<= output_lags)")
    coefficient_harmonics: int = setting(3, ge=0, unit="n/rev", doc="azimuth harmonics of the ARX coefficients")
    forgetting: float = setting(0.9, gt=0.5, le=1.0, doc="forgetting factor per revolution (memory 1/(1-f) revs)")
    mean_forgetting: float = setting(0.7, gt=0.0, lt=1.0, doc="forgetting of the flaps' periodic mean per rev")
    baseline_forgetting: float = setting(0.9, gt=0.0, lt=1.0, doc="forgetting of the baseline average per revolution")
    ridge: float = setting(1e-8, gt=0, doc="ridge (Tikhonov) weight, in revolutions of unit data")
    bias_forgetting: float = setting(
        0.5, gt=0, lt=1, doc="with revolution_differences: forgetting of the loads' bias per revolution"
    )
    revolution_differences: int = setting(
        0,
        ge=0,
        le=2,
        unit="rev",
        doc="fit the load law to the d-th difference of loads and flaps over revolutions at each azimuth "
        "step (a baseline drifting with the flight condition, and the controller's answer to it, drop out); "
        "0: to the signals themselves",
    )
    flap_effectiveness: bool = setting(True, doc="estimate a per-blade flap effectiveness (flap faults)")
    effectiveness_forgetting: float = setting(0.7, gt=0, le=1.0, doc="forgetting of the effectiveness per revolution")
    min_excitation_deg: float = setting(0.05, ge=0, unit="deg", doc="aperiodic flap RMS below which data identify nil")
    max_condition: float = setting(1e12, gt=1, doc="largest condition number of the normal matrix")
    divergence_ratio: float = setting(
        5.0, gt=1, doc="new estimate predicting its own last revolution this much worse than the last good one"
    )
    warmup_revolutions: int = setting(8, ge=1, doc="revolutions of data before an estimate can be accepted")
    max_spectral_radius: float = setting(0.98, gt=0, lt=1, doc="largest accepted radius of the load dynamics per rev")
    change_ratio: float = setting(
        20.0, gt=1, doc="last good model's prediction error above this multiple of its median: an abrupt change"
    )
    change_memory: float = setting(0.05, ge=0, le=1, doc="share of the information kept after an abrupt change")
    change_warmup: int = setting(4, ge=1, doc="revolutions after an abrupt change before an estimate can be accepted")
    prior_revolutions: float = setting(
        0.0, ge=0, unit="rev", doc="weight of the prior (OnlinePrior) in revolutions of its recorded data; 0: none"
    )


@dataclass
class EstimatorHealth:
    """What the estimator did, refused and flagged (reported in /diagnostics)."""

    steps: int = 0
    revolutions: int = 0
    accepted: int = 0
    rejected_nonfinite_data: int = 0
    history_restarts: int = 0
    nonfinite_estimate: int = 0
    ill_conditioned: int = 0
    low_excitation: int = 0
    diverging: int = 0
    unstable: int = 0
    changes: int = 0
    no_operating_point: int = 0
    last_problem: str = ""
    bursts: int = 0
    in_burst: bool = field(default=False, repr=False)

    def flag(self, counter: str, reason: str) -> bool:
        """Count a problem; True when it starts a burst (the caller logs that one)."""
        setattr(self, counter, getattr(self, counter) + 1)
        self.last_problem = reason
        new = not self.in_burst
        self.bursts += int(new)
        self.in_burst = True
        return new


@dataclass(frozen=True)
class OnlineModel:
    """A snapshot of an accepted estimate: the model, its baseline and how it was obtained.

    Attributes
    ----------
    structure : ArxStructure
    theta : ndarray (N, n_phi, p)
        Scaled ARX parameters at every azimuth step.
    scale, offset : ndarray (p,)
        Scale and offset of each per-blade output [N or N m] (loads are centred and scaled).
    effectiveness : ndarray (Nb,)
    flapless : ndarray (N, p)
        Average of the measured loads minus the model's flap response, by blade azimuth [N, N m].
    revolution : int
        Revolutions of data behind it.
    excitation_deg : float
        Aperiodic flap RMS of the data [deg].
    prediction_error : float
        Relative one-revolution-ahead prediction error of hub FZ, MX, MY over the last revolution.
    advance_ratio : float or None
        The rotor's advance ratio when it was accepted (:meth:`OnlineEstimator.set_advance_ratio`).
    """

    structure: ArxStructure
    theta: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    effectiveness: np.ndarray
    flapless: np.ndarray
    revolution: int
    excitation_deg: float
    prediction_error: float
    advance_ratio: float | None = None

    def plant(self) -> PeriodicStateSpace:
        """Flaps [rad] -> modelled blade loads, deviation from the baseline (:func:`blade_arx.realize`)."""
        meta = {
            "kind": "plant",
            "provenance": {
                "method": "online symmetric-blade periodic ARX (recursive least squares)",
                "output_lags": self.structure.output_lags,
                "input_lags": self.structure.input_lags,
                "revolutions": self.revolution,
                "excitation_deg": self.excitation_deg,
                "prediction_error": self.prediction_error,
                "flap_effectiveness": self.effectiveness.tolist(),
            },
        }
        return realize(self.structure, self.theta, self.scale, self.effectiveness, meta)

    def baseline(self) -> np.ndarray:
        """Loads without flap motion, shape (N, outputs of :meth:`plant`) [N, N m]: the average of
        the measured loads minus the model's response to the measured flaps, by blade azimuth."""
        s = self.structure
        rows = np.stack([self.flapless[s.blade_phases(k)].reshape(-1) for k in range(s.layout.steps_per_rev)])
        return rows[:, s.output_order()]


class OnlineEstimator:
    """Recursive periodic identification step by step (see the module docstring).

    Parameters
    ----------
    layout : RotorLayout
    settings : OnlineSettings
    scale : array_like, optional
        Load scale per component [N or N m], shape (len(components),). Default: the RMS of each
        component about its mean over the first revolution.
    """

    def __init__(
        self,
        layout: RotorLayout,
        settings: OnlineSettings | None = None,
        scale=None,
        prior: OnlinePrior | OnlinePriorBank | None = None,
    ) -> None:
        self.settings = st = settings or OnlineSettings()
        self.s = s = ArxStructure(
            layout,
            tuple(st.components),
            st.output_lags,
            st.input_lags,
            st.lag_samples or layout.samples_per_step,
            st.cross_lags,
        )
        self.layout = layout
        N, Nb, p = layout.steps_per_rev, layout.num_blades, s.p
        L = layout.samples_per_step
        if 2 * st.coefficient_harmonics > N:
            raise ValueError(f"coefficient_harmonics: at most N/2 = {N // 2} for N = {N}")
        self.health = EstimatorHealth()
        self._scale = None if scale is None else np.repeat(np.asarray(scale, dtype=float), L)
        self._offset: np.ndarray | None = None  # per-blade output mean of the first revolution
        self.prior = prior
        self.advance_ratio: float | None = None  # set_advance_ratio: where a prior bank is read
        self._prior_cache: tuple[float, OnlinePrior] | None = None
        self._basis = azimuth_basis(N, st.coefficient_harmonics)  # (N, nf)
        nx = N + (s.n_phi - 1) * self._basis.shape[1]
        self.R = np.zeros((nx, nx), order="F")  # upper triangle only (BLAS syrk)
        self.S = np.zeros((nx, p))
        self._pending = 1.0  # forgetting not yet applied to R, S (folded into the next syrk)
        self.theta = np.zeros((N, s.n_phi, p))
        self.g = np.ones(Nb)
        self._g_good = np.ones(Nb)
        self._Rg = np.zeros((Nb, Nb))
        self._Sg = np.zeros(Nb)
        self._rho = st.ridge * Nb * N  # one revolution of unit data is N Nb rows
        self._good: OnlineModel | None = None
        # Steps of the current revolution (rotor step k), and the history before it.
        self._ys = np.zeros((N, Nb, p))  # scaled loads
        self._us = np.zeros((N, Nb))  # flaps [FLAP_UNIT]
        self._have = np.zeros(N, dtype=bool)
        self._span = s.history + st.revolution_differences * N  # steps of history a difference regressor needs
        self._hist_y = np.zeros((self._span, Nb, p))  # scaled loads before this revolution, oldest first
        self._hist_u = np.zeros((self._span, Nb))  # and flaps [FLAP_UNIT]
        # With revolution differences the regression (R, S) sees differenced signals; the bias of the
        # loads themselves then comes from their own bias rows: counts, X_b'X_c and X_b'Y per azimuth step.
        self._level_count = np.zeros(N)
        self._level_cross = np.zeros((N, nx - N))
        self._level_moment = np.zeros((N, p))
        self._hist_valid = 0  # valid steps at the end of the history
        self._last_step: int | None = None
        self._first: list[tuple[int, np.ndarray, np.ndarray]] = []  # (k, loads, flaps) of the first revolution
        self._umean = np.zeros((N, Nb))  # periodic mean of the flaps per rotor step [FLAP_UNIT]
        self._hist_r = np.zeros((s.history, Nb, p))  # the model's flap response over the history (scaled)
        self._r_valid = False
        self._flapless = np.zeros((N, p))  # weighted sum of (loads - flap response) by blade azimuth (scaled)
        self._flapless_weight = np.zeros(N)
        self._mean_weight = 0.0
        self._uvar = 0.0
        self._uwt = 0.0
        self._recent_errors: list[float] = []  # the last good models' prediction errors
        self._since_change = 0  # revolutions since an abrupt change restarted the memory
        self._last_revolution: tuple | None = None  # (k, q, load lags, flap lags, loads) of the last complete one
        psi = layout.sample_azimuth(np.arange(N)[:, None], np.arange(L)[None, :])
        self._hub = hub_matrix(layout.blade_azimuths(psi))[:, :, HUB_INDEX][..., s.component_index]  # (N, L, 3, Nb, C)
        self.history: list[dict] = []
        if prior is not None:
            prior.check(self)
            if st.prior_revolutions > 0:  # its information is in its units: the loads take them
                self._offset, self._scale = prior.offset.copy(), prior.scale.copy()

    # ------------------------------------------------------------------ properties
    @property
    def structure(self) -> ArxStructure:
        return self.s

    @property
    def model(self) -> OnlineModel | None:
        """The last accepted estimate (None before the first)."""
        return self._good

    @property
    def load_normalization(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(offset, scale) of the per-blade loads in the regression [N, N m] (None before the first revolution)."""
        if self._offset is None or self._scale is None:
            return None
        return self._offset.copy(), self._scale.copy()

    def normal_equations(self) -> tuple[np.ndarray, np.ndarray]:
        """R = X'X (full, symmetric) and S = X'Y of the regression with every buffered step added
        and the forgetting applied; the first N rows and columns are the per-azimuth bias.

        Adding the buffered steps ends the lag history, as a gap in the data does: call it at the
        end of the recorded data (:func:`ltp_ident.online_prior.online_prior`), not mid-run."""
        self._restart()  # the buffered steps of an unfinished revolution go in (its lags are kept out)
        self._fold_forgetting()
        R = np.triu(self.R)
        return R + R.T - np.diag(np.diag(R)), self.S.copy()

    @property
    def excitation_deg(self) -> float:
        """RMS of the flaps about their periodic mean, weighted like the model's data [deg]."""
        return float(np.sqrt(self._uvar / self._uwt)) if self._uwt > 0 else 0.0

    # ------------------------------------------------------------------ per step
    def update(self, step: int, azimuth_index: int, blade_loads: np.ndarray, flap_angle: np.ndarray) -> None:
        """Take the loads of one step and the flap angles applied during it.

        Parameters
        ----------
        step : int
            Step counter (consecutive steps are step, step + 1, ...).
        azimuth_index : int
            k of the step.
        blade_loads : ndarray, shape (L, Nb, 6)
            Rotating-frame blade loads [N, N m] at the L sub-step samples.
        flap_angle : ndarray, shape (Nb,)
            Applied flap deflections [rad].

        Raises
        ------
        ValueError
            For arrays of the wrong shape (a programming error, not bad data).
        """
        h = self.health
        h.steps += 1
        lay = self.layout
        N = lay.steps_per_rev
        k = int(azimuth_index) % N
        y = np.asarray(blade_loads, dtype=float)
        u = np.asarray(flap_angle, dtype=float)
        if y.shape != (lay.samples_per_step, lay.num_blades, 6) or u.shape != (lay.num_blades,):
            raise ValueError(
                f"expected blade loads ({lay.samples_per_step}, {lay.num_blades}, 6) and flaps ({lay.num_blades},), "
                f"got {y.shape} and {u.shape}"
            )
        if self._last_step is not None and step != self._last_step + 1:
            self._restart()
        self._last_step = step
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
            h.rejected_nonfinite_data += 1
            self._restart()
            return
        rows = self.s.blade_rows(y)
        if self._offset is None:
            self._first.append((k, rows, u / FLAP_UNIT))
            if len(self._first) == N:
                self._set_scale()
            return
        if np.any(self._have[k:]):
            self._restart()  # the azimuth did not advance: a new run
        self._ys[k] = (rows - self._offset) / self._scale
        self._us[k] = u / FLAP_UNIT
        self._have[k] = True
        if k == N - 1:
            self._end_revolution()

    def _set_scale(self) -> None:
        """Offset and scale of the loads, and the first periodic means, from the first revolution."""
        C, L = len(self.s.components), self.layout.samples_per_step
        ks = np.array([k for k, _, _ in self._first])
        first = np.array([r for _, r, _ in self._first])  # (N, Nb, p)
        self._offset = first.mean(axis=(0, 1))
        if self._scale is None:
            rms = np.sqrt(((first - first.mean(axis=0)) ** 2).reshape(-1, C, L).mean(axis=(0, 2)))
            self._scale = np.repeat(np.where(rms > 0, rms, 1.0), L)
        self._umean[ks] = np.array([u for _, _, u in self._first])
        self._mean_weight = 1.0
        self._first = []

    def _restart(self) -> None:
        """Forget the lag history (a gap, bad data or a new run); the estimate is kept."""
        if self._hist_valid or self._have.any():
            self.health.history_restarts += 1
        self._process(complete=False)
        self._hist_valid = 0
        self._r_valid = False
        self._have[:] = False

    # ------------------------------------------------------------------ per revolution
    def _end_revolution(self) -> None:
        st, h = self.settings, self.health
        err = self._process(complete=True)
        h.revolutions += 1
        self._update_means()
        theta, cond = self._solve()
        g = self._solve_effectiveness() if st.flap_effectiveness and h.revolutions > st.warmup_revolutions else self.g
        self._pending *= st.forgetting
        self._scale_levels(st.bias_forgetting)
        self._Rg *= st.effectiveness_forgetting
        self._Sg *= st.effectiveness_forgetting
        self._since_change += 1
        problem = self._check(theta, g, err, cond)
        if problem is None:
            self.theta, self.g = theta, g
            if h.revolutions >= st.warmup_revolutions and self._since_change >= st.change_warmup:
                self._accept(err)
        self._have[:] = False
        self.history.append(
            {
                "revolution": h.revolutions,
                "prediction_error": err,
                "excitation_deg": self.excitation_deg,
                "effectiveness": self.g.tolist(),
                "problem": problem or "",
            }
        )

    def _rows(self, kk: np.ndarray, Phi: np.ndarray) -> np.ndarray:
        """Regression rows (T, Nb, nx): the one-hot bias of the blade's azimuth step, then every
        other regressor times the azimuth basis."""
        lay = self.layout
        N, Nb = lay.steps_per_rev, lay.num_blades
        q = (kk[:, None] + np.arange(Nb)[None, :] * lay.blade_spacing_steps) % N
        F = self._basis[q]  # (T, Nb, nf)
        T = kk.size
        X = np.zeros((T, Nb, self.R.shape[0]))
        X[np.arange(T)[:, None], np.arange(Nb)[None, :], q] = 1.0
        X[..., N:] = (Phi[..., 1:, None] * F[..., None, :]).reshape(T, Nb, -1)
        return X

    def _fold_forgetting(self) -> None:
        """Apply forgetting that no data has absorbed yet (a revolution without valid steps)."""
        if self._pending != 1.0:
            self.R *= self._pending
            self.S *= self._pending
            self._pending = 1.0

    def _solve(self) -> tuple[np.ndarray, float]:
        """Theta by Cholesky of R + rho I, expanded to every azimuth step; the condition estimate."""
        N = self.layout.steps_per_rev
        self._fold_forgetting()
        A = self.R.copy(order="F")  # upper triangular: dsyrk fills only that triangle, the rest stays 0
        A.flat[:: A.shape[0] + 1] += self._rho
        S = self.S
        w = self.settings.prior_revolutions
        if self.prior is not None and w > 0:  # a Gaussian prior on the load law (ltp_ident.online_prior)
            prior = self._prior_now()
            if prior is None:
                self.health.flag("no_operating_point", "a prior bank needs the advance ratio: none received yet")
            else:
                A[N:, N:] += w * prior.information
                S = S.copy()
                S[N:] += w * prior.moment
        absA = np.abs(A)
        anorm = float(np.max(absA.sum(axis=0) + absA.sum(axis=1) - np.diag(absA)))  # 1-norm of the symmetric matrix
        c, info = scipy.linalg.lapack.dpotrf(A, lower=0, clean=0, overwrite_a=1)
        if info != 0 or not np.all(np.isfinite(S)):
            return np.full_like(self.theta, np.nan), float("inf")
        rcond, _ = scipy.linalg.lapack.dpocon(c, anorm)
        Th, _ = scipy.linalg.lapack.dpotrs(c, S)
        bias = Th[:N]
        if self.settings.revolution_differences:  # the bias of the loads themselves, given the law
            bias = (self._level_moment - self._level_cross @ Th[N:]) / (self._level_count + self._rho)[:, None]
        return self._expand(bias, Th[N:]), (1.0 / rcond if rcond > 0 else float("inf"))

    def _expand(self, bias: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
        """theta (N, n_phi, p) at every azimuth step from the bias (N, p) and the basis coefficients."""
        nf = self._basis.shape[1]
        theta = np.empty_like(self.theta)
        theta[:, 0] = bias
        theta[:, 1:] = np.einsum("qf,ifp->qip", self._basis, coefficients.reshape(-1, nf, coefficients.shape[1]))
        return theta

    def prior_model(self, model: OnlineModel | None = None) -> OnlineModel | None:
        """``model`` (default: the last accepted estimate) with the prior's load law (its mean) in
        place of the estimate's; its bias, baseline and flap effectiveness stay. None without a
        weighted prior or without a model; a bank's prior is read at the model's own advance
        ratio (None when it had none).

        What the rotor would be if the recorded plant were still right (with today's baseline and
        flaps): a second model a re-design is checked on (:class:`ltp_ident.online_session.OnlineSession`).
        Reads only ``model`` and the prior: safe from a worker thread while the estimator runs.
        """
        model = self._good if model is None else model
        if model is None or self.settings.prior_revolutions <= 0:
            return None
        prior = self._prior_at(model.advance_ratio)
        if prior is None:
            return None
        return dataclasses.replace(model, theta=self._expand(model.theta[:, 0], prior.coefficients))

    def bank_models(self, model: OnlineModel | None = None) -> list[tuple[float, OnlineModel]]:
        """``model`` (default: the last accepted estimate) with the load law of each point of a
        weighted :class:`OnlinePriorBank` (advance ratio, model); its bias, baseline and flap
        effectiveness stay. Empty without a weighted bank or without a model. Thread-safe as
        :meth:`prior_model`."""
        model = self._good if model is None else model
        bank = self.prior
        if model is None or not isinstance(bank, OnlinePriorBank) or self.settings.prior_revolutions <= 0:
            return []
        return [
            (mu, dataclasses.replace(model, theta=self._expand(model.theta[:, 0], p.coefficients)))
            for mu, p in zip(bank.advance_ratios, bank.priors, strict=True)
        ]

    def set_advance_ratio(self, advance_ratio: float) -> None:
        """The rotor's current advance ratio [-]: picks the prior of an :class:`OnlinePriorBank`."""
        if not np.isfinite(advance_ratio):
            raise ValueError(f"advance ratio must be finite, got {advance_ratio}")
        self.advance_ratio = float(advance_ratio)

    def _prior_now(self) -> OnlinePrior | None:
        """The prior at the current advance ratio, kept while it does not change (every solve)."""
        mu = self.advance_ratio
        if not isinstance(self.prior, OnlinePriorBank) or mu is None:
            return self._prior_at(mu)
        cached = self._prior_cache
        if cached is None or cached[0] != mu:
            cached = self._prior_cache = (mu, self.prior.at(mu))
        return cached[1]

    def _prior_at(self, advance_ratio: float | None) -> OnlinePrior | None:
        """The prior at ``advance_ratio``: a bank's interpolation (None without a ratio), or the
        single prior whatever the ratio."""
        if self.prior is None or isinstance(self.prior, OnlinePrior):
            return self.prior
        return None if advance_ratio is None else self.prior.at(advance_ratio)

    def _process(self, complete: bool) -> float:
        """Add the buffered steps of this revolution to the normal equations; return the relative
        one-revolution-ahead hub prediction error (NaN unless a complete revolution was predicted).

        The regression's signals are the centred, scaled loads and the flaps themselves. (Their
        deviations from running periodic means would keep a level shift out of the load
        coefficients, but leave only the dither's small response to determine them: on the
        simulator that doubled the model's error and made most estimates unstable. A level shift
        is handled instead as an abrupt change, :meth:`_changed`.)
        """
        s, lay = self.s, self.layout
        N, Nb, H, B = lay.steps_per_rev, lay.num_blades, s.history, self._span
        ks = np.flatnonzero(self._have)  # contiguous: a restart empties the buffer
        if ks.size == 0:
            return float("nan")
        Y = np.concatenate([self._hist_y, self._ys[ks]])  # (B + T, Nb, p)
        U = np.concatenate([self._hist_u, self._us[ks]])
        T = ks.size
        t_idx = np.arange(B, B + T)
        valid_before = t_idx - (B - self._hist_valid)  # valid steps before each step
        use = valid_before >= H  # a regressor needs H valid steps before it
        err = float("nan")
        if use.any():
            tt, kk = t_idx[use], ks[use]
            ylag, ulag, Yt = self._lagged(Y, U, tt)
            q = (kk[:, None] + np.arange(Nb)[None, :] * lay.blade_spacing_steps) % N
            if complete and kk.size == N:
                self._last_revolution = (kk, q, ylag, ulag, Yt)
                if self._good is not None:
                    err = self._prediction_error(self._good.theta, self._good.effectiveness)
            if self._changed(err):
                self._restart_memory()  # this revolution is the jump itself: not learnt from
            else:
                Phi = regressors(s, ylag, ulag, self.g)  # (T', Nb, n_phi)
                X = self._rows(kk, Phi)
                f, self._pending = self._pending, 1.0
                if self.settings.revolution_differences:
                    self._accumulate_levels(q, X, Yt)
                    d = valid_before[use] >= B
                    X, Yt_fit = self._differenced_rows(Y, U, tt[d], kk[d]) if d.any() else (X[:0], Yt[:0])
                else:
                    Yt_fit = Yt
                X = X.reshape(-1, self.R.shape[0])
                if X.shape[0]:
                    self.R = scipy.linalg.blas.dsyrk(1.0, X, beta=f, c=self.R, trans=1, lower=0, overwrite_c=1)
                    self.S = f * self.S + X.T @ Yt_fit.reshape(-1, s.p)
                else:  # no step with revolutions enough behind it for its differences: forgetting waits
                    self._pending = f
                if self.settings.flap_effectiveness:
                    self._accumulate_effectiveness(q, Phi, ulag, Yt)
                self._track_excitation(ulag[:, 0] - self._umean[kk])
            self._average_flapless(q, Yt, ulag, tt - (B - H), H)
        if B:
            self._hist_y, self._hist_u = Y[-B:].copy(), U[-B:].copy()
        self._hist_valid = min(B, self._hist_valid + T)
        return err

    def _lagged(self, Y: np.ndarray, U: np.ndarray, tt: np.ndarray) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """Load lags (T, na, Nb, p) or None, flap lags (T, nb + 1, Nb) and loads (T, Nb, p) at steps tt."""
        s = self.s
        ylag = np.stack([Y[tt - i] for i in range(1, s.output_lags + 1)], axis=1) if s.output_lags else None
        ulag = np.stack([U[tt - i] for i in range(s.input_lags + 1)], axis=1)
        return ylag, ulag, Y[tt]

    def _differenced_rows(self, Y: np.ndarray, U: np.ndarray, tt: np.ndarray, kk: np.ndarray):
        """Regression rows and targets of the d-th revolution difference of the signals at steps tt
        (module docstring: revolution differences)."""
        N = self.layout.steps_per_rev
        c = DIFFERENCE_WEIGHTS[self.settings.revolution_differences]
        shift = (len(c) - 1) * N  # the differences' index i is the signals' i + shift

        def differences(x: np.ndarray) -> np.ndarray:
            return np.sum([w * x[shift - j * N : x.shape[0] - j * N] for j, w in enumerate(c)], axis=0)

        Yd, Ud = differences(Y), differences(U)
        ylag, ulag, Yt = self._lagged(Yd, Ud, tt - shift)
        return self._rows(kk, regressors(self.s, ylag, ulag, self.g)), Yt

    def _accumulate_levels(self, q: np.ndarray, X: np.ndarray, Yt: np.ndarray) -> None:
        """The bias rows of the regression on the signals themselves (module docstring: differences)."""
        N = self.layout.steps_per_rev
        qf = q.reshape(-1)
        np.add.at(self._level_count, qf, 1.0)
        np.add.at(self._level_cross, qf, X.reshape(qf.size, -1)[:, N:])
        np.add.at(self._level_moment, qf, Yt.reshape(qf.size, -1))

    def _scale_levels(self, factor: float) -> None:
        self._level_count *= factor
        self._level_cross *= factor
        self._level_moment *= factor

    def _changed(self, err: float) -> bool:
        """Whether the last good model's prediction error jumped: an abrupt change of the plant."""
        recent = self._recent_errors
        if not np.isfinite(err):
            return False
        jump = len(recent) >= 3 and err > self.settings.change_ratio * float(np.median(recent))
        if not jump:
            recent.append(err)
            del recent[:-10]
        return jump

    def _restart_memory(self) -> None:
        """After an abrupt change: keep a small part of the information, so that the new plant is
        learnt within a few revolutions (and old and new load levels are not reconciled by a
        unit-root load law)."""
        h = self.health
        h.changes += 1
        keep = self.settings.change_memory
        self._fold_forgetting()
        self.R *= keep
        self.S *= keep
        self._scale_levels(keep)
        self._Rg *= keep
        self._Sg *= keep
        self._since_change = 0
        self._recent_errors.clear()

    def _accumulate_effectiveness(self, q, Phi, ulag, Yt) -> None:
        s = self.s
        th = self.theta[q]  # (T, Nb, n_phi, p)
        Z = flap_contributions(s, th, ulag)  # (T, Nb_j, p, Nb_b)
        own = s.input_slice.start
        rest = Yt - np.einsum("tji,tjip->tjp", Phi[..., :own], th[:, :, :own])
        Zf = Z.reshape(-1, Z.shape[-1])
        self._Rg += Zf.T @ Zf
        self._Sg += Zf.T @ rest.reshape(-1)

    def _average_flapless(self, q: np.ndarray, Yt: np.ndarray, ulag: np.ndarray, tt: np.ndarray, H: int) -> None:
        """Accumulate loads minus the last good model's flap response (its deviation law, no bias,
        run along the measured flaps with its own past responses as lags): the baseline average."""
        s, good = self.s, self._good
        T, Nb = tt.size, self.layout.num_blades
        r = np.zeros((H + T, Nb, s.p))
        if good is not None:
            if self._r_valid and tt[0] == H:
                r[:H] = self._hist_r
            na = s.output_lags
            r[H:] = free_run(s, good.theta[q], ulag, good.effectiveness, r[H - na : H], bias=False)
            self._r_valid = True
        if H:
            self._hist_r = r[-H:].copy()
        b = self.settings.baseline_forgetting ** (1.0 / self.layout.steps_per_rev)
        for n in range(T):  # every blade's azimuth step once per step
            self._flapless *= b
            self._flapless_weight *= b
            np.add.at(self._flapless, q[n], Yt[n] - r[H + n])
            np.add.at(self._flapless_weight, q[n], 1.0)

    def _track_excitation(self, dev: np.ndarray) -> None:
        """Weighted mean square of the flaps about their periodic mean [deg^2] (FLAP_UNIT is 1 deg)."""
        w = self.settings.forgetting
        self._uvar = w * self._uvar + float(np.sum(dev**2)) / dev.shape[1]
        self._uwt = w * self._uwt + dev.shape[0]

    def _update_means(self) -> None:
        """Periodic mean of the flaps per rotor step over the last complete revolutions."""
        if not self._have.all():
            return
        b = self.settings.mean_forgetting
        self._mean_weight = b * self._mean_weight + 1.0
        self._umean += (self._us - self._umean) / self._mean_weight

    def _prediction_error(self, theta: np.ndarray, effectiveness: np.ndarray) -> float:
        """Predict the last complete revolution with (theta, effectiveness), feeding back the
        predictions inside the revolution; relative RMS error of hub FZ, MX, MY against their
        vibratory RMS."""
        s = self.s
        assert self._last_revolution is not None
        kk, q, ylag, ulag, Yt = self._last_revolution
        past = np.zeros((0, *Yt.shape[1:])) if ylag is None else ylag[0, ::-1]
        yhat = free_run(s, theta[q], ulag, effectiveness, past, bias=True)
        C, L = len(s.components), self.layout.samples_per_step

        def loads(Ys: np.ndarray) -> np.ndarray:  # (T, Nb, p) scaled -> (T, L, Nb, C) [N, N m]
            return (Ys * self._scale + self._offset).reshape(kk.size, -1, C, L).transpose(0, 3, 1, 2)

        M = self._hub[kk]  # (T, L, 3, Nb, C)
        measured = np.einsum("tlhjc,tljc->tlh", M, loads(Yt))
        predicted = np.einsum("tlhjc,tljc->tlh", M, loads(yhat))
        vib = measured - measured.mean(axis=(0, 1))
        energy = float(np.sum(vib**2))
        return float(np.sqrt(np.sum((measured - predicted) ** 2) / energy)) if energy > 0 else float("nan")

    def _solve_effectiveness(self) -> np.ndarray:
        """Least-squares effectiveness with sum(g) = Nb (the symmetric part is the ARX's own)."""
        Nb = self.layout.num_blades
        E = np.linalg.qr(np.vstack([np.eye(Nb - 1), -np.ones((1, Nb - 1))]))[0]  # orthonormal sum-zero basis
        one = np.ones(Nb)
        Rg = E.T @ self._Rg @ E + self._rho * np.eye(Nb - 1)
        rhs = E.T @ (self._Sg - self._Rg @ one) + self._rho * (E.T @ (self._g_good - one))
        return one + E @ np.linalg.solve(Rg, rhs)

    def _check(self, theta: np.ndarray, g: np.ndarray, err: float, cond: float) -> str | None:
        st, h = self.settings, self.health
        if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(g))):
            h.flag("nonfinite_estimate", "the estimate is not finite")
            return h.last_problem
        if np.any(g <= 0):
            h.flag("nonfinite_estimate", f"flap effectiveness {np.round(g, 3).tolist()} is not positive")
            return h.last_problem
        if cond > st.max_condition:
            h.flag("ill_conditioned", f"normal matrix condition {cond:.3g} > {st.max_condition:.3g}")
            return h.last_problem
        if h.revolutions >= st.warmup_revolutions:
            if self.excitation_deg < st.min_excitation_deg:
                h.flag("low_excitation", f"flap excitation {self.excitation_deg:.3g} deg < {st.min_excitation_deg} deg")
                return h.last_problem
            radius = load_dynamics_radius(self.s, theta)
            if not radius <= st.max_spectral_radius:
                h.flag("unstable", f"the load dynamics' spectral radius {radius:.3g} > {st.max_spectral_radius}")
                return h.last_problem
            if np.isfinite(err) and self._last_revolution is not None:
                # The estimate now includes this revolution: it must not predict it far worse than the
                # last good model did beforehand (a changed plant raises the latter, not the former).
                post = self._prediction_error(theta, g)
                if not post <= st.divergence_ratio * err:
                    h.flag("diverging", f"the new estimate predicts {post:.3g}, the last good one {err:.3g}")
                    return h.last_problem
        return None

    def _accept(self, err: float) -> None:
        h = self.health
        assert self._scale is not None and self._offset is not None  # set by the first revolution
        h.accepted += 1
        h.in_burst = False
        self._g_good = self.g.copy()
        self._good = OnlineModel(
            self.s,
            self.theta.copy(),
            self._scale.copy(),
            self._offset.copy(),
            self.g.copy(),
            self._flapless / np.maximum(self._flapless_weight, 1e-300)[:, None] * self._scale + self._offset,
            h.revolutions,
            self.excitation_deg,
            err,
            self.advance_ratio,
        )


def azimuth_basis(N: int, harmonics: int) -> np.ndarray:
    """Values at the N azimuth steps of 1, cos(h psi), sin(h psi) for h = 1..harmonics, shape (N, 2H + 1).

    At h = N/2 the sine vanishes at every step, so that column is left out.
    """
    psi = 2.0 * np.pi * np.arange(N) / N
    cols = [np.ones(N)]
    for h in range(1, harmonics + 1):
        cols.append(np.cos(h * psi))
        if 2 * h < N:
            cols.append(np.sin(h * psi))
    return np.stack(cols, axis=1)
