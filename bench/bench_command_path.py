"""Command path latency: loads published -> flap command received, against a bare rclpy ping-pong.

The driver (this process) publishes one ``BladeLoads`` per step, paced at the real-time step
period (1/N of a revolution at the nominal speed; the next step waits for the previous command),
and timestamps the ``FlapCommand`` for the next step when it arrives. Peers, each in its own
process, in the same run:

- ``bare``: a minimal rclpy node that answers every BladeLoads with a preallocated FlapCommand
  (the floor: rclpy + DDS between two processes, same messages, same QoS);
- ``controller``: ``controller_node`` (the real executable, autostart) with a periodic
  state-space controller of order 48 on 24 measurements (Fz, My of 4 blades x 3 samples);
- each with the ``single`` (rclpy SingleThreadedExecutor) or ``events`` executor
  (rclpy.experimental.EventsExecutor, spun with ``spin_once`` so that Ctrl-C and SIGTERM work);
- ``rig``: the rig path, DAQ block -> rig_bridge -> BladeLoads -> controller -> FlapCommand ->
  rig_bridge -> actuator output, with the bridge and the controller in two processes, and
  ``rig-composed``: both nodes in one process and one executor (``rotor-rig-loop``).

Reported per variant: p50, p99, p99.9, max over the measured steps, missed deadlines (a command
later than one step period), and the ratio of p99 to the bare ping-pong's with the same
executor. Usage: ``python bench/bench_command_path.py [--steps 20000] [--only ...] [--write]``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
N, L, NB = 24, 3, 4
OMEGA = 162.8
PERIOD = 2 * math.pi / (OMEGA * N)  # 1.61 ms


def make_executor(kind: str):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def spin_forever(executor) -> None:
    """spin() of the EventsExecutor ignores SIGINT and SIGTERM; spin_once in a loop does not."""
    import rclpy

    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def run_echo(kind: str) -> int:
    """The bare ping-pong peer."""
    import rclpy
    from rotor_core.topics import TOPIC_BLADE_LOADS, TOPIC_FLAP_COMMAND
    from rotor_io.ros_node import qos_profile
    from rotor_msgs.msg import BladeLoads, FlapCommand

    rclpy.init()
    node = rclpy.create_node("bare_echo")
    out = FlapCommand()
    out.deflection = [0.0] * NB
    pub = node.create_publisher(FlapCommand, TOPIC_FLAP_COMMAND, qos_profile(TOPIC_FLAP_COMMAND))

    def answer(msg) -> None:
        out.phase.step = msg.phase.step + 1
        pub.publish(out)

    node.create_subscription(BladeLoads, TOPIC_BLADE_LOADS, answer, qos_profile(TOPIC_BLADE_LOADS))
    ex = make_executor(kind)
    ex.add_node(node)
    try:
        spin_forever(ex)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    return 0


def controller_file(tmp: Path) -> Path:
    sys.path[:0] = [str(ROOT / "src" / p) for p in ("ltp_control", "rotor_core", "rotor_io")]
    from ltp_control.random_systems import random_periodic_system
    from ltp_control.rotor.controller_file import RotorController
    from rotor_core.layout import RotorLayout

    layout = RotorLayout(NB, N, L)
    K = random_periodic_system(N, 48, 24, NB, spectral_radius=0.95, seed=0)
    K = K.copy(input_names=layout.expand(["Fz.*", "My.*"]), output_names=layout.flap_channels())
    return RotorController.from_system(K.copy(C=K.C * 1e-4, D=K.D * 1e-4), layout).save(tmp / "K48.npz")


def exe(pkg: str, name: str) -> list[str]:
    return [sys.executable, str(ROOT / "install" / pkg / "lib" / pkg / name)]


class Driver:
    """Publishes loads, paced, and times the commands (this process)."""

    def __init__(self, executor_kind: str) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rotor_core.topics import TOPIC_BLADE_LOADS, TOPIC_DIAGNOSTICS, TOPIC_FLAP_COMMAND
        from rotor_io import Phase
        from rotor_io.convert import rclpy_factory
        from rotor_io.ros_node import qos_profile
        from rotor_msgs.msg import BladeLoads, FlapCommand

        rclpy.init()
        self.node = rclpy.create_node("command_path_driver")
        f = rclpy_factory()
        rng = np.random.default_rng(1)
        self.msg = f.blade_loads(Phase.of_step(0, N), rng.normal(size=(L, NB, 6)), np.zeros(NB), 0)
        self.pub = self.node.create_publisher(BladeLoads, TOPIC_BLADE_LOADS, qos_profile(TOPIC_BLADE_LOADS))
        self.node.create_subscription(
            FlapCommand, TOPIC_FLAP_COMMAND, self._on_command, qos_profile(TOPIC_FLAP_COMMAND)
        )
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, TOPIC_DIAGNOSTICS, self._on_diagnostics, 10)
        self.ex = make_executor(executor_kind)
        self.ex.add_node(self.node)
        self.sent = 0.0
        self.got = -1

    def _on_diagnostics(self, msg) -> None:
        for st in msg.status:
            if st.name.startswith("ltp_control"):
                self.diagnostics = {kv.key: kv.value for kv in st.values}

    def _on_command(self, msg) -> None:
        self.got = int(msg.phase.step) - 1
        self.received = time.perf_counter()

    def wait_matched(self, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while self.pub.get_subscription_count() == 0 and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle:
            self.ex.spin_once(timeout_sec=0.05)

    def prepare(self, step: int) -> None:
        m = self.msg
        m.phase.step, m.phase.azimuth_index = step, step % N
        m.phase.revolution = step // N

    def run(self, steps: int, warmup: int) -> np.ndarray:
        lat = np.full(steps, np.nan)
        next_t = time.perf_counter()
        for s in range(-warmup, steps):
            step = s + warmup
            while time.perf_counter() < next_t:
                pass  # pacing (the driver's own wakeup must not be in the figure)
            self.prepare(step)
            self.sent = time.perf_counter()
            self.pub.publish(self.msg)
            deadline = self.sent + 0.1
            while self.got < step and time.perf_counter() < deadline:
                self.ex.spin_once(timeout_sec=0.01)
            if s >= 0 and self.got >= step:
                lat[s] = self.received - self.sent
            next_t = max(next_t + PERIOD, time.perf_counter())
        return lat

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.shutdown()


class RigDriver(Driver):
    """Publishes DAQ blocks of one step each (packaged rig_bridge.yaml channels, encoder azimuth) and
    times the actuator output of the command for the next step."""

    def __init__(self, executor_kind: str) -> None:
        super().__init__(executor_kind)
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rotor_msgs.msg import DaqSamples

        sys.path[:0] = [str(ROOT / "src" / "rotor_rig")]
        from rotor_rig.config import read_config

        cfg = read_config()
        names = sorted(cfg.calibration.tares)
        per_step = 10 * L
        self.blocks = []
        self.spacing = 2 * math.pi / (N * per_step)
        self.template = (names, per_step)
        self.daq = self.node.create_publisher(
            DaqSamples, "/rig/daq_samples", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        )
        latched = QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.node.create_subscription(DaqSamples, "/rig/actuator_command", self._on_output, latched)
        self.msg = DaqSamples()
        self.msg.channel_names = names
        self.rng = np.random.default_rng(2)
        self.pub = self.daq

    def _on_output(self, msg) -> None:
        # Block k completes the rotor's step k, the bridge's step k - 1 (its run starts at the first
        # whole step, absolute step 1): the output for the bridge's step k is the answer to block k.
        self.got = int(msg.sequence)
        self.received = time.perf_counter()

    def prepare(self, step: int) -> None:
        # block `step`: samples 30 step + 1 .. 30 (step + 1), the last one just past the step's end
        names, per_step = self.template
        i = np.arange(per_step * step + 1, per_step * (step + 1) + 1)
        theta = (i + 0.5) * self.spacing
        m = self.msg
        m.sequence = step
        m.time = array_of(theta / OMEGA)
        m.encoder_angle = array_of(np.mod(theta, 2 * math.pi))
        m.values = array_of(self.rng.normal(0, 0.1, (per_step, len(names))).ravel())


def array_of(values: np.ndarray):
    import array

    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def measure(name: str, peers: list[list[str]], executor: str, steps: int, warmup: int, rig: bool = False) -> dict:
    from rotor_pipeline.closed_loop import stop_processes

    procs = [
        subprocess.Popen(peer, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
        for peer in peers
    ]
    driver = RigDriver(executor) if rig else Driver(executor)
    try:
        driver.wait_matched()
        load0 = os.getloadavg()[0]
        lat = driver.run(steps, warmup)
        load1 = os.getloadavg()[0]
        end = time.monotonic() + 1.5  # the controller's last diagnostics (its callback's compute time)
        while time.monotonic() < end:
            driver.ex.spin_once(timeout_sec=0.05)
        diag = driver.diagnostics
    finally:
        driver.close()
        stop_processes(procs, timeout=20.0)
    ok = lat[np.isfinite(lat)] * 1e3
    q = np.percentile(ok, [50, 99, 99.9]) if ok.size else [math.nan] * 3
    return {
        "variant": name,
        "executor": executor,
        "n": int(ok.size),
        "lost": int(np.sum(~np.isfinite(lat))),
        "p50": q[0],
        "p99": q[1],
        "p999": q[2],
        "max": float(ok.max()) if ok.size else math.nan,
        "late": int(np.sum(ok > PERIOD * 1e3)),
        "load": (load0, load1),
        "compute": (diag.get("compute_us_p50", ""), diag.get("compute_us_p99", "")),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=("driver", "echo"), default="driver")
    ap.add_argument("--executor", choices=("single", "events"), default="single")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--only", nargs="+", help="variants to run (bare, controller)")
    ap.add_argument("--write", action="store_true", help="refresh bench/RESULTS.md")
    ns = ap.parse_args(argv)
    if ns.role == "echo":
        return run_echo(ns.executor)
    tmp = Path(tempfile.mkdtemp(prefix="command_path_"))
    kfile = controller_file(tmp)
    loop_params = tmp / "rig_loop.yaml"
    loop_params.write_text(f"controller_node:\n  ros__parameters:\n    controller_file: {kfile}\n    autostart: true\n")
    controller = exe("ltp_control", "controller_node") + ["--ros-args", "-p", f"controller_file:={kfile}"]
    controller += ["-p", "autostart:=true"]
    rows = []
    for kind in ("single", "events"):
        variants = {
            "bare": [[sys.executable, str(Path(__file__)), "--role", "echo", "--executor", kind]],
            "controller": [controller + ["-p", f"executor:={kind}"]],
            "rig": [exe("rotor_rig", "rig_bridge"), controller + ["-p", f"executor:={kind}"]],
            "rig-composed": [
                exe("rotor_rig", "rig_loop") + ["--executor", kind, "--ros-args", "--params-file", str(loop_params)]
            ],
        }
        for name, cmds in variants.items():
            if ns.only and name not in ns.only:
                continue
            r = measure(name, cmds, kind, ns.steps, ns.warmup, rig=name.startswith("rig"))
            rows.append(r)
            print(
                f"{name:12s} {kind:7s} n={r['n']} lost={r['lost']} p50={r['p50']:.3f} p99={r['p99']:.3f} "
                f"p99.9={r['p999']:.3f} max={r['max']:.3f} ms late={r['late']} "
                f"load={r['load'][0]:.1f}-{r['load'][1]:.1f} callback p50/p99 {r['compute'][0]}/{r['compute'][1]} us",
                flush=True,
            )
    if ns.write:
        from _results import write_section

        bare = {r["executor"]: r for r in rows if r["variant"] == "bare"}
        lines = [
            f"Loads published -> command received, paced at the real-time step period {PERIOD * 1e3:.2f} ms, "
            f"{ns.steps} steps after {ns.warmup} warm-up steps, each peer in its own process; the driver uses the "
            "same executor kind as the peer. Late: command after one step period. Ratio: p99 / bare p99 (same "
            "executor). Machine shared with other jobs (1-min load average before-after in the last column): the "
            "tails are the machine's as much as the code's.",
            "",
            "| variant | executor | p50 [ms] | p99 [ms] | p99.9 [ms] | max [ms] | late | lost | ratio p99 | load |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            ratio = r["p99"] / bare[r["executor"]]["p99"] if r["executor"] in bare else math.nan
            lines.append(
                f"| {r['variant']} | {r['executor']} | {r['p50']:.3f} | {r['p99']:.3f} | {r['p999']:.3f} | "
                f"{r['max']:.3f} | {r['late']} | {r['lost']} | {ratio:.2f} | {r['load'][0]:.1f}-{r['load'][1]:.1f} |"
            )
        write_section("Command path: loads -> flap command over rclpy (bench_command_path.py)", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
