"""Adaptive control cores: re-design with the closed-loop check, adaptive HHC, bumpless switching."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ltp_control.hhc import HHCController
from ltp_control.model import PeriodicStateSpace
from ltp_control.random_systems import random_periodic_system
from ltp_control.rotor.adaptive import (
    CHECK_KEY,
    AdaptiveDesigner,
    AdaptiveSettings,
    check_record_problem,
    closed_loop_check,
)
from ltp_control.rotor.adaptive_hhc import META_KEY, AdaptiveHHCSettings, TMatrixAdaptation
from ltp_control.rotor.design import DesignSpec, design_controller, sample_major, select_outputs
from ltp_control.rotor.hot_swap import matched_state, swap
from ltp_control.rotor.runtime import ControllerRuntime, SafetyLimits
from rotor_core.harmonics import harmonic_coefficients
from rotor_core.layout import RotorLayout

N, L = 12, 2
LAYOUT = RotorLayout(4, N, L)
HUB = [f"{c}@{l}" for c in ("FZ", "MX") for l in range(L)]
SPEC = DesignSpec(method="h2", outputs=("FZ", "MX"), harmonics=("Nb",), actuator_penalty=0.5, actuator_limit_deg=5.0)


def hub_plant(seed: int = 0, gain: float = 1.0) -> PeriodicStateSpace:
    P = random_periodic_system(N, 6, 4, len(HUB), spectral_radius=0.6, seed=seed)
    return P.copy(
        B=gain * P.B,
        D=gain * P.D,
        input_names=LAYOUT.flap_channels(),
        output_names=HUB,
        input_units=["rad"] * 4,
        output_units=["N", "N", "N m", "N m"],
    )


def baseline(seed: int = 1) -> np.ndarray:
    psi = 2 * np.pi * np.arange(N) / N
    rng = np.random.default_rng(seed)
    return np.stack([3.0 * np.cos(4 * psi + rng.uniform(0, 6)) + rng.normal() for _ in HUB], axis=1)


def explicit_loop_radius(P: PeriodicStateSpace, K: PeriodicStateSpace) -> float:
    """Spectral radius of plant + one-step command delay + controller, stepped by hand."""
    n, m, nk = P.n, P.m, K.n
    M = np.eye(n + m + nk)
    for k in range(N):
        # state [x_p; u_k (delayed command); x_K]; y_k = C x_p + D u_k; v_k = C_K x_K + D_K y_k = u_{k+1}
        Cy = np.hstack([P.C[k], P.D[k], np.zeros((P.p, nk))])
        step = np.zeros_like(M)
        step[:n, :n], step[:n, n : n + m] = P.A[k], P.B[k]
        step[n : n + m] = np.hstack([np.zeros((m, n + m)), K.C[k % K.N]]) + K.D[k % K.N] @ Cy
        step[n + m :] = np.hstack([np.zeros((nk, n + m)), K.A[k % K.N]]) + K.B[k % K.N] @ Cy
        M = step @ M
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_closed_loop_check_against_a_loop_stepped_by_hand():
    P, base = hub_plant(), baseline()
    res = design_controller(P, SPEC, LAYOUT, baseline=base)
    chk = closed_loop_check(P, res.controller, base, SPEC, LAYOUT, min_margin=0.01, flap_limit_deg=5.0)
    Psm, _ = sample_major(select_outputs(P, SPEC.outputs, LAYOUT), L)
    assert chk.spectral_radius == pytest.approx(explicit_loop_radius(Psm, res.controller.system), rel=1e-8)
    assert chk.passed and chk.spectral_radius < 0.99 and 0 < chk.flap_peak_deg < 5.0
    tight = closed_loop_check(P, res.controller, base, SPEC, LAYOUT, min_margin=0.01, flap_limit_deg=1e-3)
    assert not tight.passed and "flap amplitude" in tight.reason
    # a controller designed for a plant with flaps ten times weaker destabilizes this one
    weak = design_controller(hub_plant(gain=0.1), SPEC, LAYOUT, baseline=base).controller
    bad = closed_loop_check(P, weak, base, SPEC, LAYOUT, min_margin=0.01, flap_limit_deg=50.0)
    assert bad.spectral_radius == pytest.approx(explicit_loop_radius(Psm, weak.system), rel=1e-8)
    assert bad.passed == (bad.spectral_radius <= 0.99)


def test_designer_accepts_checked_designs_and_keeps_the_last_good_one():
    des = AdaptiveDesigner(SPEC, LAYOUT, AdaptiveSettings(every_revolutions=3, min_margin=0.01, flap_limit_deg=5.0))
    first = des.redesign(hub_plant(), baseline(), revolution=3)
    assert first.accepted and des.controller is first.controller
    rec = first.controller.meta[CHECK_KEY]
    assert rec["passed"] and rec["revolution"] == 3
    assert check_record_problem(first.controller, min_margin=0.01, flap_limit_deg=5.0) is None
    assert "margin" in check_record_problem(first.controller, min_margin=0.5, flap_limit_deg=5.0)
    # a non-finite baseline (a model cannot be: PeriodicStateSpace refuses NaN), a design the check
    # refuses: counted, the last good controller stays
    assert not des.redesign(hub_plant(), np.full((N, len(HUB)), np.nan)).accepted
    strict = AdaptiveDesigner(SPEC, LAYOUT, AdaptiveSettings(min_margin=0.9))  # the plant's own radius is 0.6
    refused = strict.redesign(hub_plant(), baseline())
    assert not refused.accepted and "spectral radius" in refused.reason and strict.controller is None
    second = des.redesign(hub_plant(seed=5), baseline(), revolution=6)
    assert second.accepted and des.controller is second.controller
    assert (des.counters.attempts, des.counters.accepted, des.counters.refused) == (3, 2, 1)
    # the design's weights stay those of the reference baseline (the first design's)
    assert second.controller.meta["design"]["scale"] == first.controller.meta["design"]["scale"]


def test_a_design_must_also_pass_on_the_other_models():
    """The re-design on one model, checked also on another (the recorded plant): refused when it
    destabilizes that one (flaps thirty times stronger), with the model's name and the reason."""
    settings = AdaptiveSettings(min_margin=0.01, flap_limit_deg=50.0)
    weak, strong, base = hub_plant(), hub_plant(gain=30.0), baseline()
    K = design_controller(weak, SPEC, LAYOUT, baseline=base).controller
    other = closed_loop_check(strong, K, base, SPEC, LAYOUT, min_margin=0.01, flap_limit_deg=50.0)
    assert not other.passed and "spectral radius" in other.reason  # the premise
    des = AdaptiveDesigner(SPEC, LAYOUT, settings)
    out = des.redesign(weak, base, also=[("recorded plant", strong, base)])
    assert not out.accepted and out.reason.startswith("on the recorded plant: closed-loop spectral radius")
    assert des.controller is None and des.counters.refused == 1
    assert AdaptiveDesigner(SPEC, LAYOUT, settings).redesign(weak, base, also=[("itself", weak, base)]).accepted


class OtherCosts(AdaptiveDesigner):
    """The check on one other model returns set costs for the running and the new controller (the
    comparison policy under test; the check itself is tested above)."""

    def __init__(self, *args, other, running, costs, **kwargs):
        super().__init__(*args, **kwargs)
        self.other, self.running_controller, self.costs = other, running, costs

    def _check(self, plant, controller, baseline):
        real = super()._check(plant, controller, baseline)
        if plant is not self.other:
            return real
        cost = self.costs["running" if controller is self.running_controller else "new"]
        return dataclasses.replace(real, passed=True, reason="", cost=cost)


@pytest.mark.parametrize("new_cost, accepted", [(1.05, True), (1.2, False)])
def test_a_design_must_not_give_up_the_other_models(new_cost, accepted):
    """Predicted 20 % costlier than the running controller on another model (the recorded plant of
    another operating point): refused, with ``also_max_cost_rise`` 10 %; 5 % costlier: accepted."""
    here, there, base = hub_plant(), hub_plant(seed=1), baseline()
    running = design_controller(hub_plant(gain=3.0), SPEC, LAYOUT, baseline=base).controller
    settings = AdaptiveSettings(min_margin=0.01, flap_limit_deg=50.0, min_improvement=0.0, also_max_cost_rise=0.1)
    costs = {"running": 1.0, "new": new_cost}
    des = OtherCosts(SPEC, LAYOUT, settings, other=there, running=running, costs=costs)
    out = des.redesign(here, base, running=running, also=[("other point", there, base)])
    assert out.accepted is accepted
    if not accepted:
        assert out.reason == "on the other point: predicted cost 1.2 is more than 10% above the running controller's 1"


def test_check_record_is_required():
    K = design_controller(hub_plant(), SPEC, LAYOUT, baseline=baseline()).controller
    assert "unchecked" in check_record_problem(K, min_margin=0.01, flap_limit_deg=5.0)
    failed = K.with_meta(
        **{CHECK_KEY: {"passed": False, "spectral_radius": 1.2, "min_margin": 0.01, "flap_peak_deg": 1}}
    )
    assert "failed" in check_record_problem(failed, min_margin=0.01, flap_limit_deg=5.0)
    broken = K.with_meta(**{CHECK_KEY: {"passed": True}})
    assert "malformed" in check_record_problem(broken, min_margin=0.01, flap_limit_deg=5.0)


def run(rt, y_of, steps, step0=0, k0=0):
    out = []
    for t in range(steps):
        out.append(rt.update(step0 + t, (k0 + t) % N, y_of(step0 + t)).copy())
    return np.array(out)


def test_swap_to_the_same_controller_is_exact_and_to_a_neighbour_nearly_bumpless():
    P, base = hub_plant(), baseline()
    ctrl = design_controller(P, SPEC, LAYOUT, baseline=base).controller
    rng = np.random.default_rng(3)
    Y = rng.standard_normal((10 * N, len(HUB)))
    y_of = lambda t: Y[t]  # noqa: E731
    ref = ControllerRuntime(ctrl, SafetyLimits(1e9, 1e9))
    ref.activate()
    expected = run(ref, y_of, 10 * N)
    rt = ControllerRuntime(ctrl, SafetyLimits(1e9, 1e9))
    rt.activate()
    before = run(rt, y_of, 5 * N + 7)
    mismatch = swap(rt, ctrl, next_azimuth=(5 * N + 7) % N)
    after = run(rt, y_of, 5 * N - 7, step0=5 * N + 7, k0=(5 * N + 7) % N)
    assert mismatch < 1e-10
    np.testing.assert_allclose(np.vstack([before, after]), expected, rtol=1e-9, atol=1e-12)
    # a re-design on a slightly different model: matched state versus a zero state
    other = design_controller(hub_plant(seed=0, gain=1.1), SPEC, LAYOUT, baseline=base).controller
    jumps = {}
    for label, bumpless in (("matched", True), ("zero", False)):
        rt = ControllerRuntime(ctrl, SafetyLimits(1e9, 1e9))
        rt.activate()
        run(rt, y_of, 5 * N + 7)
        k = (5 * N + 7) % N
        if bumpless:
            mismatch = swap(rt, other, next_azimuth=k)
        else:
            rt.set_controller(other)
        jumps[label] = np.linalg.norm(run(rt, y_of, N, step0=5 * N + 7, k0=k) - expected[5 * N + 7 : 6 * N + 7])
    assert mismatch < 0.3 and jumps["matched"] < 0.5 * jumps["zero"], (mismatch, jumps)


def test_swap_matches_the_free_response_over_the_given_revolutions():
    P, base = hub_plant(), baseline()
    ctrl = design_controller(P, SPEC, LAYOUT, baseline=base).controller
    other = design_controller(hub_plant(seed=0, gain=1.1), SPEC, LAYOUT, baseline=base).controller
    Y = np.random.default_rng(3).standard_normal((3 * N, len(HUB)))
    for revolutions in (1, 4):
        rt = ControllerRuntime(ctrl, SafetyLimits(1e9, 1e9))
        rt.activate()
        run(rt, lambda t: Y[t], 2 * N + 5)
        x_old = rt.law.state
        expected = matched_state(ctrl.system, x_old, other.system, 5, revolutions * N)
        assert swap(rt, other, next_azimuth=5, match_revolutions=revolutions) == pytest.approx(expected[1], rel=1e-12)
        np.testing.assert_allclose(rt.law.state, expected[0], rtol=1e-12, atol=1e-14)


def test_matched_state_between_different_orders():
    A = random_periodic_system(N, 5, 3, 4, seed=1, spectral_radius=0.7)
    x = np.random.default_rng(2).standard_normal(5)
    bigger = A.copy(
        A=np.concatenate([np.concatenate([A.A, np.zeros((N, 5, 2))], 2), np.zeros((N, 2, 7))], 1),
        B=np.concatenate([A.B, np.zeros((N, 2, 3))], 1),
        C=np.concatenate([A.C, np.ones((N, 4, 2))], 2),
    )
    xb, mismatch = matched_state(A, x, bigger, k=3, steps=N)
    assert mismatch < 1e-10
    np.testing.assert_allclose(
        bigger.simulate(np.zeros((N, 3)), x0=xb, k0=3).y, A.simulate(np.zeros((N, 3)), x0=x, k0=3).y, atol=1e-10
    )


def test_t_matrix_estimate_recovers_a_known_t_matrix():
    rng = np.random.default_rng(4)
    T, z0 = rng.standard_normal((6, 5)), rng.standard_normal(6)
    est = TMatrixAdaptation(
        np.zeros((6, 5)), AdaptiveHHCSettings(forgetting=1.0, excitation_deg=1.0, prior_weight=1e-6)
    )
    for _ in range(60):
        u = np.radians(1.0) * rng.standard_normal(5)
        assert est.update(u, T @ u + z0 + 1e-9 * rng.standard_normal(6))
    np.testing.assert_allclose(est.T, T, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(est.z0, z0, rtol=1e-6, atol=1e-6)
    # bad pairs are refused; a constant command stops forgetting at the covariance bound
    assert not est.update(np.full(5, np.nan), z0) and est.counters.rejected_nonfinite == 1
    lossy = TMatrixAdaptation(T, AdaptiveHHCSettings(forgetting=0.5, max_covariance=1e6))
    for _ in range(100):
        lossy.update(np.zeros(5), z0)
    assert lossy.counters.covariance_bounded > 0 and np.trace(lossy.P) < 2e6
    np.testing.assert_allclose(lossy.T, T)  # no information about T, none lost


def quasi_static_hhc(adaptive: bool, revolutions: int = 60):
    """HHC on a memoryless periodic plant (as test_runtime), designed on a wrong gain."""
    psi = 2 * np.pi * (np.arange(N)[:, None] + (np.arange(L)[None, :] + 1) / L) / N
    D = (300 + 80 * np.cos(psi)).reshape(N, L, 1)
    P = PeriodicStateSpace.static_gain(D, input_names=["flap.1"], output_names=[f"Fz.1@{l}" for l in range(L)])
    base = 50 + 30 * np.cos(psi + 0.4)
    spec = DesignSpec(
        method="hhc",
        outputs=("Fz.1",),
        harmonics=(1.0,),
        hhc_input_harmonics=(0, 1, 2),
        hhc_relaxation=0.5,
        actuator_penalty=1e-3,
        actuator_limit_deg=10.0,
    )
    # designed on a plant whose flap acts with the opposite phase at 1/rev: plain HHC cannot converge
    wrong = P.copy(D=(300 - 80 * np.cos(psi) - 250).reshape(N, L, 1))
    K = design_controller(wrong, spec, RotorLayout(1, N, L), baseline=base).controller
    if adaptive:
        K = K.with_meta(**{META_KEY: dataclasses.asdict(AdaptiveHHCSettings(excitation_deg=0.1, prior_weight=0.1))})
    rt = ControllerRuntime(K, SafetyLimits(np.deg2rad(10), np.deg2rad(2)))
    rt.activate()
    u, ys = np.zeros(1), []
    for t in range(revolutions * N):
        k = t % N
        ys.append(D[k] @ u + base[k])
        u = rt.update(t, k, ys[-1]).copy()
    ys = np.array(ys)
    return rt, [
        abs(harmonic_coefficients(ys[r * N : (r + 1) * N].reshape(-1), N * L, [1])[0]) for r in range(revolutions)
    ]


def test_adaptive_hhc_converges_where_the_fixed_t_matrix_is_wrong():
    _, fixed = quasi_static_hhc(adaptive=False)
    rt, adaptive = quasi_static_hhc(adaptive=True)
    assert adaptive[0] == pytest.approx(30, rel=1e-6)
    assert min(fixed[-10:]) > 0.5 * fixed[0]  # the wrong T-matrix never gets there
    assert max(adaptive[-10:]) < 0.1 * adaptive[0], adaptive[-10:]
    assert rt.law.adaptation.counters.updates >= 20 and rt.law.adaptation.counters.rejected_nonfinite == 0


def drifting_baseline_loop(model: str, updates: int = 80):
    """An HHC loop z = T u + z0_k whose baseline drifts at every update (a flight-condition ramp),
    started from half the true T-matrix; the T-matrix error of the estimate and the last loads."""
    rng = np.random.default_rng(7)
    T = rng.standard_normal((6, 6)) + 3 * np.eye(6)
    z0, drift = rng.standard_normal(6), 0.05 * rng.standard_normal(6)
    settings = AdaptiveHHCSettings(forgetting=0.9, excitation_deg=0.5, prior_weight=1.0, model=model)
    est = TMatrixAdaptation(0.5 * T, settings)
    hhc = HHCController(0.5 * T, R=1e-6 * np.eye(6), relaxation=0.5)
    applied, z = np.zeros(6), None
    for k in range(updates):
        z = T @ applied + z0 + k * drift
        hhc = est.revise(hhc, applied, z)
        applied = hhc.update(z) + est.perturbation()
    return np.linalg.norm(est.T - T) / np.linalg.norm(T), np.linalg.norm(z) / np.linalg.norm(z0 + updates * drift)


def test_local_t_matrix_model_is_not_biased_by_a_drifting_baseline():
    local_error, local_z = drifting_baseline_loop("local")
    global_error, _ = drifting_baseline_loop("global")
    assert local_error < 1e-3, local_error  # measured 5.5e-6 (noise-free pairs)
    assert global_error > 1.0, global_error  # measured 4.4: the baseline's drift taken for T
    # the loop follows the ramp with the constant lag of an integrating update (drift / relaxation)
    assert local_z < 0.1, local_z
    with pytest.raises(ValueError, match="expected one of"):
        TMatrixAdaptation.from_meta({"model": "incremental"}, T0=np.eye(2))
