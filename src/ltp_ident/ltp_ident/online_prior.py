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

Operating points. A prior recorded at one advance ratio pulls the estimate towards that plant
wherever the rotor flies. :class:`OnlinePriorBank` holds priors recorded at several advance
ratios (one normalization for all) and gives the estimator the one at the current advance ratio,
:meth:`OnlinePriorBank.at`: information and moment interpolated linearly between the neighbouring
points (a precision-weighted blend of their estimates), the nearest point outside their range.
These are the ensembles a gain schedule is identified from; the online estimate adds what they
cannot know (a flap fault, the points between them, today's baseline).

The file is an ``.npz`` with the arrays and a JSON ``meta`` (format, the regression structure it
belongs to, the advance ratios); :func:`load_online_prior` reads a single prior or a bank and
refuses a file made for another structure or rotor layout.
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
BANK_FORMAT = "ltp_ident.online_prior_bank/1"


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
    advance_ratio : float or None
        The operating point it was recorded at [-] (needed in an :class:`OnlinePriorBank`).
    """

    offset: np.ndarray
    scale: np.ndarray
    information: np.ndarray
    moment: np.ndarray
    revolutions: int
    signature: dict[str, Any]
    advance_ratio: float | None = None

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
        meta = {
            "format": PRIOR_FORMAT,
            "revolutions": self.revolutions,
            "signature": self.signature,
            "advance_ratio": self.advance_ratio,
        }
        return _save(path, meta, self.offset, self.scale, self.information, self.moment)


@dataclass(frozen=True)
class OnlinePriorBank:
    """Priors recorded at several advance ratios (module docstring: operating points).

    Parameters
    ----------
    priors : sequence of OnlinePrior
        At least two, each with its ``advance_ratio`` (distinct), of one regression structure and
        one load scale (build them with :func:`online_prior`'s ``scale``).

    Raises
    ------
    ValueError
        When the priors do not fit together.
    """

    priors: tuple[OnlinePrior, ...]

    def __post_init__(self) -> None:
        ps = tuple(sorted(self.priors, key=lambda p: -1.0 if p.advance_ratio is None else p.advance_ratio))
        if len(ps) < 2:
            raise ValueError("online prior bank: needs priors at two advance ratios at least")
        mus = [p.advance_ratio for p in ps]
        if any(m is None or not np.isfinite(m) for m in mus) or len(set(mus)) < len(mus):
            raise ValueError(f"online prior bank: every prior needs its own advance ratio, got {mus}")
        first = ps[0]
        for p in ps[1:]:
            if p.signature != first.signature:
                raise ValueError("online prior bank: the priors were made for different regression structures")
            if not np.allclose(p.scale, first.scale, rtol=1e-9):
                raise ValueError("online prior bank: the priors have different load scales (build them with one scale)")
        object.__setattr__(self, "priors", ps)

    @property
    def advance_ratios(self) -> tuple[float, ...]:
        return tuple(float(p.advance_ratio) for p in self.priors)  # type: ignore[arg-type]

    @property
    def offset(self) -> np.ndarray:
        return self.priors[0].offset

    @property
    def scale(self) -> np.ndarray:
        return self.priors[0].scale

    @property
    def signature(self) -> dict[str, Any]:
        return self.priors[0].signature

    def check(self, estimator: OnlineEstimator) -> None:
        """Raise ValueError unless the bank belongs to ``estimator``'s structure and layout."""
        self.priors[0].check(estimator)

    def at(self, advance_ratio: float) -> OnlinePrior:
        """The prior at ``advance_ratio`` [-]: interpolated between the neighbouring points, the
        nearest point outside their range."""
        mus = np.array(self.advance_ratios)
        mu = float(np.clip(advance_ratio, mus[0], mus[-1]))
        i = int(np.clip(np.searchsorted(mus, mu) - 1, 0, mus.size - 2))
        a = (mu - mus[i]) / (mus[i + 1] - mus[i])
        lo, hi = self.priors[i], self.priors[i + 1]
        if a in (0.0, 1.0):
            return lo if a == 0.0 else hi
        return replace(
            lo,
            information=(1.0 - a) * lo.information + a * hi.information,
            moment=(1.0 - a) * lo.moment + a * hi.moment,
            revolutions=round((1.0 - a) * lo.revolutions + a * hi.revolutions),
            advance_ratio=mu,
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write the bank (atomically, one file); returns the path (``.npz`` added when missing)."""
        meta = {
            "format": BANK_FORMAT,
            "revolutions": [p.revolutions for p in self.priors],
            "signature": self.signature,
            "advance_ratio": list(self.advance_ratios),
        }
        information = np.stack([p.information for p in self.priors])
        moment = np.stack([p.moment for p in self.priors])
        return _save(path, meta, self.offset, self.scale, information, moment)


def _save(path, meta: dict, offset, scale, information, moment) -> Path:
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, offset=offset, scale=scale, information=information, moment=moment, meta=np.array(json.dumps(meta)))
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


def online_prior(
    layout: RotorLayout,
    settings: OnlineSettings,
    series: Iterable[LoadSeries],
    scale=None,
    advance_ratio: float | None = None,
) -> OnlinePrior:
    """Run recorded runs through the online regression and keep its information (module docstring).

    Parameters
    ----------
    layout : RotorLayout
    settings : OnlineSettings
        The online estimator's settings (structure and basis; forgetting is not applied here).
    series : iterable of LoadSeries
        Recorded runs at one operating point, with flap excitation (e.g. the identification
        ensemble). Gaps and run boundaries restart the lag history, as online.
    scale : array_like, optional
        Load scale per component [N or N m] (default: from the first revolution), e.g. another
        prior's, for an :class:`OnlinePriorBank`.
    advance_ratio : float, optional
        The operating point of the runs [-] (recorded in the prior).

    Raises
    ------
    ValueError
        When the runs hold no complete revolution of data, or leave a coefficient unexcited.
    """
    from .online import OnlineEstimator

    est = OnlineEstimator(
        layout,
        replace(settings, forgetting=1.0, prior_revolutions=0.0, flap_effectiveness=False, revolution_differences=0),
        scale=scale,
    )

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
        None if advance_ratio is None else float(advance_ratio),
    )


def online_prior_bank(
    layout: RotorLayout, settings: OnlineSettings, points: Iterable[tuple[float, Iterable[LoadSeries]]]
) -> OnlinePriorBank:
    """Priors of recorded runs at several advance ratios, in the first point's load scale.

    Parameters
    ----------
    layout, settings
        As :func:`online_prior`.
    points : iterable of (advance ratio [-], runs)
        The runs recorded at each operating point (e.g. a gain schedule's identification ensembles).

    Raises
    ------
    ValueError
        As :func:`online_prior`, naming the point; and for fewer than two distinct advance ratios.
    """
    priors: list[OnlinePrior] = []
    for mu, series in points:
        scale = None
        if priors:  # one normalization for the whole bank: the first point's, per component
            scale = priors[0].scale.reshape(len(settings.components), -1)[:, 0]
        try:
            priors.append(online_prior(layout, settings, series, scale=scale, advance_ratio=mu))
        except ValueError as exc:
            raise ValueError(f"advance ratio {mu:g}: {exc}") from None
    return OnlinePriorBank(tuple(priors))


def load_online_prior(path: str | os.PathLike) -> OnlinePrior | OnlinePriorBank:
    """Read a prior written by :meth:`OnlinePrior.save` or a bank written by
    :meth:`OnlinePriorBank.save` (errors: one line naming the file)."""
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
    if meta.get("format") not in (PRIOR_FORMAT, BANK_FORMAT):
        raise ValueError(f"{path}: format {meta.get('format')!r}, expected {PRIOR_FORMAT!r} or {BANK_FORMAT!r}")
    try:
        if meta["format"] == PRIOR_FORMAT:
            mu = meta.get("advance_ratio")
            return OnlinePrior(
                arrays["offset"],
                arrays["scale"],
                arrays["information"],
                arrays["moment"],
                int(meta["revolutions"]),
                dict(meta["signature"]),
                None if mu is None else float(mu),
            )
        points = zip(arrays["information"], arrays["moment"], meta["revolutions"], meta["advance_ratio"], strict=True)
        return OnlinePriorBank(
            tuple(
                OnlinePrior(arrays["offset"], arrays["scale"], i, m, int(r), dict(meta["signature"]), float(mu))
                for i, m, r, mu in points
            )
        )
    except KeyError as exc:
        raise ValueError(f"{path}: online prior file lacks {exc}") from None
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
