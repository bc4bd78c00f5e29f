"""The closed loop composed in one process from the nodes' cores, without ROS.

``sim_node`` (lockstep) + ``controller_node`` + ``ident_node`` online with ``lockstep_ack``: the
simulator steps, the controller runtime turns each step's loads into the next step's flaps, and the
online session learns from the loads; a swap due at the end of revolution r (a re-design, or a swap
back after a failed probation) takes effect at the first step of revolution r + 1 + latency, as in
the repeatable ROS run (docs/online.md). It is that run's oracle (tests/integration/
test_online_nodes.py: identical flaps), and a fast way to study adaptive policies: a 160-revolution
sweep takes seconds instead of a minute (tools/adaptive_study.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ltp_control.rotor.adaptive import Redesign
from ltp_control.rotor.controller_file import load_controller
from ltp_control.rotor.hot_swap import MATCH_REVOLUTIONS, SwapGate
from ltp_control.rotor.runtime import ControllerRuntime, SafetyLimits
from ltp_ident.online_prior import load_online_prior
from ltp_ident.online_session import OnlineSession, SessionEvent, read_online_config
from rotor_core.channels import step_vector
from rotor_io.bag import LoadSeries
from rotor_sim.experiment import series_from_steps
from rotor_sim.simulation import RotorSimulation


@dataclass
class ComposedRun:
    """What a composed run produced."""

    series: LoadSeries
    """The simulator's steps, as sim_node would log them."""
    session: OnlineSession | None
    """The online session (None without ``online_config``)."""


def composed_run(
    sim: RotorSimulation,
    controller_file: str | Path,
    revolutions: int,
    *,
    limits: SafetyLimits,
    dither_deg: float = 0.0,
    dither_seed: int = 0,
    online_config: str | Path | None = None,
    online_prior: str | Path | None = None,
    output_dir: str | Path = "online",
    swap_latency: int = 1,
    swap_min_margin: float = 0.02,
    swap_match_revolutions: int = MATCH_REVOLUTIONS,
    swaps: bool = True,
) -> ComposedRun:
    """Run the loop from the simulator's current state.

    Parameters
    ----------
    sim : RotorSimulation
        Trimmed (or restored from a state file); stepped in place.
    controller_file : path
        The loop's (initial) controller, as ``controller_node``'s ``controller_file``.
    revolutions : int
    limits : SafetyLimits
        controller_node's saturation, rate limit and re-arming [rad].
    dither_deg, dither_seed
        controller_node's ``dither_deg`` [deg] and ``dither_seed``.
    online_config : path, optional
        ident_node's online YAML; without it the controller runs alone (fixed, or an adaptive HHC).
    online_prior : path, optional
        ident_node's ``online_prior`` (default: the YAML's ``prior``).
    output_dir : path
        Where re-designed controller files go.
    swap_latency : int
        Whole revolutions from the end of the revolution a swap is due at to its first step (>= 1).
    swap_min_margin : float
        controller_node's ``swap_min_margin``.
    swap_match_revolutions : int
        controller_node's ``swap_match_revolutions``.
    swaps : bool
        False: re-designs are made and recorded but never swapped in (to study the designs
        themselves with the initial controller kept in the loop).
    """
    if swap_latency < 1:
        raise ValueError(f"swap_latency: expected >= 1 revolution, got {swap_latency}")
    layout = sim.layout
    N = layout.steps_per_rev
    ctrl = load_controller(controller_file, layout)
    rt = ControllerRuntime(ctrl, limits)
    rt.set_dither(np.deg2rad(dither_deg), dither_seed)
    rt.activate()
    gate = SwapGate(
        layout,
        min_margin=swap_min_margin,
        flap_limit_deg=float(np.degrees(limits.max_deflection)),
        match_revolutions=swap_match_revolutions,
    )
    session = None
    if online_config is not None:
        config = read_online_config(online_config)
        prior = load_online_prior(online_prior) if online_prior else None
        session = OnlineSession(layout, config, Path(output_dir), ctrl, initial_file=str(controller_file), prior=prior)
    index = layout.channel_index(ctrl.measurements)
    cmd = np.zeros(layout.num_blades)
    outs = []
    due: tuple[int, Redesign, SessionEvent] | None = None  # first step of the swapped-in controller
    for _ in range(int(revolutions) * N):
        o = sim.step(cmd)
        outs.append(o)
        if due is not None and session is not None and o.step == due[0] - 1:
            _, out, event = due
            due = None
            if event.file and swaps:
                ok, message = gate.request(rt, event.file, o.azimuth_index, str(controller_file))
                session.swapped(event, ok, message, out.controller if out.accepted else None)
        cmd = rt.update(o.step, o.azimuth_index, step_vector(o.blade_loads, o.hub_loads, o.flap_angle)[index]).copy()
        if session is None:
            continue
        session.estimator.set_advance_ratio(sim.advance_ratio)  # ident_node: from RotorState
        ready = session.update(o.step, o.azimuth_index, o.blade_loads, o.flap_angle)
        first = o.step + 1 + swap_latency * N
        if session.revert is not None and due is None:
            event, controller = session.revert
            session.revert = None
            due = (first, Redesign(True, event.reason, controller, None, 0.0, event.revolution), event)
        elif ready and due is None and session.model is not None:
            out, event = session.redesign(session.model)
            due = (first, out, event)
    series = series_from_steps(sim, outs)
    return ComposedRun(series, session)
