"""An online identification and adaptive re-design session: what ``ident_node --mode online`` runs.

Per step the loads go to the :class:`ltp_ident.online.OnlineEstimator`; every K revolutions
(``adaptive.every_revolutions``) the accepted estimate is realized, mapped to the design's load
channels (hub loads through :func:`ltp_ident.rotor.hub_model`), and handed to the
:class:`ltp_control.rotor.adaptive.AdaptiveDesigner`, which re-designs with the fixed design's spec
and weights and checks the predicted closed loop. A design that passes is written as a controller
file (atomically) for the controller node's hot swap; the node reports back whether the swap was
taken. The session keeps a history (per revolution: one-revolution-ahead hub prediction error,
excitation, flap effectiveness, refusals; per re-design: the verdict) for the report.

A swapped-in re-design is on probation: the measured vibration (the amplitudes of the design's
rejected harmonics in each of its channels over a revolution, weighted as the design weights them:
output weight / disturbance scale; root sum of squares) over ``adaptive.probation_revolutions``
whole revolutions, after the swap's own revolution and ``adaptive.probation_settle`` more (the
switch's transient), is compared with what the previous controller was expected to give: its
median over as many revolutions before the swap, plus the rise of the measure over the 2 K
revolutions before the swap (a linear fit, if rising) carried forward (the operating point moving
in a ramp raises the vibration whatever the controller). If it exceeds that by more than
``adaptive.max_measured_rise``, the model predicted an improvement the rotor did not show: the
session asks for the initial controller back
(:attr:`OnlineSession.revert`; the one checked before the run: an earlier re-design was checked on
a model of an operating point the rotor may have left) and pauses re-designs for two re-design
periods, so that the data the refused controller produced reach the model first. Without an
initial controller file, the previous controller comes back.

The configuration file (YAML, :class:`OnlineConfig`)::

    online: {forgetting: 0.9, ...}            # ltp_ident.online.OnlineSettings
    prior: ident_prior.npz                     # optional: ltp_ident.online_prior.OnlinePrior(Bank) file
    adaptive: {every_revolutions: 5, ...}      # ltp_control.rotor.adaptive.AdaptiveSettings
    design: {method: h2, outputs: [FZ, MX, MY], ...}   # ltp_control.rotor.design.DesignSpec
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rotor_core.channels import is_hub_channel, parse_channel
from rotor_core.config import load_config, setting
from rotor_core.channels import step_vector
from rotor_core.harmonics import harmonic_amplitudes
from rotor_core.hub import hub_map, series_hub_loads
from rotor_core.jsonio import json_default
from rotor_core.layout import RotorLayout

from ltp_control.model import PeriodicStateSpace
from ltp_control.rotor.adaptive import AdaptiveDesigner, AdaptiveSettings, Redesign, design_scale
from ltp_control.rotor.controller_file import RotorController
from ltp_control.rotor.design import DesignSpec

from .online import OnlineEstimator, OnlineModel, OnlineSettings
from .online_prior import OnlinePrior, OnlinePriorBank, load_online_prior
from .rotor import hub_model


@dataclass(frozen=True)
class OnlineConfig:
    """The online session's YAML file."""

    design: DesignSpec = setting(doc="the re-design's spec (the fixed design's)")
    online: OnlineSettings = setting(default_factory=OnlineSettings, doc="recursive identification")
    adaptive: AdaptiveSettings = setting(default_factory=AdaptiveSettings, doc="re-design schedule and checks")
    prior: str = setting("", doc="online prior file (ltp_ident.online_prior; weight: online.prior_revolutions)")


def read_online_config(path: str | Path) -> OnlineConfig:
    """Read the session's YAML file (errors: one line with the file, line and key)."""
    return load_config(OnlineConfig, path, what="online identification configuration")


@dataclass
class SessionEvent:
    """A re-design and what became of it."""

    revolution: int
    accepted: bool
    reason: str
    file: str = ""
    swapped: bool | None = None
    swap_message: str = ""
    seconds: float = 0.0
    spectral_radius: float = float("nan")
    flap_peak_deg: float = float("nan")
    kind: str = "redesign"
    """``redesign``, ``fallback`` (back to the initial controller) or ``revert`` (measured worse)."""


@dataclass
class _Probation:
    """A swapped-in re-design being measured against the controller before it."""

    since: int
    before: float
    trend: float
    """Slope of the vibration over the revolutions before the swap [per revolution] (>= 0)."""
    previous: RotorController | None
    previous_file: str
    after: list[float] = field(default_factory=list)


@dataclass
class OnlineSession:
    """Estimator and designer of one run (see the module docstring).

    Parameters
    ----------
    layout : RotorLayout
    config : OnlineConfig
    output_dir : path
        Where the re-designed controller files go.
    initial : RotorController, optional
        The controller the loop starts with (the fixed design): its weights are kept and it is the
        running controller the first re-design must improve on.
    prior : OnlinePrior or OnlinePriorBank, optional
        Information of recorded open-loop runs about the load law (:mod:`ltp_ident.online_prior`),
        weighted by ``online.prior_revolutions``; default: the file ``config.prior`` names, if any.
        A bank reads the advance ratio given to ``estimator.set_advance_ratio`` (ident_node: RotorState).
    initial_file : str
        Its file: after ``adaptive.fallback_after`` re-designs in a row refused on an unsettled
        model, the session asks for a swap back to it (the node takes its configured controller
        back without a check record).
    """

    layout: RotorLayout
    config: OnlineConfig
    output_dir: Path
    initial: RotorController | None = None
    events: list[SessionEvent] = field(default_factory=list)

    initial_file: str = ""
    prior: OnlinePrior | OnlinePriorBank | None = None

    def __post_init__(self) -> None:
        self.output_dir = Path(self.output_dir)
        self._unsettled = 0
        self._last_advance_ratio: float | None = None
        if self.prior is None and self.config.prior:
            self.prior = load_online_prior(self.config.prior)
        self.estimator = OnlineEstimator(self.layout, self.config.online, prior=self.prior)
        scale = None if self.initial is None else design_scale(self.initial)
        self.designer = AdaptiveDesigner(self.config.design, self.layout, self.config.adaptive, reference_scale=scale)
        self.running = self.initial
        self._due_at: int | None = None
        outputs = self.layout.expand(self.config.design.outputs)
        self.hub = tuple(dict.fromkeys(parse_channel(n).base for n in outputs if is_hub_channel(n)))
        self._columns = self.layout.channel_index(outputs)
        bases = [parse_channel(n).base for n in outputs]
        # columns of each design channel, step-major then @l (one channel's series over a revolution)
        self._groups = {b: [i for i, x in enumerate(bases) if x == b] for b in dict.fromkeys(bases)}
        # n/rev of the design that a revolution resolves (the harmonics the controller is judged on)
        self._orders = sorted({round(h) for h in self.config.design.rejected_harmonics(self.layout)})
        self._revolution: list[tuple[np.ndarray, np.ndarray]] = []
        self.vibration: list[float] = []
        """Measured vibration of the design's channels per whole revolution (see the module docstring)."""
        self.running_file = self.initial_file
        self.revert: tuple[SessionEvent, RotorController | None] | None = None
        """A swap back that is due (event with the file, and its controller), for the node to send."""
        self._probation: _Probation | None = None
        self._hold_until = 0

    def update(self, step: int, azimuth_index: int, blade_loads: np.ndarray, flap_angle: np.ndarray) -> bool:
        """One step of data; True when a re-design is due (at the end of every K-th revolution)."""
        before = self.estimator.health.revolutions
        self.estimator.update(step, azimuth_index, blade_loads, flap_angle)
        self._measure(azimuth_index, blade_loads, flap_angle)
        revs = self.estimator.health.revolutions
        return (
            revs != before
            and revs % self.config.adaptive.every_revolutions == 0
            and self.model is not None
            and self._probation is None
            and len(self.vibration) >= self._hold_until
        )

    def _measure(self, azimuth_index: int, blade_loads: np.ndarray, flap_angle: np.ndarray) -> None:
        """Collect a revolution's steps; at its end, its vibration and the probation's verdict."""
        N = self.layout.steps_per_rev
        if azimuth_index != len(self._revolution):  # a gap or a run starting mid-revolution
            self._revolution = []
            if azimuth_index != 0:
                return
        # copies: a caller may reuse its buffers (preallocated messages on the rig path)
        self._revolution.append((np.array(blade_loads, dtype=float), np.array(flap_angle, dtype=float)))
        if len(self._revolution) < N:
            return
        loads = np.stack([y for y, _ in self._revolution])
        flaps = np.stack([u for _, u in self._revolution])
        self._revolution = []
        hub = series_hub_loads(loads, np.arange(N), self.layout)
        data = step_vector(loads, hub, flaps)[:, self._columns]
        if not np.all(np.isfinite(data)):
            return
        scale, weights = self.designer.reference or {}, self.config.design.output_weights
        total = 0.0
        for b, cols in self._groups.items():
            series = data[:, cols].reshape(-1)
            amps = harmonic_amplitudes(series, series.size, self._orders)
            total += float(np.sum(amps**2)) * (weights.get(b, 1.0) / scale.get(b, 1.0)) ** 2
        self.vibration.append(float(np.sqrt(total)))
        self._judge_probation()

    def _judge_probation(self) -> None:
        p, st = self._probation, self.config.adaptive
        # p.since + 1 is the revolution of the swap (mixed when the swap is not at a revolution's
        # start); the next ``probation_settle`` ones carry the switch's transient
        if p is None or len(self.vibration) - 1 <= p.since + 1 + st.probation_settle:
            return
        p.after.append(self.vibration[-1])
        if len(p.after) < st.probation_revolutions:
            return
        self._probation = None
        after = float(np.median(p.after))
        # what the previous controller would have measured: its level, plus the rise the
        # operating point was causing before the swap (a ramp), carried to the judged revolutions
        K = st.probation_revolutions
        ahead = (len(self.vibration) - 1 - (len(p.after) - 1) / 2.0) - (p.since - (K - 1) / 2.0)  # centre to centre
        expected = p.before + p.trend * ahead
        if after > (1.0 + st.max_measured_rise) * expected:
            reason = (
                f"measured vibration {after:.3g} over {len(p.after)} revolutions is {after / expected - 1:.0%} above "
                f"the {expected:.3g} expected without the swap (the {p.before:.3g} before it"
                + (f" rising {p.trend:.3g} per revolution" if p.trend > 0 else "")
                + "): back to the "
                f"{'initial' if p.previous_file == self.initial_file else 'previous'} controller"
            )
            revolution = self.estimator.health.revolutions
            self.revert = (SessionEvent(revolution, True, reason, file=p.previous_file, kind="revert"), p.previous)
            self.events.append(self.revert[0])
            self._hold_until = len(self.vibration) + 2 * st.every_revolutions

    @property
    def model(self) -> OnlineModel | None:
        return self.estimator.model

    def design_plant(self, model: OnlineModel) -> tuple[PeriodicStateSpace, np.ndarray]:
        """The realized model on the design's channels (hub loads when the spec names them) and its baseline."""
        P = model.plant()
        base = model.baseline()
        if not self.hub:
            return P, base
        T, _ = hub_map(P.output_names, self.layout, self.hub)
        return hub_model(P, self.layout, self.hub), np.einsum("kpq,kq->kp", T, base)

    def redesign(self, model: OnlineModel) -> tuple[Redesign, SessionEvent]:
        """Re-design on ``model`` (may run in a worker thread: it reads only the snapshot and the
        designer); an accepted controller is written to ``output_dir``."""
        plant, base = self.design_plant(model)
        meta = {"online_model": {"revolution": model.revolution, "prediction_error": model.prediction_error}}
        also = []
        recorded = self.estimator.prior_model(model) if self.config.adaptive.prior_check else None
        if recorded is not None:
            also.append(("recorded plant", *self.design_plant(recorded)))
            for point_mu, point in self.estimator.bank_models(model):  # a design must hold where it was not made
                if not np.array_equal(point.theta, recorded.theta):  # at a point, that one was just checked
                    also.append((f"recorded plant at advance ratio {point_mu:g}", *self.design_plant(point)))
        out = self.designer.redesign(
            plant,
            base,
            running=self.running,
            model_error=model.prediction_error if np.isfinite(model.prediction_error) else 0.0,
            revolution=model.revolution,
            meta=meta,
            also=also,
        )
        ev = SessionEvent(model.revolution, out.accepted, out.reason, seconds=out.seconds)
        unsettled = not out.accepted and out.check is None and "not settled" in out.reason
        # In a ramp of the operating point the model is expected to lag (the baseline moves); one
        # that stays unsettled at a steady point is what the fallback answers.
        mu, last = model.advance_ratio, self._last_advance_ratio
        steady = mu is None or last is None or abs(mu - last) <= self.config.adaptive.steady_band
        self._last_advance_ratio = mu
        if not unsettled:
            self._unsettled = 0
        elif steady:
            self._unsettled += 1
        after = self.config.adaptive.fallback_after
        if after and self._unsettled >= after and self.initial_file and self.running is not self.initial:
            # The model has not settled for a while (a change it does not follow): the loop goes
            # back to the initial controller, checked before the run, until the model settles.
            ev.file, ev.reason = self.initial_file, f"{out.reason}; back to the initial controller"
            ev.kind = "fallback"
        if out.check is not None:
            ev.spectral_radius, ev.flap_peak_deg = out.check.spectral_radius, out.check.flap_peak_deg
        if out.accepted and out.controller is not None:
            ev.file = str(out.controller.save(self.output_dir / f"adaptive_rev{model.revolution:04d}.npz"))
        self.events.append(ev)
        return out, ev

    def swapped(self, event: SessionEvent, accepted: bool, message: str, controller: RotorController | None) -> None:
        """The controller node's answer to the swap of ``event``'s file."""
        event.swapped, event.swap_message = accepted, message
        if not accepted:
            return
        back = (self.initial, self.initial_file) if self.initial_file else (self.running, self.running_file)
        self.running = controller if controller is not None else self.initial
        self.running_file = event.file
        K = self.config.adaptive.probation_revolutions
        if event.kind == "redesign" and back[1] and len(self.vibration) >= K:
            before = float(np.median(self.vibration[-K:]))
            recent = np.asarray(self.vibration[-2 * K :])
            slope = float(np.polyfit(np.arange(recent.size), recent, 1)[0]) if recent.size >= 3 else 0.0
            self._probation = _Probation(len(self.vibration) - 1, before, max(slope, 0.0), *back)

    def history(self) -> dict[str, Any]:
        """Per-revolution estimator history, re-design events and counters (JSON-friendly)."""
        h = self.estimator.health
        return {
            "revolutions": self.estimator.history,
            "redesigns": [vars(e) for e in self.events],
            "estimator": {k: v for k, v in vars(h).items() if k != "in_burst"},
            "designer": {k: v for k, v in vars(self.designer.counters).items() if k != "history"},
        }

    def save_history(self, path: str | Path) -> Path:
        """Write :meth:`history` as JSON (atomically enough for a report: written once at the end)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.history(), default=json_default))
        tmp.replace(path)
        return path
