"""Study the sweep's adaptive controllers fast: the loop composed in one process (no ROS).

Flies the sweep scenario of a finished campaign (its ``sweep/state.npz``, trim law and controllers)
with :func:`rotor_pipeline.composed.composed_run`, which does step for step what the repeatable ROS
run does, in seconds instead of a minute; prints the window reductions and the issue's goals
against the campaign's uncontrolled reference. With ``--evaluate`` every re-designed controller of
the run is then flown fixed, without dither, through the whole sweep: how good the designs were,
apart from the swaps. Used for the measurements of docs/online.md ("Why the adaptive H2 loses").

    python tools/adaptive_study.py --campaign out/demo                     # adaptive H2, as the demo
    python tools/adaptive_study.py --campaign out/demo --fixed             # the fixed design alone
    python tools/adaptive_study.py --campaign out/demo --no-swap --evaluate --config my_online.yaml

Angles in degrees on the command line; everything else SI.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
from ltp_control.rotor.hot_swap import MATCH_REVOLUTIONS
from ltp_control.rotor.runtime import SafetyLimits
from rotor_core.resources import package_file
from rotor_pipeline.composed import composed_run
from rotor_pipeline.config import load_campaign_config
from rotor_pipeline.sweep import goals, per_revolution, sweep_overrides
from rotor_sim.config import load_config as load_rotor_config
from rotor_sim.scenario import table_rows, trim_table
from rotor_sim.simulation import RotorSimulation
from rotor_sim.state_file import load_state_file


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--campaign", type=Path, default=Path("out/demo"), help="a campaign's --out folder (with sweep/)")
    ap.add_argument("--config", default="", help="ident_node online YAML (default: the packaged online_hub_h2.yaml)")
    ap.add_argument("--controller", default="", help="the loop's controller file (default: the sweep's fixed design)")
    ap.add_argument("--fixed", action="store_true", help="no online identification: the controller alone")
    ap.add_argument(
        "--dither-deg", type=float, default=None, help="flap dither RMS [deg] (default: the sweep's; --fixed: 0)"
    )
    ap.add_argument("--dither-seed", type=int, default=0, help="seed of the dither (controller_node dither_seed)")
    ap.add_argument("--no-fault", action="store_true", help="the scenario without its flap fault")
    ap.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="measurement noise of the loads relative to each channel's RMS (options.noise_level; trims anew)",
    )
    ap.add_argument("--latency", type=int, default=1, help="swap latency [rev] (>= 1)")
    ap.add_argument(
        "--prior",
        default=None,
        help="online prior file (default: the campaign's sweep/online_prior.npz, as the demo; 'none': without)",
    )
    ap.add_argument(
        "--match", type=int, default=MATCH_REVOLUTIONS, help="revolutions of free response a swap matches (>= 1)"
    )
    ap.add_argument("--no-swap", action="store_true", help="re-design but keep the initial controller in the loop")
    ap.add_argument("--evaluate", action="store_true", help="fly every re-design fixed, without dither, afterwards")
    ns = ap.parse_args(argv)
    try:
        return study(ns)
    except (FileNotFoundError, ValueError) as exc:
        print(f"adaptive_study: {exc}", file=sys.stderr)
        return 2


def study(ns: argparse.Namespace) -> int:
    cfg = load_campaign_config(None)
    plan, cl = cfg.sweep, cfg.closed_loop
    if ns.no_fault:
        plan = dataclasses.replace(plan, fault=None)
    sweep_json = ns.campaign / "sweep" / "sweep.json"
    if not sweep_json.is_file():
        raise FileNotFoundError(f"{sweep_json}: run `rotor-demo --out {ns.campaign}` (or --only sweep) first")
    reference = {c: np.array(v) for c, v in json.loads(sweep_json.read_text())["reference"].items()}
    steady = load_rotor_config(None, cfg.rotor_overrides)
    mus = sorted({p.advance_ratio for p in plan.schedule})
    overrides = sweep_overrides(plan, dict(cfg.rotor_overrides), table_rows(trim_table(steady, mus)))
    state = load_state_file(ns.campaign / "sweep" / "state.npz")
    if ns.noise:
        overrides["options.noise_level"] = ns.noise
    if ns.noise or ns.no_fault:  # the state file belongs to the sweep's configuration: trim this one anew
        trimmed = RotorSimulation(load_rotor_config(None, overrides))
        trimmed.trim()
        state = trimmed.save_state()
    limits = SafetyLimits(np.deg2rad(cl.max_deflection_deg), np.deg2rad(cl.max_rate_deg_per_step), rearm_steps=24)
    controller = ns.controller or str(ns.campaign / "controllers" / f"{plan.fixed}.npz")
    online = None if ns.fixed else (ns.config or str(package_file("ltp_ident", "config/online_hub_h2.yaml")))
    dither = plan.dither_deg if ns.dither_deg is None else ns.dither_deg
    prior = ns.prior
    if prior is None:
        built = ns.campaign / "sweep" / "online_prior.npz"
        prior = str(built) if built.is_file() else None
    elif prior == "none":
        prior = None

    def fly(ctrl: str, dither_deg: float, online_config: str | None, out: Path):
        sim = RotorSimulation(load_rotor_config(None, overrides))
        sim.restore_state(state)
        run = composed_run(
            sim,
            ctrl,
            plan.revolutions,
            limits=limits,
            dither_deg=dither_deg,
            dither_seed=ns.dither_seed,
            online_config=online_config,
            online_prior=prior if online_config else None,
            output_dir=out,
            swap_latency=ns.latency,
            swap_match_revolutions=ns.match,
            swaps=not ns.no_swap,
        )
        amp = per_revolution(run.series, sim.layout, plan.revolutions)
        row = goals({"run": amp}, reference, plan)["controllers"]["run"]
        flap = float(np.degrees(np.max(np.abs(run.series.flap_angle))))
        return run, row, flap

    with tempfile.TemporaryDirectory(prefix="adaptive_study_") as tmp:
        fixed_dither = 0.0 if ns.dither_deg is None else ns.dither_deg  # --fixed: no dither unless asked
        run, row, flap = fly(controller, fixed_dither if ns.fixed else dither, online, Path(tmp))
        print(_line(Path(controller).name + ("" if ns.fixed else " + online"), row, flap))
        events = [] if run.session is None else run.session.events
        for e in events:
            verdict = "swapped" if e.swapped else ("designed" if e.file else "refused")
            print(f"  revolution {e.revolution:4d} {e.kind:8s} {verdict:8s} {e.reason[:90]}")
        if ns.evaluate:
            for e in events:
                if e.kind == "redesign" and e.file:
                    _, r, f = fly(e.file, 0.0, None, Path(tmp))
                    print(_line(f"  design of revolution {e.revolution}, flown fixed", r, f))
    return 0


def _line(name: str, row: dict, flap: float) -> str:
    w = " ".join(f"{v:.0f}" for v in row["window_reduction"]["FZ"])
    return (
        f"{name}: FZ 4/rev windows [{w}] worst {row['min_FZ_reduction_after_first_window']:.1f} "
        f"mean {row['mean_FZ_reduction']:.1f}; MX/MY raise {row['max_MX_increase']:.1f}/{row['max_MY_increase']:.1f}; "
        f"flap peak {flap:.2f} deg"
    )


if __name__ == "__main__":
    sys.exit(main())
