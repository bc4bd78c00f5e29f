"""ROS 2 node ``ident_node``: collect runs from the load topics and identify a periodic model.

Typical use is during ``ros2 bag play`` of an identification ensemble, or live on a rig. Every
``BladeLoads`` (and ``HubLoads`` when hub channels are asked for) message is recorded; a run ends
when the step counter goes backwards (the next bag starts) and dropped messages split a run at the
gap, as :func:`ltp_ident.ensemble.ensemble_from_series` does for bags. Identification runs on the
``~/identify`` service (std_srvs/Trigger; from another shell ``ident_node --trigger`` calls it, for
the route without the ros2 CLI) or, with ``idle_timeout`` > 0, when no data has arrived for that
long after some did. The model is written atomically to ``output_file``; after an error
(too few windows, no excitation, NaN) nothing is written and the service says why. The parameters
(:data:`PARAMETERS`, ``--help``) are checked at start: a bad one stops the node with one line.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rotor_core.channels import is_hub_channel
from rotor_core.topics import (
    TOPIC_BLADE_LOADS,
    TOPIC_FLAP_COMMAND,
    TOPIC_HUB_LOADS,
    TOPIC_LOCKSTEP_ACK,
    TOPIC_STATE,
)
from rotor_io.recorder import SeriesRecorder
from rotor_core.layout import RotorLayout
from rotor_io.convert import blade_loads_arrays
from rotor_io.ros_node import NodeParameter, ParameterError, ParameterSet, qos_profile, run_node
from rotor_msgs.msg import BladeLoads, FlapCommand, HubLoads, RotorPhase, RotorState
from rotor_msgs.srv import SwapController
from std_srvs.srv import Trigger

from ltp_control.rotor.adaptive import Redesign
from ltp_control.rotor.controller_file import load_controller

from .cli import write_model
from .config import channel_check
from .ensemble import ensemble_from_series, remove_periodic_mean
from .input_lsq import IdentificationWarning
from .moesp import METHODS, SCALINGS, periodic_moesp
from .online_prior import load_online_prior
from .online_session import OnlineSession, read_online_config

PARAMETERS: tuple[NodeParameter, ...] = (
    NodeParameter("inputs", ["flap.1"], "flap channels of the model", read_only=True, check=channel_check("flap")),
    NodeParameter(
        "outputs",
        ["Fz.1", "My.1"],
        "load channels of the model (Fz.1: every sub-step sample; Fz.*: every blade; FZ: hub)",
        read_only=True,
        check=channel_check("load"),
    ),
    NodeParameter("order", 12, "model order n", minimum=1),
    NodeParameter("horizon", 4, "future horizon s; needs (s - 1) p >= n", minimum=2),
    NodeParameter("method", "po-moesp", "identification method (po-moesp: any output noise)", choices=METHODS),
    NodeParameter("output_scaling", "rms", "rms: every output channel scaled to unit RMS first", choices=SCALINGS),
    NodeParameter("past_horizon", 0, "PO-MOESP past horizon (0: the horizon)", minimum=0),
    NodeParameter(
        "model_period", 0, "model period in steps (0: the data's steps per revolution; 1: LTI)", unit="steps", minimum=0
    ),
    NodeParameter("remove_mean", True, "subtract the data's own periodic mean"),
    NodeParameter(
        "output_file",
        "model.npz",
        "model file (.npz) written after identification",
        check=lambda v: None if v else "empty",
    ),
    NodeParameter(
        "idle_timeout", 0.0, "identify once no data came for this long (0: only on ~/identify)", unit="s", minimum=0.0
    ),
    NodeParameter(
        "mode",
        "batch",
        "batch: record and identify on request; online: recursive identification and adaptive re-design while "
        "the loop runs (ltp_ident.online_session)",
        choices=("batch", "online"),
        read_only=True,
    ),
    NodeParameter("online_config", "", "online mode: YAML with online / adaptive / design sections", read_only=True),
    NodeParameter(
        "online_prior",
        "",
        "online mode: prior file of recorded open-loop runs, or a bank of them at several advance ratios "
        "(read at RotorState's advance ratio) (ltp-ident online-prior; overrides the YAML's prior)",
        read_only=True,
    ),
    NodeParameter(
        "initial_controller", "", "online mode: the loop's first controller (its weights are kept)", read_only=True
    ),
    NodeParameter("output_dir", "online", "online mode: re-designed controller files and the history", read_only=True),
    NodeParameter(
        "swap_service", "/controller_node/swap_controller", "online mode: controller_node's hot-swap service"
    ),
    NodeParameter(
        "lockstep_ack",
        False,
        "online mode with sim_node lockstep and await_ack: acknowledge every step on /rotor/lockstep_ack and "
        "hold the loop until a due hot swap is in, so that it lands swap_latency revolutions after it was due",
        read_only=True,
    ),
    NodeParameter(
        "swap_latency",
        1,
        "online mode with lockstep_ack: whole revolutions between the end of the revolution a re-design is due "
        "at and the first step of the swapped-in controller (the re-design's time in rotor time)",
        unit="rev",
        minimum=1,
        read_only=True,
    ),
)


class IdentNode(Node):
    """Thin wrapper: messages -> :class:`rotor_io.recorder.SeriesRecorder` -> periodic MOESP; or, in
    online mode, messages -> :class:`OnlineRunner`."""

    def __init__(self, parameter_overrides: Sequence[Parameter] | None = None) -> None:
        super().__init__("ident_node", parameter_overrides=list(parameter_overrides or []))
        self.params = ParameterSet(self, PARAMETERS)
        self.finished = False
        self.last_error: str | None = None
        self.online: OnlineRunner | None = None
        if self.params["mode"] == "online":
            self.online = OnlineRunner(self)
            return
        self._series: list = []
        self._rec: SeriesRecorder | None = None
        self._last_step: int | None = None
        self._last_rx: float | None = None
        self._needs_hub = any(is_hub_channel(o) for o in self.params["outputs"])
        self.create_subscription(BladeLoads, TOPIC_BLADE_LOADS, self._on_blade, qos_profile(TOPIC_BLADE_LOADS))
        if self._needs_hub:
            self.create_subscription(HubLoads, TOPIC_HUB_LOADS, self._on_hub, qos_profile(TOPIC_HUB_LOADS))
        self.create_service(Trigger, "~/identify", self._on_identify)
        timeout = self.params["idle_timeout"]
        if timeout > 0:
            self.create_timer(min(0.5, timeout / 4), self._check_idle)

    # ------------------------------------------------------------------ recording
    def _recorder(self, step: int) -> SeriesRecorder:
        if self._rec is None or (self._last_step is not None and step < self._last_step):
            self._close_run()
            self._rec = SeriesRecorder(require_hub=self._needs_hub)
        self._last_step = step
        return self._rec

    def _close_run(self) -> None:
        if self._rec is not None and len(self._rec):
            try:
                self._series.append(self._rec.series())
            except ValueError as exc:
                self.get_logger().error(f"dropping a run: {exc}")
        self._rec = None

    def _on_blade(self, msg: Any) -> None:
        try:
            self._recorder(int(msg.phase.step)).add_blade(msg)
            self._last_rx = time.monotonic()
        except Exception as exc:  # never let a callback raise
            self.get_logger().error(f"rejected a BladeLoads message: {exc}", throttle_duration_sec=5.0)

    def _on_hub(self, msg: Any) -> None:
        try:
            if self._rec is not None:
                self._rec.add_hub(msg)
        except Exception as exc:  # never let a callback raise
            self.get_logger().error(f"rejected a HubLoads message: {exc}", throttle_duration_sec=5.0)

    # ------------------------------------------------------------------ identification
    def identify(self) -> str:
        """Identify from everything recorded so far; return a summary (raises on failure)."""
        p = self.params
        self._close_run()
        if not self._series:
            raise ValueError("no load messages recorded yet")
        data = ensemble_from_series(
            self._series, p["inputs"], p["outputs"], sources=[f"topic run {i}" for i in range(len(self._series))]
        )
        if p["remove_mean"]:
            data = remove_periodic_mean(data)
        N = p["model_period"] or data.steps_per_rev
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IdentificationWarning)  # logged below from the diagnostics
            model, diag = periodic_moesp(
                data,
                N,
                p["order"],
                p["horizon"],
                method=p["method"],
                past_horizon=p["past_horizon"] or None,
                output_scaling=p["output_scaling"],
            )
        for text in diag.warnings:
            self.get_logger().warning(text)
        provenance = {**model.meta.get("provenance", {}), "source": "ident_node"}
        path = write_model(model.copy(meta={**model.meta, "provenance": provenance}), Path(p["output_file"]))
        return (
            f"identified order {p['order']}, N = {N} from {len(data.runs)} run(s), "
            f"{data.num_revolutions:.1f} revolutions -> {path}"
            + (f"; {len(diag.warnings)} warning(s): " + " | ".join(diag.warnings) if diag.warnings else "")
        )

    def _identify_reported(self) -> tuple[bool, str]:
        try:
            message = self.identify()
        except Exception as exc:  # reported to the caller, never raised into the executor
            self.last_error = f"identification failed: {exc}"
            self.get_logger().error(self.last_error)
            return False, self.last_error
        self.last_error = None
        self.get_logger().info(message)
        return True, message

    def _on_identify(self, request: Any, response: Any) -> Any:
        response.success, response.message = self._identify_reported()
        return response

    def _check_idle(self) -> None:
        timeout = self.params["idle_timeout"]
        if self.finished or self._last_rx is None or time.monotonic() - self._last_rx < timeout:
            return
        self._identify_reported()
        self.finished = True


class OnlineRunner:
    """ident_node's online mode: each BladeLoads to the session; re-designs in a worker thread (so
    that no step is missed while a design runs); accepted files to controller_node's hot swap.

    With ``lockstep_ack`` (sim_node lockstep with ``await_ack``) every processed step is
    acknowledged on ``/rotor/lockstep_ack``, and a due swap (re-design or swap back) holds the
    acknowledgement of step s* - 2, s* = the first step of the revolution ``swap_latency`` whole
    revolutions after the one it was due at: the simulator then waits while the design runs. The
    swap is asked for once the controller has commanded step s* - 1 (it has taken the loads of
    s* - 2), and the held step is acknowledged when the swap is answered (or the design refused).
    So the new controller's first command is that of step s* in every run, whatever the design's
    wall-clock time: runs are repeatable, and the latency is a parameter in rotor time.

    The history (``output_dir/online_history.json``) is written when the data stop for
    ``idle_timeout`` (the node then exits) or at shutdown.
    """

    HOLD_COMMAND_WAIT = 2.0
    """Seconds a held swap waits for the controller's command of step s* - 1 before it is asked for
    anyway (a controller that stopped commanding must not stall the loop for ever)."""

    def __init__(self, node: IdentNode) -> None:
        p = node.params
        self.node = node
        if not p["online_config"]:
            raise ParameterError("parameter online_config: the online mode needs its YAML file")
        try:
            config = read_online_config(p["online_config"])
            initial = load_controller(p["initial_controller"]) if p["initial_controller"] else None
            prior_file = p["online_prior"] or config.prior
            self.prior = load_online_prior(prior_file) if prior_file else None
        except (ValueError, FileNotFoundError) as exc:
            raise ParameterError(f"online mode: {exc}") from None
        self.initial = initial
        self.config = config
        self.session: OnlineSession | None = None  # built with the layout of the first message
        self.output_dir = Path(p["output_dir"])
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="redesign")
        self.pending: Future | None = None  # a re-design (or swap back) from its start to its answer
        self.asked = False  # its swap request is out
        self.client = node.create_client(SwapController, p["swap_service"])
        self.last_rx: float | None = None
        self.problems_logged = 0
        self.lockstep = bool(p["lockstep_ack"])
        self.latency = int(p["swap_latency"])
        self.hold_step: int | None = None  # lockstep: the step whose acknowledgement waits for the swap
        self.held: Any = None  # lockstep: the RotorPhase of the held step, once it arrived
        self.held_since = 0.0
        self.commanded = -1  # lockstep: the latest step the controller commanded
        self.advance_ratio: float | None = None  # from RotorState: where a prior bank is read
        node.create_subscription(BladeLoads, TOPIC_BLADE_LOADS, self.on_blade, qos_profile(TOPIC_BLADE_LOADS))
        node.create_subscription(RotorState, TOPIC_STATE, self.on_state, qos_profile(TOPIC_STATE))
        if self.lockstep:
            self.ack = node.create_publisher(RotorPhase, TOPIC_LOCKSTEP_ACK, qos_profile(TOPIC_LOCKSTEP_ACK))
            node.create_subscription(FlapCommand, TOPIC_FLAP_COMMAND, self.on_command, qos_profile(TOPIC_FLAP_COMMAND))
        node.create_timer(0.05 if not self.lockstep else 0.005, self.poll)

    def on_command(self, msg: Any) -> None:
        self.commanded = max(self.commanded, int(msg.phase.step))

    def on_state(self, msg: Any) -> None:
        mu = float(msg.advance_ratio)
        if not np.isfinite(mu):
            self.node.get_logger().warning(f"RotorState advance ratio {mu}: ignored", throttle_duration_sec=5.0)
            return
        self.advance_ratio = mu
        if self.session is not None:
            self.session.estimator.set_advance_ratio(mu)

    def on_blade(self, msg: Any) -> None:
        try:
            loads, flaps = blade_loads_arrays(msg)
            if self.session is None:
                layout = RotorLayout(int(msg.num_blades), int(msg.phase.steps_per_rev), int(msg.samples_per_step))
                first = self.node.params["initial_controller"]
                self.session = OnlineSession(
                    layout, self.config, self.output_dir, self.initial, initial_file=first, prior=self.prior
                )
                if self.advance_ratio is not None:
                    self.session.estimator.set_advance_ratio(self.advance_ratio)
            self.last_rx = time.monotonic()
            step = int(msg.phase.step)
            due = self.session.update(step, int(msg.phase.azimuth_index), loads, flaps)
            h = self.session.estimator.health
            if h.bursts != self.problems_logged:  # one line per burst of refused estimates
                self.problems_logged = h.bursts
                self.node.get_logger().warning(f"online estimate refused: {h.last_problem}; the last good model stays")
            if self.session.revert is not None and self.pending is None:
                event, controller = self.session.revert
                self.session.revert = None
                self.node.get_logger().warning(f"revolution {event.revolution}: {event.reason}")
                self.pending = Future()
                self.pending.set_result((Redesign(True, event.reason, controller, None, 0.0, event.revolution), event))
                self._due(step)
            elif due and self.pending is None:
                model = self.session.model
                self.pending = self.worker.submit(self.session.redesign, model)
                self._due(step)
        except Exception as exc:  # never let a callback raise
            self.node.get_logger().error(f"online identification: {exc}", throttle_duration_sec=5.0)
        if self.lockstep:
            if self.hold_step is not None and int(msg.phase.step) >= self.hold_step:
                self.held, self.held_since = msg.phase, time.monotonic()
            else:
                self.ack.publish(msg.phase)

    def _due(self, step: int) -> None:
        """A swap became due at the end of revolution ``step``: where the loop is held for it."""
        if self.lockstep:
            self.hold_step = step + self.latency * self.session.layout.steps_per_rev - 1

    def _release(self) -> None:
        """The due swap is settled: acknowledge the held step, the loop goes on."""
        self.pending, self.asked, self.hold_step = None, False, None
        self.last_rx = time.monotonic()  # the idle clock starts again: the hold stopped the data
        if self.lockstep and self.held is not None:
            self.ack.publish(self.held)
        self.held = None

    def poll(self) -> None:
        """Hand a finished re-design to the swap service; finish after idle_timeout without data."""
        node = self.node
        try:
            if self.pending is not None and self.pending.done() and not self.asked:
                out, event = self.pending.result()
                if not event.file:
                    node.get_logger().info(f"re-design at revolution {event.revolution} refused: {out.reason}")
                    self._release()
                elif self.lockstep and not self._at_hold():
                    pass  # the loop has not reached the swap's step yet
                elif not self.client.service_is_ready():
                    self.session.swapped(event, False, "no swap service", None)
                    node.get_logger().error(f"no swap service {node.params['swap_service']}; {event.file} not used")
                    self._release()
                else:
                    request = SwapController.Request(controller_file=event.file)
                    ctrl = out.controller if out.accepted else None  # None: back to the initial controller
                    self.asked = True
                    self.client.call_async(request).add_done_callback(
                        lambda f, event=event, ctrl=ctrl: self.answered(f, event, ctrl)
                    )
            timeout = node.params["idle_timeout"]
            idle = self.last_rx is not None and timeout > 0 and time.monotonic() - self.last_rx > timeout
            # While a swap holds the loop the data stop because of us: not an end of the run.
            busy = self.hold_step is not None or (self.pending is not None and not self.asked)
            if idle and not busy and not node.finished:
                self.finish()
        except Exception as exc:  # never let a callback raise
            node.get_logger().error(f"online mode: {exc}", throttle_duration_sec=5.0)

    def _at_hold(self) -> bool:
        """Lockstep: the held step is in and the controller has taken it (or stopped commanding)."""
        if self.held is None:
            return False
        if self.commanded >= int(self.held.step) + 1:
            return True
        return time.monotonic() - self.held_since > self.HOLD_COMMAND_WAIT

    def answered(self, future: Future, event: Any, controller: Any) -> None:
        try:
            response = future.result()
            self.session.swapped(event, bool(response.accepted), str(response.message), controller)
            text = f"revolution {event.revolution}: {response.message}"
            if response.accepted:  # two call sites: rclpy's logger keeps one severity per call site
                self.node.get_logger().info(text)
            else:
                self.node.get_logger().warning(text)
        finally:
            self._release()

    def finish(self) -> None:
        """Write the history and stop the node's spin loop."""
        if self.session is not None:
            path = self.session.save_history(self.output_dir / "online_history.json")
            h = self.session.estimator.health
            c = self.session.designer.counters
            self.node.get_logger().info(
                f"online: {h.revolutions} revolutions, {h.accepted} estimates accepted, {c.accepted} of "
                f"{c.attempts} re-designs accepted -> {path}"
            )
        self.worker.shutdown(wait=False)
        self.node.finished = True


def _spin_until_finished(node: Node, executor: SingleThreadedExecutor) -> int:
    assert isinstance(node, IdentNode)
    try:
        while rclpy.ok() and not node.finished:
            executor.spin_once(timeout_sec=0.1)
    finally:
        if node.online is not None and not node.finished:
            node.online.finish()  # SIGINT: the history is still written
    return 0 if node.last_error is None else 1


def trigger(service: str, timeout: float, ros_args: Sequence[str]) -> int:
    """Call a running ident_node's ``~/identify`` (std_srvs/Trigger); print its answer.

    The PyPI route has no ``ros2 service call``; ``ident_node --trigger`` is it for this node.
    Exit status 0 when the identification succeeded, 1 when it failed, 2 when no node answered.
    """
    rclpy.init(args=["ident_node", *ros_args])
    node = rclpy.create_node("ident_trigger")
    try:
        client = node.create_client(Trigger, service)
        if not client.wait_for_service(timeout_sec=timeout):
            print(f"ident_node --trigger: no service {service} within {timeout:g} s", file=sys.stderr)
            return 2
        future = client.call_async(Trigger.Request())
        # Identification may take a while: wait as long as it runs (Ctrl-C stops waiting).
        while rclpy.ok() and not future.done():
            rclpy.spin_once(node, timeout_sec=0.1)
        response = future.result()
        print(response.message, file=sys.stdout if response.success else sys.stderr)
        return 0 if response.success else 1
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ident_node`` (exit 0 after a successful idle-timeout identification, 1 after a
    failed one, 2 for a bad parameter); ``ident_node --trigger`` asks a running one to identify now."""
    argv = list(sys.argv[1:] if args is None else args)
    if "--trigger" in argv:
        parser = argparse.ArgumentParser(
            prog="ident_node --trigger", description="Ask a running ident_node to identify now (~/identify)."
        )
        parser.add_argument("--trigger", action="store_true", required=True)
        parser.add_argument("--service", default="/ident_node/identify", help="default: /ident_node/identify")
        parser.add_argument("--timeout", type=float, default=10.0, help="wait this long for the service [s]")
        ros = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
        ns = parser.parse_args(argv[:ros])
        return trigger(ns.service, ns.timeout, argv[ros:])
    return run_node(
        "ident_node",
        "Identification node: records the load and flap topics into runs and identifies a periodic model "
        "(periodic MOESP) on the ~/identify service or when the data stop (idle_timeout). From another shell, "
        "`ident_node --trigger` calls ~/identify of the running node and prints the result (the PyPI route's "
        "`ros2 service call`).",
        PARAMETERS,
        IdentNode,
        argv,
        run=_spin_until_finished,
    )
