"""Online periodic identification (ltp_ident.online, ltp_ident.blade_arx) against known periodic systems.

The truth is a rotor of identical blades, each a periodic state-space system in its own azimuth
driven by every flap (relative to the blade) with a periodic baseline d added to its loads. With
C_q of full column rank such a rotor has an exact symmetric-blade ARX law with one output and one
input lag, so the estimate must reproduce it: the realization's response to any flap input and the
baseline are compared with the truth simulated directly (an independent loop over blades).
"""

from __future__ import annotations

import numpy as np
import pytest
from rotor_core.channels import BLADE_COMPONENTS
from rotor_core.hub import hub_map
from rotor_core.layout import RotorLayout

from ltp_ident.blade_arx import FLAP_UNIT, ArxStructure, load_dynamics_radius, realize, regressors
from ltp_ident.online import OnlineEstimator, OnlineSettings, azimuth_basis

from _online_helpers import (
    COMPONENTS,
    EXACT,
    LAYOUT,
    TruthRotor,
    closed_loop,
    random_flaps,
    run,
    truth_response,
)


def test_realization_reproduces_the_arx_law():
    """blade_arx.realize against the ARX recursion evaluated directly, with an uneven effectiveness."""
    lay = RotorLayout(num_blades=4, steps_per_rev=8, samples_per_step=3)
    s = ArxStructure(lay, ("Fz", "Mx", "My"), output_lags=2, input_lags=3, lag_samples=2)
    rng = np.random.default_rng(1)
    theta = 0.2 * rng.standard_normal((8, s.n_phi, s.p))
    theta[:, 0] = 0.0  # the realization is the deviation model: no bias
    scale = rng.uniform(0.5, 3.0, s.p)
    g = np.array([1.0, 0.6, 1.2, 0.9])
    P = realize(s, theta, scale, g)
    assert (P.N, P.n, P.m, P.p) == (8, s.order, 4, 4 * s.p)
    T = 40
    u = rng.standard_normal((T, 4)) * FLAP_UNIT
    ys = np.zeros((T, 4, s.p))
    us = u / FLAP_UNIT
    for t in range(T):
        for j in range(4):
            q = (t + j * lay.blade_spacing_steps) % 8
            acc = np.zeros(s.p)
            for i in range(1, 3):
                if t - i >= 0:
                    lagged = ys[t - i, j][s.lag_index]
                    acc += theta[q, 1 + (i - 1) * s.p_lag : 1 + i * s.p_lag].T @ lagged
            col = s.input_slice.start
            for r in range(4):
                for i in range(4):
                    b = (j + r) % 4
                    if t - i >= 0:
                        acc += theta[q, col] * g[b] * us[t - i, b]
                    col += 1
            ys[t, j] = acc
    direct = (ys * scale).reshape(T, -1)[:, s.output_order()]
    np.testing.assert_allclose(P.simulate(u).y, direct, rtol=1e-10, atol=1e-12)
    # the regressor builder agrees with the same law
    t = 10
    ylag = ys[[t - 1, t - 2]][None]
    ulag = us[[t, t - 1, t - 2, t - 3]][None]
    phi = regressors(s, ylag, ulag, g)[0]
    q = (t + np.arange(4) * lay.blade_spacing_steps) % 8
    np.testing.assert_allclose(np.einsum("ji,jip->jp", phi, theta[q]), ys[t], rtol=1e-10, atol=1e-12)


def test_load_dynamics_radius_is_the_realizations():
    lay = RotorLayout(num_blades=4, steps_per_rev=8, samples_per_step=3)
    rng = np.random.default_rng(2)
    for cross in (0, 1):
        s = ArxStructure(lay, ("Fz", "Mx"), output_lags=2, input_lags=2, lag_samples=2, cross_lags=cross)
        theta = 0.4 * rng.standard_normal((8, s.n_phi, s.p))
        P = realize(s, theta, np.ones(s.p), np.ones(4))
        exact = np.max(np.abs(np.linalg.eigvals(P.monodromy())))
        assert load_dynamics_radius(s, theta) == pytest.approx(exact, rel=1e-9)


def test_azimuth_basis():
    F = azimuth_basis(12, 6)
    assert F.shape == (12, 12) and np.linalg.matrix_rank(F) == 12  # complete at H = N / 2
    assert azimuth_basis(12, 2).shape == (12, 5)


@pytest.mark.parametrize("effectiveness", [None, (1.0, 0.7, 1.0)])
def test_open_loop_estimate_is_exact_for_a_known_periodic_rotor(effectiveness):
    truth = TruthRotor(LAYOUT, seed=3, effectiveness=effectiveness)
    est = OnlineEstimator(LAYOUT, OnlineSettings(**EXACT))
    run(truth, est, 100, random_flaps(4))
    m = est.model
    assert m is not None and est.health.accepted >= 90
    # effectiveness up to the common factor the symmetric law absorbs (the alternation between the
    # effectiveness and the law converges geometrically: 0.5 % after 40 revolutions, 1e-6 after 120)
    g_true = truth.g / truth.g.mean()
    np.testing.assert_allclose(m.effectiveness, g_true, rtol=1e-5)
    u = np.random.default_rng(5).standard_normal((36, 3)) * np.radians(1.0)
    P = m.plant()
    ref = truth_response(truth, u)
    err = np.linalg.norm(P.simulate(u).y - ref) / np.linalg.norm(ref)
    assert err < 1e-4
    # baseline: the truth's d at every blade azimuth, in the plant's output order
    N, Nb = LAYOUT.steps_per_rev, LAYOUT.num_blades
    s = m.structure
    d = np.stack([truth.d[(k + np.arange(Nb) * LAYOUT.blade_spacing_steps) % N].reshape(-1) for k in range(N)])
    np.testing.assert_allclose(m.baseline(), d[:, s.output_order()], atol=1e-3)
    assert np.isfinite(est.history[-1]["prediction_error"]) and est.history[-1]["prediction_error"] < 1e-3


@pytest.mark.parametrize("noise, tolerance", [(0.0, 1e-3), (1.0, 0.03)])
def test_closed_loop_with_dither_and_unequal_channel_noise(noise, tolerance):
    """Measurement noise ten times larger on Fz than on My (about 1 % and 0.1 % of the loads).

    Noise on the lagged loads biases an equation-error (ARX) estimate in proportion to its variance
    (measured: 0.45 %, 1.4 %, 4.4 % model error at half, once and twice this noise); noise-free, the
    closed-loop estimate is exact but for the running periodic means the signals are taken from
    (they move with the dither; measured 0.01 %).
    """
    truth = TruthRotor(LAYOUT, seed=6)
    rng = np.random.default_rng(7)
    Nb, L = LAYOUT.num_blades, LAYOUT.samples_per_step
    sigma = np.zeros((L, Nb, 6))
    sigma[:, :, BLADE_COMPONENTS.index("Fz")] = 0.02 * noise
    sigma[:, :, BLADE_COMPONENTS.index("My")] = 0.002 * noise
    settings = OnlineSettings(**{**EXACT, "forgetting": 0.98, "flap_effectiveness": False})
    est = OnlineEstimator(LAYOUT, settings)
    closed_loop(truth, est, 200, rng, sigma=sigma)
    u = np.random.default_rng(8).standard_normal((36, 3)) * np.radians(1.0)
    ref = truth_response(truth, u)
    err = np.linalg.norm(est.model.plant().simulate(u).y - ref) / np.linalg.norm(ref)
    assert err < tolerance, err
    assert est.health.low_excitation == 0 and est.health.diverging == 0


def drifting_closed_loop(differences: int) -> tuple[float, OnlineEstimator]:
    """60 revolutions of closed loop while the baseline drifts 2 % of its RMS per revolution (a
    flight condition changing; the feedback follows it); the model's response error."""
    truth = TruthRotor(LAYOUT, seed=6)
    drift = 0.02 * np.random.default_rng(3).standard_normal(truth.d.shape)
    settings = OnlineSettings(**{**EXACT, "flap_effectiveness": False, "revolution_differences": differences})
    est = OnlineEstimator(LAYOUT, settings)
    closed_loop(truth, est, 60, np.random.default_rng(7), drift=drift, dither_deg=0.05)
    u = np.random.default_rng(8).standard_normal((36, 3)) * np.radians(1.0)
    ref = truth_response(truth, u)
    assert est.model is not None
    return float(np.linalg.norm(est.model.plant().simulate(u).y - ref) / np.linalg.norm(ref)), est


@pytest.mark.parametrize("differences", [1, 2])
def test_revolution_differences_keep_a_drifting_baseline_out_of_the_law(differences):
    """Fitting the signals, the drift is explained by the loads' own lags (a unit-root law): the
    estimates are refused as unstable but one, 6 % off (measured). Differences over revolutions
    cancel the periodic part and, with the fit's own bias, a linear drift: exact."""
    levels, est0 = drifting_closed_loop(0)
    assert levels > 0.03 and est0.health.unstable > 40
    err, est = drifting_closed_loop(differences)
    assert err < 1e-3, err
    assert est.health.unstable == 0 and est.health.accepted >= 50
    assert est.history[-1]["prediction_error"] < 0.03  # the loads' own bias follows the drift (measured 1.4 %)


def test_flap_fault_is_tracked_in_closed_loop():
    """A 30 % effectiveness loss of flap 2 at revolution 30: the model follows within 10 revolutions."""
    truth = TruthRotor(LAYOUT, seed=6)
    est = OnlineEstimator(LAYOUT, OnlineSettings(**EXACT))
    errors = closed_loop(truth, est, 40, np.random.default_rng(7), fault=(30, (1.0, 0.7, 1.0)))
    # the fault shows in the prediction of the last good model (measured 13 % after 1-3 % before) ...
    assert errors[30] > 3 * np.median(errors[25:30])
    assert errors[39] < 0.5 * errors[30]  # ... and is being identified (measured 4 % after 10 revolutions)
    g = est.model.effectiveness
    assert np.argmin(g) == 1 and g[1] / np.delete(g, 1).mean() < 0.9  # true 0.7, biased towards symmetry
    assert est.health.diverging == 0


def test_loss_of_excitation_keeps_the_last_good_model_and_counts_one_burst():
    truth = TruthRotor(LAYOUT, seed=9)
    est = OnlineEstimator(LAYOUT, OnlineSettings(**{**EXACT, "forgetting": 0.9, "min_excitation_deg": 0.1}))
    step = run(truth, est, 20, random_flaps(10, level_deg=1.0))
    bursts = est.health.bursts
    periodic = np.radians(1.0) * np.cos(2 * np.pi * 2 * np.arange(LAYOUT.steps_per_rev) / LAYOUT.steps_per_rev)
    # The excitation is weighted like the data (memory 10 revolutions): it falls below 0.1 deg, where
    # the data in memory stop identifying anything, about 44 revolutions after the dither stops.
    run(truth, est, 60, lambda t, y: np.full(LAYOUT.num_blades, periodic[t % LAYOUT.steps_per_rev]), step0=step)
    h = est.health
    assert h.low_excitation > 10 and h.bursts == bursts + 1
    first = next(r for r in est.history if "excitation" in r["problem"])["revolution"]
    assert 40 <= first - 20 <= 50
    assert est.model.revolution == first - 1  # the last good model is the one before the burst
    assert "excitation" in h.last_problem


def test_bad_data_restarts_the_history_and_keeps_the_estimate():
    truth = TruthRotor(LAYOUT, seed=11)
    est = OnlineEstimator(LAYOUT, OnlineSettings(**EXACT))
    step = run(truth, est, 10, random_flaps(12))
    before = est.model
    bad = truth.step(np.zeros(3))
    bad[0, 1, 2] = np.nan
    est.update(step, 0, bad, np.zeros(3))
    est.update(step + 1, 1, truth.step(np.zeros(3)), np.array([0.0, np.inf, 0.0]))
    assert est.health.rejected_nonfinite_data == 2 and est.health.history_restarts >= 1
    assert est.model is before
    step = run(truth, est, 3, random_flaps(13), step0=step + 2)
    restarts = est.health.history_restarts
    # a gap in the step counter (lost messages) restarts the history too; identification carries on
    for _ in range(5):
        truth.step(np.zeros(3))
    run(truth, est, 10, random_flaps(14), step0=step + 5)
    assert est.health.history_restarts == restarts + 1 and est.model.revolution > before.revolution + 5
    with pytest.raises(ValueError, match="expected blade loads"):
        est.update(step + 500, 0, np.zeros((2, 3, 5)), np.zeros(3))


def test_diverging_estimate_is_refused_and_a_changed_plant_is_not():
    truth = TruthRotor(LAYOUT, seed=14)
    est = OnlineEstimator(LAYOUT, OnlineSettings(**EXACT))
    step = run(truth, est, 15, random_flaps(15))
    truth.C = -2.0 * truth.C  # the plant changes abruptly: the last good model predicts badly, the new one adapts
    step = run(truth, est, 20, random_flaps(16), step0=step)
    after = [r["prediction_error"] for r in est.history[-20:]]
    assert est.health.changes == 1  # detected: the memory restarts, the new plant is learnt in a few revolutions
    assert est.health.diverging == 0 and after[-1] < 0.1 * after[0]  # measured 5 % (15 % without the restart)
    good = est.model
    est.S[:] *= -1e3  # a corrupted recursion: the new estimate blows up
    refused = est.health.diverging + est.health.unstable
    run(truth, est, 1, random_flaps(17), step0=step)
    assert est.health.diverging + est.health.unstable == refused + 1 and est.model is good


def test_settings_are_checked():
    with pytest.raises(ValueError, match="coefficient_harmonics"):
        OnlineEstimator(LAYOUT, OnlineSettings(coefficient_harmonics=7, components=COMPONENTS))
    with pytest.raises(ValueError, match="components"):
        ArxStructure(LAYOUT, ("Fq",), 1, 1)
    with pytest.raises(ValueError, match="lag_samples"):
        ArxStructure(LAYOUT, COMPONENTS, 1, 1, lag_samples=3)


@pytest.fixture(scope="module")
def trimmed():
    """The default simulated rotor, trimmed (the untrimmed one has a lightly damped 0.1/rev thrust
    oscillation of +-10 N), and its periodic state."""
    simulation = pytest.importorskip("rotor_sim.simulation")
    sim = simulation.RotorSimulation()
    sim.trim()
    return sim, sim.save_state()


@pytest.mark.slow
@pytest.mark.parametrize(
    "noise, base_tol, hub_tol, pred_tol",
    [(0.0, 0.3, (0.25, 0.3, 0.15), 0.06), (1.0, 0.4, (0.35, 0.25, 0.25), 0.12)],
    ids=["noise-free", "unequal-noise"],
)
def test_simulator_baseline_and_flap_response_under_periodic_flap_motion(trimmed, noise, base_tol, hub_tol, pred_tol):
    """The trimmed aeroelastic simulator with the flaps moving periodically (as a converged
    controller's do: 3 deg at 4/rev) plus a 0.3 deg dither; with measurement noise of unequal level
    per component (1 %, 0.5 % and 2 % of the vibration of Fz, Mx, My) or none.

    Oracles from the simulator itself: the baseline is the run with the flaps at rest; the flap
    response is the difference of noise-free runs from the same state with and without a random
    1 deg flap input. Measured (30 revolutions, memory 10): noise-free, baseline 24 % of the
    vibration, hub FZ / MX / MY response 17 / 23 / 9 %, one-revolution-ahead hub prediction 3-4 %;
    with the noise, 30 %, 27 / 18 / 18 % and 5-8 %. The own-blade ARX is an equation-error fit:
    noise on the lagged loads biases it (on the earlier simulator, whose flap response was weaker
    against the noise, the same noise cost 69 % on hub FZ).
    """
    sim, start = trimmed
    sim.restore_state(start)
    lay = sim.layout
    N, Nb = lay.steps_per_rev, lay.num_blades
    k0 = start["step_index"] % N
    revs = 30
    T = revs * N
    psi = lay.blade_azimuths(lay.step_azimuth(np.arange(k0, k0 + T)))  # (T, Nb)
    rng = np.random.default_rng(0)
    flaps = np.radians(3.0) * np.cos(4 * psi + 0.5) + np.radians(0.3) * rng.standard_normal((T, Nb))
    moved = sim.run(flaps)
    comps = [BLADE_COMPONENTS.index(c) for c in ("Fz", "Mx", "My")]
    sim.restore_state(start)
    rest = sim.run(np.zeros((4 * N, Nb)))
    vib = np.array([rest["blade_loads"][..., c].std() for c in comps])
    sigma = np.zeros(6)
    sigma[comps] = vib * np.array([0.01, 0.005, 0.02]) * noise
    est = OnlineEstimator(lay, OnlineSettings())
    loads = moved["blade_loads"] + sigma * rng.standard_normal(moved["blade_loads"].shape)
    for t in range(T):
        est.update(t, (k0 + t) % N, loads[t], flaps[t])
    m = est.model
    assert m is not None and est.health.diverging == 0 and est.health.low_excitation == 0
    s = m.structure

    def rows(out):
        return np.stack([s.blade_rows(y).reshape(-1) for y in out["blade_loads"]])[:, s.output_order()]

    order = np.argsort((k0 + np.arange(N)) % N)  # rotor step order of a revolution starting at k0
    truth_base = rows(rest)[-N:][order]
    base_err = np.linalg.norm(m.baseline() - truth_base) / np.linalg.norm(truth_base - truth_base.mean(axis=0))
    u = np.radians(1.0) * np.random.default_rng(1).standard_normal((4 * N, Nb))
    sim.restore_state(start)
    response = rows(sim.run(u)) - rows(rest)
    model = m.plant().simulate(u, k0=k0).y
    T_hub, names = hub_map(list(m.plant().output_names), lay, ("FZ", "MX", "MY"))
    ks = (k0 + np.arange(4 * N)) % N
    hub_model_, hub_truth = (np.einsum("tpq,tq->tp", T_hub[ks], y) for y in (model, response))
    hub_err = [
        np.linalg.norm(hub_model_[:, i : i + 3] - hub_truth[:, i : i + 3]) / np.linalg.norm(hub_truth[:, i : i + 3])
        for i in (0, 3, 6)
    ]
    pred = np.array([r["prediction_error"] for r in est.history[-10:]])
    assert base_err < base_tol, base_err
    assert np.all(np.array(hub_err) < hub_tol), hub_err
    assert np.all(pred < pred_tol), pred
