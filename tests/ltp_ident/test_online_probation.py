"""The online session's measured probation of a swapped-in re-design (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest
from rotor_core.hub import series_hub_loads
from rotor_core.layout import RotorLayout
from rotor_core.resources import package_file

from ltp_ident.online_session import OnlineSession, SessionEvent, read_online_config

LAYOUT = RotorLayout(4, 24, 3)


@pytest.fixture()
def session(tmp_path):
    config = read_online_config(package_file("ltp_ident", "config/online_hub_h2.yaml"))
    return OnlineSession(LAYOUT, config, tmp_path, initial=None, initial_file="initial.npz")


def _pattern(seed: int = 0) -> np.ndarray:
    """One revolution of blade loads (N, L, Nb, 6) with a vibratory hub part."""
    return np.random.default_rng(seed).standard_normal((LAYOUT.steps_per_rev, LAYOUT.samples_per_step, 4, 6))


def _feed(session: OnlineSession, pattern: np.ndarray, gain: float, revolutions: int, offset: int = 0) -> None:
    N = LAYOUT.steps_per_rev
    for r in range(revolutions):
        for k in range(N):
            step = (offset + r) * N + k
            session.update(step, k, gain * pattern[k], np.zeros(4))


def _swap_in(session: OnlineSession, revolution: int) -> SessionEvent:
    event = SessionEvent(revolution, True, "", file=f"adaptive_rev{revolution:04d}.npz")
    session.swapped(event, True, "swapped", None)
    return event


def test_vibration_is_the_rejected_harmonic_of_the_hub_loads(session):
    N, L = LAYOUT.steps_per_rev, LAYOUT.samples_per_step
    psi = 2 * np.pi * np.arange(N * L) / (N * L)
    loads = np.zeros((N * L, 4, 6))
    # 4/rev and 8/rev Fz, the same on every blade: hub FZ 4/rev 2 N and 8/rev 1.2 N
    loads[:, :, 2] = (0.5 * np.cos(4 * psi) + 0.3 * np.sin(8 * psi))[:, None]
    _feed(session, loads.reshape(N, L, 4, 6), 1.0, 1)
    assert session.config.design.harmonics == ("Nb",)
    assert session.vibration == pytest.approx([2.0], rel=1e-12)  # the 8/rev is not what the design rejects


def test_vibration_weights_the_channels_as_the_design(session):
    pattern = _pattern(3)
    _feed(session, pattern, 1.0, 1)
    N, L = LAYOUT.steps_per_rev, LAYOUT.samples_per_step
    hub = series_hub_loads(pattern, np.arange(N), LAYOUT).reshape(N * L, 6)
    amp4 = 2 * np.abs(np.fft.rfft(hub, axis=0)[4]) / (N * L)
    w = {"MX": 0.4, "MY": 0.35}
    assert session.config.design.output_weights == w
    expected = np.sqrt(amp4[2] ** 2 + (w["MX"] * amp4[3]) ** 2 + (w["MY"] * amp4[4]) ** 2)
    assert session.vibration == pytest.approx([expected], rel=1e-12)


def test_a_swap_that_raises_the_measured_vibration_is_swapped_back(session):
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    _swap_in(session, 5)
    assert session.running_file == "adaptive_rev0005.npz"
    settle = session.config.adaptive.probation_settle
    assert settle == 2
    # the swap's own revolution and the settling ones are not judged, then 3 of probation
    _feed(session, pattern, 3.0, 1 + settle + 2, offset=5)
    assert session.revert is None
    _feed(session, pattern, 3.0, 1, offset=5 + 1 + settle + 2)
    assert session.revert is not None
    event, controller = session.revert
    assert (event.kind, event.file, controller) == ("revert", "initial.npz", None)
    assert "back to the initial controller" in event.reason and event in session.events
    # re-designs pause for two periods while the data of the refused controller reach the model
    assert session._hold_until == len(session.vibration) + 2 * session.config.adaptive.every_revolutions


def test_the_switch_transient_is_not_judged(session):
    """A rise only in the swap's revolution and the settling ones after it (the bumpless switch's
    residual transient) keeps the swapped-in controller."""
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    _swap_in(session, 5)
    settle = session.config.adaptive.probation_settle
    _feed(session, pattern, 5.0, 1 + settle, offset=5)
    _feed(session, pattern, 1.0, 4, offset=5 + 1 + settle)
    assert session.revert is None and session._probation is None
    assert session.running_file == "adaptive_rev0005.npz"


@pytest.mark.parametrize("factor, kept", [(1.0, True), (1.2, False)])
def test_a_rise_the_operating_point_was_causing_is_not_held_against_the_swap(session, factor, kept):
    """The vibration rising 5 % per revolution before the swap (a ramp) and on after it: kept,
    although the judged revolutions are 35-45 % above the level before the swap; 20 % above the
    continued rise is not."""
    pattern = _pattern()
    for r in range(12):
        _feed(session, pattern, (1.0 + 0.05 * r) * (factor if r >= 6 else 1.0), 1, offset=r)
        if r == 5:
            _swap_in(session, 6)
    assert session._probation is None
    assert (session.revert is None) == kept
    if not kept:
        assert "expected without the swap" in session.revert[0].reason and "rising" in session.revert[0].reason


def test_a_swap_within_the_allowed_rise_is_kept(session):
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    _swap_in(session, 5)
    _feed(session, pattern, 1.1, 6, offset=5)
    assert session.revert is None and session._probation is None
    assert session.running_file == "adaptive_rev0005.npz"


def test_a_revert_or_fallback_is_not_put_on_probation(session):
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    session.swapped(SessionEvent(5, True, "", file="initial.npz", kind="fallback"), True, "", None)
    _feed(session, pattern, 3.0, 5, offset=5)
    assert session.revert is None


def test_non_finite_revolutions_are_not_measured(session):
    pattern = _pattern()
    _feed(session, pattern, 1.0, 1)
    bad = pattern.copy()
    bad[3, 0, 1, 2] = np.nan
    _feed(session, bad, 1.0, 1, offset=1)
    assert len(session.vibration) == 1


def test_the_revert_goes_to_the_initial_controller_not_an_earlier_redesign(session):
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    _swap_in(session, 5)
    _feed(session, pattern, 1.0, 6, offset=5)  # kept
    _swap_in(session, 11)
    _feed(session, pattern, 3.0, 6, offset=11)  # the swap's, 2 settling and 3 judged revolutions
    assert session.revert is not None and session.revert[0].file == "initial.npz"


def test_without_an_initial_file_the_previous_controller_comes_back(tmp_path):
    config = read_online_config(package_file("ltp_ident", "config/online_hub_h2.yaml"))
    session = OnlineSession(LAYOUT, config, tmp_path)
    pattern = _pattern()
    _feed(session, pattern, 1.0, 5)
    _swap_in(session, 5)  # from open loop: nothing to go back to, no probation
    assert session._probation is None
    _feed(session, pattern, 1.0, 6, offset=5)
    _swap_in(session, 11)
    _feed(session, pattern, 3.0, 6, offset=11)  # the swap's, 2 settling and 3 judged revolutions
    assert session.revert is not None and session.revert[0].file == "adaptive_rev0005.npz"
    assert "back to the previous controller" in session.revert[0].reason


def test_a_reused_load_buffer_is_measured_as_sent(session):
    pattern = _pattern()
    buffer = np.empty_like(pattern[0])
    for k in range(LAYOUT.steps_per_rev):  # one buffer filled anew every step, as a rig publisher does
        buffer[:] = pattern[k]
        session.update(k, k, buffer, np.zeros(4))
    fresh = OnlineSession(session.layout, session.config, session.output_dir)
    _feed(fresh, pattern, 1.0, 1)
    assert session.vibration == pytest.approx(fresh.vibration, rel=1e-12)


def _unsettled_model(session: OnlineSession, revolution: int, advance_ratio: float | None):
    from ltp_ident.online import OnlineModel

    est = session.estimator
    N, p = LAYOUT.steps_per_rev, est.structure.p
    return OnlineModel(
        est.structure,
        np.zeros((N, est.structure.n_phi, p)),
        np.ones(p),
        np.zeros(p),
        np.ones(4),
        np.zeros((N, p)),
        revolution,
        0.1,
        1.0,  # one-revolution-ahead error: far above max_model_error
        advance_ratio,
    )


@pytest.mark.parametrize(
    "advance_ratios, fallback_at",
    [
        ((0.17, 0.20, 0.24, 0.28, 0.28), 4),  # the ramp's unsettled re-designs do not count
        ((None, None, None, None, None), 1),  # without an advance ratio every one counts
    ],
)
def test_fallback_counts_unsettled_redesigns_at_a_steady_operating_point(session, advance_ratios, fallback_at):
    session.running = "a swapped-in re-design"  # not the initial controller
    kinds = []
    for i, mu in enumerate(advance_ratios):
        _, event = session.redesign(_unsettled_model(session, 5 * (i + 1), mu))
        assert "not settled" in event.reason
        kinds.append(event.kind)
    assert session.config.adaptive.fallback_after == 2
    assert kinds.index("fallback") == fallback_at
