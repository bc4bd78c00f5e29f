"""Adaptive control over ROS 2, the nodes in their own processes: controller_node's hot swap and
ident_node's online mode in a closed loop with sim_node."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros

NB, N, L = 4, 24, 3
INPUTS = [f"Fz.{b}@{l}" for b in range(1, 5) for l in range(L)]
CHECK = {"passed": True, "spectral_radius": 0.5, "min_margin": 0.05, "flap_peak_deg": 1.0, "flap_limit_deg": 5.0}


def controller_files(tmp_path):
    from ltp_control.random_systems import random_periodic_system
    from ltp_control.rotor.adaptive import CHECK_KEY
    from ltp_control.rotor.controller_file import RotorController
    from rotor_core.layout import RotorLayout

    K = random_periodic_system(N, 5, len(INPUTS), 4, spectral_radius=0.7, seed=0)
    K = K.copy(input_names=INPUTS, output_names=[f"flap.{b}" for b in range(1, 5)], C=K.C * 1e-4, D=K.D * 1e-4)
    ctrl = RotorController.from_system(K, RotorLayout(NB, N, L))
    return (
        K,
        ctrl.save(tmp_path / "K.npz"),  # the node's configured controller
        ctrl.save(tmp_path / "K_unchecked.npz"),
        ctrl.with_meta(**{CHECK_KEY: CHECK}).save(tmp_path / "K_checked.npz"),
    )


def start(package, executable, params):
    from rotor_pipeline.closed_loop import find_executable, ros_arguments

    cmd = [sys.executable, str(find_executable(package, executable))] + ros_arguments(params)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))


def stop(proc) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def trimmed_state_and_weak_controller(tmp_path):
    """A trimmed simulator state file and a weak hub controller to start from, with the design
    weights the re-designs keep (channels sample-major, as the designs')."""
    from ltp_control.random_systems import random_periodic_system
    from ltp_control.rotor.controller_file import RotorController
    from rotor_core.layout import RotorLayout
    from rotor_sim.simulation import RotorSimulation
    from rotor_sim.state_file import save_state_file

    sim = RotorSimulation()
    sim.trim()
    state = save_state_file(tmp_path / "state.npz", sim)
    hub = [f"{c}@{l}" for l in range(L) for c in ("FZ", "MX", "MY")]
    K = random_periodic_system(N, 4, len(hub), 4, spectral_radius=0.5, seed=3)
    K = K.copy(input_names=hub, output_names=[f"flap.{b}" for b in range(1, 5)], C=K.C * 1e-5, D=K.D * 1e-5)
    initial = RotorController.from_system(K, RotorLayout(NB, N, L), meta={"design": {"scale": [1.0, 1.5, 1.5] * L}})
    return state, initial.save(tmp_path / "initial.npz")


def recorded_prior(state, tmp_path, config):
    """The online prior of three 6-revolution open-loop runs with 1 deg random flaps from ``state``."""
    from ltp_ident.online_prior import online_prior
    from ltp_ident.online_session import read_online_config
    from rotor_sim.experiment import series_from_run
    from rotor_sim.simulation import RotorSimulation
    from rotor_sim.state_file import load_state_file

    runs = []
    for seed in range(3):
        sim = RotorSimulation()
        sim.restore_state(load_state_file(state))
        flaps = np.deg2rad(1.0) * np.random.default_rng(seed).standard_normal((6 * N, NB))
        runs.append(series_from_run(sim, sim.run(flaps)))
    return online_prior(sim.layout, read_online_config(config).online, runs).save(tmp_path / "prior.npz")


def test_hot_swap_is_checked_counted_and_bumpless(tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rotor_core.topics import TOPIC_BLADE_LOADS, TOPIC_DIAGNOSTICS, TOPIC_FLAP_COMMAND
    from rotor_io import Phase
    from rotor_io.convert import rclpy_factory
    from rotor_msgs.msg import BladeLoads, FlapCommand
    from rotor_msgs.srv import SwapController

    K, configured, unchecked, checked = controller_files(tmp_path)
    proc = start("ltp_control", "controller_node", {"controller_file": str(configured), "autostart": True})
    rclpy.init()
    node = rclpy.create_node("swap_test_peer")
    try:
        commands, diags = {}, []
        node.create_subscription(FlapCommand, TOPIC_FLAP_COMMAND, lambda m: commands.setdefault(m.phase.step, m), 100)
        node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, diags.append, 10)
        pub = node.create_publisher(BladeLoads, TOPIC_BLADE_LOADS, 10)
        client = node.create_client(SwapController, "/controller_node/swap_controller")
        assert client.wait_for_service(timeout_sec=20.0), stop(proc)
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        f = rclpy_factory()
        Y = np.random.default_rng(1).normal(size=(60, L, NB, 6))

        def send(t):
            pub.publish(f.blade_loads(Phase.of_step(t, N), Y[t], np.zeros(NB), t))
            end = time.monotonic() + 3
            while t + 1 not in commands and time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
            assert t + 1 in commands, f"no command for step {t + 1}"

        def swap(path):
            future = client.call_async(SwapController.Request(controller_file=str(path)))
            rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
            return future.result()

        for t in range(30):
            send(t)
        refused = [swap(unchecked), swap(tmp_path / "missing.npz")]
        assert not any(r.accepted for r in refused)
        assert "unchecked" in refused[0].message and "does not exist" in refused[1].message
        accepted = swap(checked)
        assert accepted is not None and accepted.accepted, stop(proc)
        assert "matched to 0.0 %" in accepted.message, accepted.message
        for t in range(30, 45):
            send(t)
        back = swap(configured)  # the operator's own controller needs no check record
        assert back is not None and back.accepted, back
        for t in range(45, 60):
            send(t)
        got = np.array([np.asarray(commands[t + 1].deflection) for t in range(60)])
        meas = np.stack([Y[t][:, :, 2].T.reshape(-1) for t in range(60)])
        # swapping to the same controller with a matched state changes nothing, step by step
        np.testing.assert_allclose(got, K.simulate(meas).y, rtol=1e-9, atol=1e-14)
        end = time.monotonic() + 3
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        values = {kv.key: kv.value for kv in diags[-1].status[0].values}
        assert (values["swaps_accepted"], values["swaps_refused"]) == ("2", "2")
    finally:
        node.destroy_node()
        rclpy.shutdown()
        out = stop(proc)
    assert out.count("swap refused") == 2 and "swapped in" in out


@pytest.mark.slow
def test_ident_node_online_in_closed_loop_with_sim_node(tmp_path):
    """sim_node (lockstep) + controller_node (dither, hot swap) + ident_node online, 25 revolutions."""
    from rotor_core.resources import package_file
    from rotor_pipeline.closed_loop import run_closed_loop

    state, initial = trimmed_state_and_weak_controller(tmp_path)
    online = tmp_path / "online"
    res = run_closed_loop(
        state_file=state,
        revolutions=25,
        controller_file=initial,
        controller_params={"dither_deg": 0.1, "watchdog_timeout": 5.0},
        companions=[
            (
                "ltp_ident",
                "ident_node",
                {
                    "mode": "online",
                    "online_config": str(package_file("ltp_ident", "config/online_hub_h2.yaml")),
                    "initial_controller": str(initial),
                    "output_dir": str(online),
                    "idle_timeout": 3.0,
                },
            )
        ],
        timeout=600.0,
    )
    history = json.loads((online / "online_history.json").read_text())
    est, des = history["estimator"], history["designer"]
    assert est["revolutions"] >= 23 and est["accepted"] >= 10, est
    assert des["attempts"] >= 1
    errors = [r["prediction_error"] for r in history["revolutions"][-5:]]
    assert all(0 < e < 0.5 for e in errors), errors
    swapped = [e for e in history["redesigns"] if e["swapped"]]
    assert bool(swapped) == ("swapped in" in res.controller_output)
    for e in swapped:
        assert (online / os.path.basename(e["file"])).is_file()
    assert res.series.num_steps == 25 * N


@pytest.mark.filterwarnings("ignore::ltp_control.periodic_eig.PeriodicQRWarning")  # handled; the nodes log it
def test_lockstep_ack_makes_adaptive_runs_repeatable(tmp_path):
    """With sim_node await_ack and ident_node lockstep_ack a swap lands at the same step whatever the
    re-design's wall-clock time: two runs give the same flaps, and both equal the loop composed
    from the cores in one process (re-designs at revolutions 10 and 15, swaps one revolution later).
    The prior is a bank (of one recording at two advance ratios, as the sweep passes its schedule's):
    ident_node must read it at RotorState's advance ratio from the first revolution on."""
    from ltp_control.rotor.runtime import SafetyLimits
    from rotor_pipeline.composed import composed_run
    from rotor_sim.simulation import RotorSimulation
    from rotor_sim.state_file import load_state_file

    from rotor_core.resources import package_file
    from rotor_pipeline.closed_loop import run_closed_loop

    state, initial = trimmed_state_and_weak_controller(tmp_path)
    config = str(package_file("ltp_ident", "config/online_hub_h2.yaml"))
    from dataclasses import replace

    from ltp_ident.online_prior import OnlinePriorBank, load_online_prior

    one = load_online_prior(recorded_prior(state, tmp_path, config))
    points = (replace(one, advance_ratio=0.2), replace(one, advance_ratio=0.4))
    prior = OnlinePriorBank(points).save(tmp_path / "bank.npz")  # ident_node online_prior, as the sweep passes it
    revolutions, dither = 18, 0.1
    runs = []
    for i in range(2):
        online = tmp_path / f"online{i}"
        res = run_closed_loop(
            state_file=state,
            revolutions=revolutions,
            controller_file=initial,
            controller_params={"dither_deg": dither, "watchdog_timeout": 30.0},
            sim_params={"await_ack": True},
            companions=[
                (
                    "ltp_ident",
                    "ident_node",
                    {
                        "mode": "online",
                        "online_config": config,
                        "online_prior": str(prior),
                        "initial_controller": str(initial),
                        "output_dir": str(online),
                        "idle_timeout": 3.0,
                        "lockstep_ack": True,
                        "swap_latency": 1,
                    },
                )
            ],
            timeout=600.0,
        )
        assert "unacknowledged 0" in res.sim_output, res.sim_output[-500:]
        assert res.series.num_steps == revolutions * N
        history = json.loads((online / "online_history.json").read_text())
        assert history["estimator"]["no_operating_point"] == 0, history["estimator"]
        runs.append((res.series.flap_angle, history))
    sim = RotorSimulation()
    sim.restore_state(load_state_file(state))
    limits = SafetyLimits(np.deg2rad(5.0), np.deg2rad(5.0), rearm_steps=24)  # controller_node's defaults
    run = composed_run(
        sim,
        initial,
        revolutions,
        limits=limits,
        dither_deg=dither,
        online_config=config,
        online_prior=prior,
        output_dir=tmp_path / "c",
    )
    composed, session = run.series.flap_angle, run.session
    swapped = [e["revolution"] for e in runs[0][1]["redesigns"] if e["swapped"]]
    assert swapped == [e.revolution for e in session.events if e.swapped], (runs[0][1]["redesigns"], session.events)
    assert swapped, "no re-design was swapped in: the test would not exercise the hold"
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_allclose(runs[0][0], composed, rtol=0, atol=1e-12)


def test_await_ack_without_an_acknowledging_node_steps_on(tmp_path):
    """sim_node await_ack with nobody acknowledging (ident_node not started, or gone): one
    ack_timeout, counted and logged, then the loop runs on the commands alone to the end."""
    from rotor_pipeline.closed_loop import run_closed_loop

    state, initial = trimmed_state_and_weak_controller(tmp_path)
    res = run_closed_loop(
        state_file=state,
        revolutions=3,
        controller_file=initial,
        sim_params={"await_ack": True, "ack_timeout": 0.5, "startup_timeout": 2.0},
        timeout=120.0,
    )
    assert res.series.num_steps == 3 * N
    assert "unacknowledged 1" in res.sim_output, res.sim_output[-800:]
    assert "no longer waiting for acknowledgements" in res.sim_output
