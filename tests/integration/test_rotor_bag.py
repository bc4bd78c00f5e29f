"""rotor-bag over rclpy, each tool in its own process as a user runs it: record <- play, SIGINT, ident_node."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]


def exe(pkg: str, name: str) -> list[str]:
    path = ROOT / "install" / pkg / "lib" / pkg / name
    assert path.is_file(), f"{path} missing: run `make setup`"
    return [sys.executable, str(path)]


def source_bag(path: Path, steps: int = 240, period_ns: int = 1_612_000) -> Path:
    """A closed-loop-like bag: blade and hub loads per step, the flap command of the next, latched state."""
    from rotor_core.topics import TOPIC_FLAP_COMMAND, TOPIC_QOS, TOPIC_TYPES
    from rotor_io import ROTOR_STATE_FIELDS, Phase
    from rotor_io.bag import bag_factory, typestore
    from rotor_io.bagfile import BagWriter, bag_qos

    store = typestore()
    f = bag_factory(store)
    rng = np.random.default_rng(3)
    with BagWriter(path) as w:
        for topic, msgtype in TOPIC_TYPES.items():
            w.add_topic(topic, msgtype, [bag_qos(TOPIC_QOS[topic])], typestore=store)
        state = {k: 1 for k in ROTOR_STATE_FIELDS}
        w.write("/rotor/state", 0, store.serialize_cdr(f.rotor_state(state, 0), TOPIC_TYPES["/rotor/state"]))
        for s in range(steps):
            t = (s + 1) * period_ns
            ph = Phase.of_step(s, 24)
            blade = f.blade_loads(ph, rng.normal(size=(3, 4, 6)), rng.normal(size=4), t)
            w.write("/rotor/blade_loads", t, store.serialize_cdr(blade, TOPIC_TYPES["/rotor/blade_loads"]))
            hub = f.hub_loads(ph, rng.normal(size=(3, 6)), t)
            w.write("/rotor/hub_loads", t, store.serialize_cdr(hub, TOPIC_TYPES["/rotor/hub_loads"]))
            cmd = f.flap_command(ph.advanced(1), rng.normal(size=4), t + 1000)
            w.write(TOPIC_FLAP_COMMAND, t + 1000, store.serialize_cdr(cmd, TOPIC_TYPES[TOPIC_FLAP_COMMAND]))
    return path


def raw_by_topic(bag: Path) -> dict[str, list[bytes]]:
    from rotor_io.bagfile import bag_messages

    out: dict[str, list[bytes]] = {}
    for m in bag_messages(bag):
        out.setdefault(m.topic, []).append(m.data)
    return out


def start_recorder(out: Path, *extra: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [*exe("rotor_io", "rotor-bag"), "record", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ),
    )
    time.sleep(2.0)  # the recorder has started and its graph polling runs
    return proc


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> str:
    proc.send_signal(sig)
    try:
        out = proc.communicate(timeout=30)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return out


def wait_for_graph(topic: str, publishers: int, subscribers: int, timeout: float = 30.0) -> None:
    """Until the ROS graph shows the topic's publishers and subscribers (seen from this process):
    a fast play must not start before the recorder subscribed to what it records."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("graph_probe", context=context)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if node.count_publishers(topic) >= publishers and node.count_subscribers(topic) >= subscribers:
                time.sleep(0.5)  # the recorder's own polling matches it within its period
                return
            time.sleep(0.1)
        raise AssertionError(f"{topic}: no {publishers} publisher(s) and {subscribers} subscriber(s) in {timeout} s")
    finally:
        rclpy.shutdown(context=context)


def play(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*exe("rotor_io", "rotor-bag"), "play", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=dict(os.environ),
    )


def test_fast_play_into_recorder_loses_nothing_and_sigint_closes_the_bag(tmp_path):
    from rotor_io.bag import typestore
    from rotor_io.bagfile import bag_info

    src = source_bag(tmp_path / "src")
    rec = start_recorder(tmp_path / "rec")
    try:
        res = play("--fast", str(src))
    finally:
        time.sleep(0.5)
        log = stop(rec)
    assert res.returncode == 0, res.stderr
    assert rec.returncode == 0, log
    meta = yaml.safe_load((tmp_path / "rec" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    want, got = raw_by_topic(src), raw_by_topic(tmp_path / "rec")
    assert set(got) == set(want)
    for topic in want:  # every message, byte for byte, in order (flap commands included)
        assert got[topic] == want[topic], topic
    store = typestore()
    for t in bag_info(tmp_path / "rec").topics:  # the graph's hashes, checked against rosbags' own
        assert t.type_hash == store.hash_rihs01(t.msgtype)
    # the recorded offered QoS is what the player offered (the source bag's)
    qos = {t.name: t.qos[0] for t in bag_info(tmp_path / "rec").topics}
    assert qos["/rotor/state"].durability.name == "TRANSIENT_LOCAL"
    assert qos["/rotor/blade_loads"].reliability.name == "RELIABLE"


def test_timed_play_keeps_the_recorded_spacing_and_sigterm_closes_too(tmp_path):
    from rotor_io.bagfile import bag_messages

    period = 8_000_000  # 240 steps of 8 ms: 1.92 s of bag time, 0.96 s at rate 2
    src = source_bag(tmp_path / "src", steps=240, period_ns=period)
    rec = start_recorder(tmp_path / "rec", "--topics", "/rotor/blade_loads", "/clock")
    try:
        res = play("--rate", "2", "--clock", "--wait-for", "1", str(src))
    finally:
        time.sleep(0.5)
        log = stop(rec, signal.SIGTERM)
    assert res.returncode == 0 and rec.returncode == 0, res.stderr + log
    recv = np.array([m.timestamp for m in bag_messages(tmp_path / "rec", ["/rotor/blade_loads"])]) * 1e-9
    assert recv.size == 240
    # The player never publishes early: the received span is at least the scaled bag span (minus
    # delivery jitter of the first message); being late is the machine's load, not checked here.
    assert recv[-1] - recv[0] >= 0.95 * 239 * period * 1e-9 / 2
    clock = [m for m in bag_messages(tmp_path / "rec", ["/clock"])]
    assert len(clock) >= 240  # one tick per bag time (commands come 1 us after the loads)


def test_bad_input_is_one_line(tmp_path):
    res = play("--fast", str(tmp_path / "nope"))
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0, res.stderr
    assert "does not exist" in res.stderr
    src = source_bag(tmp_path / "src", steps=5)
    res = play(str(src), "--topics", "/nope")
    assert res.returncode == 2 and "no bag has topic(s) ['/nope']" in res.stderr
    res = play("--fast", "--wait-timeout", "1", str(src))  # nobody subscribes
    assert res.returncode == 1 and "0 of 1 subscriber node(s) matched within 1 s" in res.stderr


@pytest.mark.slow
def test_played_experiment_identified_by_ident_node_equals_offline_cli(tmp_path):
    from ltp_control.model import PeriodicStateSpace

    env = dict(os.environ)
    runs = [tmp_path / "ens" / f"run_{i:03d}" for i in range(3)]
    res = subprocess.run(
        [*exe("rotor_sim", "rotor-sim"), "experiment", "--runs", "3", "--revs", "12", "--workers", "1"]
        + ["--out", str(tmp_path / "ens")],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    outputs = ["Fz.1", "My.1"]
    cfg = {
        "data": {"bags": [str(r) for r in runs], "inputs": ["flap.1"], "outputs": outputs, "baseline": "data"},
        "model": {"order": 8, "horizon": 4, "method": "moesp", "lti": False},
        "output": {"dir": str(tmp_path / "offline"), "name": "model"},
    }
    (tmp_path / "ident.yaml").write_text(yaml.safe_dump(cfg))
    res = subprocess.run(
        [*exe("ltp_ident", "ltp-ident"), "identify", "-c", str(tmp_path / "ident.yaml")],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    # ident_node with its default idle_timeout 0: identification on request, here `ident_node --trigger`
    node = subprocess.Popen(
        [*exe("ltp_ident", "ident_node"), "--ros-args"]
        + ["-p", "inputs:=[flap.1]", "-p", f"outputs:=[{', '.join(outputs)}]", "-p", "order:=8"]
        + ["-p", "horizon:=4", "-p", "method:=moesp", "-p", "remove_mean:=true"]
        + ["-p", f"output_file:={tmp_path / 'online.npz'}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        played = play("--fast", *map(str, runs), timeout=300)
        asked = subprocess.run(
            [*exe("ltp_ident", "ident_node"), "--trigger"], capture_output=True, text=True, timeout=300, env=env
        )
    finally:
        node.send_signal(signal.SIGINT)
        log = node.communicate(timeout=30)[0]
    assert played.returncode == 0, played.stderr
    assert asked.returncode == 0, asked.stderr + log
    assert "from 3 run(s)" in asked.stdout
    online = PeriodicStateSpace.load(tmp_path / "online.npz")
    offline = PeriodicStateSpace.load(tmp_path / "offline" / "model_ltp.npz")

    def markov(sys_, lags):
        out = np.zeros((sys_.N, lags + 1, sys_.p, sys_.m))
        for k in range(sys_.N):
            u = np.zeros((lags + 1, sys_.m))
            u[0, 0] = 1.0
            out[k] = sys_.simulate(u, k0=k).y[:, :, None]
        return out

    h_on, h_off = markov(online, 48), markov(offline, 48)
    err = np.linalg.norm(h_on - h_off) / np.linalg.norm(h_off)
    assert err < 1e-6, err


@pytest.mark.slow
def test_played_closed_loop_bag_drives_a_controller_to_the_recorded_commands(tmp_path):
    import sys as _sys

    from rotor_core.topics import TOPIC_FLAP_COMMAND
    from rotor_io.bag import typestore
    from rotor_io.bagfile import bag_messages
    from rotor_io.convert import flap_deflection

    _sys.path.insert(0, str(Path(__file__).parent))
    from test_lifecycle_runs import small_controller

    env = dict(os.environ)
    ctrl_file = small_controller(tmp_path)
    ctrl_cmd = [*exe("ltp_control", "controller_node"), "--ros-args", "-p", f"controller_file:={ctrl_file}"]
    ctrl_cmd += ["-p", "autostart:=true"]

    def commands(bag):
        store = typestore()
        out = {}
        for m in bag_messages(bag, [TOPIC_FLAP_COMMAND]):
            msg = store.deserialize_cdr(m.data, m.msgtype)
            out.setdefault(int(msg.phase.step), flap_deflection(msg, 4).copy())
        return out

    # the closed loop, recorded as a user would: sim_node in lockstep, controller_node, rotor-bag record
    ctrl = subprocess.Popen(ctrl_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    rec = start_recorder(tmp_path / "loop")
    try:
        sim = subprocess.run(
            [*exe("rotor_sim", "sim_node"), "--ros-args", "-p", "mode:=lockstep", "-p", "revolutions:=3"]
            + ["-p", "trim:=false", "-p", "min_subscribers:=2"],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        time.sleep(0.5)
    finally:
        rec_log = stop(rec)
        ctrl.send_signal(signal.SIGINT)
        ctrl.communicate(timeout=30)
    assert sim.returncode == 0, sim.stderr[-2000:]
    assert rec.returncode == 0, rec_log
    recorded = commands(tmp_path / "loop")
    # the recorded loads played into a fresh controller; its commands recorded
    ctrl = subprocess.Popen(ctrl_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    rec = start_recorder(tmp_path / "replay", "--topics", TOPIC_FLAP_COMMAND)
    try:
        wait_for_graph(TOPIC_FLAP_COMMAND, publishers=1, subscribers=1)  # the controller and the recorder
        res = play(
            "--fast", str(tmp_path / "loop"), "--topics", "/rotor/blade_loads", "/rotor/hub_loads", "/rotor/state"
        )
        time.sleep(0.5)
    finally:
        rec_log = stop(rec)
        ctrl.send_signal(signal.SIGINT)
        ctrl.communicate(timeout=30)
    assert res.returncode == 0, res.stderr
    replayed = commands(tmp_path / "replay")
    steps = range(1, 3 * 24 + 1)  # the commands computed from the 72 recorded steps' loads
    assert all(s in recorded and s in replayed for s in steps), (sorted(recorded)[:5], sorted(replayed)[:5])
    assert any(np.any(recorded[s]) for s in steps)
    for s in steps:
        np.testing.assert_array_equal(replayed[s], recorded[s], err_msg=f"step {s}")
