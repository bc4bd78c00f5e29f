"""Prescribed tip-vortex wake against Peters-He; writes the ``vortex_wake`` section of bench/RESULTS.md.

In one run, on the default SHARCS-like rotor (N = 24, L = 3: tip vortex released every 5 deg, 4
revolutions of wake age):

* revolutions per wall-clock and CPU second of the compiled step for both wakes, and the time to
  build the vortex wake's Biot-Savart influence table,
* trim at mu = 0.28 with both wakes (controls, mean inflow against momentum theory),
* thesis Table 4.1 (random flap on blade 1) for both wakes beside the thesis,
* the BVI signature: trimmed baseline blade Fz at low advance ratio with descent (shaft tilted aft)
  against mu = 0.28 level flight, its 5/rev-and-up content on the advancing and retreating sides,
  and a figure (``--figures DIR``).

Usage: ``python bench/bench_vortex_wake.py [--quick] [--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("rotor_core", "rotor_io", "rotor_sim"):
    sys.path.insert(0, str(ROOT / "src" / pkg))
sys.path.insert(0, str(ROOT / "bench"))

from bench_rotor_sim import sensitivity, timed_revs  # noqa: E402
from rotor_sim.config import default_config  # noqa: E402
from rotor_sim.reference import thesis_reference  # noqa: E402
from rotor_sim.simulation import RotorSimulation  # noqa: E402
from _results import publish  # noqa: E402

TITLE = "vortex_wake: prescribed tip-vortex wake vs Peters-He (bench_vortex_wake.py)"
BVI = {"operating__advance_ratio": 0.15, "operating__shaft_tilt_deg": -4.0}  # descent: shaft aft
LEVEL = {"operating__advance_ratio": 0.28}


def trimmed(wake: str, **overrides) -> tuple[RotorSimulation, dict, float, object]:
    sim = RotorSimulation(default_config(aerodynamics__wake=wake, **overrides), backend="numba")
    sim.run(np.zeros((1, 4)))  # compile / load the cached kernel, build the wake table
    t = time.perf_counter()
    res = sim.trim()
    return sim, sim.save_state(), time.perf_counter() - t, res


def table_time() -> float:
    sim = RotorSimulation(default_config(aerodynamics__wake="prescribed_vortex"))
    t = time.perf_counter()
    sim._update_vortex_geometry()
    return time.perf_counter() - t


def high_harmonics(sim: RotorSimulation, state: dict, lowest: int = 5) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Blade-1 Fz over one trimmed revolution [N] (72 samples), its part from ``lowest``/rev up, and
    that part's RMS on the advancing (0-180 deg) and retreating sides."""
    sim.restore_state(state)
    fz = sim.run(np.zeros((sim.steps_per_rev, 4)), noise=False)["blade_loads"][:, :, 0, 2].ravel()
    spec = np.fft.rfft(fz)
    spec[:lowest] = 0.0
    hi = np.fft.irfft(spec, fz.size)
    psi = (np.arange(fz.size) + 1) * 2 * np.pi / fz.size
    adv = psi <= np.pi
    return fz, hi, float(np.sqrt(np.mean(hi[adv] ** 2))), float(np.sqrt(np.mean(hi[~adv] ** 2)))


def figure(curves: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, (fz, hi) in curves.items():
        psi = (np.arange(fz.size) + 1) * 360.0 / fz.size
        axes[0].plot(psi, fz, label=label)
        axes[1].plot(psi, hi, label=label)
    axes[0].set_ylabel("blade-1 Fz [N]")
    axes[1].set_ylabel("Fz, 5/rev and up [N]")
    axes[1].set_xlabel("azimuth [deg]")
    axes[1].set_xticks(range(0, 361, 45))
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("Trimmed baseline, prescribed tip-vortex wake: BVI on the advancing side in descent")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    ap.add_argument("--figures", help="write vortex_bvi.png into this directory (e.g. docs/figures)")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    q = args.quick
    revs = 2 if q else 10
    rows = {}
    for wake in ("peters_he", "prescribed_vortex"):
        sim, state, t_trim, res = trimmed(wake, **LEVEL)
        wall, cpu, _ = timed_revs(sim, state, revs)
        sens = sensitivity(sim, state, 3 if q else 6)
        rows[wake] = {
            "sim": sim,
            "state": state,
            "trim": t_trim,
            "res": res,
            "wall": wall,
            "cpu": cpu,
            "sens": sens,
            "inflow": res.mean_inflow / res.momentum_inflow,
        }
    t_table = table_time()
    bvi_sim, bvi_state, t_bvi, bvi_res = trimmed("prescribed_vortex", **BVI)
    bvi = high_harmonics(bvi_sim, bvi_state)
    lvl = high_harmonics(rows["prescribed_vortex"]["sim"], rows["prescribed_vortex"]["state"])
    ph_bvi_sim, ph_bvi_state, _, _ = trimmed("peters_he", **BVI)
    ph_bvi = high_harmonics(ph_bvi_sim, ph_bvi_state)
    if args.figures:
        figure(
            {
                "vortex, mu 0.15, shaft 4 deg aft (descent)": bvi[:2],
                "vortex, mu 0.28, shaft 3 deg forward": lvl[:2],
                "Peters-He, mu 0.15, shaft 4 deg aft": ph_bvi[:2],
            },
            Path(args.figures) / "vortex_bvi.png",
        )

    ph, vx = rows["peters_he"], rows["prescribed_vortex"]
    v = vx["sim"]
    lines = [
        f"Default rotor, mu = 0.28, N = 24, L = 3. Vortex wake: {v.num_blades} tip vortices, "
        f"{v._ring_length} segments each ({360 / v._samples_per_rev:g} deg, "
        f"{v.config.vortex_wake_revs:g} revolutions of age), influence table "
        f"{v._vortex_table.nbytes / 1e6:.0f} MB. {'QUICK mode. ' if q else ''}Machine: {os.cpu_count()} cores "
        f"shared (load average {os.getloadavg()[0]:.1f} at the end); CPU-time rates are the single-core figure.",
        "",
        "| measure | Peters-He | prescribed vortex |",
        "|---|---|---|",
        f"| compiled step, wall / CPU [rev/s], {revs} revs, random flap | {ph['wall']:.1f} / {ph['cpu']:.1f} | "
        f"{vx['wall']:.1f} / {vx['cpu']:.1f} (ratio vortex / Peters-He {vx['cpu'] / ph['cpu']:.2f}) |",
        f"| Biot-Savart influence table (once per flight condition) | - | {t_table:.2f} s |",
        f"| trim at mu = 0.28 | {ph['trim']:.1f} s, {ph['res'].revolutions} revs | "
        f"{vx['trim']:.1f} s, {vx['res'].revolutions} revs |",
        "| trimmed theta0, theta1c, theta1s [deg] | "
        + " | ".join(", ".join(f"{a:.2f}" for a in np.degrees(r["res"].controls)) for r in (ph, vx))
        + " |",
        f"| mean induced inflow / momentum theory | {ph['inflow']:.3f} | {vx['inflow']:.3f} |",
        "",
        "Sensitivity to a random flap on blade 1 (0-5/rev, 6 deg peak), relative L2 in % of the baseline "
        "vibratory part: Peters-He / prescribed vortex (thesis Table 4.1):",
        "",
        "| loads | x | y | z | Mx | My | Mz |",
        "|---|---|---|---|---|---|---|",
    ]
    t41 = thesis_reference().sensitivity_relative_l2_percent
    thesis = [list(t41.hub.values())] + [list(getattr(t41, f"blade{b}").values()) for b in range(1, 5)]
    names = ["FX,FY,FZ,MX,MY,MZ (hub)"] + [f"Fx..Mz blade {b}" for b in range(1, 5)]
    for i, name in enumerate(names):
        cells = [f"{ph['sens'][i, j]:.1f} / {vx['sens'][i, j]:.1f} ({thesis[i][j]:.1f})" for j in range(len(thesis[i]))]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    ctl = ", ".join(f"{a:.2f}" for a in np.degrees(bvi_res.controls))
    lines += [
        "",
        "BVI signature, trimmed baseline blade-1 Fz, RMS of its 5/rev-and-up part on the advancing (0-180 deg) / "
        "retreating side [N]:",
        "",
        "| condition | advancing | retreating |",
        "|---|---|---|",
        f"| vortex, mu 0.15, shaft 4 deg aft (descent; trim {t_bvi:.0f} s, controls {ctl} deg) | "
        f"{bvi[2]:.2f} | {bvi[3]:.2f} |",
        f"| vortex, mu 0.28, shaft 3 deg forward (level) | {lvl[2]:.2f} | {lvl[3]:.2f} |",
        f"| Peters-He, mu 0.15, shaft 4 deg aft | {ph_bvi[2]:.2f} | {ph_bvi[3]:.2f} |",
    ]
    body = "\n".join(lines)
    publish(TITLE, body, write=not args.no_write)


if __name__ == "__main__":
    main()
