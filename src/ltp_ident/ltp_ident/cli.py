"""``ltp-ident``: identify, validate and choose the order of periodic models from rosbag2 ensembles.

Subcommands
    identify  Identify the LTP model (and the LTI model of the same data for comparison), save them
              as ltp_model .npz files with provenance and validation figures, write tables and plots.
    validate  Validate saved models on other runs (LTP vs LTI, one-blade vs all-blade, rotor/hub).
    orders    Singular values of all phases and validation error versus order.
    rotor     Turn a one-flap model into the Nb-flap rotor model (thesis Eq. 4.6), optionally with
              fixed-frame hub-load outputs, for ``ltp-control design``.
    online-prior
              What an open-loop ensemble knows about the online load law, as a prior for
              ``ident_node --mode online`` in closed loop (:mod:`ltp_ident.online_prior`).

The configuration file (``-c``, YAML) is described in :mod:`ltp_ident.config`; ``--set
SECTION.KEY=VALUE`` overrides one of its keys. Relative paths are taken from the working
directory. Outputs are written under a temporary name and moved into place at the end, so a
failed command leaves no partial model, table or figure behind.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
from rotor_core.cli import add_set_option, run_cli, set_overrides
from rotor_core.config import config_to_mapping
from rotor_core.jsonio import dumps
from rotor_core.layout import RotorLayout
from tqdm import tqdm

from ltp_control.model import PeriodicStateSpace

from . import config as config_doc
from .config import DataSection, IdentConfig, Recording, read_ident_config
from .input_lsq import IdentificationWarning
from .ensemble import (
    Ensemble,
    bag_runs,
    channel_base,
    ensemble_from_bags,
    input_channels,
    output_channels,
    remove_periodic_mean,
)
from .metrics import predict, validation_table
from .moesp import METHODS, MoespDiagnostics, periodic_moesp, periodic_moesp_orders
from .rotor import hub_model, model_layout, rotor_model


# ---------------------------------------------------------------------------- data
def load_data(section: DataSection, *, what: str = "data") -> Ensemble:
    """The ensemble a data section describes (bags or a saved ensemble), its baseline removed."""
    if section.ensemble:
        data = Ensemble.load(section.ensemble)
        layout = data.layout
        inputs, outputs = list(section.inputs), list(section.outputs)
        if layout is not None:
            inputs = input_channels(inputs, layout) if inputs else []
            outputs = output_channels(outputs, layout, section.substeps) if outputs else []
        if inputs or outputs:
            data = data.select(outputs=outputs or None, inputs=inputs or None)
    else:
        data = ensemble_from_bags(
            section.bag_paths(what), section.inputs, section.outputs, substeps=section.substeps, progress=True
        )
    baseline = section.baseline
    if baseline == "none":
        return data
    if baseline == "data":
        return remove_periodic_mean(data)
    assert isinstance(baseline, Recording)
    ref = load_data(
        DataSection(
            bags=baseline.bags,
            ensemble=baseline.ensemble,
            inputs=data.input_names,
            outputs=tuple(dict.fromkeys(channel_base(n) for n in data.output_names)),
            substeps=section.substeps,
        ),
        what=f"{what}.baseline",
    )
    return remove_periodic_mean(data, ref)


def split_data(cfg: IdentConfig) -> tuple[Ensemble, Ensemble | None]:
    """Identification and validation ensembles of a configuration (validation None when absent)."""
    data_section = cfg.require_data()
    data = load_data(data_section)
    val = cfg.validation
    if val.given:
        return data, load_data(val.merged(data_section), what="validation")
    hold = val.holdout_runs
    if not hold:
        return data, None
    R = len(data.runs)
    if hold >= R:
        raise ValueError(f"validation.holdout_runs: {hold} leaves no identification runs (data has {R})")
    return data.subset(range(R - hold)), data.subset(range(R - hold, R))


# ---------------------------------------------------------------------------- output
@contextlib.contextmanager
def _missing_parents(path: Path) -> Iterator[None]:
    """Create the missing parent directories of ``path``; remove them again (when empty) if the block fails."""
    created = []
    d = Path(path).absolute().parent
    while not d.exists():
        created.append(d)
        d = d.parent
    for c in reversed(created):
        c.mkdir()
    try:
        yield
    except BaseException:
        for c in created:
            with contextlib.suppress(OSError):
                c.rmdir()
        raise


@contextlib.contextmanager
def staged_directory(out: Path) -> Iterator[Path]:
    """A temporary directory beside ``out`` whose files move into ``out`` when the block succeeds.

    On an exception nothing reaches ``out``: neither ``out`` nor missing parents are left created.
    """
    out = _checked_dir(Path(out))
    with _missing_parents(out):
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.absolute().parent))
        try:
            yield tmp
            out.mkdir(exist_ok=True)
            for f in sorted(tmp.iterdir()):
                os.replace(f, out / f.name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)


def write_model(model: PeriodicStateSpace, path: Path) -> Path:
    """Save atomically: a failed save leaves no partial model file (nor new directories) behind."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"--out: {str(path)!r} is a directory; give the model file to write")
    with _missing_parents(path):
        fd, tmp = tempfile.mkstemp(suffix=".npz", dir=path.absolute().parent)
        os.close(fd)
        try:
            written = model.save(tmp)
            os.replace(written, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    return path


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def fmt(v: Any) -> str:
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def _validation_report(tables: dict[str, dict]) -> str:
    labels = list(tables)
    channels = list(dict.fromkeys(c for t in tables.values() for c in t["channels"]))

    def value(t: dict, key: str, ch: str) -> Any:
        return t[key][t["channels"].index(ch)] if ch in t["channels"] else "-"

    rows = [
        [ch] + [value(tables[lb], "rel_l2", ch) for lb in labels] + [value(tables[lb], "fit", ch) for lb in labels]
        for ch in channels
    ]
    text = [
        "Relative L2 error (thesis Eq. 4.1) and fit, percent:",
        "",
        _markdown_table(["channel"] + [f"L2 {lb}" for lb in labels] + [f"fit {lb}" for lb in labels], rows),
        "",
    ]
    harmonics = list(next(iter(tables.values()))["harmonic_error"])
    for lb in labels:
        t = tables[lb]
        rows = [[ch] + [t["harmonic_error"][h][i] for h in harmonics] for i, ch in enumerate(t["channels"])]
        text += [
            f"Amplitude error at n/rev, percent ({lb}):",
            "",
            _markdown_table(["channel"] + [f"{h}/rev" for h in harmonics], rows),
            "",
        ]
    rows = [[lb, tables[lb]["spectral_radius"], "yes" if tables[lb]["stable"] else "NO"] for lb in labels]
    text += ["Floquet analysis:", "", _markdown_table(["model", "spectral radius", "stable"], rows), ""]
    return "\n".join(text)


def _validation_plots(
    models: dict[str, PeriodicStateSpace], val: Ensemble, out: Path, initial_state: str
) -> dict[str, dict]:
    from . import plots

    preds = {}
    tables = {}
    for label, model in tqdm(models.items(), desc="validating", unit="model", disable=None):
        pr = predict(model, val, initial_state=initial_state)
        preds[label] = pr
        tables[label] = validation_table(model, pr, val.steps_per_rev)
    channels = list(dict.fromkeys(c for t in tables.values() for c in t["channels"]))[:8]
    first = {label: pr[0] for label, pr in preds.items()}
    plots.time_traces(first, channels, val.steps_per_rev, out / "time_traces.png")
    if val.runs[0].num_samples >= val.steps_per_rev:
        plots.spectra(first, channels, val.steps_per_rev, out / "spectra.png")
    plots.floquet(
        {lb: np.array([complex(*z) for z in t["floquet_multipliers"]]) for lb, t in tables.items()},
        out / "floquet.png",
    )
    return tables


# ---------------------------------------------------------------------------- subcommands
def _config(ns: argparse.Namespace) -> IdentConfig:
    """The configuration with the command line's --set, model options and --orders applied (checked as file keys)."""
    overrides = set_overrides(ns)
    for key in ("order", "horizon", "method", "past_horizon"):
        value = getattr(ns, key, None)
        if value is not None:
            overrides[f"model.{key}"] = value
    if getattr(ns, "orders", None):
        overrides["orders"] = ns.orders
    return read_ident_config(ns.config, overrides)


def _print_warnings(ns: argparse.Namespace, notes: Sequence[str]) -> None:
    for text in notes:
        print(f"ltp-ident {ns.command}: warning: {text}", file=sys.stderr)


def _checked_dir(out: Path) -> Path:
    """``out``, refused before any work when it exists as something else than a directory."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out: {str(out)!r} exists and is not a directory")
    return out


def _out_dir(ns: argparse.Namespace, cfg: IdentConfig) -> Path:
    return _checked_dir(Path(ns.out) if ns.out else Path(cfg.output.dir))


def cmd_identify(ns: argparse.Namespace) -> int:
    from . import plots

    cfg = _config(ns)
    mc = cfg.model
    out = _out_dir(ns, cfg)
    ident, val = split_data(cfg)
    N = mc.steps_per_rev or ident.steps_per_rev
    periods = {"LTP": N} if N > 1 else {}
    if mc.lti or N == 1:
        periods["LTI"] = 1
    models: dict[str, PeriodicStateSpace] = {}
    diags: dict[str, MoespDiagnostics] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)  # reported below from the diagnostics
        for label, Nk in tqdm(periods.items(), desc="identifying", unit="model", disable=None):
            models[label], diags[label] = periodic_moesp(ident, Nk, mc.order, mc.horizon, **mc.moesp_options)
    report = [
        "# ltp-ident identify\n",
        f"Identification data: {len(ident.runs)} runs, "
        f"{ident.num_revolutions:.1f} revolutions, {ident.m} inputs, {ident.p} outputs.\n",
    ]
    notes = [f"{label}: {text}" for label, d in diags.items() for text in d.warnings]
    _print_warnings(ns, notes)
    if notes:
        report += ["## Warnings\n", *[f"- {t}" for t in notes], ""]
    with staged_directory(out) as stage:
        for label, d in diags.items():
            plots.singular_values(
                d.singular_values,
                d.order[0],
                stage / f"singular_values_{label}.png",
                title=f"{label}: singular values of {'L22' if d.method == 'moesp' else 'L32'}",
            )
            report.append(
                f"{label}: order {d.order[0]}, horizon {d.horizon}, method {d.method}, windows per phase "
                f">= {int(d.windows.min())} (needed {d.min_windows}), rank margin >= "
                f"{float(np.min(d.rank_margin)):.3g}, output scaling {mc.output_scaling}, spectral radius "
                f"{d.spectral_radius:.4g}, identification residual {d.residual:.3f} % (channels at unit RMS).\n"
            )
        tables: dict[str, dict] = {}
        if val is not None:
            tables = _validation_plots(models, val, stage, ns.initial_state)
            report += [
                "## Validation\n",
                f"{len(val.runs)} runs, {val.num_revolutions:.1f} revolutions.\n",
                _validation_report(tables),
            ]
        written = []
        for label, model in models.items():
            prov = model.meta["provenance"]
            if val is not None:
                t = tables[label]
                prov["validation"] = {
                    "runs": [r.source for r in val.runs],
                    "channels": t["channels"],
                    "rel_l2_percent": t["rel_l2"],
                    "fit_percent": t["fit"],
                    "spectral_radius": t["spectral_radius"],
                }
            prov["config"] = config_to_mapping(cfg)
            name = f"{cfg.output.name}_{label.lower()}.npz"
            write_model(model, stage / name)
            written.append(out / name)
        (stage / "report.md").write_text("\n".join(report))
        summary = {
            "models": [str(w) for w in written],
            "validation": tables,
            "diagnostics": {lb: d.summary() for lb, d in diags.items()},
        }
        (stage / "summary.json").write_text(dumps(summary, indent=2))
    print("\n".join(report))
    print("wrote " + ", ".join(str(w) for w in written))
    return 0


def layout_of(
    model: PeriodicStateSpace,
    *,
    blades: int | None = None,
    steps_per_rev: int | None = None,
    samples_per_step: int | None = None,
) -> RotorLayout:
    """The rotor layout of a model: its metadata, with the numbers given on the command line.

    A model whose metadata has the layout must agree with the numbers given; one without it
    (written before models carried it) needs them, except N, which defaults to a periodic
    model's period.
    """
    given = {"num_blades": blades, "steps_per_rev": steps_per_rev, "samples_per_step": samples_per_step}
    if all(v is None for v in given.values()):
        try:
            return model_layout(model)
        except ValueError as exc:
            raise ValueError(f"{exc} (--blades, --steps-per-rev, --samples-per-step)") from None
    nested = model.meta.get("layout")
    meta: dict[str, Any] = nested if isinstance(nested, dict) else model.meta
    values = {k: v if v is not None else meta.get(k) for k, v in given.items()}
    if values["steps_per_rev"] is None and model.N > 1:
        values["steps_per_rev"] = model.N
    options = {"num_blades": "--blades", "steps_per_rev": "--steps-per-rev", "samples_per_step": "--samples-per-step"}
    missing = [options[k] for k, v in values.items() if v is None]
    if missing:
        raise ValueError(f"model: its metadata has no rotor layout; give {', '.join(missing)}")
    return model_layout(model, RotorLayout.from_meta(values, source="the rotor layout"))


def _hub_components(text: str) -> tuple[str, ...]:
    return tuple(h.strip() for h in text.split(",") if h.strip())


def cmd_validate(ns: argparse.Namespace) -> int:
    cfg = _config(ns)
    out = _checked_dir(Path(ns.out))
    models: dict[str, PeriodicStateSpace] = {}
    for spec in ns.model:
        label, _, path = spec.rpartition("=")
        model = PeriodicStateSpace.load(path)
        if ns.rotor is not None:
            model = rotor_model(model, layout_of(model, blades=ns.rotor or None))
        if ns.hub:
            layout = model_layout(model)
            if model.m != layout.num_blades:
                raise ValueError(f"--hub: {path} is a one-flap model; add --rotor to form its rotor model first")
            model = hub_model(model, layout, _hub_components(ns.hub), missing="zero")
        models[label or Path(path).stem] = model
    rec = cfg.validation
    if ns.ensemble:
        rec = replace(rec, ensemble=ns.ensemble, bags=(), holdout_runs=0)
    if ns.bags:
        rec = replace(rec, bags=tuple(ns.bags), ensemble=None, holdout_runs=0)
    if not rec.given:
        raise ValueError("validate: needs validation data: --bags, --ensemble or a validation section with either")
    section = rec.merged(
        cfg.data,
        inputs=tuple(dict.fromkeys(n for m in models.values() for n in m.input_names)),
        outputs=tuple(dict.fromkeys(channel_base(n) for m in models.values() for n in m.output_names)),
    )
    val = load_data(section, what="validation")
    with staged_directory(out) as stage:
        tables = _validation_plots(models, val, stage, ns.initial_state)
        text = "# ltp-ident validate\n\n" + _validation_report(tables)
        (stage / "report.md").write_text(text)
        (stage / "summary.json").write_text(dumps(tables, indent=2))
    print(text)
    return 0


def cmd_orders(ns: argparse.Namespace) -> int:
    from . import plots

    cfg = _config(ns)
    mc = cfg.model
    out = _out_dir(ns, cfg)
    ident, val = split_data(cfg)
    if val is None:
        raise ValueError("orders: needs validation data (a validation section with bags/ensemble or holdout_runs)")
    N = mc.steps_per_rev or ident.steps_per_rev
    errors: dict[str, list[float]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentificationWarning)  # listed per order in the report
        results = periodic_moesp_orders(ident, N, cfg.orders, mc.horizon, **mc.moesp_options)
    orders = sorted(results)
    for n in tqdm(orders, desc="validating orders", unit="order", disable=None):
        model, _ = results[n]
        t = validation_table(model, predict(model, val, initial_state=ns.initial_state), val.steps_per_rev)
        for ch, e in zip(t["channels"], t["rel_l2"]):
            errors.setdefault(ch, []).append(e)
    rows = [[n] + [errors[ch][i] for ch in errors] for i, n in enumerate(orders)]
    notes = [f"order {n}: {text}" for n in orders for text in results[n][1].warnings]
    text = (
        "# ltp-ident orders\n\nValidation relative L2 error [%] versus order:\n\n"
        + _markdown_table(["order"] + list(errors), rows)
        + "\n"
        + ("\n## Warnings\n\n" + "\n".join(f"- {t}" for t in notes) + "\n" if notes else "")
    )
    with staged_directory(out) as stage:
        plots.singular_values(results[orders[-1]][1].singular_values, None, stage / "singular_values.png")
        plots.error_vs_order(orders, errors, stage / "error_vs_order.png")
        (stage / "report.md").write_text(text)
    print(text)
    return 0


def cmd_rotor(ns: argparse.Namespace) -> int:
    """One-flap model -> Nb-flap rotor model (thesis Eq. 4.6), optionally with hub-load outputs."""
    if Path(ns.out).is_dir():
        raise ValueError(f"--out: {ns.out!r} is a directory; give the model file to write")
    model = PeriodicStateSpace.load(ns.model)
    layout = layout_of(model, blades=ns.blades, steps_per_rev=ns.steps_per_rev, samples_per_step=ns.samples_per_step)
    rot = rotor_model(model, layout)
    if ns.hub:
        rot = hub_model(rot, layout, _hub_components(ns.hub))
    provenance = {**model.meta.get("provenance", {}), "rotor_model_of": str(ns.model), "hub": ns.hub or None}
    path = write_model(rot.copy(meta={**rot.meta, "kind": "plant", "provenance": provenance}), Path(ns.out))
    print(
        f"rotor model ({layout.num_blades} blades, N = {layout.steps_per_rev}): {rot.n} states, "
        f"inputs {', '.join(rot.input_names)}; {rot.p} outputs -> {path}"
    )
    return 0


def cmd_online_prior(ns: argparse.Namespace) -> int:
    """Build the online estimator's prior from recorded open-loop runs."""
    from rotor_core.resources import package_file
    from rotor_io.bag import read_bag

    from .online_prior import OnlinePrior, online_prior, online_prior_bank
    from .online_session import read_online_config

    if ns.point and ns.advance_ratio is not None:
        raise ValueError("--advance-ratio goes with --bags (each --point names its own)")
    config = read_online_config(ns.config or package_file("ltp_ident", "config/online_hub_h2.yaml"))
    groups = [(ns.advance_ratio, ns.bags)] if ns.bags else [(_advance_ratio(p[0]), p[1:]) for p in ns.point]
    loaded = []
    for mu, bags in groups:
        if not bags:
            raise ValueError(f"--point {mu:g}: no bags named after the advance ratio")
        runs = bag_runs(bags)
        if not runs:
            raise ValueError(f"{' '.join(bags)}: no runs")
        loaded.append((mu, [read_bag(r)[0] for r in tqdm(runs, desc="reading bags", unit="bag", disable=None)]))
    first = loaded[0][1][0]
    layout = RotorLayout(first.blade_loads.shape[2], first.steps_per_rev, first.blade_loads.shape[1])
    if ns.bags:
        prior: Any = online_prior(layout, config.online, loaded[0][1], advance_ratio=ns.advance_ratio)
        points: list[OnlinePrior] = [prior]
    else:
        prior = online_prior_bank(layout, config.online, loaded)
        points = list(prior.priors)
    path = prior.save(ns.out)
    w = config.online.prior_revolutions
    where = "".join(f" at advance ratio {p.advance_ratio:g}" for p in points[:1] if p.advance_ratio is not None)
    if len(points) > 1:
        where = f" at {len(points)} advance ratios ({', '.join(f'{p.advance_ratio:g}' for p in points)})"
    print(
        f"online prior{where} from {sum(len(s) for _, s in loaded)} runs, "
        f"{sum(p.revolutions for p in points)} revolutions: {points[0].information.shape[0]} "
        f"coefficients x {points[0].moment.shape[1]} load samples -> {path}"
        + ("" if w > 0 else "; note: the configuration's online.prior_revolutions is 0, so it would not be used")
    )
    return 0


def _advance_ratio(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"--point: expected an advance ratio first, then bags; got {text!r}") from None
    if not (np.isfinite(value) and value >= 0):
        raise ValueError(f"--point: advance ratio must be finite and >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _positive_ints(text: str) -> list[int]:
    return [_positive_int(t.strip()) for t in text.split(",")]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ltp-ident",
        description=(__doc__ or "").split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Configuration keys: see `ltp-ident identify --help`.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser, out_required: bool = False) -> None:
        p.add_argument("--config", "-c", help="YAML configuration file (see `ltp-ident identify --help`)")
        add_set_option(p, "the configuration")
        p.add_argument("--out", "-o", required=out_required, help="output directory (tables, plots, models)")
        p.add_argument(
            "--initial-state",
            choices=("estimate", "zero"),
            default="estimate",
            help="initial state of validation runs: least-squares estimate or zero (default estimate)",
        )

    def model_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--order", type=_positive_int, help="model order n (model.order)")
        p.add_argument("--horizon", type=_positive_int, help="window length s, needs (s-1) p >= n (model.horizon)")
        p.add_argument("--method", choices=METHODS, help="identification method (model.method)")
        p.add_argument("--past-horizon", dest="past_horizon", type=_positive_int, help="PO-MOESP past horizon")

    p = sub.add_parser(
        "identify",
        help="identify LTP (and LTI) models",
        description=(__doc__ or "") + "\n" + (config_doc.__doc__ or ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    common(p)
    model_opts(p)
    p.set_defaults(func=cmd_identify)
    p = sub.add_parser("validate", help="validate saved models on data")
    common(p, out_required=True)
    p.add_argument(
        "--model",
        "-m",
        action="append",
        required=True,
        help="model file, optionally LABEL=path; repeat to compare models",
    )
    p.add_argument("--bags", nargs="+", help="validation rosbag2 directories")
    p.add_argument("--ensemble", help="validation ensemble .npz")
    p.add_argument(
        "--rotor",
        type=_positive_int,
        nargs="?",
        const=0,
        metavar="NB",
        help="turn one-flap models into rotor models (azimuth shift N/NB) first; NB defaults to the model's metadata",
    )
    p.add_argument("--hub", help="compare fixed-frame hub loads instead, e.g. FZ,MX,MY (of rotor models)")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("orders", help="singular values and validation error versus order")
    common(p)
    model_opts(p)
    p.add_argument("--orders", type=_positive_ints, help="comma-separated orders (default: the config's orders)")
    p.set_defaults(func=cmd_orders)
    p = sub.add_parser("rotor", help="one-flap model -> Nb-flap rotor model (azimuth shift), optionally hub loads")
    p.add_argument("--model", "-m", required=True, help="one-flap model .npz (input flap.1)")
    p.add_argument("--blades", type=_positive_int, help="number of blades Nb (default: the model's metadata)")
    p.add_argument("--steps-per-rev", type=_positive_int, help="N (default: the model's metadata)")
    p.add_argument("--samples-per-step", type=_positive_int, help="L (default: the model's metadata)")
    p.add_argument("--hub", help="replace blade outputs by fixed-frame hub loads, e.g. FZ,MX,MY")
    p.add_argument("--out", "-o", required=True, help="rotor model .npz to write")
    p.set_defaults(func=cmd_rotor)
    p = sub.add_parser(
        "online-prior",
        help="prior of the online estimator from recorded open-loop runs",
        description=(cmd_online_prior.__doc__ or "")
        + " The runs' information about the load law's dynamic coefficients (the per-azimuth bias left "
        "free) is weighted by the online configuration's online.prior_revolutions; give the file to "
        "ident_node (online_prior) or the configuration (prior).",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--bags", nargs="+", help="rosbag2 run directories or experiment folders (manifest.yaml) of one operating point"
    )
    where.add_argument(
        "--point",
        nargs="+",
        action="append",
        metavar=("MU", "BAGS"),
        help="an advance ratio and the bags recorded there; repeat for a bank of priors that ident_node reads "
        "at RotorState's advance ratio, e.g. --point 0.17 bags/ident_mu0.170 --point 0.28 bags/ident",
    )
    p.add_argument("--advance-ratio", type=float, help="with --bags: the advance ratio they were recorded at [-]")
    p.add_argument("--config", "-c", help="online YAML (default: the packaged config/online_hub_h2.yaml)")
    p.add_argument("--out", "-o", required=True, help="prior .npz to write")
    p.set_defaults(func=cmd_online_prior)
    return parser


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ltp-ident``; returns the exit status (0 ok, 2 bad input or data)."""
    return run_cli(build_parser(), args)


if __name__ == "__main__":
    sys.exit(main())
