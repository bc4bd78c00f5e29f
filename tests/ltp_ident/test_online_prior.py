"""The online estimator's prior from recorded open-loop runs (ltp_ident.online_prior).

Oracles: the known periodic rotor of test_online (an exact symmetric-blade ARX law), a brute-force
solve of the full normal equations for the marginalization, and closed-loop runs with and without
the prior on the same data.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from rotor_io.bag import LoadSeries

from ltp_ident.online import OnlineEstimator, OnlineSettings
from ltp_ident.online_prior import load_online_prior, online_prior

from _online_helpers import EXACT, LAYOUT, TruthRotor, closed_loop, random_flaps, truth_response


def truth_rotor() -> TruthRotor:
    """As many states as loads per blade (p = n = 4): the ARX law is exact and, unlike p > n (a load
    combination then is a flap combination plus a constant), its regressors are independent."""
    return TruthRotor(LAYOUT, n=4, seed=6)


SETTINGS = OnlineSettings(**{**EXACT, "flap_effectiveness": False, "forgetting": 0.9, "min_excitation_deg": 0.0})


def recorded_runs(truth: TruthRotor, runs: int, revolutions: int, seed: int = 0) -> list[LoadSeries]:
    """Open-loop runs with 2 deg white flaps, each starting at step 0 (as an ensemble's bags)."""
    N = LAYOUT.steps_per_rev
    out = []
    for r in range(runs):
        flaps = random_flaps(seed + r)
        truth.x[:] = 0.0
        truth.k = 0
        T = revolutions * N
        u = np.array([flaps(t, None) for t in range(T)])
        y = np.array([truth.step(u[t]) for t in range(T)])
        out.append(LoadSeries(N, np.arange(T), np.arange(T) % N, np.arange(T), y, u))
    return out


def response_error(model, truth: TruthRotor) -> float:
    u = np.random.default_rng(5).standard_normal((36, LAYOUT.num_blades)) * np.radians(1.0)
    ref = truth_response(truth, u)
    return float(np.linalg.norm(model.plant().simulate(u).y - ref) / np.linalg.norm(ref))


@pytest.fixture(scope="module")
def prior():
    return online_prior(LAYOUT, SETTINGS, recorded_runs(truth_rotor(), runs=3, revolutions=20))


def test_prior_is_the_full_solve_with_the_bias_marginalized(prior):
    """information^-1 moment must be the dynamic coefficients of the full (bias + dynamics) solve,
    and for the exact ARX law those are the truth's: the estimator fed the same runs predicts it."""
    N = LAYOUT.steps_per_rev
    est = OnlineEstimator(LAYOUT, replace(SETTINGS, forgetting=1.0))
    for s in recorded_runs(truth_rotor(), runs=3, revolutions=20):
        for t in range(s.step.size):
            est.update(int(s.step[t]), int(s.azimuth_index[t]), s.blade_loads[t], s.flap_angle[t])
    R, S = est.normal_equations()
    full = np.linalg.solve(R, S)  # brute force, no ridge: the bias and the dynamics together
    np.testing.assert_allclose(prior.coefficients, full[N:], rtol=1e-7, atol=1e-9)
    assert prior.revolutions == est.health.revolutions


def test_prior_weight_zero_changes_nothing(prior):
    truth_a, truth_b = truth_rotor(), truth_rotor()
    plain = OnlineEstimator(LAYOUT, SETTINGS)
    unweighted = OnlineEstimator(LAYOUT, SETTINGS, prior=prior)  # prior_revolutions 0
    closed_loop(truth_a, plain, 20, np.random.default_rng(1))
    closed_loop(truth_b, unweighted, 20, np.random.default_rng(1))
    np.testing.assert_array_equal(unweighted.theta, plain.theta)


def test_prior_keeps_what_a_small_dither_cannot_identify(prior):
    """Closed loop, 0.01 deg of dither and unequal load noise: the prior's model stays accurate
    where the data alone give a poor one; the baseline, new here, is learnt from the data."""
    Nb, L = LAYOUT.num_blades, LAYOUT.samples_per_step
    sigma = np.zeros((L, Nb, 6))
    sigma[:, :, 2] = 0.02  # Fz
    sigma[:, :, 4] = 0.002  # My
    errors = {}
    for weight in (0.0, 3.0):
        truth = truth_rotor()
        truth.d = truth.d + 3.0  # another operating point's baseline than the recording's
        est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=weight), prior=prior)
        closed_loop(truth, est, 30, np.random.default_rng(2), sigma=sigma, dither_deg=0.01)
        assert est.model is not None
        errors[weight] = response_error(est.model, truth)
    assert errors[3.0] < 0.02, errors
    assert errors[3.0] < errors[0.0] / 5, errors


def test_a_changed_plant_pulls_the_estimate_away_from_the_prior(prior):
    """Recorded on one rotor, flown on another (every flap gain 1.5x). A revolution informs in
    proportion to the flap excitation squared: 0.3 deg of dither against the recording's 2 deg is
    0.0225 recorded revolutions, 0.2 over the memory of 10. A prior of 0.05 revolutions is outweighed
    (the estimate goes most of the way to the new plant), one of 1 revolution is not."""
    recorded, u = truth_rotor(), np.random.default_rng(5).standard_normal((36, LAYOUT.num_blades)) * np.radians(1.0)
    errors = {}
    for weight in (0.05, 1.0):
        truth = truth_rotor()
        truth.B, truth.D = 1.5 * truth.B, 1.5 * truth.D
        est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=weight), prior=prior)
        closed_loop(truth, est, 40, np.random.default_rng(3), dither_deg=0.3)
        errors[weight] = response_error(est.model, truth)
    new = truth_response(truth, u)
    gap = np.linalg.norm(truth_response(recorded, u) - new) / np.linalg.norm(new)
    assert errors[0.05] < 0.3 * gap, (errors, gap)
    assert errors[1.0] > 2 * errors[0.05], (errors, gap)


def test_prior_file_round_trip_and_mismatch(prior, tmp_path):
    path = prior.save(tmp_path / "prior")
    assert path.suffix == ".npz"
    back = load_online_prior(path)
    np.testing.assert_array_equal(back.information, prior.information)
    assert back.signature == prior.signature and back.revolutions == prior.revolutions
    with pytest.raises(ValueError, match="input_lags"):
        OnlineEstimator(LAYOUT, replace(SETTINGS, input_lags=2), prior=back)
    with pytest.raises(FileNotFoundError, match="no such online prior"):
        load_online_prior(tmp_path / "missing.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not an online prior"):
        load_online_prior(tmp_path / "bad.npz")


def test_runs_without_excitation_are_refused():
    N, Nb = LAYOUT.steps_per_rev, LAYOUT.num_blades
    truth = truth_rotor()
    T = 10 * N
    y = np.array([truth.step(np.zeros(Nb)) for _ in range(T)])
    still = LoadSeries(N, np.arange(T), np.arange(T) % N, np.arange(T), y, np.zeros((T, Nb)))
    with pytest.raises(ValueError, match="unexcited"):
        online_prior(LAYOUT, SETTINGS, [still])
    with pytest.raises(ValueError, match="no complete revolution"):
        online_prior(LAYOUT, SETTINGS, [])


def test_prior_model_is_the_recording_with_todays_baseline(prior):
    """After the bias of a new operating point is learnt, the prior model has the recorded load law
    (the truth's response) and the estimate's baseline."""
    truth = truth_rotor()
    truth.d = truth.d + 3.0
    est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=3.0), prior=prior)
    assert est.prior_model() is None  # nothing accepted yet
    closed_loop(truth, est, 12, np.random.default_rng(4), dither_deg=0.01)
    recorded = est.prior_model()
    assert recorded is not None
    assert response_error(recorded, truth_rotor()) < 1e-6
    np.testing.assert_array_equal(recorded.theta[:, 0], est.model.theta[:, 0])
    np.testing.assert_array_equal(recorded.baseline(), est.model.baseline())
    assert OnlineEstimator(LAYOUT, SETTINGS, prior=prior).prior_model() is None  # unweighted: none


def test_online_prior_command(prior, tmp_path, capsys):
    import yaml
    from rotor_io.bag import write_bag

    from ltp_ident.cli import main

    folder = tmp_path / "ident"
    runs = recorded_runs(truth_rotor(), runs=3, revolutions=20)
    for i, run in enumerate(runs):
        write_bag(folder / f"run_{i:03d}", run)
    (folder / "manifest.yaml").write_text(
        yaml.safe_dump(
            {"format": "rotor_sim.experiment/1", "runs": [{"run": i, "path": f"run_{i:03d}"} for i in range(3)]}
        )
    )
    structure = {k: v for k, v in EXACT.items() if k != "forgetting"}
    cfg = {
        "online": {**structure, "flap_effectiveness": False, "min_excitation_deg": 0.0, "prior_revolutions": 2.0},
        "design": {"method": "h2", "outputs": ["FZ"], "harmonics": ["Nb"]},
    }
    (tmp_path / "online.yaml").write_text(yaml.safe_dump(cfg))
    assert (
        main(["online-prior", "--bags", str(folder), "-c", str(tmp_path / "online.yaml"), "-o", str(tmp_path / "p")])
        == 0
    )
    assert "3 runs, 59 revolutions" in capsys.readouterr().out  # the first one sets the load scale
    built = load_online_prior(tmp_path / "p.npz")
    np.testing.assert_allclose(built.information, prior.information, rtol=1e-12)
    assert main(["online-prior", "--bags", str(tmp_path / "none"), "-o", str(tmp_path / "q.npz")]) == 2
    assert "no such bag directory" in capsys.readouterr().err
    assert not (tmp_path / "q.npz").exists()
