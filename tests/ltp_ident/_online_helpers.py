"""The known periodic rotor the online-identification tests identify (see test_online's docstring)."""

from __future__ import annotations

import numpy as np
from rotor_core.channels import BLADE_COMPONENTS
from rotor_core.layout import RotorLayout

from ltp_ident.blade_arx import FLAP_UNIT, ArxStructure

LAYOUT = RotorLayout(num_blades=3, steps_per_rev=12, samples_per_step=2)
COMPONENTS = ("Fz", "My")
EXACT = dict(
    components=COMPONENTS,
    output_lags=1,
    input_lags=1,
    lag_samples=2,
    coefficient_harmonics=6,  # N / 2: every azimuth step free, the truth's coefficients are arbitrary
    forgetting=0.9,  # finite memory: rows formed with an early effectiveness estimate fade
    warmup_revolutions=2,
)


class TruthRotor:
    """Nb identical periodic blades (order n, p = C L loads) with a flap effectiveness and a baseline."""

    def __init__(self, layout: RotorLayout, n: int = 3, seed: int = 0, effectiveness=None) -> None:
        rng = np.random.default_rng(seed)
        self.lay = lay = layout
        N, Nb = lay.steps_per_rev, lay.num_blades
        self.p = p = len(COMPONENTS) * lay.samples_per_step
        self.n = n
        Q = [np.linalg.qr(rng.standard_normal((n, n)))[0] for _ in range(N)]
        self.A = np.array([0.8 * q for q in Q])  # monodromy radius 0.8^N
        self.B = 0.5 * rng.standard_normal((N, n, Nb))  # flap r places ahead of the blade
        self.C = rng.standard_normal((N, p, n))
        self.D = 0.3 * rng.standard_normal((N, p, Nb))
        self.d = 2.0 * rng.standard_normal((N, p)) + 5.0  # baseline at each blade azimuth
        self.g = np.ones(Nb) if effectiveness is None else np.asarray(effectiveness, float)
        self.x = np.zeros((Nb, n))
        self.k = 0

    def step(self, u: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Blade loads (L, Nb, 6) of one step with flaps u (Nb,) [rad]; the state advances."""
        lay = self.lay
        N, Nb, L = lay.steps_per_rev, lay.num_blades, lay.samples_per_step
        ue = self.g * u / FLAP_UNIT
        out = np.zeros((L, Nb, 6))
        xn = np.empty_like(self.x)
        for j in range(Nb):
            q = (self.k + j * lay.blade_spacing_steps) % N
            rel = ue[(j + np.arange(Nb)) % Nb]
            y = self.C[q] @ self.x[j] + self.D[q] @ rel + self.d[q]
            xn[j] = self.A[q] @ self.x[j] + self.B[q] @ rel
            for c, comp in enumerate(COMPONENTS):
                out[:, j, BLADE_COMPONENTS.index(comp)] = y[c * L : (c + 1) * L]
        if noise is not None:
            out = out + noise
        self.x = xn
        self.k = (self.k + 1) % N
        return out


def run(truth, est, revolutions, flaps, step0=0):
    """Drive truth and estimator with flaps(t, loads_so_far) -> (Nb,) rad."""
    N = truth.lay.steps_per_rev
    last = None
    for t in range(revolutions * N):
        u = flaps(t, last)
        k = truth.k
        last = truth.step(u)
        est.update(step0 + t, k, last, u)
    return step0 + revolutions * N


def random_flaps(seed: int, level_deg: float = 2.0):
    rng = np.random.default_rng(seed)
    return lambda t, y: np.radians(level_deg) * rng.standard_normal(LAYOUT.num_blades)


def truth_response(truth: TruthRotor, u: np.ndarray) -> np.ndarray:
    """Deviation response (no baseline) of the truth from rest to u (T, Nb), in the realization's output order."""
    fresh = TruthRotor(truth.lay, truth.n, effectiveness=truth.g)
    fresh.A, fresh.B, fresh.C, fresh.D, fresh.d = truth.A, truth.B, truth.C, truth.D, np.zeros_like(truth.d)
    s = ArxStructure(truth.lay, COMPONENTS, 1, 1, 2)
    rows = [s.blade_rows(fresh.step(ut)).reshape(-1)[s.output_order()] for ut in u]
    return np.array(rows)


def closed_loop(truth, est, revolutions, rng, gain=0.002, sigma=None, fault=None, step0=0, dither_deg=0.3, drift=None):
    """Periodic output feedback of the blades' Fz (about 1 deg of flap) plus a white dither (deg RMS).

    The feedback alone is a function of the loads, periodic up to the noise, and so (nearly)
    collinear with the per-azimuth bias; the dither is what identifies the plant. ``drift``
    (N, p): the baseline's change per revolution (a changing flight condition), spread over its steps.
    """
    N, Nb = LAYOUT.steps_per_rev, LAYOUT.num_blades
    K = gain * np.random.default_rng(99).standard_normal((N, Nb, Nb))
    fz = BLADE_COMPONENTS.index("Fz")
    last = None
    errors = []
    for t in range(revolutions * N):
        if fault is not None and t == fault[0] * N:
            truth.g = np.asarray(fault[1], dtype=float)
        if drift is not None:
            truth.d = truth.d + drift / N
        u = (np.zeros(Nb) if last is None else K[t % N] @ last[-1, :, fz]) + np.radians(
            dither_deg
        ) * rng.standard_normal(Nb)
        last = truth.step(u, noise=None if sigma is None else sigma * rng.standard_normal(sigma.shape))
        est.update(step0 + t, t % N, last, u)
        if t % N == N - 1:
            errors.append(est.history[-1]["prediction_error"] if est.history else np.nan)
    return np.array(errors)
