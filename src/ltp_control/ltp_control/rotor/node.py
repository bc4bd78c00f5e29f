"""ROS 2 lifecycle node ``controller_node``: a periodic controller between loads and flaps.

Lifecycle:
``configure``
    Load ``controller_file`` (a ``rotor_controller`` file of kind ``state_space`` or ``hhc``, or
    a YAML schedule of such files by advance ratio), check its layout (blades, period, samples
    per step) against the parameters that are set, and build the :class:`ControllerRuntime`.
    A mismatch fails the transition with a message that names it. With a schedule, the latched
    ``/rotor/state`` selects the controller designed nearest the reported advance ratio, and a
    change of operating point switches it (command continuous through the rate limit).
``activate``
    Close the loop: every ``BladeLoads`` (and ``HubLoads`` when the controller measures hub
    channels) of step k yields a ``FlapCommand`` for step k + 1, published from that callback.
``deactivate``
    Fade the flaps to zero at the rate limit (commands keep going out until they are zero).

Safety: saturation and rate limits; a watchdog timer (no loads for ``watchdog_timeout`` s: fade
to zero and report); a new run (the step counter goes back: a restarted simulator, the next bag:
fade, reset the controller state, re-arm on the new run's steps, logged once, ``new_runs`` in the
diagnostics, which go to WARN); non-finite or wrongly sized data (the safe command, logged once
per burst, recovery after ``rearm_steps`` good steps); ``~/estop`` and ``~/clear_estop`` services
(std_srvs/Trigger): an e-stop zeroes the flaps at once and takes the node to ``inactive``, and
after ``~/clear_estop`` an ``activate`` transition closes the loop again. Counters and per-step
compute time (p50/p99/max) go to ``/diagnostics`` once per second. No exception escapes a callback.

Adaptive control: ``~/swap_controller`` (rotor_msgs/SwapController) installs the controller of a
file between two steps without a bump (matched controller state), only when the file carries a
passed closed-loop check at least as strict as ``swap_min_margin`` and the flap limit; otherwise
the swap is refused, counted in the diagnostics and logged, and the running controller stays
(:mod:`ltp_control.rotor.hot_swap`). ``dither_deg`` adds a white dither to the closed-loop commands
(within the limits) for an identification in closed loop (``ident_node`` online mode).
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn
from rotor_core.layout import RotorLayout
from rotor_core.topics import (
    TOPIC_BLADE_LOADS,
    TOPIC_DIAGNOSTICS,
    TOPIC_FLAP_COMMAND,
    TOPIC_HUB_LOADS,
    TOPIC_STATE,
)
from rotor_io import Phase
from rotor_io.convert import phase_of, rclpy_factory
from rotor_io.ros_node import NodeParameter, ParameterSet, qos_profile, run_node
from rotor_msgs.msg import BladeLoads, FlapCommand, HubLoads, RotorState
from rotor_msgs.srv import SwapController
from std_srvs.srv import Trigger

try:  # Jazzy's rclpy has it from 7.1.4 (the EventsExecutor backport); older installs do not
    from rclpy.experimental import EventsExecutor
except ImportError:  # pragma: no cover - depends on the installed rclpy
    EventsExecutor = None

from .controller_file import ControllerFileError, RotorController, load_controller
from .hot_swap import MATCH_REVOLUTIONS, SwapGate
from .runtime import ControllerRuntime, Mode, SafetyLimits
from .schedule import ControllerSchedule, load_schedule

PARAMETERS = (
    NodeParameter(
        "controller_file",
        "",
        "controller file (.npz from `ltp-control design`) or a YAML schedule of them by advance ratio",
    ),
    NodeParameter("num_blades", 0, "blades of the rotor; 0: take it from the controller file", minimum=0),
    NodeParameter("steps_per_rev", 0, "control steps per revolution; 0: from the controller file", minimum=0),
    NodeParameter("samples_per_step", 0, "load samples per step; 0: from the controller file", minimum=0),
    NodeParameter("max_deflection_deg", 5.0, "flap saturation", "deg", above=0.0, maximum=45.0),
    NodeParameter("max_rate_deg_per_step", 5.0, "largest flap change per control step", "deg/step", above=0.0),
    NodeParameter("watchdog_timeout", 0.5, "no loads for this long: fade the flaps to zero and report", "s", above=0.0),
    NodeParameter("rearm_steps", 24, "good consecutive steps before closing the loop again after a fault", minimum=0),
    NodeParameter("autostart", False, "configure and activate at start"),
    NodeParameter(
        "dither_deg",
        0.0,
        "RMS of a white dither added to the closed-loop flap commands (online identification)",
        "deg",
        minimum=0.0,
    ),
    NodeParameter("dither_seed", 0, "seed of the dither", minimum=0),
    NodeParameter(
        "swap_min_margin",
        0.02,
        "closed-loop margin a hot-swapped controller's check record must show",
        minimum=0.0,
        maximum=0.99,
    ),
    NodeParameter(
        "swap_match_revolutions",
        MATCH_REVOLUTIONS,
        "revolutions of free response a hot-swapped controller's starting state matches (bumpless switch)",
        "rev",
        minimum=1,
    ),
    NodeParameter(
        "executor",
        "single",
        "rclpy executor: single (SingleThreadedExecutor) or events (rclpy.experimental.EventsExecutor, "
        "lower per-callback overhead)",
        choices=("single", "events"),
        read_only=True,
        check=lambda v: (
            "events needs rclpy >= 7.1.4 (this one has no EventsExecutor)"
            if v == "events" and EventsExecutor is None
            else None
        ),
    ),
)


def spin_until_shutdown(executor: Any) -> None:
    """Spin until the context shuts down (Ctrl-C, SIGTERM, a shutdown transition's end).

    ``spin_once`` in a loop, because ``EventsExecutor.spin()`` of Jazzy's rclpy ignores SIGINT and
    SIGTERM (measured: still running after both); looping on ``spin_once`` it stops on either.
    """
    while rclpy.ok(context=executor_context(executor)):
        executor.spin_once(timeout_sec=0.1)


def executor_context(executor: Any) -> Any:
    return getattr(executor, "context", None) or rclpy.get_default_context()


def main(args: Sequence[str] | None = None) -> int:
    """``controller_node``: see the module docstring; ``--help`` lists the parameters."""

    def run(node: Any, executor: Any) -> int:
        if node.params["executor"] == "events":
            executor.remove_node(node)
            executor = EventsExecutor()
            executor.add_node(node)
        if node.params["autostart"]:
            if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                return 1
            node.trigger_activate()
        spin_until_shutdown(executor)
        return 0

    return run_node(
        "controller_node",
        "Periodic flap controller (a lifecycle node: configure / activate / deactivate / cleanup; "
        "~/estop and ~/clear_estop services).",
        PARAMETERS,
        ControllerNode,
        args,
        run,
    )


class ControllerNode(LifecycleNode):
    """Thin lifecycle wrapper around :class:`ControllerRuntime`."""

    def __init__(self, name: str = "controller_node") -> None:
        super().__init__(name)
        self.params = ParameterSet(self, PARAMETERS)
        self.runtime: ControllerRuntime | None = None
        self.schedule: ControllerSchedule | None = None
        # rclpy's Node keeps its own _services/_timers lists; these names must not shadow them.
        self._owned_subs: list = []
        self._owned_timers: list = []
        self._owned_services: list = []
        self._pub = None
        self._diag = None
        self._warned = False
        self._guard_change_state()

    def _guard_change_state(self) -> None:
        """Refuse, instead of dying on, a transition the current state does not have.

        rclpy's ``change_state`` service raises RCLError into the executor for a transition id
        that is not valid from the current state (``configure`` while inactive), which ends the
        process; an operator's mistake must only be answered with ``success: false``.
        """
        name = f"{self.get_fully_qualified_name()}/change_state"
        for srv in self.services:
            if srv.srv_name == name:
                inner = srv.callback

                def guarded(request: Any, response: Any, inner: Any = inner) -> Any:
                    try:
                        return inner(request, response)
                    except RCLError as exc:
                        self.get_logger().error(f"transition {request.transition.id} refused: {exc}")
                        response.success = False
                        return response

                srv.callback = guarded

    # ------------------------------------------------------------------ lifecycle
    def _rotor_layout(self, ctrl: RotorController) -> RotorLayout:
        """The rotor's layout: the parameters where given (non-zero), the file's otherwise."""
        given = {k: int(self.params[k]) for k in ("num_blades", "steps_per_rev", "samples_per_step")}
        return RotorLayout(**{k: v or getattr(ctrl.layout, k) for k, v in given.items()})

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        path = str(self.params["controller_file"])
        try:
            if not path:
                raise ControllerFileError("parameter controller_file is empty")
            if path.endswith((".yaml", ".yml")):
                self.schedule = load_schedule(path)
                ctrl = self.schedule.controllers[0]
            else:
                self.schedule = None
                ctrl = load_controller(path)
            layout = self._rotor_layout(ctrl)
            layout.check_compatible(ctrl.layout, what=f"controller file {path!r}")
            limits = SafetyLimits(
                max_deflection=np.deg2rad(float(self.params["max_deflection_deg"])),
                max_rate=np.deg2rad(float(self.params["max_rate_deg_per_step"])),
                rearm_steps=int(self.params["rearm_steps"]),
            )
            self.runtime = ControllerRuntime(ctrl, limits)
            self.runtime.set_dither(np.deg2rad(float(self.params["dither_deg"])), int(self.params["dither_seed"]))
            self._swap = SwapGate(
                layout,
                min_margin=float(self.params["swap_min_margin"]),
                flap_limit_deg=float(self.params["max_deflection_deg"]),
                match_revolutions=int(self.params["swap_match_revolutions"]),
            )
        except ValueError as exc:  # ControllerFileError, ConfigError, layout mismatch, unstable law
            self.get_logger().error(f"configure refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.ctrl = ctrl
        self.layout = layout
        self.nb, self.N, self.L = layout.num_blades, layout.steps_per_rev, layout.samples_per_step
        self._index = layout.channel_index(ctrl.measurements)
        self._vec = np.zeros(layout.step_vector_size)
        self._y = np.zeros(len(ctrl.measurements))
        self._empty = np.zeros(0)
        self._factory = rclpy_factory()
        # One command message, reused every step; self._cmd is a view of its deflection array.
        self._cmd_msg = self._factory.flap_command(Phase.of_step(0, self.N), np.zeros(self.nb), 0)
        self._cmd = np.frombuffer(self._cmd_msg.deflection, dtype=np.float64)
        self._out_index = ctrl.flap_index
        self._needs_hub = ctrl.needs_hub
        self._hub_pending: dict[int, Any] = {}
        self._blade_pending: dict[int, Any] = {}
        self._times = np.zeros(4096)
        self._ntimes = 0
        self._last_rx: float | None = None
        self._last_phase = None
        self._runs_seen = 0
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        loads_qos = qos_profile(TOPIC_BLADE_LOADS)
        # A plain publisher, not a lifecycle one: the fade-out after deactivate must still go out.
        self._pub = self.create_publisher(FlapCommand, TOPIC_FLAP_COMMAND, qos_profile(TOPIC_FLAP_COMMAND))
        self._diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        self._owned_subs = [self.create_subscription(BladeLoads, TOPIC_BLADE_LOADS, self._on_blade, loads_qos)]
        if self._needs_hub:
            self._owned_subs.append(
                self.create_subscription(HubLoads, TOPIC_HUB_LOADS, self._on_hub, qos_profile(TOPIC_HUB_LOADS))
            )
        self._owned_timers = [
            # A fifth of the timeout is resolution enough; a faster timer only wakes the executor
            # (each wake of rclpy's executor walks all of the node's entities) between steps.
            self.create_timer(float(self.params["watchdog_timeout"]) / 5, self._watchdog),
            self.create_timer(1.0, self._publish_diagnostics),
        ]
        if self.schedule is not None:
            self._owned_subs.append(
                self.create_subscription(RotorState, TOPIC_STATE, self._on_state, qos_profile(TOPIC_STATE))
            )
            self._scheduled = 0
        self._owned_services = [
            self.create_service(Trigger, "~/estop", self._on_estop),
            self.create_service(Trigger, "~/clear_estop", self._on_clear_estop),
            self.create_service(SwapController, "~/swap_controller", self._on_swap),
        ]
        order = ctrl.system.n if ctrl.system is not None else 0
        self.get_logger().info(
            f"configured {ctrl.description} from {path}: order {order}, {len(ctrl.measurements)} measurements -> "
            f"{len(ctrl.flaps)} flaps, rotor {layout.to_meta()}"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        if self.runtime is None:
            return TransitionCallbackReturn.FAILURE
        try:
            self.runtime.activate()
        except RuntimeError as exc:
            self.get_logger().error(f"activate refused: {exc}")
            return TransitionCallbackReturn.FAILURE
        return super().on_activate(state)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        if self.runtime is not None:
            self.runtime.deactivate()
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: State) -> TransitionCallbackReturn:
        if self.runtime is not None:
            self.runtime.estop()
        self._teardown()
        return TransitionCallbackReturn.SUCCESS

    def _teardown(self) -> None:
        for s in self._owned_subs:
            self.destroy_subscription(s)
        for t in self._owned_timers:
            self.destroy_timer(t)
        for v in self._owned_services:
            self.destroy_service(v)
        if self._pub is not None:
            self.destroy_publisher(self._pub)
        if self._diag is not None:
            self.destroy_publisher(self._diag)
        self._owned_subs, self._owned_timers, self._owned_services = [], [], []
        self._pub, self._diag = None, None
        self.runtime = None

    # ------------------------------------------------------------------ data path
    def _on_state(self, msg) -> None:
        """Gain scheduling: switch to the controller designed nearest the reported operating point."""
        try:
            value = float(getattr(msg, self.schedule.variable))
            i = self.schedule.nearest(value)
            if i != self._scheduled:
                c = self.schedule.controllers[i]
                self.runtime.set_controller(c)
                self._scheduled = i
                self.ctrl = c
                self.get_logger().info(
                    f"scheduled {c.description} ({self.schedule.variable} {self.schedule.points[i]} for {value:.4g})"
                )
        except Exception as exc:  # never let a callback raise
            self._report(f"rotor state callback: {exc}")

    def _on_hub(self, msg) -> None:
        try:
            self._hub_pending[int(msg.phase.step)] = msg
            self._try_step(int(msg.phase.step))
        except Exception as exc:  # never let a callback raise
            self._report(f"hub loads callback: {exc}")

    def _on_blade(self, msg) -> None:
        try:
            if self._needs_hub:
                self._blade_pending[int(msg.phase.step)] = msg
                self._try_step(int(msg.phase.step))
            else:
                self._step(msg, None)
        except Exception as exc:  # never let a callback raise
            self._report(f"blade loads callback: {exc}")

    def _try_step(self, step: int) -> None:
        if step in self._blade_pending and step in self._hub_pending:
            self._step(self._blade_pending.pop(step), self._hub_pending.pop(step))
        # A partner that never comes must not pile up; older halves are dropped.
        for pending in (self._blade_pending, self._hub_pending):
            for s in [s for s in pending if s < step - 2]:
                del pending[s]

    def _step(self, blade, hub) -> None:
        t0 = time.perf_counter()
        rt = self.runtime
        if rt is None:
            return
        step = int(blade.phase.step)
        k = int(blade.phase.azimuth_index)
        self._last_rx = time.monotonic()
        y = self._measure(blade, hub)
        u = rt.update(step, k, y)
        if rt.counters.new_runs != self._runs_seen:
            self._runs_seen = rt.counters.new_runs
            self.get_logger().warning(
                f"{rt.counters.last_fault}: fading, state reset, re-arming after {rt.limits.rearm_steps} good steps"
            )
        if y is self._empty:
            self._report(rt.counters.last_fault or "malformed loads message")
        elif rt.counters.last_fault and rt.counters._in_burst:
            self._report(rt.counters.last_fault)
        else:
            self._warned = False
        self._last_phase = phase_of(blade)
        self._publish(self._last_phase.advanced(1), u)
        dt = time.perf_counter() - t0
        self._times[self._ntimes % self._times.size] = dt
        self._ntimes += 1

    def _measure(self, blade, hub) -> np.ndarray:
        """The controller's measurement vector, or an empty array if the message layout is wrong."""
        nb, L = self.nb, self.L
        if (
            blade.num_blades != nb
            or blade.samples_per_step != L
            or blade.phase.steps_per_rev != self.N
            or len(blade.loads) != L * nb * 6
            or len(blade.flap_angle) != nb
            or (hub is not None and len(hub.loads) != L * 6)
        ):
            return self._empty
        nbl = L * nb * 6
        v = self._vec
        v[:nbl] = np.frombuffer(blade.loads, dtype=np.float64)
        if hub is not None:
            v[nbl : nbl + 6 * L] = np.frombuffer(hub.loads, dtype=np.float64)
        v[nbl + 6 * L :] = np.frombuffer(blade.flap_angle, dtype=np.float64)
        np.take(v, self._index, out=self._y)
        return self._y

    def _publish(self, phase, u: np.ndarray) -> None:
        rt = self.runtime
        if rt.mode in (Mode.IDLE, Mode.ESTOP) and not np.any(self._cmd):
            return  # nothing commanded and nothing to fade
        self._cmd[:] = 0.0
        self._cmd[self._out_index] = u
        stamp = self.get_clock().now().nanoseconds if self._sim_time else time.time_ns()  # the same without sim time
        self._pub.publish(self._factory.retarget(self._cmd_msg, phase, stamp))

    def _report(self, text: str) -> None:
        if not self._warned:
            self.get_logger().error(f"{text}; publishing the safe command")
            self._warned = True

    def _watchdog(self) -> None:
        try:
            rt = self.runtime
            if rt is None or self._last_rx is None or rt.mode not in (Mode.ACTIVE, Mode.FADING, Mode.FAULT):
                return
            if time.monotonic() - self._last_rx > float(self.params["watchdog_timeout"]):
                u = rt.stale()
                self._report("no loads within watchdog_timeout")
                if self._last_phase is not None:
                    # Keep commanding the steps the rotor is presumably in while loads are missing.
                    self._last_phase = self._last_phase.advanced(1)
                    self._publish(self._last_phase.advanced(1), u)
        except Exception as exc:  # never let a callback raise
            self._report(f"watchdog: {exc}")

    def _on_estop(self, request, response):
        if self.runtime is not None:
            self.runtime.estop()
            self._cmd[:] = 0.0
            if self._last_phase is not None:
                self._publish(self._last_phase.advanced(1), self.runtime.command)
            # Leave 'active' so that, after ~/clear_estop, an activate transition closes the loop again.
            if self._state_machine.current_state[1] == "active":
                self.trigger_deactivate()
        response.success = self.runtime is not None
        response.message = "e-stop latched (node inactive)" if response.success else "not configured"
        self.get_logger().warning(response.message)
        return response

    def _on_swap(self, request, response):
        """Hot swap (:class:`ltp_control.rotor.hot_swap.SwapGate`); between two steps, as callbacks are."""
        try:
            rt = self.runtime
            if rt is None:
                response.accepted, response.message = False, "swap refused: not configured"
            elif self.schedule is not None:
                response.accepted, response.message = False, "swap refused: the node is gain-scheduling"
            else:
                k = 0 if self._last_phase is None else (int(self._last_phase.azimuth_index) + 1) % self.N
                path, configured = str(request.controller_file), str(self.params["controller_file"])
                response.accepted, response.message = self._swap.request(rt, path, k, configured)
                if response.accepted:
                    self.ctrl = rt.controller
        except Exception as exc:  # never let a callback raise; the running controller stays
            response.accepted, response.message = False, f"swap refused: {exc}"
        if response.accepted:  # two call sites: rclpy's logger keeps one severity per call site
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
        return response

    def _on_clear_estop(self, request, response):
        if self.runtime is not None:
            self.runtime.clear_estop()
        response.success = self.runtime is not None
        response.message = "e-stop cleared; activate to close the loop" if response.success else "not configured"
        return response

    def _publish_diagnostics(self) -> None:
        try:
            rt = self.runtime
            if rt is None:
                return
            c = rt.counters
            n = min(self._ntimes, self._times.size)
            t = np.sort(self._times[:n]) * 1e6 if n else np.zeros(1)
            level = DiagnosticStatus.OK
            faults = c.rejected_nonfinite or c.rejected_size or c.watchdog_trips or c.new_runs
            if rt.mode in (Mode.FAULT, Mode.ESTOP) or faults:
                level = DiagnosticStatus.WARN
            values = {
                "mode": rt.mode.value,
                "updates": c.updates,
                "rejected_nonfinite": c.rejected_nonfinite,
                "rejected_size": c.rejected_size,
                "out_of_order": c.out_of_order,
                "phase_jumps": c.phase_jumps,
                "watchdog_trips": c.watchdog_trips,
                "saturated": c.saturated,
                "rate_limited": c.rate_limited,
                "estops": c.estops,
                "new_runs": c.new_runs,
                "last_fault": c.last_fault,
                "swaps_accepted": self._swap.counters.accepted,
                "swaps_refused": self._swap.counters.refused,
                "last_swap_refusal": self._swap.counters.last_reason,
                "dither_deg": self.params["dither_deg"],
                "compute_us_p50": f"{np.percentile(t, 50):.1f}",
                "compute_us_p99": f"{np.percentile(t, 99):.1f}",
                "compute_us_max": f"{t[-1]:.1f}",
            }
            status = DiagnosticStatus(
                name="ltp_control: controller",
                hardware_id=self.get_name(),
                level=level,
                message=f"{rt.mode.value}; {c.updates} updates",
                values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
            )
            arr = DiagnosticArray(status=[status])
            arr.header.stamp = self.get_clock().now().to_msg()
            self._diag.publish(arr)
        except Exception as exc:  # never let a callback raise
            self._report(f"diagnostics: {exc}")
