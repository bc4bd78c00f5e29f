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
from ltp_ident.online_prior import OnlinePriorBank, load_online_prior, online_prior, online_prior_bank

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


def write_experiment(folder, runs: list[LoadSeries]) -> None:
    """Bags and manifest as rotor-sim's experiment writes them."""
    import yaml
    from rotor_io.bag import write_bag

    for i, run in enumerate(runs):
        write_bag(folder / f"run_{i:03d}", run)
    (folder / "manifest.yaml").write_text(
        yaml.safe_dump(
            {
                "format": "rotor_sim.experiment/1",
                "runs": [{"run": i, "path": f"run_{i:03d}"} for i in range(len(runs))],
            }
        )
    )


def write_online_yaml(tmp_path):
    import yaml

    structure = {k: v for k, v in EXACT.items() if k != "forgetting"}
    cfg = {
        "online": {**structure, "flap_effectiveness": False, "min_excitation_deg": 0.0, "prior_revolutions": 2.0},
        "design": {"method": "h2", "outputs": ["FZ"], "harmonics": ["Nb"]},
    }
    (tmp_path / "online.yaml").write_text(yaml.safe_dump(cfg))
    return tmp_path / "online.yaml"


def test_online_prior_command(prior, tmp_path, capsys):
    from ltp_ident.cli import main

    folder = tmp_path / "ident"
    write_experiment(folder, recorded_runs(truth_rotor(), runs=3, revolutions=20))
    write_online_yaml(tmp_path)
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


def stiffer_rotor() -> TruthRotor:
    """The recorded rotor at another operating point: every flap gain 1.5x."""
    truth = truth_rotor()
    truth.B, truth.D = 1.5 * truth.B, 1.5 * truth.D
    return truth


@pytest.fixture(scope="module")
def bank():
    points = [(0.3, recorded_runs(stiffer_rotor(), 3, 20, seed=10)), (0.2, recorded_runs(truth_rotor(), 3, 20))]
    return online_prior_bank(LAYOUT, SETTINGS, points)


def test_bank_interpolates_between_its_points_and_holds_outside(bank):
    low, high = bank.priors
    assert bank.advance_ratios == (0.2, 0.3)  # sorted
    first = online_prior(LAYOUT, SETTINGS, recorded_runs(stiffer_rotor(), 3, 20, seed=10))
    np.testing.assert_allclose(high.coefficients, first.coefficients, rtol=1e-9)  # built first: its own scale
    np.testing.assert_array_equal(low.scale, high.scale)  # the others take it
    assert bank.at(0.2) is low and bank.at(0.1) is low and bank.at(0.3) is high and bank.at(0.5) is high
    mid = bank.at(0.275)
    np.testing.assert_allclose(mid.information, 0.25 * low.information + 0.75 * high.information)
    np.testing.assert_allclose(mid.moment, 0.25 * low.moment + 0.75 * high.moment)
    assert mid.advance_ratio == 0.275


def test_bank_gives_the_estimator_the_plant_of_its_operating_point(bank, prior):
    """Flown at the bank's second point with 0.01 deg of dither (far too little to learn a plant
    from): the bank's estimate is that point's plant, the single first-point prior's is not."""
    errors = {}
    for name, p in (("bank", bank), ("single", prior)):
        truth = stiffer_rotor()
        est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=3.0), prior=p)
        est.set_advance_ratio(0.3)
        closed_loop(truth, est, 20, np.random.default_rng(2), dither_deg=0.01)
        errors[name] = response_error(est.model, truth)
    assert errors["bank"] < 0.01 and errors["single"] > 0.2, errors


def test_bank_without_an_advance_ratio_is_flagged_and_used_without_prior(bank):
    est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=3.0), prior=bank)
    closed_loop(truth_rotor(), est, 4, np.random.default_rng(2))
    assert est.health.no_operating_point == 4 and "advance ratio" in est.health.last_problem
    assert est.prior_model() is None
    with pytest.raises(ValueError, match="finite"):
        est.set_advance_ratio(float("nan"))


def test_bank_file_round_trip_and_refusals(bank, prior, tmp_path):
    back = load_online_prior(bank.save(tmp_path / "bank.npz"))
    assert isinstance(back, OnlinePriorBank) and back.advance_ratios == bank.advance_ratios
    for a, b in zip(back.priors, bank.priors, strict=True):
        np.testing.assert_array_equal(a.moment, b.moment)
        assert a.revolutions == b.revolutions and a.signature == b.signature
    own_scale = online_prior(LAYOUT, SETTINGS, recorded_runs(stiffer_rotor(), 3, 20), advance_ratio=0.3)
    with pytest.raises(ValueError, match="load scales"):
        OnlinePriorBank((replace(prior, advance_ratio=0.2), own_scale))
    with pytest.raises(ValueError, match="own advance ratio"):
        OnlinePriorBank((prior, own_scale))
    with pytest.raises(ValueError, match="two advance ratios"):
        OnlinePriorBank((own_scale,))


def test_online_prior_command_builds_a_bank_from_points(bank, tmp_path, capsys):
    from ltp_ident.cli import main

    write_experiment(tmp_path / "mu30", recorded_runs(stiffer_rotor(), 3, 20, seed=10))
    write_experiment(tmp_path / "mu20", recorded_runs(truth_rotor(), 3, 20))
    cfg, out = str(write_online_yaml(tmp_path)), str(tmp_path / "bank.npz")
    points = ["--point", "0.3", str(tmp_path / "mu30"), "--point", "0.2", str(tmp_path / "mu20")]
    assert main(["online-prior", *points, "-c", cfg, "-o", out]) == 0
    assert "at 2 advance ratios (0.2, 0.3) from 6 runs" in capsys.readouterr().out
    built = load_online_prior(out)
    assert isinstance(built, OnlinePriorBank)
    for a, b in zip(built.priors, bank.priors, strict=True):
        np.testing.assert_allclose(a.information, b.information, rtol=1e-12)
    assert main(["online-prior", "--point", "fast", str(tmp_path / "mu20"), "-c", cfg, "-o", out]) == 2
    assert "expected an advance ratio first" in capsys.readouterr().err
    assert main(["online-prior", "--point", "0.2", "-c", cfg, "-o", out]) == 2
    assert "no bags named" in capsys.readouterr().err
    assert main(["online-prior", "--point", "0.2", str(tmp_path / "mu20"), "-c", cfg, "-o", out]) == 2
    assert "two advance ratios" in capsys.readouterr().err
    assert main(["online-prior", *points, "--advance-ratio", "0.2", "-c", cfg, "-o", out]) == 2
    assert "--advance-ratio goes with --bags" in capsys.readouterr().err


def test_bank_models_carry_each_points_load_law(bank):
    est = OnlineEstimator(LAYOUT, replace(SETTINGS, prior_revolutions=3.0), prior=bank)
    assert est.bank_models() == []  # nothing accepted yet
    est.set_advance_ratio(0.2)
    closed_loop(truth_rotor(), est, 12, np.random.default_rng(4), dither_deg=0.01)
    points = est.bank_models()
    assert [mu for mu, _ in points] == [0.2, 0.3]
    assert est.model.advance_ratio == 0.2
    assert response_error(points[0][1], truth_rotor()) < 1e-6 and response_error(points[1][1], stiffer_rotor()) < 1e-6
    np.testing.assert_array_equal(points[1][1].baseline(), est.model.baseline())  # today's baseline stays
