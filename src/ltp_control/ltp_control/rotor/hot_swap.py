"""Bumpless switching between controllers while the loop runs.

A new controller started from a zero state outputs nearly nothing at first: the flaps fall back
towards zero (as fast as the rate limit lets them) and the vibration the old controller had
cancelled returns until the new one has built up its own state, a bump of a few revolutions at
every switch. Instead the new controller starts from the state whose free response, its output
over the next ``match_revolutions`` revolutions with no further input, matches the old
controller's from its present state in least squares,

    x_new = argmin || O_new(k) x - O_old(k) x_old ||,   O(k) = [C_k; C_{k+1} A_k; ...],

so both predict the same command trajectory from the present on and the loads see no step. Two
controllers designed on nearly the same model (adaptive re-designs, neighbouring schedule points)
have nearly the same free responses, so the residual is small; it is reported. It is not zero for
re-designs on the rotor (40-55 %), and what is left shows as a transient of a few revolutions: a
longer match weights the slow modes that carry it (:data:`MATCH_REVOLUTIONS`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rotor_core.layout import RotorLayout

from ltp_control.model import PeriodicStateSpace

from .adaptive import check_record_problem
from .controller_file import ControllerFileError, RotorController, load_controller
from .runtime import ControllerRuntime, StateSpaceLaw


MATCH_REVOLUTIONS = 4
"""Revolutions of free response a swap matches by default. Measured on the sweep's rotor (a
re-design at mu 0.17 swapped in, hub FZ 4/rev reduction of the two revolutions after the swap,
88 % without a swap): 66 / 40 % matching one revolution, 58 / 78 % four, 58 / 82 % eight, 13 / 90 %
from a zero state (docs/online.md)."""


def free_response_matrix(K: PeriodicStateSpace, k: int, steps: int) -> np.ndarray:
    """O(k): outputs at steps k, k+1, ..., k+steps-1 of the free response from the state at step k,
    shape (steps * p, n)."""
    N, n = K.N, K.n
    O = np.empty((steps * K.p, n))
    Phi = np.eye(n)
    for i in range(steps):
        j = (k + i) % N
        O[i * K.p : (i + 1) * K.p] = K.C[j] @ Phi
        Phi = K.A[j] @ Phi
    return O


def matched_state(
    old: PeriodicStateSpace, x_old: np.ndarray, new: PeriodicStateSpace, k: int, steps: int
) -> tuple[np.ndarray, float]:
    """State of ``new`` whose free response from step k matches that of ``old`` from ``x_old``.

    Parameters
    ----------
    old, new : PeriodicStateSpace
        Controllers with the same outputs.
    x_old : ndarray, shape (old.n,)
    k : int
        Azimuth index of the next step.
    steps : int
        Length of the matched response (a revolution is enough for the slowest harmonic).

    Returns
    -------
    x_new : ndarray, shape (new.n,)
    mismatch : float
        Relative residual of the matched responses (0 for identical controllers).
    """
    target = free_response_matrix(old, k, steps) @ np.asarray(x_old, dtype=float)
    O = free_response_matrix(new, k, steps)
    x_new = np.linalg.lstsq(O, target, rcond=None)[0]
    scale = float(np.linalg.norm(target))
    mismatch = float(np.linalg.norm(O @ x_new - target) / scale) if scale > 0 else 0.0
    return x_new, mismatch


def swap(
    runtime: ControllerRuntime,
    controller: RotorController,
    next_azimuth: int,
    match_revolutions: int = MATCH_REVOLUTIONS,
) -> float | None:
    """Install ``controller`` into a running runtime without a bump.

    The command, limits, mode and counters carry over (:meth:`ControllerRuntime.set_controller`);
    between state-space controllers the new state is :func:`matched_state`, between HHC controllers
    the command harmonics carry over. Raises as :meth:`ControllerRuntime.set_controller` does.

    Returns
    -------
    float or None
        The relative mismatch of the matched free responses (None when no state was matched).
    """
    old = runtime.law
    runtime.set_controller(controller)
    new = runtime.law
    if isinstance(old, StateSpaceLaw) and isinstance(new, StateSpaceLaw):
        x, mismatch = matched_state(old.K, old.state, new.K, next_azimuth, match_revolutions * runtime.N)
        new.set_state(x)
        return mismatch
    if not isinstance(old, StateSpaceLaw) and not isinstance(new, StateSpaceLaw) and old.ub.size == new.ub.size:
        new.hhc.u = old.hhc.u.copy()
        new._table[:] = old._table
        new._applied = old._applied.copy()
    return None


@dataclass
class SwapCounters:
    """Hot swaps asked for, done and refused (reported in /diagnostics)."""

    requests: int = 0
    accepted: int = 0
    refused: int = 0
    last_reason: str = ""
    last_mismatch: float = float("nan")


class SwapGate:
    """What ``controller_node``'s ``~/swap_controller`` service does, without ROS.

    A request names a controller file. It is refused, counted, and the running controller stays,
    when the file is unreadable or for another rotor, measures or commands other channels, has a
    law that cannot run (e.g. unstable), or carries no passed closed-loop check at least as strict
    as the node's limits (:func:`ltp_control.rotor.adaptive.check_record_problem`); otherwise it is
    installed bumplessly (:func:`swap`) at the next step. A return to the controller the node was
    configured with (the operator's) needs no record.

    Parameters
    ----------
    layout : RotorLayout
        The rotor's.
    min_margin : float
        Required closed-loop margin of the check record.
    flap_limit_deg : float
        Largest predicted flap amplitude of the check record [deg] (the node's saturation).
    match_revolutions : int
        Revolutions of free response the new state matches (:func:`swap`).
    """

    def __init__(
        self,
        layout: RotorLayout,
        *,
        min_margin: float,
        flap_limit_deg: float,
        match_revolutions: int = MATCH_REVOLUTIONS,
    ) -> None:
        if match_revolutions < 1:
            raise ValueError(f"match_revolutions: expected >= 1, got {match_revolutions}")
        self.layout, self.min_margin, self.flap_limit_deg = layout, float(min_margin), float(flap_limit_deg)
        self.match_revolutions = int(match_revolutions)
        self.counters = SwapCounters()

    def request(
        self, runtime: ControllerRuntime, path: str, next_azimuth: int, configured: str = ""
    ) -> tuple[bool, str]:
        """Check the file and swap it in; (accepted, message).

        ``configured`` is the file the node was configured with (the operator's choice): a return
        to it needs no check record.
        """
        c = self.counters
        c.requests += 1
        try:
            ctrl = load_controller(path, self.layout)
            back = bool(configured) and Path(path).resolve() == Path(configured).resolve()
            problem = (
                None
                if back
                else check_record_problem(ctrl, min_margin=self.min_margin, flap_limit_deg=self.flap_limit_deg)
            )
            if problem is not None:
                raise ControllerFileError(problem)
            mismatch = swap(runtime, ctrl, next_azimuth, self.match_revolutions)
        except ValueError as exc:  # ControllerFileError, an unstable or mismatched law
            c.refused += 1
            c.last_reason = f"swap refused ({path}): {exc}"
            return False, c.last_reason
        c.accepted += 1
        c.last_mismatch = float("nan") if mismatch is None else mismatch
        match = "" if mismatch is None else f", free responses matched to {100 * mismatch:.1f} %"
        return True, f"swapped in {ctrl.description} from {path}{match}"
