"""Closed-loop runs over ROS 2: sim_node and controller_node in their own processes.

This is how a rig run looks: the simulator node (lockstep) publishes loads, the controller node
answers with flap commands, and the simulator logs what it published to a rosbag2 directory, as a
rig's data logger would (a subscriber-side recorder lost the first steps to DDS discovery or lagged
the loop in our runs). Executables are found the way ``ros2 run`` finds them:
``<prefix>/lib/<package>/<executable>`` for each prefix of ``AMENT_PREFIX_PATH``. This module
starts processes and reads their bag; it does not import rclpy itself.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import yaml
from rotor_io.bag import LoadSeries, read_bag


class ClosedLoopError(RuntimeError):
    """A node failed, or the run did not complete; the message carries the node's last output."""


def find_executable(package: str, executable: str) -> Path:
    """Return the installed executable of a package, as ``ros2 run`` would resolve it."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        path = Path(prefix) / "lib" / package / executable
        if path.is_file():
            return path
    raise FileNotFoundError(
        f"executable {executable!r} of package {package!r} not found under AMENT_PREFIX_PATH "
        f"({', '.join(prefixes) or 'empty'}); build the workspace and source install/setup.bash"
    )


def ros_arguments(params: Mapping[str, object]) -> list[str]:
    """``--ros-args -p name:=value ...`` for a parameter mapping (strings quoted so they stay strings)."""
    out = ["--ros-args"]
    for key, value in params.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            # ROS parses parameter values as YAML: single-quote so strings stay strings.
            text = "'" + value.replace("'", "''") + "'"
        else:
            text = repr(value)
        out += ["-p", f"{key}:={text}"]
    return out


@dataclass
class ClosedLoopResult:
    """What a closed-loop run produced."""

    series: LoadSeries  # from the simulator's log
    sim_output: str
    controller_output: str
    wall_time: float
    companion_outputs: tuple[str, ...] = ()  # of the companion nodes, in their order

    @property
    def sim_steps_per_second(self) -> float:
        """Lockstep loop rate measured by sim_node itself (from its closing log line), steps/s."""
        m = re.search(r"finished (\d+) steps in ([0-9.]+) s", self.sim_output)
        return int(m.group(1)) / float(m.group(2)) if m and float(m.group(2)) > 0 else float("nan")


def run_closed_loop(
    *,
    state_file: str | Path,
    revolutions: int,
    controller_file: str | Path,
    overrides: Mapping[str, object] | None = None,
    controller_params: Mapping[str, object] | None = None,
    bag: str | Path | None = None,
    timeout: float = 600.0,
    command_timeout: float = 2.0,
    companions: Sequence[tuple[str, str, Mapping[str, object]]] = (),
    sim_params: Mapping[str, object] | None = None,
) -> ClosedLoopResult:
    """Run ``sim_node`` (lockstep) against ``controller_node`` and return what the simulator logged.

    Parameters
    ----------
    state_file : path
        Trimmed simulator state (``rotor-sim trim --save-state``) to start from.
    revolutions : int
        Length of the run.
    controller_file : path
        Controller file (or schedule) for ``controller_node``.
    overrides : mapping, optional
        Simulator configuration overrides (``{"operating.advance_ratio": 0.224}``).
    controller_params : mapping, optional
        Extra ROS parameters of the controller node (limits, watchdog).
    bag : path, optional
        Where the simulator writes its log of the run (default: a temporary directory).
    companions : sequence of (package, executable, parameters)
        Further nodes in their own processes for the run (e.g. ``ident_node`` in online mode),
        started before the simulator and stopped (SIGINT) after it.
    sim_params : mapping, optional
        Extra ROS parameters of the simulator node (e.g. ``await_ack`` for a lockstep companion).

    Raises
    ------
    ClosedLoopError
        When a node exits early or fails, or the run exceeds ``timeout`` seconds.
    """
    env = dict(os.environ)
    log_bag = Path(bag) if bag is not None else Path(tempfile.mkdtemp(prefix="closed_loop_")) / "log"
    sim_cmd = [sys.executable, str(find_executable("rotor_sim", "sim_node"))] + ros_arguments(
        {
            "mode": "lockstep",
            "revolutions": int(revolutions),
            "state_file": str(state_file),
            "trim": False,
            "command_timeout": float(command_timeout),
            "timeout_action": "hold",
            "min_subscribers": 1,  # the controller
            "record_bag": str(log_bag),
            "overrides": yaml.safe_dump(dict(overrides or {}), default_flow_style=True).strip() if overrides else "",
            **dict(sim_params or {}),
        }
    )
    ctrl_cmd = [sys.executable, str(find_executable("ltp_control", "controller_node"))] + ros_arguments(
        {"controller_file": str(controller_file), "autostart": True, **dict(controller_params or {})}
    )
    t0 = time.monotonic()
    ctrl_proc = subprocess.Popen(ctrl_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    others = [
        subprocess.Popen(
            [sys.executable, str(find_executable(pkg, exe))] + ros_arguments(dict(params)),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        for pkg, exe, params in companions
    ]
    sim_proc = subprocess.Popen(sim_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    procs = [ctrl_proc, *others, sim_proc]
    names = ["controller_node", *(exe for _, exe, _ in companions), "sim_node"]
    try:
        deadline = t0 + timeout
        while sim_proc.poll() is None:
            if time.monotonic() > deadline:
                stop_processes(procs)
                tails = "\n".join(f"--- {name}:\n{_tail(p)}" for name, p in zip(names, procs))
                raise ClosedLoopError(f"closed-loop run did not finish within {timeout} s; last output:\n{tails}")
            if ctrl_proc.poll() is not None:
                raise ClosedLoopError(f"controller_node exited early:\n{_tail(ctrl_proc)}")
            for (_, exe, _), proc in zip(companions, others):
                if proc.poll() is not None and proc.returncode != 0:
                    raise ClosedLoopError(f"{exe} exited early (status {proc.returncode}):\n{_tail(proc)}")
            time.sleep(0.02)
        wall = time.monotonic() - t0
        sim_out = sim_proc.stdout.read() if sim_proc.stdout else ""
        if sim_proc.returncode != 0:
            raise ClosedLoopError(f"sim_node failed (exit {sim_proc.returncode}):\n{sim_out[-3000:]}")
    finally:
        stop_processes(procs)
    ctrl_out = ctrl_proc.stdout.read() if ctrl_proc.stdout else ""
    other_out = tuple(p.stdout.read() if p.stdout else "" for p in others)
    if not log_bag.exists():
        raise ClosedLoopError(f"sim_node wrote no log bag {log_bag}:\n{sim_out[-1500:]}")
    series, _ = read_bag(log_bag)
    return ClosedLoopResult(series, sim_out, ctrl_out, wall, other_out)


def stop_processes(procs: Sequence[subprocess.Popen], timeout: float = 10.0) -> None:
    """SIGINT every process still running (the nodes write their logs and histories), then kill
    those that have not ended ``timeout`` seconds [s] after it."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()


def _tail(proc: subprocess.Popen) -> str:
    return proc.stdout.read()[-3000:] if proc.stdout else ""
