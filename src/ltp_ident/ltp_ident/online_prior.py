"""What recorded open-loop experiments know about the online load law: a prior for closed loop.

In closed loop only the aperiodic part of the flap motion identifies the plant, and the dither that
provides it must stay small (it costs vibration): a few revolutions of it inform the load law's
coefficients far less than an identification ensemble with degree-sized random flaps. The ensemble
the fixed design was identified from is run once through the online estimator's own regression
(same structure, scale and basis, no forgetting); its information about the dynamic coefficients,
with the per-azimuth bias marginalized out (the bias is the operating point's baseline and must be
learnt anew), is kept per revolution of data. The estimator adds it, weighted by
``OnlineSettings.prior_revolutions``, to the normal equations it solves every revolution
(a Gaussian prior centred on the ensemble's estimate): directions the dither excites follow the new
data, the others stay at the recorded plant.

The file is an ``.npz`` with the arrays and a JSON ``meta`` (format, the regression structure it
belongs to); :func:`load_online_prior` refuses a file made for another structure or rotor layout.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rotor_core.layout import RotorLayout

if TYPE_CHECKING:
    from rotor_io.bag import LoadSeries

    from .online import OnlineEstimator, OnlineSettings

PRIOR_FORMAT = "ltp_ident.online_prior/1"


@dataclass(frozen=True)
class OnlinePrior:
    """Information of recorded data about the online load law's dynamic coefficients.

    Attributes
    ----------
    offset, scale : ndarray, shape (p,)
        The loads' offset and scale of the regression [N, N m] (the online estimator adopts them).
    information : ndarray, shape (n, n)
        X'X of the dynamic coefficients per revolution of data, the bias marginalized out
        (Schur complement), in the scaled units of the regression.
    moment : ndarray, shape (n, p)
        The matching X'Y per revolution (``information @ theta_prior``).
    revolutions : int
        Revolutions of data it was built from.
    signature : dict
        The regression structure and layout it belongs to.
    """

    offset: np.ndarray
    scale: np.ndarray
    information: np.ndarray
    moment: np.ndarray
    revolutions: int
    signature: dict[str, Any]

    @cached_property
    def coefficients(self) -> np.ndarray:
        """The recorded runs' estimate of the load-law coefficients, shape (n, p) (the prior's mean)."""
        return np.linalg.solve(self.information, self.moment)

    def check(self, estimator: OnlineEstimator) -> None:
        """Raise ValueError unless the prior belongs to ``estimator``'s structure and layout."""
        mine = structure_signature(estimator.layout, estimator.settings)
        if self.signature != mine:
            diff = sorted(k for k in set(mine) | set(self.signature) if mine.get(k) != self.signature.get(k))
            raise ValueError(
                "online prior: made for another regression structure or rotor layout "
                f"(differs in {', '.join(diff)}): rebuild it with these settings"
            )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the prior (atomically); returns the path (``.npz`` added when missing)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"format": PRIOR_FORMAT, "revolutions": self.revolutions, "signature": self.signature}
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(
            tmp,
            offset=self.offset,
            scale=self.scale,
            information=self.information,
            moment=self.moment,
            meta=np.array(json.dumps(meta)),
        )
        tmp.replace(path)
        return path


def structure_signature(layout: RotorLayout, settings: OnlineSettings) -> dict[str, Any]:
    """What a prior must share with the estimator that uses it (JSON-friendly)."""
    return {
        "steps_per_rev": layout.steps_per_rev,
        "num_blades": layout.num_blades,
        "samples_per_step": layout.samples_per_step,
        "components": list(settings.components),
        "output_lags": settings.output_lags,
        "input_lags": settings.input_lags,
        "lag_samples": settings.lag_samples or layout.samples_per_step,
        "cross_lags": settings.cross_lags,
        "coefficient_harmonics": settings.coefficient_harmonics,
    }


def online_prior(layout: RotorLayout, settings: OnlineSettings, series: Iterable[LoadSeries]) -> OnlinePrior:
    """Run recorded runs through the online regression and keep its information (module docstring).

    Parameters
    ----------
    layout : RotorLayout
    settings : OnlineSettings
        The online estimator's settings (structure and basis; forgetting is not applied here).
    series : iterable of LoadSeries
        Recorded runs at one operating point, with flap excitation (e.g. the identification
        ensemble). Gaps and run boundaries restart the lag history, as online.

    Raises
    ------
    ValueError
        When the runs hold no complete revolution of data, or leave a coefficient unexcited.
    """
    from .online import OnlineEstimator

    est = OnlineEstimator(layout, replace(settings, forgetting=1.0, prior_revolutions=0.0, flap_effectiveness=False))
    for run in series:
        for t in range(run.step.size):
            est.update(int(run.step[t]), int(run.azimuth_index[t]), run.blade_loads[t], run.flap_angle[t])
    R, S = est.normal_equations()
    revs, norm = est.health.revolutions, est.load_normalization
    if revs == 0 or norm is None:
        raise ValueError("online prior: the runs hold no complete revolution of data")
    N = layout.steps_per_rev
    Rbb, Rbr, Rrr = R[:N, :N], R[:N, N:], R[N:, N:]
    Sb, Sr = S[:N], S[N:]
    bias = np.diag(Rbb)  # one-hot bias columns: Rbb is diagonal (counts per azimuth step)
    if np.any(bias <= 0):
        raise ValueError("online prior: the runs leave azimuth steps without data")
    information = Rrr - Rbr.T @ (Rbr / bias[:, None])
    moment = Sr - Rbr.T @ (Sb / bias[:, None])
    d = np.diag(information)
    if np.any(d <= 1e-9 * d.max()):
        raise ValueError("online prior: the runs leave load-law coefficients unexcited (flap excitation?)")
    information = 0.5 * (information + information.T)
    return OnlinePrior(
        *norm,
        information / revs,
        moment / revs,
        int(revs),
        structure_signature(layout, settings),
    )


def load_online_prior(path: str | os.PathLike) -> OnlinePrior:
    """Read a prior written by :meth:`OnlinePrior.save` (errors: one line naming the file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such online prior file (build one with `ltp-ident online-prior`)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError):  # numpy's text would suggest unpickling: not for a data file
        raise ValueError(f"{path}: not an online prior file (not a readable .npz archive)") from None
    try:
        meta = json.loads(str(arrays.pop("meta")[()]))
    except (KeyError, ValueError) as exc:
        raise ValueError(f"{path}: not an online prior file (no readable meta: {exc})") from None
    if meta.get("format") != PRIOR_FORMAT:
        raise ValueError(f"{path}: format {meta.get('format')!r}, expected {PRIOR_FORMAT!r}")
    try:
        return OnlinePrior(
            arrays["offset"],
            arrays["scale"],
            arrays["information"],
            arrays["moment"],
            int(meta["revolutions"]),
            dict(meta["signature"]),
        )
    except KeyError as exc:
        raise ValueError(f"{path}: online prior file lacks {exc}") from None
