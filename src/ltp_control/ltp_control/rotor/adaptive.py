"""Adaptive H2: re-design on the current online model, check the predicted closed loop, keep the last good.

:class:`AdaptiveDesigner` is called every K revolutions with the latest plant model (flaps [rad]
-> the design's load channels, e.g. an online estimate mapped to hub loads) and its baseline. It
runs the ordinary design (:func:`ltp_control.rotor.design.design_controller`, the same spec as the
fixed design) and accepts the result only when the predicted closed loop passes
:func:`closed_loop_check`:

* the Floquet multipliers of the *full* (unreduced) model in closed loop with the controller and
  the one-step computation delay lie inside the circle of radius 1 - ``min_margin``;
* the controller itself is stable (a rig fault that opens the loop must not leave a diverging
  controller state);
* the flap amplitude the model loop predicts against the baseline stays within the flap limit.

A design that fails (or raises, e.g. a Riccati equation without a stabilizing solution) is refused
and counted; the last accepted controller stays. The accepted controller file carries its check
record (meta ``closed_loop_check``), which ``controller_node`` verifies before a hot swap
(:func:`check_record_problem`): the loop never receives an unchecked controller.

Weights. The disturbance scale of the design (the H2 weights that normalise each channel) belongs
to the designer, not to the plant: it stays the reference's (the fixed design's, from its
controller file, or the first re-design's), and only the plant, the baseline's shape and mean
(the controller's input offset) and the flap prediction follow the current estimate. The online
baseline's vibration is the least accurate part of the estimate (it is the counterfactual load
without the flaps, while the flaps move); on the earlier simulator with 1 % load noise it was 70 %
off, and designs scaled by it lost ten points of hub FZ reduction that the reference scale kept.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from rotor_core.channels import parse_channel
from rotor_core.config import setting
from rotor_core.layout import RotorLayout

from ltp_control.interconnect import delay_input, feedback
from ltp_control.model import PeriodicStateSpace

from .controller_file import RotorController
from .design import DesignSpec, design_controller, predict_harmonics, sample_major, select_outputs

CHECK_KEY = "closed_loop_check"
"""Controller-file meta key of the check record."""


@dataclass(frozen=True)
class AdaptiveSettings:
    """When to re-design and what a re-design must satisfy (YAML layout; degrees at this boundary)."""

    every_revolutions: int = setting(5, ge=1, unit="rev", doc="re-design every K revolutions")
    min_margin: float = setting(0.02, ge=0, lt=1, doc="closed-loop spectral radius at most 1 - margin")
    flap_limit_deg: float = setting(5.0, gt=0, unit="deg", doc="largest predicted flap amplitude")
    max_model_error: float = setting(
        0.25, gt=0, doc="re-design only on a model whose one-revolution-ahead prediction error is below this"
    )
    fallback_after: int = setting(
        2,
        ge=0,
        doc="re-designs in a row on an unsettled model at a steady operating point (steady_band) before "
        "returning to the initial controller (0: never)",
    )
    also_max_cost_rise: float = setting(
        0.1,
        ge=0,
        doc="largest rise of a re-design's predicted cost against the running controller's on each other "
        "model it is checked on (the recorded plants: a design for one operating point must not give up the others)",
    )
    steady_band: float = setting(
        0.002,
        ge=0,
        doc="advance-ratio change since the previous re-design up to which the operating point counts as steady "
        "(unsettled re-designs in a ramp do not count towards fallback_after; without an advance ratio all count)",
    )
    min_improvement: float = setting(
        0.1, ge=0, lt=1, doc="swap only when the predicted cost falls by this fraction against the running controller"
    )
    probation_revolutions: int = setting(
        3, ge=1, unit="rev", doc="whole revolutions a swapped-in re-design is measured on before it is kept"
    )
    prior_check: bool = setting(
        True,
        doc="also check a re-design on the recorded plant (the online prior's load law, and that of every point "
        "of a prior bank; stability margin, flap limit, also_max_cost_rise), when the session has one",
    )
    probation_settle: int = setting(
        2, ge=0, unit="rev", doc="whole revolutions after a swap left out of its probation (the switch's transient)"
    )
    max_measured_rise: float = setting(
        0.15,
        gt=0,
        doc="a re-design whose measured vibration over its probation exceeds what the previous controller "
        "was expected to give (its level before the swap and the rise of the revolutions before it, "
        "carried forward) by this fraction is replaced by the initial controller, and re-designs pause "
        "for 2 K revolutions (the revolution-to-revolution spread at a steady point: 2-4 %)",
    )


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`closed_loop_check`."""

    passed: bool
    reason: str
    spectral_radius: float
    controller_spectral_radius: float
    flap_peak_deg: float
    cost: float = float("nan")

    def record(self, min_margin: float, flap_limit_deg: float, **extra: Any) -> dict[str, Any]:
        """The check as stored in a controller file's meta."""
        return {
            "passed": self.passed,
            "spectral_radius": self.spectral_radius,
            "controller_spectral_radius": self.controller_spectral_radius,
            "min_margin": min_margin,
            "flap_peak_deg": self.flap_peak_deg,
            "flap_limit_deg": flap_limit_deg,
            **extra,
        }


def closed_loop_check(
    plant: PeriodicStateSpace,
    controller: RotorController,
    baseline: np.ndarray,
    spec: DesignSpec,
    layout: RotorLayout,
    *,
    min_margin: float,
    flap_limit_deg: float,
) -> CheckResult:
    """Predicted closed loop of ``controller`` on ``plant`` (see the module docstring).

    Parameters
    ----------
    plant : PeriodicStateSpace
        Flap inputs [rad], outputs including the controller's measurements (as for the design).
    controller : RotorController
        A ``state_space`` controller with the computation delay.
    baseline : ndarray, shape (N, plant.p)
        Periodic loads without flap motion (the output disturbance of the prediction).
    spec : DesignSpec
        Selects the measured channels (its ``outputs``).
    layout : RotorLayout
    min_margin : float
        Required distance of the multipliers from the unit circle.
    flap_limit_deg : float
        Largest acceptable predicted flap amplitude [deg].
    """
    K = controller.system
    if K is None or not controller.computation_delay:
        return CheckResult(False, "only state-space controllers with the computation delay are checked", *[np.nan] * 3)
    sel = select_outputs(plant, spec.outputs, layout)
    P, bases = sample_major(sel, layout.samples_per_step)
    if list(P.output_names) != list(controller.measurements):
        return CheckResult(False, "the controller measures other channels than the model provides", *[np.nan] * 3)
    order = [list(plant.output_names).index(n) for n in P.output_names]
    if not (np.all(np.isfinite(K.A)) and np.all(np.isfinite(K.B)) and np.all(np.isfinite(K.C))):
        return CheckResult(False, "the controller is not finite", *[np.nan] * 3)
    # u_{k+1} = K(y)_k: the plant driven by the controller's output one step late, positive feedback
    loop = feedback(delay_input(P), K, sign=1)
    rho = loop.spectral_radius()
    rho_k = K.spectral_radius()
    if not rho <= 1.0 - min_margin:
        return CheckResult(False, f"closed-loop spectral radius {rho:.4f} > 1 - {min_margin}", rho, rho_k, np.nan)
    pred = predict_harmonics(P, K, np.asarray(baseline, dtype=float)[:, order], bases, layout)
    peak = float(pred["flap_peak_deg"])
    cost = predicted_cost(pred, spec, layout, controller)
    if not rho_k < 1.0:
        reason = f"the controller is unstable (spectral radius {rho_k:.4f})"
    elif not peak <= flap_limit_deg:
        reason = f"predicted flap amplitude {peak:.2f} deg > {flap_limit_deg} deg"
    else:
        return CheckResult(True, "", rho, rho_k, peak, cost)
    return CheckResult(False, reason, rho, rho_k, peak, cost)


def predicted_cost(
    prediction: dict[str, Any], spec: DesignSpec, layout: RotorLayout, controller: RotorController
) -> float:
    """sum over the controlled channels of (weight x amplitude / scale)^2 at the rejected harmonics,
    from :func:`ltp_control.rotor.design.predict_harmonics` (the H2 weights' normalisation)."""
    scale = np.asarray(controller.meta.get("design", {}).get("scale", []), dtype=float)
    names = list(controller.measurements)
    per_channel: dict[str, float] = {}
    for name, s in zip(names, scale):
        per_channel.setdefault(parse_channel(name).base, s)
    harmonics = list(prediction["harmonics"])
    after = np.asarray(prediction["amplitude_after"], dtype=float)  # (harmonics, channels)
    total = 0.0
    for c, ch in enumerate(prediction["channels"]):
        w = float(spec.output_weights.get(ch, 1.0)) / float(per_channel.get(ch, 1.0))
        for h in spec.rejected_harmonics(layout):
            if int(round(h)) in harmonics:
                total += (w * after[harmonics.index(int(round(h))), c]) ** 2
    return float(total)


def design_scale(controller: RotorController) -> dict[str, float]:
    """The disturbance scale per channel base name a designed controller was weighted with."""
    scale = controller.meta.get("design", {}).get("scale")
    if scale is None or len(scale) != len(controller.measurements):
        raise ValueError("the controller file records no disturbance scale per measurement (meta design.scale)")
    return {parse_channel(n).base: float(v) for n, v in zip(controller.measurements, scale)}


def rescaled_baseline(plant: PeriodicStateSpace, baseline: np.ndarray, scale: Mapping[str, float]) -> np.ndarray:
    """The baseline with each channel's vibration rescaled to an RMS of ``scale[channel]`` (its
    mean and shape kept): what :func:`design_controller` then weights the channels with."""
    out = np.asarray(baseline, dtype=float).copy()
    bases = [parse_channel(n).base for n in plant.output_names]
    for b in set(bases):
        cols = [i for i, x in enumerate(bases) if x == b]
        vib = out[:, cols] - out[:, cols].mean(axis=0)
        rms = float(np.sqrt(np.mean(vib**2)))
        if b in scale and rms > 0:
            out[:, cols] = out[:, cols].mean(axis=0) + vib * (scale[b] / rms)
    return out


def check_record_problem(controller: RotorController, *, min_margin: float, flap_limit_deg: float) -> str | None:
    """Why a controller may not be swapped in (None: it may).

    The controller file must carry a passed :func:`closed_loop_check` record at least as strict as
    the node's own limits.
    """
    rec = controller.meta.get(CHECK_KEY)
    if not isinstance(rec, dict):
        return f"the controller file has no '{CHECK_KEY}' record (an unchecked controller)"
    try:
        passed = rec["passed"] is True
        rho, margin, peak = float(rec["spectral_radius"]), float(rec["min_margin"]), float(rec["flap_peak_deg"])
    except (KeyError, TypeError, ValueError):
        return f"the '{CHECK_KEY}' record is malformed"
    if not passed:
        return f"its closed-loop check failed ({rec.get('reason', 'no reason given')})"
    if not (np.isfinite(rho) and rho <= 1.0 - min_margin and margin >= min_margin):
        return f"its closed-loop spectral radius {rho:.4f} does not meet the margin {min_margin}"
    if not peak <= flap_limit_deg:
        return f"its predicted flap amplitude {peak:.2f} deg exceeds {flap_limit_deg} deg"
    return None


@dataclass
class Redesign:
    """One re-design and its verdict."""

    accepted: bool
    reason: str
    controller: RotorController | None
    check: CheckResult | None
    seconds: float
    revolution: int


@dataclass
class DesignerCounters:
    """Re-designs tried, accepted and refused (reported in /diagnostics)."""

    attempts: int = 0
    accepted: int = 0
    refused: int = 0
    failed: int = 0
    last_reason: str = ""
    history: list[Redesign] = field(default_factory=list, repr=False)


class AdaptiveDesigner:
    """Re-designs a controller on each new model and keeps the last good one.

    Parameters
    ----------
    spec : DesignSpec
        The design (the same as the fixed design's), method ``h2`` (or ``hinf``).
    layout : RotorLayout
    settings : AdaptiveSettings
    reference_scale : mapping, optional
        Disturbance scale per channel base name (``{"FZ": 0.9, ...}`` [N, N m]) kept for good (see
        the module docstring), e.g. :func:`design_scale` of the fixed design's controller;
        default: the first re-design's.
    """

    def __init__(
        self,
        spec: DesignSpec,
        layout: RotorLayout,
        settings: AdaptiveSettings | None = None,
        reference_scale: Mapping[str, float] | None = None,
    ) -> None:
        if spec.method not in ("h2", "hinf"):
            raise ValueError(f"spec: adaptive re-design supports methods h2 and hinf, got {spec.method!r}")
        self.settings = settings or AdaptiveSettings()
        self.spec = replace(spec, actuator_limit_deg=self.settings.flap_limit_deg)
        self.layout = layout
        self.reference = None if reference_scale is None else {k: float(v) for k, v in reference_scale.items()}
        self.counters = DesignerCounters()
        self.controller: RotorController | None = None

    def redesign(
        self,
        plant: PeriodicStateSpace,
        baseline: np.ndarray,
        *,
        running: RotorController | None = None,
        model_error: float = 0.0,
        revolution: int = 0,
        meta: dict | None = None,
        also: Sequence[tuple[str, PeriodicStateSpace, np.ndarray]] = (),
    ) -> Redesign:
        """Design on ``plant``, check, and keep the result if it passes.

        Parameters
        ----------
        plant : PeriodicStateSpace
            Flaps [rad] -> load channels including the spec's outputs.
        baseline : ndarray, shape (N, plant.p)
            Its loads without flap motion [N, N m].
        revolution : int
            Revolution of the model (for the record).
        running : RotorController, optional
            The controller in the loop now (default: the last accepted one). The new one must be
            predicted better on the same model by ``min_improvement`` (a re-design for no gain
            is a swap for no gain); a running controller the model predicts unstable or beyond
            the flap limit is always replaced.
        model_error : float
            The model's relative one-revolution-ahead prediction error (a model that has not
            settled after a change is not designed on).
        meta : dict, optional
            Added to the controller's provenance (e.g. the model's).
        also : sequence of (name, plant, baseline)
            Other models the new controller must also pass the check on (stability margin, flap
            limit, and a predicted cost at most ``also_max_cost_rise`` above the running
            controller's there; the improvement is required on ``plant``): e.g. the recorded
            plants of a prior bank's operating points.

        Returns
        -------
        Redesign
            ``accepted`` with the new controller, or the reason it was refused (the last good
            controller, :attr:`controller`, stays).
        """
        c, st = self.counters, self.settings
        c.attempts += 1
        t0 = time.perf_counter()
        baseline = np.asarray(baseline, dtype=float)
        outcome: Redesign
        if not np.all(np.isfinite(baseline)):
            outcome = Redesign(False, "the model's baseline is not finite", None, None, 0.0, revolution)
        elif not model_error <= st.max_model_error:
            reason = f"the model predicts with {model_error:.3g} relative error (> {st.max_model_error}): not settled"
            outcome = Redesign(False, reason, None, None, 0.0, revolution)
        else:
            design_base = baseline if self.reference is None else rescaled_baseline(plant, baseline, self.reference)
            try:
                res = design_controller(plant, self.spec, self.layout, baseline=design_base)
                if self.reference is None:
                    self.reference = design_scale(res.controller)
                chk = self._check(plant, res.controller, baseline)
            except (ValueError, np.linalg.LinAlgError, ArithmeticError) as exc:  # DesignError, RiccatiError, ...
                c.failed += 1
                outcome = Redesign(False, f"design failed: {exc}", None, None, time.perf_counter() - t0, revolution)
            else:
                seconds = time.perf_counter() - t0
                current = running if running is not None else self.controller
                worse = None
                if chk.passed and current is not None and current.system is not None:
                    old = self._check(plant, current, baseline)
                    if old.passed and not chk.cost < (1.0 - st.min_improvement) * old.cost:
                        worse = (
                            f"predicted cost {chk.cost:.4g} is not {st.min_improvement:.0%} below "
                            f"the running controller's {old.cost:.4g}"
                        )
                if chk.passed and worse is None:
                    for name, other, other_base in also:
                        other_base = np.asarray(other_base, dtype=float)
                        alt = self._check(other, res.controller, other_base)
                        if not alt.passed:
                            worse = f"on the {name}: {alt.reason}"
                            break
                        if current is not None and current.system is not None:
                            ref = self._check(other, current, other_base)
                            if ref.passed and not alt.cost <= (1.0 + st.also_max_cost_rise) * ref.cost:
                                worse = (
                                    f"on the {name}: predicted cost {alt.cost:.4g} is more than "
                                    f"{st.also_max_cost_rise:.0%} above the running controller's {ref.cost:.4g}"
                                )
                                break
                if chk.passed and worse is not None:
                    outcome = Redesign(False, worse, None, chk, seconds, revolution)
                elif chk.passed:
                    record = chk.record(st.min_margin, st.flap_limit_deg, revolution=revolution, seconds=seconds)
                    provenance = {**res.controller.meta.get("provenance", {}), **(meta or {}), "adaptive": True}
                    ctrl = res.controller.with_meta(**{CHECK_KEY: record, "provenance": provenance})
                    outcome = Redesign(True, "", ctrl, chk, seconds, revolution)
                else:
                    outcome = Redesign(False, chk.reason, None, chk, seconds, revolution)
        if outcome.accepted:
            c.accepted += 1
            self.controller = outcome.controller
        else:
            c.refused += 1
            c.last_reason = outcome.reason
        c.history.append(outcome)
        return outcome

    def _check(self, plant: PeriodicStateSpace, controller: RotorController, baseline: np.ndarray) -> CheckResult:
        st = self.settings
        return closed_loop_check(
            plant,
            controller,
            baseline,
            self.spec,
            self.layout,
            min_margin=st.min_margin,
            flap_limit_deg=st.flap_limit_deg,
        )
