"""The loop composed in one process (rotor_pipeline.composed); its equality with the ROS run is
tested in tests/integration/test_online_nodes.py."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.filterwarnings("ignore::ltp_control.periodic_eig.PeriodicQRWarning")
def test_the_online_session_acts_only_through_swaps(tmp_path):
    """With swaps off, re-designs are made but the loop is the fixed one, step for step; with them
    on, the flaps change from the first step of the revolution the swap is due at."""
    from ltp_control.random_systems import random_periodic_system
    from ltp_control.rotor.controller_file import RotorController
    from ltp_control.rotor.runtime import SafetyLimits
    from rotor_core.layout import RotorLayout
    from rotor_core.resources import package_file
    from rotor_pipeline.composed import composed_run
    from rotor_sim.simulation import RotorSimulation

    sim = RotorSimulation()
    sim.trim()
    state = sim.save_state()
    L, N = sim.layout.samples_per_step, sim.layout.steps_per_rev
    hub = [f"{c}@{l}" for l in range(L) for c in ("FZ", "MX", "MY")]
    K = random_periodic_system(N, 4, len(hub), 4, spectral_radius=0.5, seed=3)
    K = K.copy(input_names=hub, output_names=[f"flap.{b}" for b in range(1, 5)], C=K.C * 1e-5, D=K.D * 1e-5)
    initial = RotorController.from_system(K, RotorLayout(4, N, L), meta={"design": {"scale": [1.0, 1.5, 1.5] * L}})
    path = initial.save(tmp_path / "initial.npz")
    config = package_file("ltp_ident", "config/online_hub_h2.yaml")
    limits = SafetyLimits(np.deg2rad(5.0), np.deg2rad(5.0), rearm_steps=24)

    def run(**kw):
        s = RotorSimulation()
        s.restore_state(state)
        return composed_run(s, path, 14, limits=limits, dither_deg=0.1, output_dir=tmp_path / "o", **kw)

    fixed = run()
    kept = run(online_config=config, swaps=False)
    adaptive = run(online_config=config)
    assert fixed.session is None and kept.session is not None and kept.session.events
    np.testing.assert_array_equal(kept.series.flap_angle, fixed.series.flap_angle)
    assert [e.revolution for e in adaptive.session.events if e.swapped] == [10], adaptive.session.events
    differ = np.flatnonzero(np.any(adaptive.series.flap_angle != fixed.series.flap_angle, axis=1))
    # the swapped-in controller's first command is that of a revolution's first step: the one after
    # the revolution following the estimator's 10th (its first revolution fills the lags)
    assert differ.size and differ[0] == 12 * N, differ[:3]
    with pytest.raises(ValueError, match="swap_latency"):
        run(online_config=config, swap_latency=0)
