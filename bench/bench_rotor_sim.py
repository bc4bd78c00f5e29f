"""Benchmark and validation figures of rotor_sim; writes the ``rotor_sim`` section of bench/RESULTS.md.

At the default discretisation (N = 24, L = 3, RK4 at 5 deg), in one run:

* revolutions per wall-clock and CPU second of one process, compiled step (numba) beside the numpy
  reference, against real time (Omega / 2 pi), and their agreement,
* RK4 against RK4 with 8x finer steps,
* ensemble throughput (26 runs) on 1 and 2 process-pool workers and on a 2-worker Dask LocalCluster,
* trim over mu = 0 ... 0.40 in steps of 0.01 with measurement noise on,
* the operating-point study of the trim against the thesis (shaft-tilt convention),
* validation: thesis Table 4.1 sensitivity, linearity, impulse asymmetry, hub filtering.

Usage: ``python bench/bench_rotor_sim.py [--quick] [--figures docs/figures]`` (never a timing
assertion); the section is written through ``bench/_results.py``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("rotor_core", "rotor_io", "rotor_sim"):
    sys.path.insert(0, str(ROOT / "src" / pkg))
sys.path.insert(0, str(ROOT / "bench"))

from rotor_sim.config import default_config, load_config  # noqa: E402
from rotor_sim.excitation import flap_schedule  # noqa: E402
from rotor_sim.experiment import run_ensemble  # noqa: E402
from rotor_sim.reference import thesis_reference  # noqa: E402
from rotor_sim.simulation import RotorSimulation  # noqa: E402
from _results import publish  # noqa: E402

TITLE = "rotor_sim: simulator speed, accuracy, ensembles, validation (bench_rotor_sim.py)"
THESIS_MU = (0.28, 0.224, 0.17)


def timed_revs(sim: RotorSimulation, state: dict, revs: int) -> tuple[float, float, dict]:
    sim.restore_state(state)
    u = flap_schedule({"kind": "random", "blades": [1], "max_deg": 5.0}, revs * sim.steps_per_rev, 24, 4, seed=1)
    w, c = time.perf_counter(), time.process_time()
    out = sim.run(u)
    return revs / (time.perf_counter() - w), revs / (time.process_time() - c), out


def rk4_error(state: dict, revs: int) -> float:
    """Blade-1 Fz under a 2.7/rev flap: RK4 at 5 deg against RK4 at 0.625 deg, relative to its vibratory RMS."""
    spec = {"kind": "harmonic", "blades": [1], "harmonics": [{"order": 2.7, "amplitude_deg": 4.0}]}
    runs = []
    for sub in (1, 8):
        sim = RotorSimulation(default_config(discretisation__rk_subdivision=sub))
        sim.restore_state(state)
        runs.append(sim.run(flap_schedule(spec, revs * 24, 24, 4))["blade_loads"][:, -1, 0, 2])
    coarse, fine = runs
    return float(np.linalg.norm(coarse - fine) / np.linalg.norm(fine - fine.mean()))


def ensemble(sim: RotorSimulation, runs: int, revs: float, executor: cf.Executor, workers_write: bool) -> float:
    spec = {"kind": "random", "blades": [1], "max_deg": 5.0, "max_harmonic": 5.0}
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        run_ensemble(
            sim, spec, runs, revs, Path(d) / "ens", executor=executor, progress=False, workers_write=workers_write
        )
        return runs * revs / (time.perf_counter() - t)


def ensembles(sim: RotorSimulation, runs: int, revs: float) -> dict[str, float]:
    rates = {}
    for workers in (1, 2):
        for writer in ("workers", "client"):
            with cf.ProcessPoolExecutor(max_workers=workers) as ex:
                # warm workers before the clock starts: rotor_sim imported, kernel loaded, simulation built
                ensemble(sim, workers, 0.1, ex, True)
                rates[f"pool{workers}_{writer}"] = ensemble(sim, runs, revs, ex, writer == "workers")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return rates
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as client:
        ensemble(sim, 2, 0.1, client.get_executor(), False)
        rates["dask2"] = ensemble(sim, runs, revs, client.get_executor(), False)
    return rates


def trim_sweep(mus: np.ndarray) -> list[dict]:
    rows = []
    for mu in mus:
        sim = RotorSimulation(load_config(None, {"operating.advance_ratio": float(mu), "options.noise_level": 0.01}))
        t = time.perf_counter()
        res = sim.trim(raise_on_failure=False)
        rows.append(
            {
                "mu": float(mu),
                "ok": res.converged,
                "time": time.perf_counter() - t,
                "revs": res.revolutions,
                "controls": np.degrees(res.controls),
                "inflow_ratio": res.mean_inflow / res.momentum_inflow,
            }
        )
    return rows


def operating_point(tilts: tuple[float, ...]) -> dict[tuple[float, float], np.ndarray]:
    """Trimmed controls [deg] at the thesis' advance ratios for shaft tilts [deg, + forward]."""
    out = {}
    for tilt in tilts:
        for mu in THESIS_MU:
            sim = RotorSimulation(load_config(None, {"operating.advance_ratio": mu, "operating.shaft_tilt_deg": tilt}))
            out[(tilt, mu)] = np.degrees(sim.trim().controls)
    return out


def linearity(sim: RotorSimulation, state: dict, revs: int) -> list[tuple[float, float, float, float]]:
    N = sim.steps_per_rev
    sim.restore_state(state)
    base = sim.run(np.zeros((revs * N, 4)))["blade_loads"][:, :, 0]

    def d(amp):
        spec = {"kind": "harmonic", "blades": [1], "harmonics": [{"order": 2.7, "amplitude_deg": amp}]}
        sim.restore_state(state)
        return sim.run(flap_schedule(spec, revs * N, N, 4))["blade_loads"][:, :, 0] - base

    def err(a, b, c, comp):
        return float(np.linalg.norm(a[..., comp] + b[..., comp] - c[..., comp]) / np.linalg.norm(c[..., comp]))

    rows = []
    for a in (1.0, 2.0, 3.0, 4.0):
        da, d2a, d3a = d(a), d(2 * a), d(3 * a)
        rows.append((3 * a, *(err(da, d2a, d3a, c) for c in (2, 4, 0))))
    return rows


def sensitivity(sim: RotorSimulation, state: dict, revs: int) -> np.ndarray:
    """Thesis Table 4.1: random flap on blade 1 (0-5/rev, 6 deg peak), relative L2 change [%] of the
    loads against the baseline's vibratory (mean-removed) part; rows hub, blades 1-4."""
    N = sim.steps_per_rev
    sim.restore_state(state)
    base = sim.run(np.zeros((revs * N, 4)))
    spec = {"kind": "random", "blades": [1], "max_deg": 6.0, "max_harmonic": 5.0}
    sim.restore_state(state)
    pert = sim.run(flap_schedule(spec, revs * N, N, 4, seed=3))
    rows = []
    for key, shape in (("hub_loads", (-1, 1, 6)), ("blade_loads", (-1, 4, 6))):
        b = base[key].reshape(shape)
        p = pert[key].reshape(shape)
        rows.append(100 * np.linalg.norm(p - b, axis=0) / np.linalg.norm(b - b.mean(axis=0), axis=0))
    return np.vstack(rows)


def impulse_ratio(sim: RotorSimulation, state: dict) -> float:
    N = sim.steps_per_rev
    sim.restore_state(state)
    base = sim.run(np.zeros((2 * N, 4)))["blade_loads"][:, :, 0, 2]
    e = {}
    for az, k in ((90, 6), (270, 18)):
        sim.restore_state(state)
        fz = sim.run(flap_schedule({"kind": "impulse", "azimuth_deg": az, "amplitude_deg": 4.0}, 2 * N, N, 4))
        e[az] = np.linalg.norm(fz["blade_loads"][:, :, 0, 2][k : k + N] - base[k : k + N])
    return float(e[90] / e[270])


def baseline_harmonics(sim: RotorSimulation, state: dict) -> np.ndarray:
    """Amplitudes of the hub loads' 4/rev and 8/rev harmonics [N, N m] (rows), trimmed baseline."""
    sim.restore_state(state)
    hub = sim.run(np.zeros((sim.steps_per_rev, 4)))["hub_loads"].reshape(-1, 6)
    spec = np.abs(np.fft.rfft(hub, axis=0)) * 2.0 / hub.shape[0]
    h = np.arange(spec.shape[0])
    filt = float((spec[h % 4 != 0].max(axis=0) / spec[4]).max())
    return np.vstack([spec[4], spec[8], [filt] * 6])


def figures(sim: RotorSimulation, state: dict, out_dir: Path) -> None:
    """Impulse responses (thesis Fig. 4.8) and superposition (Fig. 4.6) of blade 1, as PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    N, L = sim.steps_per_rev, sim.samples_per_step
    revs = 3
    sim.restore_state(state)
    base = sim.run(np.zeros((revs * N, 4)))["blade_loads"][:, :, 0]
    psi = (np.arange(revs * N * L) + 1) * 360.0 / (N * L)

    def delta(spec):
        sim.restore_state(state)
        return (sim.run(flap_schedule(spec, revs * N, N, 4))["blade_loads"][:, :, 0] - base).reshape(-1, 6)

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for az, rev, style in ((90, 0, "-"), (270, 0, "--"), (90, 1, ":")):
        d = delta({"kind": "impulse", "azimuth_deg": az, "amplitude_deg": 4.0, "revolution": rev})
        for ax, comp, name in zip(axes, (2, 4), ("Fz1 [N]", "My1 [N m]")):
            ax.plot(psi, d[:, comp], style, label=f"impulse at {az} deg, revolution {rev}")
            ax.set_ylabel(name)
    axes[0].legend()
    axes[1].set_xlabel("blade-1 azimuth [deg]")
    fig.suptitle("4 deg one-step flap impulse on blade 1: change of blade-1 loads")
    fig.tight_layout()
    fig.savefig(out_dir / "rotor_sim_impulse.png", dpi=110)
    plt.close(fig)

    spec = lambda a: {"kind": "harmonic", "harmonics": [{"order": 2.7, "amplitude_deg": a}]}  # noqa: E731
    d2, d4, d6 = delta(spec(2.0)), delta(spec(4.0)), delta(spec(6.0))
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, comp, name in zip(axes, (2, 4), ("Fz1 [N]", "My1 [N m]")):
        ax.plot(psi, d6[:, comp], "-", label="response to 6 deg")
        ax.plot(psi, d2[:, comp] + d4[:, comp], "--", label="response to 2 deg + response to 4 deg")
        ax.set_ylabel(name)
    axes[0].legend()
    axes[1].set_xlabel("blade-1 azimuth [deg]")
    fig.suptitle("Superposition, flap 2.7/rev on blade 1 (change from the trimmed baseline)")
    fig.tight_layout()
    fig.savefig(out_dir / "rotor_sim_linearity.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="short runs (CI)")
    ap.add_argument("--figures", help="also write validation PNGs into this directory (e.g. docs/figures)")
    args = ap.parse_args()
    q = args.quick
    sim = RotorSimulation(backend="numba")
    sim.run(np.zeros((1, 4)))  # compile (or load the cached kernel) before timing
    t = time.perf_counter()
    res = sim.trim()
    t_trim = time.perf_counter() - t
    state = sim.save_state()
    real_time = sim.omega / (2 * math.pi)
    ref_sim = RotorSimulation(backend="numpy")
    np_wall, np_cpu, np_out = timed_revs(ref_sim, state, 1 if q else 3)
    nb_wall, nb_cpu, nb_out = timed_revs(sim, state, 1 if q else 3)
    agree = max(
        float(np.abs(nb_out[k] - np_out[k]).max() / np.abs(np_out[k]).max()) for k in ("blade_loads", "hub_loads")
    )
    # best of 3: one 40-revolution run on a shared machine varied by 118-167 rev/s
    rates = [timed_revs(sim, state, 5 if q else 40)[:2] for _ in range(3)]
    nb_wall, nb_cpu = max(w for w, _ in rates), max(c for _, c in rates)
    acc = rk4_error(state, 1 if q else 2)
    ens_runs, ens_revs = (4, 1.0) if q else (26, 16.5)  # the thesis' ensemble: 26 runs, 430 revolutions
    ens = ensembles(sim, ens_runs, ens_revs)
    sweep = trim_sweep(np.round(np.linspace(0.0, 0.40, 5 if q else 41), 3))
    tilts = (3.0, -1.5) if q else (3.0, 0.0, -1.5, -3.0)
    op = operating_point(tilts)
    lin = linearity(sim, state, 2 if q else 5)
    sens = sensitivity(sim, state, 3 if q else 6)
    imp = impulse_ratio(sim, state)
    harm = baseline_harmonics(sim, state)
    ref = thesis_reference()
    if args.figures:
        figures(sim, state, Path(args.figures))

    lines = [
        f"Default SHARCS-like rotor, mu = 0.28, N = 24, L = 3, RK4 at 5 deg, {sim.state_size} states "
        f"({sim.wake.states.size} Peters-He wake states). {'QUICK mode. ' if q else ''}"
        f"Machine: {os.cpu_count()} cores shared with other agents' jobs (load average {os.getloadavg()[0]:.1f} at the "
        "end), so wall-clock rates and ensemble speed-ups are lower bounds; CPU-time rates are the single-core figure.",
        "",
        "| measure | value |",
        "|---|---|",
        f"| trim at mu = 0.28 (periodic orbits, Newton) | {t_trim:.1f} s, {res.revolutions} revs, "
        f"periodic residual {res.periodic_residual:.1e} |",
        f"| real time (Omega / 2 pi) | {real_time:.2f} rev/s |",
        f"| numpy reference step, wall / CPU | {np_wall:.1f} / {np_cpu:.1f} rev/s = {np_cpu / real_time:.2f} x real "
        "time (CPU) |",
        f"| compiled step (numba), wall / CPU, best of 3 | {nb_wall:.1f} / {nb_cpu:.1f} rev/s = "
        f"{nb_cpu / real_time:.2f} x real time (CPU); {nb_cpu / np_cpu:.1f} x the numpy reference |",
        f"| largest relative difference compiled vs numpy (loads, random flap) | {agree:.1e} |",
        f"| RK4 error vs RK4 8x finer (blade-1 Fz, 2.7/rev flap, rel. to vibratory RMS) | {acc:.1e} |",
        f"| ensemble {ens_runs} runs x {ens_revs:g} revs, 1 worker (process pool, workers write the bags) | "
        f"{ens['pool1_workers']:.1f} rev/s |",
        f"| same, 2 workers | {ens['pool2_workers']:.1f} rev/s, speed-up "
        f"{ens['pool2_workers'] / ens['pool1_workers']:.2f} |",
        f"| same, 1 / 2 workers, the client writes the bags | {ens['pool1_client']:.1f} / {ens['pool2_client']:.1f} "
        f"rev/s, speed-up {ens['pool2_client'] / ens['pool1_client']:.2f} |",
    ]
    if "dask2" in ens:
        lines.append(
            f"| same, Dask LocalCluster 2 workers (client writes the bags) | {ens['dask2']:.1f} rev/s, "
            f"speed-up {ens['dask2'] / ens['pool1_client']:.2f} over 1 process-pool worker |"
        )
    ok = sum(r["ok"] for r in sweep)
    lines += [
        "",
        f"Trim over mu = 0 ... 0.40 ({len(sweep)} points), measurement noise 1 %: {ok} of {len(sweep)} converged; "
        f"time {min(r['time'] for r in sweep):.1f}-{max(r['time'] for r in sweep):.1f} s, "
        f"{min(r['revs'] for r in sweep)}-{max(r['revs'] for r in sweep)} revolutions per trim; "
        f"Peters-He mean inflow / momentum theory {min(r['inflow_ratio'] for r in sweep):.3f}-"
        f"{max(r['inflow_ratio'] for r in sweep):.3f}.",
        "",
        "| mu | theta0 | theta1c | theta1s [deg] | converged |",
        "|---|---|---|---|---|",
    ]
    step = 1 if q else 5
    lines += [
        f"| {r['mu']:.2f} | {r['controls'][0]:.2f} | {r['controls'][1]:.2f} | {r['controls'][2]:.2f} | {r['ok']} |"
        for r in sweep[::step]
    ]
    lines += [
        "",
        "Operating point: trimmed theta0 / theta1c / theta1s [deg] against the thesis (C_T/sigma = 0.075) for "
        "shaft tilts (+ forward):",
        "",
        "| mu | thesis | " + " | ".join(f"tilt {t:+.1f} deg" for t in tilts) + " |",
        "|---|---|" + "---|" * len(tilts),
    ]
    for mu in THESIS_MU:
        fc = ref.flight_condition(mu)
        th = f"{fc.theta0_deg:.2f} / {fc.theta1c_deg:.2f} / {fc.theta1s_deg:.2f}" if fc else "-"
        cells = " | ".join("{:.2f} / {:.2f} / {:.2f}".format(*op[(t, mu)]) for t in tilts)
        lines.append(f"| {mu} | {th} | {cells} |")
    lines += [
        "",
        "Linearity (thesis Sec. 4.3): 2.7/rev flap on blade 1, ||d(a) + d(2a) - d(3a)|| / ||d(3a)|| of blade 1:",
        "",
        "| largest amplitude 3a [deg] | Fz | My | Fx (in-plane) |",
        "|---|---|---|---|",
    ]
    lines += [f"| {a:.0f} | {fz:.2e} | {my:.2e} | {fx:.2e} |" for a, fz, my, fx in lin]
    lines += [
        "",
        f"Impulse response (4 deg, one step): ||dFz_1|| over one revolution, 90 deg / 270 deg = {imp:.2f}.",
        "Trimmed baseline hub loads, 4/rev amplitudes FX..MZ: "
        + ", ".join(f"{v:.2f}" for v in harm[0])
        + "; 8/rev: "
        + ", ".join(f"{v:.2f}" for v in harm[1])
        + f" [N, N m]; largest non-4n/rev harmonic / 4/rev = {harm[2, 0]:.1e}.",
        "",
        "Sensitivity to a random flap on blade 1 (0-5/rev, 6 deg peak), relative L2 in % of the baseline "
        "vibratory part (thesis Table 4.1 in brackets):",
        "",
        "| loads | x | y | z | Mx | My | Mz |",
        "|---|---|---|---|---|---|---|",
    ]
    t41 = ref.sensitivity_relative_l2_percent
    thesis = [list(t41.hub.values())] + [list(getattr(t41, f"blade{b}").values()) for b in range(1, 5)]
    names = ["FX,FY,FZ,MX,MY,MZ (hub)"] + [f"Fx..Mz blade {b}" for b in range(1, 5)]
    for i, (name, row) in enumerate(zip(names, sens)):
        lines.append(f"| {name} | " + " | ".join(f"{v:.1f} ({thesis[i][j]:.1f})" for j, v in enumerate(row)) + " |")
    body = "\n".join(lines)
    publish(TITLE, body)


if __name__ == "__main__":
    main()
