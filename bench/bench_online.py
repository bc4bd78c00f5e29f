"""Online identification: the update for one revolution of the all-blade problem, against alternatives.

Data: the simulated rotor (trimmed at mu 0.28) with a 0.3 deg white dither on the four flaps, 60
revolutions. The estimator (:class:`ltp_ident.online.OnlineEstimator`, default settings) takes the
steps one by one; the time of the 24 ``update`` calls of a revolution is recorded after its
warm-up (20 revolutions). Two alternatives in the same run solve the same regression (the rows
the estimator formed, captured in a first pass) the textbook ways:

* recursive least squares in covariance form, one rank-1 update per row with exponential
  forgetting per row (96 rows per revolution);
* the batch least-squares solution over a sliding window of the last 1/(1-f) revolutions, re-solved
  every revolution (numpy lstsq).

The estimator's figure includes everything it does per revolution (regressors, accumulation,
solve, effectiveness, checks, the one-revolution-ahead prediction); its "core" row times the
accumulation and the solve only, the work the alternatives do. Goal (issue 11): under 5 ms for
24 outputs (Fz and My of the four blades at the L = 3 samples) and 4 flaps.

Usage: ``python bench/bench_online.py [--quick] [--write]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
for pkg in ("rotor_core", "rotor_io", "rotor_sim", "ltp_control", "ltp_ident"):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / pkg))

import numpy as np  # noqa: E402
from _results import write_section  # noqa: E402
from ltp_ident.online import OnlineEstimator, OnlineSettings  # noqa: E402
from ltp_ident.online_prior import online_prior  # noqa: E402
from rotor_io.bag import LoadSeries  # noqa: E402
from rotor_core.layout import RotorLayout  # noqa: E402
from rotor_sim.simulation import RotorSimulation  # noqa: E402

LAYOUT = RotorLayout()  # the simulated default rotor: 4 blades, N = 24, L = 3


class Capture(OnlineEstimator):
    """The estimator, keeping the regression rows X (rows, nx) and targets Y (rows, p) of every
    complete revolution it learnt from."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.rows: list[tuple[np.ndarray, np.ndarray]] = []
        self._X: np.ndarray | None = None

    def _rows(self, kk, Phi):
        X = super()._rows(kk, Phi)
        self._X = X.reshape(-1, X.shape[-1]).copy()
        return X

    def _end_revolution(self) -> None:
        self._X = None
        super()._end_revolution()
        if self._X is not None and self._last_revolution is not None:
            Yt = self._last_revolution[4]
            self.rows.append((self._X, Yt.reshape(-1, Yt.shape[-1]).copy()))


def simulate(revs: int) -> tuple[list, int]:
    sim = RotorSimulation()
    sim.trim()
    N, Nb = sim.steps_per_rev, sim.num_blades
    rng = np.random.default_rng(0)
    out = sim.run(np.radians(0.3) * rng.standard_normal((revs * N, Nb)))
    steps = [(t, int(out["azimuth_index"][t]), out["blade_loads"][t], out["flap_angle"][t]) for t in range(revs * N)]
    return steps, N


def time_estimator(steps, N, settings, warm: int, prior=None) -> np.ndarray:
    est = OnlineEstimator(LAYOUT, settings, prior=prior)
    times = []
    for r in range(len(steps) // N):
        t0 = time.perf_counter()
        for s in steps[r * N : (r + 1) * N]:
            est.update(*s)
        if r >= warm:
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def prior_of(steps, N, settings):
    """The online prior of the simulated steps (as a recorded run; ltp_ident.online_prior)."""
    t, k, y, u = (np.array(v) for v in zip(*steps))
    return online_prior(LAYOUT, settings, [LoadSeries(N, t, k, t, y, u)])


def captured_rows(steps, N, settings) -> list[tuple[np.ndarray, np.ndarray]]:
    est = Capture(LAYOUT, settings)
    for st in steps:
        est.update(*st)
    return est.rows


def core_times(rows, settings, nx: int, warm: int) -> np.ndarray:
    """Accumulation + Cholesky solve only (what the estimator does besides its checks)."""
    import scipy.linalg.blas
    import scipy.linalg.lapack

    R = np.zeros((nx, nx), order="F")
    S = np.zeros((nx, rows[0][1].shape[1]))
    rho = settings.ridge * rows[0][0].shape[0]
    times = []
    for r, (X, Y) in enumerate(rows):
        t0 = time.perf_counter()
        R = scipy.linalg.blas.dsyrk(1.0, X, beta=settings.forgetting, c=R, trans=1, lower=0, overwrite_c=1)
        S = settings.forgetting * S + X.T @ Y
        A = np.triu(R)
        A.flat[:: nx + 1] += rho
        c, _ = scipy.linalg.lapack.dpotrf(A, lower=0, clean=0, overwrite_a=1)
        scipy.linalg.lapack.dpotrs(c, S)
        if r >= warm:
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def covariance_rls_times(rows, settings, nx: int, warm: int) -> np.ndarray:
    rows_per_rev = rows[0][0].shape[0]
    lam = settings.forgetting ** (1.0 / rows_per_rev)
    P = np.eye(nx) * 1e6
    theta = np.zeros((nx, rows[0][1].shape[1]))
    times = []
    for r, (X, Y) in enumerate(rows):
        t0 = time.perf_counter()
        for x, y in zip(X, Y):
            Px = P @ x
            k = Px / (lam + x @ Px)
            theta += np.outer(k, y - x @ theta)
            P = (P - np.outer(k, Px)) / lam
        if r >= warm:
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def window_lstsq_times(rows, settings, warm: int) -> np.ndarray:
    W = int(round(1.0 / (1.0 - settings.forgetting)))
    times = []
    for r in range(len(rows)):
        t0 = time.perf_counter()
        lo = max(0, r - W + 1)
        X = np.vstack([rows[i][0] for i in range(lo, r + 1)])
        Y = np.vstack([rows[i][1] for i in range(lo, r + 1)])
        np.linalg.lstsq(X, Y, rcond=None)
        if r >= warm:
            times.append(time.perf_counter() - t0)
    return np.array(times) * 1e3


def _latency(sweep: dict) -> str:
    """How the adaptive H2's swaps were timed in the run (sweep.swap_latency; older runs: wall clock)."""
    latency = sweep.get("swap_latency")
    if not latency:
        return "whenever its re-design finished (wall clock: runs not repeatable)"
    return f"{latency} revolution(s) after they were due, the lockstep loop held meanwhile (repeatable runs)"


def _prior(sweep: dict) -> str:
    """The adaptive H2's online prior in the run (sweep.online_prior; older runs: none)."""
    p = sweep.get("online_prior")
    if not p:
        return "its online estimate without a prior"
    if p.get("source") == "online YAML":
        return f"its online estimate with the prior its online YAML names ({Path(p['file']).name})"
    points = p.get("advance_ratios") or []
    where = (
        f"the identification ensembles at advance ratios {', '.join(f'{m:g}' for m in points)} (a bank read at "
        "the current advance ratio"
        if len(points) > 1
        else "the identification ensemble ("
    )
    return (
        f"its online estimate with the prior of {where}; {p['runs']} runs, "
        f"{p['revolutions']} revolutions per point) weighted as {p['weight_revolutions']:g} of them"
    )


def sweep_text(results_json: str) -> str:
    """The sweep's goals table from a campaign's results.json (measured over ROS 2 by the campaign)."""
    import json

    sweep = json.loads(Path(results_json).read_text())["sweep"]
    g = sweep["goals"]
    rows = []
    for name, row in g["controllers"].items():
        fault = row.get("fault") or {}
        rows.append(
            f"| {name} | {row['min_FZ_reduction_after_first_window']:.1f} | {row['mean_FZ_reduction']:.1f} | "
            f"{-row['max_MX_increase']:.1f} | {-row['max_MY_increase']:.1f} | "
            f"{fault.get('recovery_revolutions', '-')} | {sweep['runs'][name]['flap_peak_deg']:.2f} |"
        )
    online = sweep.get("online", {})
    errs = np.array([r["prediction_error"] for r in online.get("revolutions", [])], dtype=float)
    errs = errs[np.isfinite(errs)]
    verdicts = ", ".join(f"{k}: {v}" for k, v in g.get("adaptive_h2", {}).items())
    return (
        f"Advance ratio {min(sweep['advance_ratio']):.2f}-{max(sweep['advance_ratio']):.2f} over "
        f"{len(sweep['advance_ratio'])} revolutions with a flap-effectiveness fault, each controller over ROS 2 "
        f"(sim_node lockstep, controller_node, ident_node online for the adaptive H2); hub 4/rev reductions in % of "
        f"the uncontrolled rotor through the same scenario, {g['window']}-revolution windows after the first. "
        f"Adaptive H2 swaps {_latency(sweep)}; {_prior(sweep)}.\n\n"
        "| controller | min FZ window | mean FZ | min MX window | min MY window | revs to recover from the fault "
        "| flap peak [deg] |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n"
        + "\n".join(rows)
        + f"\n\nGoals of the adaptive H2: {verdicts}. Online model one-revolution-ahead hub prediction error: "
        f"median {np.median(errs):.3f}, 90th percentile {np.percentile(errs, 90):.3f} over {errs.size} revolutions."
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 revolutions, no RESULTS.md update")
    ap.add_argument("--write", action="store_true", help="update bench/RESULTS.md")
    ap.add_argument("--sweep", help="also copy the goals of a campaign's sweep stage (its results.json) to RESULTS.md")
    ns = ap.parse_args(argv)
    if ns.sweep:
        write_section("Adaptive control through the flight-speed sweep (rotor-demo sweep stage)", sweep_text(ns.sweep))
    revs, warm = (20, 10) if ns.quick else (60, 20)
    steps, N = simulate(revs)
    load = os.getloadavg()[0]
    lines = []
    for comps in (("Fz", "My"), ("Fz", "Mx", "My")):
        st = OnlineSettings(components=comps)
        est = time_estimator(steps, N, st, warm)
        prior = prior_of(steps, N, st)
        with_prior = time_estimator(steps, N, dataclasses.replace(st, prior_revolutions=3.0), warm, prior=prior)
        differenced = dataclasses.replace(st, prior_revolutions=10.0, revolution_differences=2)
        with_differences = time_estimator(steps, N, differenced, warm, prior=prior)
        rows = captured_rows(steps, N, st)
        nx = rows[0][0].shape[1]
        w = max(0, warm - (revs - len(rows)))
        core = core_times(rows, st, nx, w)
        rls = covariance_rls_times(rows, st, nx, w)
        lsq = window_lstsq_times(rows, st, w)
        p = len(comps) * LAYOUT.samples_per_step * LAYOUT.num_blades
        best = min(np.median(rls), np.median(lsq))
        for name, t in (
            ("online estimator, full update", est),
            ("online estimator with a prior, full update", with_prior),
            ("online estimator, prior + revolution differences 2 (the packaged YAML), full update", with_differences),
            ("online estimator, accumulate + solve", core),
            ("covariance-form RLS, per row", rls),
            (f"sliding-window lstsq ({int(round(1 / (1 - st.forgetting)))} revs)", lsq),
        ):
            lines.append(
                f"| {p} | {nx} | {name} | {np.median(t):.2f} | {np.percentile(t, 90):.2f} | {t.max():.2f} | "
                f"{best / np.median(t):.2f} |"
            )
    head = (
        f"Update for one revolution (24 steps), N = 24, L = 3, 4 blades and flaps, memory 10 revolutions, "
        f"azimuth harmonics 3; milliseconds per revolution over {revs - warm} revolutions after a {warm}-revolution "
        f"warm-up; load average {load:.1f} on this 2-core machine during the run (shared: timings are noisy). "
        "Ratio: median of the faster alternative / median of the row.\n\n"
        "| outputs | parameters per output | method | median | p90 | max | alternative / this |\n"
        "| ---: | ---: | --- | ---: | ---: | ---: | ---: |\n"
    )
    text = head + "\n".join(lines)
    print(text)
    if ns.write and not ns.quick:
        write_section("Online identification update (bench_online.py)", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
