"""Model mismatch: controllers designed on the Peters-He plant's identified models fly the vortex-wake plant.

Takes two finished campaigns (``rotor-demo --out A`` on the default Peters-He plant and
``rotor-demo --out B --set aerodynamics.wake=prescribed_vortex``), flies the controllers of A over
ROS 2 (sim_node + controller_node, lockstep) on B's trimmed vortex-wake rotor at the design advance
ratio, and puts the n/rev changes beside those of B's own controllers (re-identified on the vortex
plant) and of A's on their own plant. Writes the ``vortex_mismatch`` section of bench/RESULTS.md.

Usage: ``python bench/vortex_mismatch.py --peters-he out/ph --vortex out/vortex [--designs ...]
[--revolutions 40 --settle 20] [--no-write]``. Run with the workspace sourced (the nodes are
found on AMENT_PREFIX_PATH) and a ROS domain of its own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from _results import publish  # noqa: E402
from rotor_pipeline.campaign import harmonic_table  # noqa: E402
from rotor_pipeline.closed_loop import run_closed_loop  # noqa: E402

TITLE = "vortex_mismatch: Peters-He-designed controllers on the vortex-wake plant (vortex_mismatch.py)"
CHANNELS = ("FZ", "MX", "MY")


def change(table: dict, base: dict, channel: str, harmonic: int) -> float:
    """Change [%] of the channel's amplitude at ``harmonic`` n/rev against the uncontrolled baseline."""
    i = table["harmonics"].index(harmonic)
    return 100.0 * (table[channel][i] / base[channel][i] - 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peters-he", required=True, type=Path, help="campaign output on the Peters-He plant")
    ap.add_argument("--vortex", required=True, type=Path, help="campaign output on the vortex-wake plant")
    ap.add_argument("--designs", nargs="+", default=["hub_Nbrev_h2", "hub_Nbrev_hhc"])
    ap.add_argument("--mu", type=float, default=0.28)
    ap.add_argument("--revolutions", type=int, default=40)
    ap.add_argument("--settle", type=int, default=20)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    ph = json.loads((args.peters_he / "results.json").read_text())
    vx = json.loads((args.vortex / "results.json").read_text())
    N = int(vx["layout"]["steps_per_rev"])
    nb = int(vx["layout"]["num_blades"])
    key = f"{args.mu:.3f}"
    base_vx, base_ph = vx["baseline"][key], ph["baseline"][key]
    params = {"max_deflection_deg": 5.0, "max_rate_deg_per_step": 5.0, "watchdog_timeout": 5.0}
    lines = [
        f"mu = {args.mu}, {args.revolutions} revolutions, harmonics over the last {args.revolutions - args.settle}. "
        f"Hub {nb}/rev change in % of the uncontrolled amplitude (negative: reduced) for FZ / MX / MY, and the "
        "flap peak:",
        "",
        "| design | Peters-He controller on Peters-He plant | vortex-identified controller on vortex plant | "
        "Peters-He controller on vortex plant (mismatch) |",
        "|---|---|---|---|",
    ]
    for name in args.designs:
        res = run_closed_loop(
            state_file=args.vortex / "states" / f"trim_mu{key}.npz",
            revolutions=args.revolutions,
            controller_file=args.peters_he / "controllers" / f"{name}.npz",
            overrides={"aerodynamics.wake": "prescribed_vortex", "operating.advance_ratio": args.mu},
            controller_params=params,
            bag=args.vortex / "bags" / f"mismatch_{name}_mu{key}",
        )
        table = harmonic_table(res.series, args.settle * N)
        diverged = not np.all(np.isfinite(res.series.blade_loads))
        cells = []
        for t, base in (
            (ph["closed_loop"].get(f"{name}@{key}"), base_ph),
            (vx["closed_loop"].get(f"{name}@{key}"), base_vx),
        ):
            if t is None:
                cells.append("not run")
                continue
            cells.append(
                " / ".join(f"{change(t, base, c, nb):+.1f}" for c in CHANNELS) + f", flap {t['flap_peak_deg']:.1f} deg"
            )
        cells.append(
            " / ".join(f"{change(table, base_vx, c, nb):+.1f}" for c in CHANNELS)
            + f", flap {table['flap_peak_deg']:.1f} deg"
            + (" (diverged)" if diverged else "")
        )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    lines += [
        "",
        f"Uncontrolled hub {nb}/rev amplitudes FZ / MX / MY: Peters-He "
        + " / ".join(f"{base_ph[c][base_ph['harmonics'].index(nb)]:.2f}" for c in CHANNELS)
        + ", vortex "
        + " / ".join(f"{base_vx[c][base_vx['harmonics'].index(nb)]:.2f}" for c in CHANNELS)
        + " [N, N m].",
    ]
    body = "\n".join(lines)
    publish(TITLE, body, write=not args.no_write)


if __name__ == "__main__":
    main()
