"""The campaign's sweep stage: a flight-speed sweep with a flap fault, four controllers in turn.

The advance ratio follows a schedule (default 0.28 -> 0.17 -> 0.28 over 160 revolutions, the
pilot's trim law interpolated from controls trimmed at the schedule's advance ratios), and one
blade's flap loses part of its effectiveness at a given revolution (default 30 % of blade 1's at
revolution 40, at mu 0.28). Each controller flies the same scenario over ROS 2 (``sim_node`` in
lockstep, ``controller_node``, and for the adaptive H2 ``ident_node`` in online mode, each in its
own process):

* fixed: the design-point hub controller (``fixed``, e.g. ``hub_Nbrev_h2``);
* scheduled: the campaign's schedule of that design over the advance ratio (when the schedule
  stage ran);
* adaptive H2: the fixed design to start with, a dither on the flaps, re-designed on the online
  model every K revolutions and hot-swapped when the check passes (:mod:`ltp_ident.online_session`);
* adaptive HHC: the design-point HHC (``hhc``) with the on-line T-matrix estimate
  (:mod:`ltp_control.rotor.adaptive_hhc`).

The reference is the uncontrolled rotor through the same scenario (in process: no controller).
Per revolution the hub FZ, MX, MY amplitudes at the blade-passage harmonic give the reductions;
the goals of issue 11 are evaluated on them (:func:`goals`). Everything goes below ``out/sweep``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import yaml
from ltp_control.rotor.adaptive_hhc import META_KEY, AdaptiveHHCSettings
from ltp_control.rotor.controller_file import load_controller
from ltp_ident.ensemble import bag_runs
from ltp_ident.online_prior import OnlinePrior, load_online_prior, online_prior, online_prior_bank
from ltp_ident.online_session import read_online_config
from rotor_core.config import setting
from rotor_core.jsonio import json_default
from rotor_core.layout import RotorLayout
from rotor_core.resources import package_file
from rotor_io.bag import LoadSeries, read_bag
from rotor_sim.config import FlapFault, SchedulePoint, load_config as load_rotor_config
from rotor_sim.experiment import series_from_run
from rotor_sim.scenario import table_rows, trim_table
from rotor_sim.simulation import RotorSimulation
from rotor_sim.state_file import save_state_file

from .closed_loop import run_closed_loop

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

HUB = ("FZ", "MX", "MY")
KINDS = ("fixed", "scheduled", "adaptive_h2", "adaptive_hhc")


def _default_schedule() -> tuple[SchedulePoint, ...]:
    return tuple(
        SchedulePoint(r, mu) for r, mu in ((0, 0.28), (50, 0.28), (80, 0.17), (110, 0.17), (140, 0.28), (160, 0.28))
    )


HOLD_TIMEOUT = 120.0
"""Seconds the simulator waits at most for the online session's acknowledgement (a held swap)."""


@dataclass(frozen=True, kw_only=True)
class SweepPlan:
    """The sweep stage of the campaign YAML (``sweep:``); revolutions, advance ratios, degrees."""

    enabled: bool = setting(True, doc="run the sweep stage with the campaign")
    revolutions: int = setting(160, ge=2, unit="rev", doc="length of every run")
    schedule: tuple[SchedulePoint, ...] = setting(default_factory=_default_schedule, doc="advance ratio over time")
    fault: FlapFault | None = setting(
        default_factory=lambda: FlapFault(1, 40.0, 0.3), doc="flap effectiveness loss (null: none)"
    )
    fixed: str = setting("hub_Nbrev_h2", doc="the design flown fixed, scheduled and as the adaptive H2's start")
    hhc: str = setting("hub_Nbrev_hhc", doc="the HHC design the adaptive HHC starts from")
    dither_deg: float = setting(0.01, ge=0, unit="deg", doc="white dither RMS of the adaptive H2's flaps")
    online_config: str = setting("", doc="ident_node online YAML (empty: ltp_ident's config/online_hub_h2.yaml)")
    online_prior: bool = setting(
        True,
        doc="adaptive H2: the online estimator's prior from the campaign's identification ensembles, weighted "
        "by the YAML's online.prior_revolutions: a bank over the gain schedule's advance ratios (bags/ident at "
        "the fixed design's, bags/ident_mu<mu> at the others) when the campaign has a schedule, else bags/ident",
    )
    swap_latency: int = setting(
        1,
        ge=0,
        unit="rev",
        doc="adaptive H2: whole revolutions of rotor time from a due re-design to its swap, the loop held "
        "while the design runs (repeatable runs); 0: whenever the re-design finishes on this machine",
    )
    adaptive_hhc: AdaptiveHHCSettings = setting(
        default_factory=lambda: AdaptiveHHCSettings(
            forgetting=0.98, excitation_deg=0.02, prior_weight=10.0, model="local"
        ),
        doc="the adaptive HHC's T-matrix estimate",
    )
    window: int = setting(10, ge=1, unit="rev", doc="revolutions per window of the goals")


def sweep_overrides(plan: SweepPlan, base: dict[str, Any], trim_points: list[dict[str, float]]) -> dict[str, Any]:
    """Rotor configuration overrides of the scenario (schedule, trim law, fault)."""
    return {
        **base,
        "operating.advance_ratio": float(plan.schedule[0].advance_ratio),
        "operating.schedule": [dataclasses.asdict(p) for p in plan.schedule],
        "operating.trim_table": trim_points,
        "faults.flap_effectiveness": [] if plan.fault is None else [dataclasses.asdict(plan.fault)],
    }


def per_revolution(series: LoadSeries, layout: RotorLayout, revolutions: int) -> dict[str, np.ndarray]:
    """Hub FZ, MX, MY amplitudes [N, N m] at the blade-passage harmonic, per complete revolution."""
    N, S, h = layout.steps_per_rev, layout.samples_per_rev, layout.blade_passage_harmonic
    first = int((-series.azimuth_index[0]) % N)
    out = {}
    for c in HUB:
        x = series.channels(layout.expand([c]))[first:]  # (T, L)
        revs = min(revolutions, x.shape[0] // N)
        X = x[: revs * N].reshape(revs, S)
        phase = np.exp(-2j * np.pi * h * np.arange(S) / S)
        out[c] = 2.0 * np.abs(X @ phase) / S
    return out


def goals(
    amplitudes: dict[str, dict[str, np.ndarray]], reference: dict[str, np.ndarray], plan: SweepPlan
) -> dict[str, Any]:
    """Window reductions and the issue's goals from per-revolution amplitudes.

    Reductions are 100 (1 - A / A_uncontrolled) per revolution, averaged over windows of
    ``plan.window`` revolutions; the first window is the settling one. Fault recovery: revolutions
    after the fault until the 3-revolution running mean of the FZ reduction is back within 5
    points of its mean over the window before the fault.
    """
    w = plan.window
    out: dict[str, Any] = {"window": w, "controllers": {}}
    for name, amp in amplitudes.items():
        red = {c: 100.0 * (1.0 - amp[c] / reference[c][: amp[c].size]) for c in HUB}
        n = min(r.size for r in red.values()) // w
        windows = {c: red[c][: n * w].reshape(n, w).mean(axis=1) for c in HUB}
        row: dict[str, Any] = {
            "per_revolution_reduction": {c: red[c].tolist() for c in HUB},
            "window_reduction": {c: windows[c].tolist() for c in HUB},
            "min_FZ_reduction_after_first_window": float(windows["FZ"][1:].min()) if n > 1 else float("nan"),
            "max_MX_increase": float(-windows["MX"][1:].min()) if n > 1 else float("nan"),
            "max_MY_increase": float(-windows["MY"][1:].min()) if n > 1 else float("nan"),
            "mean_FZ_reduction": float(np.mean(red["FZ"][w:])) if red["FZ"].size > w else float("nan"),
        }
        if plan.fault is not None:
            f = int(plan.fault.revolution)
            fz = red["FZ"]
            if w <= f < fz.size - 3:
                pre = float(np.mean(fz[f - w : f]))
                run = np.convolve(fz[f:], np.ones(3) / 3, mode="valid")
                back = np.flatnonzero(run >= pre - 5.0)
                row["fault"] = {
                    "pre_fault_reduction": pre,
                    "recovery_revolutions": int(back[0]) + 2 if back.size else None,
                }
        out["controllers"][name] = row
    ah2 = out["controllers"].get("adaptive_h2")
    if ah2 is not None:
        mean = {k: v["mean_FZ_reduction"] for k, v in out["controllers"].items()}
        out["adaptive_h2"] = {
            "FZ_80_in_every_window": bool(ah2["min_FZ_reduction_after_first_window"] >= 80.0),
            "MX_MY_not_raised_10": bool(ah2["max_MX_increase"] <= 10.0 and ah2["max_MY_increase"] <= 10.0),
            "at_least_scheduled": None if "scheduled" not in mean else bool(mean["adaptive_h2"] >= mean["scheduled"]),
            "better_than_fixed": None if "fixed" not in mean else bool(mean["adaptive_h2"] > mean["fixed"]),
            "better_than_adaptive_hhc": None
            if "adaptive_hhc" not in mean
            else bool(mean["adaptive_h2"] > mean["adaptive_hhc"]),
            "fault_recovered_in_10": None
            if "fault" not in ah2 or ah2["fault"]["recovery_revolutions"] is None
            else bool(ah2["fault"]["recovery_revolutions"] <= 10),
        }
    return out


def run_sweep(
    plan: SweepPlan,
    out: Path,
    controllers: dict[str, Path],
    *,
    rotor_overrides: dict[str, Any] | None = None,
    closed_loop_params: dict[str, Any] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Fly the scenario with every available controller; results for the report.

    Parameters
    ----------
    plan : SweepPlan
    out : path
        The campaign's output directory (the sweep writes below ``out/sweep``).
    controllers : mapping
        The campaign's controller files by name (``fixed``, ``hhc``, and ``<fixed>_scheduled``).
    rotor_overrides : mapping, optional
        The campaign's rotor configuration overrides.
    closed_loop_params : mapping, optional
        controller_node parameters (limits, watchdog).

    Raises
    ------
    FileNotFoundError
        When the fixed or HHC design has no controller file (run the campaign's design stage).
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    folder = Path(out) / "sweep"
    for need in (plan.fixed, plan.hhc):
        if need not in controllers or not Path(controllers[need]).is_file():
            raise FileNotFoundError(f"sweep: no controller file for design {need!r}; run the campaign's designs first")
    shutil.rmtree(folder, ignore_errors=True)  # the stage owns this folder: a second run replaces it
    folder.mkdir(parents=True)
    base = dict(rotor_overrides or {})
    steady = load_rotor_config(None, base)
    mus = sorted({p.advance_ratio for p in plan.schedule})
    points = table_rows(trim_table(steady, mus))
    overrides = sweep_overrides(plan, base, points)
    sim = RotorSimulation(load_rotor_config(None, overrides))
    sim.trim()
    state = save_state_file(folder / "state.npz", sim)
    layout = sim.layout
    N = layout.steps_per_rev
    ref_series = series_from_run(sim, sim.run(np.zeros((plan.revolutions * N, layout.num_blades))))
    reference = per_revolution(ref_series, layout, plan.revolutions)
    mu = [sim.advance_ratio_at(r + 0.5) for r in range(plan.revolutions)]
    held = plan.swap_latency > 0
    adaptive = {"dither_deg": plan.dither_deg}
    if held:
        # The simulator waits while a re-design runs (up to HOLD_TIMEOUT): the controller's
        # watchdog must not take that for lost loads (a 7 s design faulted a 5 s watchdog and
        # faded the flaps: one revolution at -12 %).
        adaptive["watchdog_timeout"] = HOLD_TIMEOUT + 5.0
    runs = {
        "fixed": (controllers[plan.fixed], {}, []),
        "adaptive_h2": (controllers[plan.fixed], adaptive, ["ident"]),
    }
    scheduled = controllers.get(f"{plan.fixed}_scheduled")
    if scheduled is not None and Path(scheduled).is_file():
        runs["scheduled"] = (scheduled, {}, [])
    hhc = load_controller(controllers[plan.hhc]).with_meta(**{META_KEY: dataclasses.asdict(plan.adaptive_hhc)})
    runs["adaptive_hhc"] = (hhc.save(folder / "adaptive_hhc.npz"), {}, [])
    online_config = plan.online_config or str(package_file("ltp_ident", "config/online_hub_h2.yaml"))
    ensembles = campaign_ensembles(Path(out), controllers, plan.fixed)
    prior = build_online_prior(plan, online_config, ensembles, folder / "online_prior.npz", layout)
    results: dict[str, Any] = {
        "advance_ratio": mu,
        "reference": {c: reference[c].tolist() for c in HUB},
        "swap_latency": plan.swap_latency,
        "online_prior": prior,
        "runs": {},
    }
    amplitudes = {}
    for name in tqdm([k for k in KINDS if k in runs], desc="sweep", unit="run", disable=not progress):
        path, extra, companions = runs[name]
        comp = []
        if companions:
            comp = [
                (
                    "ltp_ident",
                    "ident_node",
                    {
                        "mode": "online",
                        "online_config": online_config,
                        "online_prior": prior["file"] if prior else "",
                        "initial_controller": str(path),
                        "output_dir": str(folder / "online"),
                        "idle_timeout": 3.0,
                        "lockstep_ack": plan.swap_latency > 0,
                        "swap_latency": max(plan.swap_latency, 1),
                    },
                )
            ]
        res = run_closed_loop(
            state_file=state,
            revolutions=plan.revolutions,
            controller_file=path,
            overrides=overrides,
            controller_params={**dict(closed_loop_params or {}), **extra},
            bag=folder / f"bag_{name}",
            companions=comp,
            sim_params={"await_ack": bool(companions) and held, "ack_timeout": HOLD_TIMEOUT},
            timeout=1800.0,
        )
        amplitudes[name] = per_revolution(res.series, layout, plan.revolutions)
        flaps = res.series.flap_angle
        results["runs"][name] = {
            "controller_file": str(path),
            "amplitude": {c: amplitudes[name][c].tolist() for c in HUB},
            "flap_peak_deg": float(np.degrees(np.max(np.abs(flaps)))) if flaps.size else 0.0,
            "diverged": bool(not np.all(np.isfinite(res.series.blade_loads))),
            "steps_per_second": res.sim_steps_per_second,
        }
        if companions:
            hist = folder / "online" / "online_history.json"
            if hist.is_file():
                results["online"] = json.loads(hist.read_text())
    results["goals"] = goals(amplitudes, reference, plan)
    results["seconds"] = round(time.perf_counter() - t0, 1)
    (folder / "sweep.json").write_text(json.dumps(results, default=json_default))
    return results


def figure(results: dict[str, Any], path: Path, harmonic: int) -> Path:
    """Hub FZ, MX, MY amplitude at the blade-passage harmonic per revolution for every controller,
    the advance ratio, and the online model's one-revolution-ahead prediction error."""
    f, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ref = results["reference"]
    for ax, c in zip(axes, HUB):
        ax.plot(ref[c], color="0.6", lw=1.5, label="uncontrolled")
        for name, run in results["runs"].items():
            ax.plot(run["amplitude"][c], lw=1.0, label=name.replace("_", " "))
        ax.set_ylabel(f"{c} {harmonic}/rev [{'N' if c == 'FZ' else 'N m'}]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=5, loc="upper center")
    mu_ax = axes[0].twinx()
    mu_ax.plot(results["advance_ratio"], "k:", lw=1)
    mu_ax.set_ylabel("advance ratio (dotted)")
    online = results.get("online", {}).get("revolutions", [])
    if online:
        axes[3].plot([r["revolution"] for r in online], [r["prediction_error"] for r in online], "C2.-", ms=3)
    axes[3].set_ylabel("online model:\none-rev-ahead hub\nprediction error [-]")
    axes[3].set_xlabel("revolution")
    axes[3].grid(alpha=0.3)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)
    return path


def report_lines(results: dict[str, Any], figures: Path, harmonic: int) -> list[str]:
    """The report's sweep section (Markdown lines), with its figure written to ``figures``."""
    g = results["goals"]
    lines = ["## Flight-speed sweep with a flap fault (issue 11)", ""]
    lines += [
        f"Advance ratio {min(results['advance_ratio']):.2f}-{max(results['advance_ratio']):.2f} over "
        f"{len(results['advance_ratio'])} revolutions; reductions of the hub {harmonic}/rev amplitudes in % of the "
        f"uncontrolled rotor through the same scenario, per {g['window']}-revolution window (negative = raised). "
        + (
            f"The adaptive H2's swaps land {results['swap_latency']} revolution(s) after they are due (the lockstep "
            "loop waits for the re-design: repeatable runs)."
            if results.get("swap_latency")
            else "The adaptive H2's swaps land when its re-design finishes (wall clock: not repeatable)."
        )
        + (_prior_sentence(prior) if (prior := results.get("online_prior")) else ""),
        "",
    ]
    rows = []
    for name, row in g["controllers"].items():
        wr = row["window_reduction"]
        fault = row.get("fault", {})
        rows.append(
            [
                name,
                " ".join(f"{v:.0f}" for v in wr["FZ"]),
                f"{row['min_FZ_reduction_after_first_window']:.1f}",
                f"{row['mean_FZ_reduction']:.1f}",
                f"{row['max_MX_increase']:.1f}",
                f"{row['max_MY_increase']:.1f}",
                "-" if not fault else f"{fault['pre_fault_reduction']:.1f}",
                "-" if not fault or fault["recovery_revolutions"] is None else str(fault["recovery_revolutions"]),
                f"{results['runs'][name]['flap_peak_deg']:.2f}",
            ]
        )
    head = [
        "controller",
        f"FZ {harmonic}/rev reduction per window",
        "min after 1st",
        "mean",
        "max MX raise",
        "max MY raise",
        "FZ before fault",
        "revs to recover",
        "flap peak [deg]",
    ]
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    if "adaptive_h2" in g:
        verdicts = ", ".join(f"{k}: {v}" for k, v in g["adaptive_h2"].items())
        lines += ["", f"Goals of the adaptive H2 (measured): {verdicts}"]
    online = results.get("online")
    if online:
        est, des = online["estimator"], online["designer"]
        errs = [r["prediction_error"] for r in online["revolutions"] if r["prediction_error"] == r["prediction_error"]]
        lines += [
            "",
            f"Online model: {est['accepted']} of {est['revolutions']} revolutions' estimates accepted "
            f"(refused: {est['unstable']} unstable, {est['diverging']} diverging, {est['low_excitation']} "
            f"low excitation; {est['changes']} abrupt changes); one-revolution-ahead hub prediction error "
            f"median {np.median(errs):.3f}, 90th percentile {np.percentile(errs, 90):.3f}. Re-designs: "
            f"{des['accepted']} accepted of {des['attempts']} ({des['failed']} failed); swapped back after "
            f"a measured rise: {sum(e.get('kind') == 'revert' for e in online['redesigns'])}.",
        ]
    name = figure(results, Path(figures) / "sweep.png", harmonic).name
    lines += ["", f"![{name}](figures/{name})", ""]
    return lines


def _prior_sentence(prior: dict[str, Any]) -> str:
    weight = f"{prior['revolutions']} revolutions, weighted as {prior['weight_revolutions']:g} of them"
    if prior.get("source") == "online YAML":
        return f" Its online estimate has the prior its online YAML names ({Path(prior['file']).name}: {weight})."
    points = prior.get("advance_ratios", [])
    if len(points) > 1:
        at = ", ".join(f"{m:g}" for m in points)
        return (
            f" Its online estimate has the identification ensembles at advance ratios {at} as its prior, read "
            f"at the current advance ratio ({prior['runs']} runs, {weight} per point)."
        )
    return f" Its online estimate has the identification ensemble as its prior ({prior['runs']} runs, {weight})."


def campaign_ensembles(out: Path, controllers: dict[str, Path], fixed: str) -> list[tuple[float | None, Path]]:
    """The campaign's identification ensembles by advance ratio, the fixed design's first:
    ``bags/ident`` and, at the other points of the design's gain schedule, ``bags/ident_mu<mu>``
    (the campaign's names). Without a schedule, ``bags/ident`` alone at the fixed design's
    operating point (None when its controller file does not say)."""
    bags = Path(out) / "bags"
    schedule = controllers.get(f"{fixed}_scheduled")
    if schedule is not None and Path(schedule).is_file():
        entries = yaml.safe_load(Path(schedule).read_text())["controllers"]
        found: list[tuple[float | None, Path]] = [(float(entries[0]["advance_ratio"]), bags / "ident")]
        return found + [
            (float(e["advance_ratio"]), bags / f"ident_mu{float(e['advance_ratio']):.3f}") for e in entries[1:]
        ]
    point = load_controller(controllers[fixed]).meta.get("operating_point", {}).get("advance_ratio")
    return [(None if point is None else float(point), bags / "ident")]


def build_online_prior(
    plan: SweepPlan,
    online_config: str,
    ensembles: list[tuple[float | None, Path]],
    path: Path,
    layout: RotorLayout,
) -> dict[str, Any] | None:
    """Build the adaptive H2's online prior from a campaign's identification ensembles
    (:func:`campaign_ensembles`: a bank when there are several) and write it to ``path``; its record
    for the results. The YAML's own prior file, when it names one, is what ident_node uses: it is
    recorded instead (``source``), nothing is built. None when no prior is weighted."""
    config = read_online_config(online_config)
    w = config.online.prior_revolutions
    if w <= 0:
        return None
    if config.prior:
        named = load_online_prior(config.prior)
        revolutions = named.revolutions if isinstance(named, OnlinePrior) else max(p.revolutions for p in named.priors)
        return {"file": config.prior, "source": "online YAML", "revolutions": revolutions, "weight_revolutions": w}
    if not plan.online_prior:
        return None
    for _, ensemble in ensembles:
        if not (ensemble / "manifest.yaml").is_file():
            raise FileNotFoundError(
                f"sweep: online_prior needs the campaign's identification ensemble {ensemble} "
                "(run the campaign's experiments, or set sweep.online_prior: false)"
            )
    runs = {mu: bag_runs([ensemble]) for mu, ensemble in ensembles}
    if len(ensembles) > 1:
        points = [(mu, (read_bag(r)[0] for r in runs[mu])) for mu, _ in ensembles]
        bank = online_prior_bank(layout, config.online, points)  # type: ignore[arg-type]
        saved, priors = bank.save(path), list(bank.priors)
    else:
        mu = ensembles[0][0]
        one = online_prior(layout, config.online, (read_bag(r)[0] for r in runs[mu]), advance_ratio=mu)
        saved, priors = one.save(path), [one]
    return {
        "file": str(saved),
        "source": "identification ensembles",
        "advance_ratios": [p.advance_ratio for p in priors],
        "runs": sum(len(r) for r in runs.values()),
        "revolutions": min(p.revolutions for p in priors),
        "weight_revolutions": w,
    }


def campaign_controllers(out: Path) -> dict[str, Path]:
    """The controller files a campaign left in ``out/controllers``: ``<design>.npz`` by design name,
    and ``<design>_schedule.yaml`` as ``<design>_scheduled`` (the names the campaign registers)."""
    folder = Path(out) / "controllers"
    found = {p.stem: p for p in folder.glob("*.npz")}
    found.update({p.stem[: -len("_schedule")] + "_scheduled": p for p in folder.glob("*_schedule.yaml")})
    return found


def sweep_only(cfg: Any, out: Path, *, progress: bool = True, quick: bool = False) -> Path:
    """``rotor-demo --only sweep``: the sweep on an earlier campaign's controllers; results.json
    gains (or replaces) its ``sweep`` entry and the report is rewritten."""
    from .report import write_report

    out = Path(out)
    path = out / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no campaign results here; run rotor-demo --out {out} first")
    results = json.loads(path.read_text())
    cl = cfg.closed_loop
    params = {"max_deflection_deg": cl.max_deflection_deg, "max_rate_deg_per_step": cl.max_rate_deg_per_step}
    t0 = time.perf_counter()
    results["sweep"] = run_sweep(
        cfg.sweep,
        out,
        campaign_controllers(out),
        rotor_overrides=cfg.rotor_overrides,
        closed_loop_params={**params, "watchdog_timeout": 5.0},
        progress=progress,
    )
    results.setdefault("timing", {})["sweep"] = round(time.perf_counter() - t0, 2)
    path.write_text(json.dumps(results, indent=1, default=json_default))
    return write_report(results, out, quick=quick)
