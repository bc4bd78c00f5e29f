"""ROS 2 node ``sim_node``: the rotor simulator on the rotor_msgs topics.

Each control step it publishes ``/rotor/blade_loads`` and ``/rotor/hub_loads`` (stamped with the
end of the step in sim time) and ``/clock``; ``/rotor/state`` is latched. Modes:

``lockstep``
    After publishing the loads of step s, wait (up to ``command_timeout`` wall seconds) for the
    ``FlapCommand`` of step s + 1, then integrate it. On timeout apply the gate's fallback
    (``timeout_action``: hold or zero) and count the miss. With ``await_ack`` it also waits (up to
    ``ack_timeout``) for a ``RotorPhase`` of step s on ``/rotor/lockstep_ack``: an online
    identification node (``ident_node`` online mode with ``lockstep_ack``) that must see every
    step, and that holds the loop while a hot swap is due, so that the swap lands at the same step
    in every run whatever the re-design's wall-clock time.
``realtime``
    Paced to the rotor speed; the latest valid command for the step is applied, none is awaited.
    A command missing when its step starts is a missed deadline (``missed_steps``), one arriving
    after its step a late command (``stale``); a step the simulator itself finishes after its
    wall-clock deadline is an overrun (``overruns``, ``max_lag_ms``).
``fast``
    No pacing, open loop: commands are applied when present, never awaited.

With ``operating.schedule`` in the rotor configuration the advance ratio changes with time
(``/rotor/state`` is republished whenever it does) and the controls follow
``operating.trim_table`` - or, when it is empty, a table trimmed at start at the schedule's
advance ratios; ``faults.flap_effectiveness`` entries degrade a blade's flap from a revolution on.

QoS (rotor_core.topics.TOPIC_QOS): loads reliable, volatile, keep_last 100 (a recorder lagging the
lockstep loop loses nothing); commands reliable, keep_last 10 (a late command is useless);
state reliable, transient_local, depth 1 (late joiners get the operating point); ``/clock``
reliable, keep_last 10, so that recorders see every tick. Missed/rejected commands and the loop
rate go to ``/diagnostics``.

Every parameter is validated before anything runs (the rotor configuration and its
``overrides`` included): a bad one is one line on stderr and exit status 2.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import Executor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from rotor_core.config import ConfigError
from rotor_core.topics import (
    TOPIC_BLADE_LOADS,
    TOPIC_CLOCK,
    TOPIC_DIAGNOSTICS,
    TOPIC_FLAP_COMMAND,
    TOPIC_HUB_LOADS,
    TOPIC_LOCKSTEP_ACK,
    TOPIC_STATE,
)
from rotor_io import Phase
from rotor_io.bag import write_bag
from rotor_io.convert import rclpy_factory
from rotor_io.ros_node import NodeParameter, ParameterError, ParameterSet, qos_profile, run_node
from rotor_msgs.msg import BladeLoads, FlapCommand, HubLoads, RotorPhase, RotorState

from .command_gate import TIMEOUT_ACTIONS, CommandGate
from .config import RotorConfig, load_config
from .experiment import series_from_steps
from .scenario import trim_table
from .simulation import RotorSimulation, SimulationDiverged, StepOutput
from .state_file import load_state_file

MODES = ("lockstep", "realtime", "fast")


def _existing_file(value: str) -> str | None:
    return None if not value or Path(value).is_file() else f"file {value!r} does not exist"


def _new_path(value: str) -> str | None:
    if value and Path(value).exists():
        return f"{value!r} already exists; choose a new rosbag2 directory"
    return None


def _override_map(text: str) -> dict[str, Any]:
    """The ``overrides`` parameter (a YAML mapping of dotted keys) as a dict."""
    if not text.strip():
        return {}
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if not isinstance(data, dict):
        raise ParameterError(
            f"parameter overrides: expected a YAML mapping like '{{operating.advance_ratio: 0.224}}', got {text!r}"
        )
    return {str(k): v for k, v in data.items()}


def _rotor_config(path: str, overrides: str) -> RotorConfig:
    """The rotor configuration of the parameters; a bad file or override is a :class:`ParameterError`."""
    try:
        load_config(path or None)
    except ConfigError as exc:
        raise ParameterError(f"parameter config_file: {exc}") from None
    try:
        return load_config(path or None, _override_map(overrides))
    except ConfigError as exc:  # the file alone is valid: the override is to blame
        raise ParameterError(f"parameter overrides: {exc.key + ': ' if exc.key else ''}{exc.message}") from None


PARAMETERS = (
    NodeParameter(
        "config_file",
        "",
        "rotor YAML (empty: the packaged config/sharcs.yaml; angles in degrees there)",
        read_only=True,
        check=_existing_file,
    ),
    NodeParameter(
        "overrides",
        "",
        "rotor configuration overrides, a YAML mapping of SECTION.KEY: value, e.g. '{operating.advance_ratio: 0.224}'",
        read_only=True,
    ),
    NodeParameter("mode", "lockstep", "stepping mode", choices=MODES, read_only=True),
    NodeParameter("command_timeout", 1.0, "lockstep: wait this long for the next step's command", "s", above=0.0),
    NodeParameter(
        "await_ack",
        False,
        "lockstep: also wait for each step's RotorPhase on /rotor/lockstep_ack (ident_node online, lockstep_ack)",
        read_only=True,
    ),
    NodeParameter(
        "ack_timeout",
        120.0,
        "lockstep with await_ack: wait this long for a step's acknowledgement (a due hot swap holds it)",
        "s",
        above=0.0,
    ),
    NodeParameter("timeout_action", "hold", "what a missed command applies", choices=TIMEOUT_ACTIONS, read_only=True),
    NodeParameter("revolutions", 0, "revolutions to run; 0: until stopped", "rev", minimum=0, read_only=True),
    NodeParameter("trim", True, "trim at start (ignored when state_file is given)", read_only=True),
    NodeParameter(
        "state_file",
        "",
        "trimmed state (.npz) from `rotor-sim trim --save-state`",
        read_only=True,
        check=_existing_file,
    ),
    NodeParameter(
        "startup_timeout",
        30.0,
        "lockstep and realtime: wait this long for a controller and the subscribers",
        "s",
        above=0.0,
    ),
    NodeParameter(
        "min_subscribers",
        1,
        "lockstep and realtime: load subscribers to wait for (2 with a recorder)",
        minimum=0,
        read_only=True,
    ),
    NodeParameter(
        "record_bag",
        "",
        "write what was published to this new rosbag2 directory at the end",
        read_only=True,
        check=_new_path,
    ),
)


def main(args: Sequence[str] | None = None) -> int:
    """``sim_node``: see the module docstring; ``--help`` lists the parameters."""

    def run(node: Any, executor: Executor) -> int:
        return node.run(executor)

    return run_node(
        "sim_node",
        "Rotor simulator node: publishes blade/hub loads per control step, takes flap commands.",
        PARAMETERS,
        SimNode,
        args,
        run,
    )


class SimNode(Node):
    """Thin ROS wrapper around :class:`rotor_sim.simulation.RotorSimulation`.

    Raises
    ------
    ParameterError
        A parameter, the rotor configuration or its overrides are invalid (before any work).
    """

    def __init__(self) -> None:
        super().__init__("sim_node")
        self.params = p = ParameterSet(self, PARAMETERS)
        config = _rotor_config(str(p["config_file"]), str(p["overrides"]))
        self.mode = str(p["mode"])
        self.revolutions = int(p["revolutions"])
        self.record_bag = str(p["record_bag"])
        if config.schedule and not config.trim_table and p["trim"] and not p["state_file"]:
            mus = sorted({pt.advance_ratio for pt in config.schedule})
            self.get_logger().info(f"trim law of the schedule: trimming at mu = {', '.join(f'{m:g}' for m in mus)} ...")
            config = dataclasses.replace(config, trim_table=trim_table(config, mus))
        self.sim = RotorSimulation(config)
        if p["state_file"]:
            try:
                self.sim.restore_state(load_state_file(str(p["state_file"])))
            except ValueError as exc:  # StateFileError, or a state of another configuration
                raise ParameterError(f"parameter state_file: {exc}") from None
        elif p["trim"]:
            self.get_logger().info("trimming ...")
            self.sim.trim()
        self.gate = CommandGate(self.sim.num_blades, config.flap_max_deflection, str(p["timeout_action"]))
        self.factory = rclpy_factory()
        self.pub_blade = self.create_publisher(BladeLoads, TOPIC_BLADE_LOADS, qos_profile(TOPIC_BLADE_LOADS))
        self.pub_hub = self.create_publisher(HubLoads, TOPIC_HUB_LOADS, qos_profile(TOPIC_HUB_LOADS))
        self.pub_state = self.create_publisher(RotorState, TOPIC_STATE, qos_profile(TOPIC_STATE))
        self.pub_clock = self.create_publisher(Clock, TOPIC_CLOCK, 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        self.sub_cmd = self.create_subscription(
            FlapCommand, TOPIC_FLAP_COMMAND, self._on_command, qos_profile(TOPIC_FLAP_COMMAND)
        )
        self.await_ack = bool(p["await_ack"]) and self.mode == "lockstep"
        self._acked = -1  # last step acknowledged on /rotor/lockstep_ack
        self.ack_timeouts = 0
        if self.await_ack:
            self.sub_ack = self.create_subscription(
                RotorPhase, TOPIC_LOCKSTEP_ACK, self._on_ack, qos_profile(TOPIC_LOCKSTEP_ACK)
            )
        self._step_ns = 2 * np.pi / (self.sim.omega * self.sim.steps_per_rev) * 1e9
        self._warned_reject = 0
        self.overruns = 0  # realtime: steps the simulator finished after their wall-clock deadline
        self.max_lag = 0.0
        self.pub_state.publish(self.factory.rotor_state(self.sim.rotor_state(), 0))

    def _on_command(self, msg: Any) -> None:
        try:
            ok = self.gate.offer(int(msg.phase.step), np.asarray(msg.deflection, dtype=np.float64))
        except Exception as exc:  # never let a callback raise
            self.gate.counters.rejected += 1
            self.gate.counters.last_rejection = f"malformed command: {exc}"
            ok = False
        if not ok and self.gate.counters.rejected > self._warned_reject:
            # Log the first rejection of a burst only; the counters carry the rest.
            if self._warned_reject == 0 or self.gate.counters.rejected - self._warned_reject > 100:
                self.get_logger().error(
                    f"rejected flap command ({self.gate.counters.last_rejection}); applying the safe command"
                )
            self._warned_reject = self.gate.counters.rejected

    def _on_ack(self, msg: Any) -> None:
        self._acked = max(self._acked, int(msg.step))

    def _stamp(self, step: int) -> int:
        """End of ``step`` in sim time [ns] (step 0 starts at t = 0 with blade 1 at psi = 0)."""
        return int(round((step + 1) * self._step_ns))

    def _publish_step(self, out: StepOutput) -> None:
        t_ns = self._stamp(out.step)
        phase = Phase.of_step(out.step, self.sim.steps_per_rev)
        self.pub_blade.publish(self.factory.blade_loads(phase, out.blade_loads, out.flap_angle, t_ns))
        self.pub_hub.publish(self.factory.hub_loads(phase, out.hub_loads, t_ns))
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.pub_clock.publish(clock)

    def _publish_diagnostics(self, steps: int, rate: float) -> None:
        c = self.gate.counters
        status = DiagnosticStatus(
            name="rotor_sim: stepping",
            hardware_id="rotor_sim",
            level=DiagnosticStatus.OK if c.timeouts == c.rejected == self.overruns == 0 else DiagnosticStatus.WARN,
            message=f"{self.mode}: {steps} steps, {c.timeouts} missed commands, {c.rejected} rejected",
            values=[
                KeyValue(key=k, value=str(v))
                for k, v in (
                    ("steps", steps),
                    ("applied", c.applied),
                    ("missed_steps", c.timeouts),
                    ("rejected", c.rejected),
                    ("stale", c.stale),
                    ("overruns", self.overruns),
                    ("ack_timeouts", self.ack_timeouts),
                    ("max_lag_ms", f"{self.max_lag * 1e3:.2f}"),
                    ("last_rejection", c.last_rejection),
                    ("steps_per_second", f"{rate:.1f}"),
                )
            ],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)

    def _wait_for_peers(self, executor: Executor) -> None:
        # In lockstep (and realtime) a step published before the controller (and any recorder) has matched would
        # be lost to it; wait (bounded) until our loads writer has min_subscribers matched readers
        # and our command reader a matched writer. Matching is not atomic across the two
        # participants (the peer's side may complete a little later), hence the short settle.
        startup_timeout = float(self.params["startup_timeout"])
        deadline = time.monotonic() + startup_timeout
        while executor.context.ok() and time.monotonic() < deadline:
            if (
                self.pub_blade.get_subscription_count() >= int(self.params["min_subscribers"])
                and self.sub_cmd.get_publisher_count() > 0
                and (not self.await_ack or self.sub_ack.get_publisher_count() > 0)
            ):
                settle = time.monotonic() + 0.3
                while time.monotonic() < settle:
                    executor.spin_once(timeout_sec=0.05)
                return
            executor.spin_once(timeout_sec=0.05)
        self.get_logger().warning(
            f"lockstep: no controller matched within startup_timeout = {startup_timeout} s; starting anyway"
        )

    def run(self, executor: Executor) -> int:
        """Step until the requested revolutions are done or the node is shut down; the exit status."""
        if self.mode in (
            "lockstep",
            "realtime",
        ):  # realtime too: misses before the controller matched are not the loop's
            self._wait_for_peers(executor)
        N = self.sim.steps_per_rev
        total = self.revolutions * N if self.revolutions > 0 else None
        dt_wall = self._step_ns * 1e-9
        start = time.monotonic()
        done = 0
        cmd = np.zeros(self.sim.num_blades)
        log: list[StepOutput] = []
        ok = executor.context.ok
        published_mu = self.sim.advance_ratio
        while ok() and (total is None or done < total):
            try:
                out = self.sim.step(cmd)
            except SimulationDiverged as exc:
                self.get_logger().fatal(f"simulation stopped: {exc}")
                return 1
            try:
                self._publish_step(out)
                if self.sim.advance_ratio != published_mu:  # a scheduled flight condition
                    published_mu = self.sim.advance_ratio
                    self.pub_state.publish(self.factory.rotor_state(self.sim.rotor_state(), self._stamp(out.step)))
            except Exception:
                if ok():
                    raise
                break  # shut down (Ctrl-C, SIGTERM) between the check and the publish
            if self.record_bag:
                log.append(out)
            done += 1
            next_step = out.step + 1
            if self.mode == "lockstep":
                deadline = time.monotonic() + float(self.params["command_timeout"])
                while not self.gate.has(next_step) and time.monotonic() < deadline and ok():
                    executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))
                if self.await_ack:
                    self._wait_for_ack(executor, out.step)
            elif self.mode == "realtime":
                lag = time.monotonic() - (start + done * dt_wall)
                if lag > 0:  # the step took longer than real time allows: the next one starts late
                    self.overruns += 1
                    self.max_lag = max(self.max_lag, lag)
                while time.monotonic() < start + done * dt_wall and ok():
                    executor.spin_once(timeout_sec=max(0.0, start + done * dt_wall - time.monotonic()))
            else:
                executor.spin_once(timeout_sec=0.0)
            cmd, _ = self.gate.take(next_step)
            if done % N == 0:
                self._publish_diagnostics(done, done / max(time.monotonic() - start, 1e-9))
        if ok():
            self._publish_diagnostics(done, done / max(time.monotonic() - start, 1e-9))
        c = self.gate.counters
        self.get_logger().info(
            f"finished {done} steps in {time.monotonic() - start:.2f} s; missed {c.timeouts}, "
            f"rejected {c.rejected}, late {c.stale}"
            + (f", unacknowledged {self.ack_timeouts}" if self.params["await_ack"] else "")
            + (f", overruns {self.overruns} (max lag {self.max_lag * 1e3:.2f} ms)" if self.mode == "realtime" else "")
        )
        if self.record_bag and log:
            self._write_log(log)
        return 0

    def _wait_for_ack(self, executor: Executor, step: int) -> None:
        """Spin until ``step`` is acknowledged; on ``ack_timeout`` count it, log it, stop waiting for acks."""
        deadline = time.monotonic() + float(self.params["ack_timeout"])
        while self._acked < step and time.monotonic() < deadline and executor.context.ok():
            executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))
        if self._acked < step and executor.context.ok():
            # The participant is presumed gone: the loop goes on with the commands alone rather
            # than waiting ack_timeout at every step.
            self.ack_timeouts += 1
            self.await_ack = False
            self.get_logger().error(
                f"step {step} not acknowledged on {TOPIC_LOCKSTEP_ACK} within ack_timeout; "
                "no longer waiting for acknowledgements"
            )

    def _write_log(self, log: list[StepOutput]) -> None:
        """Write what was published, as a rig's data logger would: lossless, whatever the subscribers did."""
        series = series_from_steps(self.sim, log)
        write_bag(self.record_bag, series, rotor_state=self.sim.rotor_state())
        self.get_logger().info(f"recorded {len(log)} steps to {self.record_bag}")
