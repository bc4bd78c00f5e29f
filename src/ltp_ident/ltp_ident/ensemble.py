"""Ensembles of identification runs: the data type periodic MOESP works on.

An ensemble is a list of gap-free runs sampled on the rotor's periodic time base (N control steps
per revolution). Each run holds its input u (T, m), its output y (T, p) and the azimuth index k0 of
its first sample, so sample t of the run has phase (k0 + t) mod N. Runs from different experiments
(bags) are simply different entries of the list; a dropped message splits a recording into two
runs, so no identification window ever spans a gap or two experiments.

Channel names
-------------
As defined by :mod:`rotor_core.channels` (the one parser): inputs ``flap.<blade>`` [rad]; outputs
``<component>.<blade>@<l>`` (rotating-frame blade loads, ``Fz.2@0``) and ``<COMPONENT>@<l>``
(fixed-frame hub loads, ``FZ@2``), where ``l`` (0-based) is the sub-step sample of the control
step. The L samples of one step form the lifted output of that step (multi-rate lifting, thesis
Sec. 4.4); a request for ``Fz.2`` expands to ``Fz.2@0 .. Fz.2@{L-1}``. Ensembles built from
plain arrays may use any names (``u0``, ``y0``); only the rotor tools need channel names.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
from rotor_core.channels import channel_unit, is_hub_channel, parse_channel
from rotor_core.jsonio import json_default
from rotor_core.layout import RotorLayout
from rotor_io.bag import LoadSeries, read_bag

ENSEMBLE_FORMAT = "ltp_ident_ensemble"
ENSEMBLE_VERSION = 1


@dataclass(frozen=True)
class Run:
    """One gap-free stretch of samples on the periodic time base.

    Attributes
    ----------
    u : ndarray, shape (T, m)
        Inputs (SI units, radians for flap angles).
    y : ndarray, shape (T, p)
        Outputs (SI units).
    k0 : int
        Azimuth index (phase) of the first sample, 0 <= k0 < steps_per_rev.
    source : str
        Where the samples come from (bag path and segment, or a label).
    """

    u: np.ndarray
    y: np.ndarray
    k0: int = 0
    source: str = ""

    @property
    def num_samples(self) -> int:
        return int(self.u.shape[0])


@dataclass(frozen=True)
class Ensemble:
    """Runs that share channels and the periodic time base.

    Attributes
    ----------
    runs : tuple of Run
    steps_per_rev : int
        N, control steps per revolution.
    input_names, output_names : tuple of str
    input_units, output_units : tuple of str
    samples_per_step : int or None
        L of the recording the outputs were lifted from (None when unknown).
    operating_point : dict
        Advance ratio, rotor speed, shaft tilt, trim, ... (SI units, radians).
    meta : dict
        Provenance: source bags, baseline removal, ...
    num_blades : int or None
        Nb of the rotor the data come from (None when unknown).
    """

    runs: tuple[Run, ...]
    steps_per_rev: int
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_units: tuple[str, ...] = ()
    output_units: tuple[str, ...] = ()
    samples_per_step: int | None = None
    operating_point: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    num_blades: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.steps_per_rev, (int, np.integer)) or self.steps_per_rev < 1:
            raise ValueError(f"steps_per_rev: expected a positive integer, got {self.steps_per_rev!r}")
        if self.num_blades is not None and self.samples_per_step is not None:
            RotorLayout(self.num_blades, self.steps_per_rev, self.samples_per_step)  # checks the three numbers
        object.__setattr__(self, "runs", tuple(self.runs))
        object.__setattr__(self, "input_names", tuple(self.input_names))
        object.__setattr__(self, "output_names", tuple(self.output_names))
        object.__setattr__(self, "input_units", tuple(self.input_units) or ("",) * len(self.input_names))
        object.__setattr__(self, "output_units", tuple(self.output_units) or ("",) * len(self.output_names))
        m, p = len(self.input_names), len(self.output_names)
        if len(self.input_units) != m or len(self.output_units) != p:
            raise ValueError("input_units/output_units: expected one unit string per channel")
        for i, run in enumerate(self.runs):
            label = f"run {i}" + (f" ({run.source})" if run.source else "")
            if run.u.ndim != 2 or run.u.shape[1] != m:
                raise ValueError(f"{label}: u must have shape (T, {m}), got {run.u.shape}")
            if run.y.ndim != 2 or run.y.shape != (run.u.shape[0], p):
                raise ValueError(f"{label}: y must have shape ({run.u.shape[0]}, {p}), got {run.y.shape}")
            if not 0 <= run.k0 < self.steps_per_rev:
                raise ValueError(f"{label}: k0 must lie in [0, {self.steps_per_rev}), got {run.k0}")
            for name, arr, names in (("u", run.u, self.input_names), ("y", run.y, self.output_names)):
                bad = ~np.isfinite(arr)
                if bad.any():
                    t, c = np.argwhere(bad)[0]
                    raise ValueError(
                        f"{label}: {name} is not finite (NaN or inf) at sample {t}, "
                        f"channel {names[c]!r} ({int(bad.sum())} bad values)"
                    )

    @property
    def m(self) -> int:
        return len(self.input_names)

    @property
    def p(self) -> int:
        return len(self.output_names)

    @property
    def num_samples(self) -> int:
        return sum(r.num_samples for r in self.runs)

    @property
    def num_revolutions(self) -> float:
        return self.num_samples / self.steps_per_rev

    @property
    def layout(self) -> RotorLayout | None:
        """The rotor layout of the data, or None when the blade count or L is unknown."""
        if self.num_blades is None or self.samples_per_step is None:
            return None
        return RotorLayout(self.num_blades, self.steps_per_rev, self.samples_per_step)

    def windows_per_phase(self, length: int, N: int | None = None, *, past: int = 0) -> np.ndarray:
        """Number of windows of ``past + length`` samples per phase, counted by the phase of the
        sample ``past`` samples after the window start; shape (N,)."""
        N = self.steps_per_rev if N is None else N
        counts = np.zeros(N, dtype=int)
        for run in self.runs:
            starts = np.arange(past, run.num_samples - length + 1)
            if starts.size:
                counts += np.bincount((run.k0 + starts) % N, minlength=N)
        return counts

    def select(self, outputs: Sequence[str] | None = None, inputs: Sequence[str] | None = None) -> "Ensemble":
        """Return the ensemble restricted to the named channels (order as given).

        A name without ``@`` selects all lifted samples of that channel (``Fz.1`` -> ``Fz.1@0..``).
        """
        oi = _indices("outputs", outputs, self.output_names)
        ii = _indices("inputs", inputs, self.input_names)
        runs = [replace(r, u=r.u[:, ii], y=r.y[:, oi]) for r in self.runs]
        return replace(
            self,
            runs=tuple(runs),
            input_names=tuple(self.input_names[i] for i in ii),
            output_names=tuple(self.output_names[i] for i in oi),
            input_units=tuple(self.input_units[i] for i in ii),
            output_units=tuple(self.output_units[i] for i in oi),
        )

    def subset(self, indices: Iterable[int]) -> "Ensemble":
        """Return the ensemble of the runs with the given indices."""
        return replace(self, runs=tuple(self.runs[i] for i in indices))

    def save(self, path: str | Path) -> Path:
        """Write the ensemble to a ``.npz`` file (arrays ``u<i>``, ``y<i>`` and a JSON ``meta``)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        record = {
            "format": ENSEMBLE_FORMAT,
            "version": ENSEMBLE_VERSION,
            "steps_per_rev": int(self.steps_per_rev),
            "samples_per_step": self.samples_per_step,
            "num_blades": self.num_blades,
            "input_names": list(self.input_names),
            "output_names": list(self.output_names),
            "input_units": list(self.input_units),
            "output_units": list(self.output_units),
            "operating_point": self.operating_point,
            "meta": self.meta,
            "runs": [{"k0": int(r.k0), "source": r.source} for r in self.runs],
        }
        arrays: dict[str, np.ndarray] = {"meta": np.array(json.dumps(record, default=json_default))}
        for i, r in enumerate(self.runs):
            arrays[f"u{i}"], arrays[f"y{i}"] = r.u, r.y
        np.savez(path, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as the allow_pickle flag
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Ensemble":
        """Read an ensemble written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If the file does not exist.
        ValueError
            If it is not a readable ensemble file of this format and version (one line naming it).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"path: ensemble file {str(path)!r} does not exist")
        try:
            with np.load(path, allow_pickle=False) as archive:
                if "meta" not in archive.files:
                    raise ValueError("no 'meta' entry")
                record = json.loads(str(archive["meta"][()]))
                if record.get("format") != ENSEMBLE_FORMAT or record.get("version") != ENSEMBLE_VERSION:
                    raise ValueError(f"format {record.get('format')!r} version {record.get('version')!r}")
                runs = [
                    Run(archive[f"u{i}"], archive[f"y{i}"], int(r["k0"]), r.get("source", ""))
                    for i, r in enumerate(record["runs"])
                ]
                N, inputs, outputs = record["steps_per_rev"], record["input_names"], record["output_names"]
                input_units, output_units = record["input_units"], record["output_units"]
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(
                f"path: {str(path)!r} is not a readable {ENSEMBLE_FORMAT} v{ENSEMBLE_VERSION} file "
                f"({type(exc).__name__}: {exc})"
            ) from None
        return cls(
            tuple(runs),
            N,
            inputs,
            outputs,
            input_units,
            output_units,
            record.get("samples_per_step"),
            record.get("operating_point", {}),
            record.get("meta", {}),
            record.get("num_blades"),
        )


def layout_meta(layout: RotorLayout) -> dict:
    """Model metadata of the rotor layout: ``layout`` (:meth:`RotorLayout.to_meta`, complete also for
    an LTI model, whose file's ``steps_per_rev`` is its period 1) and the flat ``num_blades`` and
    ``samples_per_step`` of the ltp_model format."""
    return {"layout": layout.to_meta(), "num_blades": layout.num_blades, "samples_per_step": layout.samples_per_step}


def channel_base(name: str) -> str:
    """A channel name without its sub-step sample (``Fz.1@2`` -> ``Fz.1``); other names unchanged."""
    try:
        return parse_channel(name).base
    except ValueError:
        return name


def _indices(arg: str, wanted: Sequence[str] | None, names: Sequence[str]) -> list[int]:
    if wanted is None:
        return list(range(len(names)))
    if isinstance(wanted, str):
        wanted = [wanted]
    out: list[int] = []
    for w in wanted:
        if w in names:
            out.append(names.index(w))
            continue
        lifted = [i for i, n in enumerate(names) if n != w and channel_base(n) == w]
        if not lifted:
            raise ValueError(f"{arg}: no channel named {w!r}; available: {', '.join(names)}")
        out.extend(lifted)
    return out


def ensemble_from_arrays(
    u: np.ndarray | Sequence[np.ndarray],
    y: np.ndarray | Sequence[np.ndarray],
    steps_per_rev: int,
    *,
    k0: int | Sequence[int] = 0,
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    input_units: Sequence[str] | None = None,
    output_units: Sequence[str] | None = None,
    samples_per_step: int | None = None,
    sources: Sequence[str] | None = None,
    operating_point: dict | None = None,
    meta: dict | None = None,
    num_blades: int | None = None,
) -> Ensemble:
    """Build an ensemble from arrays.

    Parameters
    ----------
    u, y : ndarray (T, m) and (T, p), or sequences of such arrays (one per run)
        Inputs and outputs; 1-D arrays are taken as one channel.
    steps_per_rev : int
        N.
    k0 : int or sequence of int
        Phase of the first sample of each run.
    samples_per_step, num_blades : int, optional
        L and Nb of the rotor the data come from (with both, models identified from the
        ensemble carry the rotor layout in their metadata).
    """
    us = [u] if isinstance(u, np.ndarray) else list(u)
    ys = [y] if isinstance(y, np.ndarray) else list(y)
    if len(us) != len(ys):
        raise ValueError(f"u, y: expected as many input as output arrays, got {len(us)} and {len(ys)}")
    if not us:
        raise ValueError("u: expected at least one run")
    k0s = [int(k0)] * len(us) if isinstance(k0, (int, np.integer)) else [int(k) for k in k0]
    if len(k0s) != len(us):
        raise ValueError(f"k0: expected {len(us)} values, got {len(k0s)}")
    runs = []
    for i, (ui, yi, ki) in enumerate(zip(us, ys, k0s)):
        ui = np.asarray(ui, dtype=float)
        yi = np.asarray(yi, dtype=float)
        ui = ui[:, None] if ui.ndim == 1 else ui
        yi = yi[:, None] if yi.ndim == 1 else yi
        src = sources[i] if sources is not None else f"run {i}"
        runs.append(Run(ui, yi, ki, src))
    m, p = runs[0].u.shape[1], runs[0].y.shape[1]
    return Ensemble(
        tuple(runs),
        steps_per_rev,
        tuple(input_names) if input_names is not None else tuple(f"u{j}" for j in range(m)),
        tuple(output_names) if output_names is not None else tuple(f"y{j}" for j in range(p)),
        tuple(input_units or ()),
        tuple(output_units or ()),
        samples_per_step,
        dict(operating_point or {}),
        dict(meta or {}),
        num_blades,
    )


# ---------------------------------------------------------------------------- periodic mean
def periodic_mean(data: Ensemble) -> np.ndarray:
    """Phase-averaged output of an ensemble, shape (N, p): mean of y over all samples of phase k."""
    N = data.steps_per_rev
    total = np.zeros((N, data.p))
    count = np.zeros(N)
    for run in data.runs:
        k = (run.k0 + np.arange(run.num_samples)) % N
        np.add.at(total, k, run.y)
        count += np.bincount(k, minlength=N)
    if np.any(count == 0):
        missing = np.flatnonzero(count == 0)
        raise ValueError(f"data: no samples at phase(s) {missing.tolist()}; the periodic mean needs every phase")
    return total / count[:, None]


def remove_periodic_mean(data: Ensemble, baseline: Ensemble | np.ndarray | None = None) -> Ensemble:
    """Subtract the periodic (phase-averaged) mean output from every run.

    Parameters
    ----------
    data : Ensemble
    baseline : Ensemble, ndarray (N, p) or None
        Baseline runs (zero flap input) whose periodic mean is the baseline vibration; an array
        is used as that mean directly; None uses the periodic mean of ``data`` itself.
    """
    if baseline is None:
        mean, label = periodic_mean(data), "periodic mean of the data itself"
    elif isinstance(baseline, Ensemble):
        if baseline.steps_per_rev != data.steps_per_rev:
            raise ValueError(
                f"baseline: steps_per_rev {baseline.steps_per_rev} differs from the data's {data.steps_per_rev}"
            )
        missing = [n for n in data.output_names if n not in baseline.output_names]
        if missing:
            raise ValueError(f"baseline: lacks the output channels {missing}")
        mean = periodic_mean(baseline.select(outputs=list(data.output_names)))
        label = "periodic mean of baseline runs: " + ", ".join(r.source for r in baseline.runs)
    else:
        mean = np.asarray(baseline, dtype=float)
        if mean.shape != (data.steps_per_rev, data.p):
            raise ValueError(f"baseline: expected shape ({data.steps_per_rev}, {data.p}), got {mean.shape}")
        label = "given periodic mean"
    N = data.steps_per_rev
    runs = tuple(replace(r, y=r.y - mean[(r.k0 + np.arange(r.num_samples)) % N]) for r in data.runs)
    return replace(data, runs=runs, meta={**data.meta, "baseline_removed": label})


# ---------------------------------------------------------------------------- from load series
def output_channels(outputs: Sequence[str], layout: RotorLayout, substeps: Sequence[int] | None = None) -> list[str]:
    """Fully qualified load channels of ``outputs`` (``Fz.1`` -> ``Fz.1@0..``, ``Fz.*`` -> every blade).

    Parameters
    ----------
    outputs : sequence of str
        Blade or hub load channels (:mod:`rotor_core.channels`); flap angles are refused.
    layout : RotorLayout
    substeps : sequence of int, optional
        Sub-step samples a name without ``@l`` expands to (default all L).

    Raises
    ------
    ValueError
        For a name that is not a load channel or a sample outside [0, L); the message names it.
    """
    L = layout.samples_per_step
    subs = list(range(L)) if substeps is None else [int(s) for s in substeps]
    for s in subs:
        if not 0 <= s < L:
            raise ValueError(f"substeps: sample {s} outside [0, {L}) (samples_per_step of the data)")
    names: list[str] = []
    for name in outputs:
        ch = parse_channel(name)
        if ch.kind == "flap":
            raise ValueError(f"outputs: {name!r} is a flap angle, not a load channel")
        expanded = layout.expand([name])
        names += expanded if ch.sample is not None else [n for n in expanded if parse_channel(n).sample in subs]
    return names


def input_channels(inputs: Sequence[str], layout: RotorLayout) -> list[str]:
    """Fully qualified flap channels of ``inputs`` (``flap.*`` -> every blade); loads are refused."""
    for name in inputs:
        if parse_channel(name).kind != "flap":
            raise ValueError(f"inputs: {name!r} is not a flap channel flap.1 .. flap.{layout.num_blades}")
    return layout.expand(inputs)


def series_channels(
    series: LoadSeries, inputs: Sequence[str], outputs: Sequence[str], *, substeps: Sequence[int] | None = None
) -> tuple[np.ndarray, np.ndarray, list[str], list[str], list[str], list[str]]:
    """Extract named channels from a :class:`rotor_io.bag.LoadSeries` (see :func:`output_channels`).

    Returns
    -------
    u : ndarray (T, m), y : ndarray (T, p), input_names, output_names, input_units, output_units
    """
    layout = series.layout
    unames = input_channels(inputs, layout)
    ynames = output_channels(outputs, layout, substeps)
    if series.hub_loads is None:
        hub = [n for n in ynames if is_hub_channel(n)]
        if hub:
            raise ValueError(
                f"outputs: {hub[0]!r} is a hub load but the data has no hub loads (topic /rotor/hub_loads missing)"
            )
    V = series.channels(unames + ynames)
    u, y = V[:, : len(unames)], V[:, len(unames) :]
    return (u, y, unames, ynames, [channel_unit(n) for n in unames], [channel_unit(n) for n in ynames])


def ensemble_from_series(
    series_list: Sequence[LoadSeries],
    inputs: Sequence[str],
    outputs: Sequence[str],
    *,
    sources: Sequence[str] | None = None,
    substeps: Sequence[int] | None = None,
    operating_point: dict | None = None,
    min_samples: int = 1,
) -> Ensemble:
    """Build an ensemble from load series, splitting every series at its gaps (dropped messages).

    All series must share one rotor layout (blades, steps per revolution, samples per step);
    gap-free stretches shorter than ``min_samples`` steps are dropped.
    """
    runs = []
    names: tuple[list[str], list[str], list[str], list[str]] | None = None
    layout: RotorLayout | None = None
    for i, series in enumerate(series_list):
        src = f"bag {sources[i]}" if sources is not None else f"series {i}"
        if layout is None:
            layout = series.layout
        else:
            layout.check_compatible(series.layout, what=f"{src}: the recording")
        try:
            u, y, un, yn, uu, yu = series_channels(series, inputs, outputs, substeps=substeps)
        except ValueError as exc:
            raise ValueError(f"{src}: {exc}") from exc
        names = (un, yn, uu, yu)
        segs = series.segments()
        for seg in segs:
            if seg.stop - seg.start < min_samples:
                continue
            label = (
                src
                if len(segs) == 1
                else (f"{src} [steps {int(series.step[seg.start])}..{int(series.step[seg.stop - 1])}]")
            )
            runs.append(Run(u[seg].copy(), y[seg].copy(), int(series.azimuth_index[seg.start]), label))
    if names is None or layout is None or not runs:
        raise ValueError("series_list: no samples to build an ensemble from")
    return Ensemble(
        tuple(runs),
        layout.steps_per_rev,
        tuple(names[0]),
        tuple(names[1]),
        tuple(names[2]),
        tuple(names[3]),
        layout.samples_per_step,
        dict(operating_point or {}),
        {"sources": list(sources or [])},
        layout.num_blades,
    )


def bag_runs(paths: Sequence[str | Path]) -> list[Path]:
    """The run bags of bag directories and experiment folders, in order.

    An experiment folder (``rotor-sim experiment``) holds a ``manifest.yaml`` listing its runs'
    bag directories; any other directory is taken as one bag.
    """
    import yaml

    runs: list[Path] = []
    for p in map(Path, paths):
        manifest = p / "manifest.yaml"
        if manifest.is_file():
            try:
                entries = yaml.safe_load(manifest.read_text())["runs"]
                runs.extend(p / str(e["path"]) for e in entries)
            except (yaml.YAMLError, KeyError, TypeError) as exc:
                raise ValueError(f"{manifest}: not an experiment manifest ({exc})") from None
        elif p.is_dir():
            runs.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such bag directory or experiment folder")
    return runs


def ensemble_from_bags(
    paths: Sequence[str | Path],
    inputs: Sequence[str],
    outputs: Sequence[str],
    *,
    substeps: Sequence[int] | None = None,
    min_samples: int = 1,
    progress: bool = False,
) -> Ensemble:
    """Read rosbag2 directories (via :func:`rotor_io.bag.read_bag`) into one ensemble.

    Each bag is split at dropped messages; the operating point is taken from the first bag's
    latched ``/rotor/state`` message. Errors of unreadable, truncated or incomplete bags name
    the bag and the topic (:class:`rotor_io.bag.BagError`). ``progress`` shows a tqdm bar.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if not paths:
        raise ValueError("paths: expected at least one bag directory")
    paths = list(paths)
    series, op = [], None
    it = paths
    if progress:
        from tqdm import tqdm

        it = tqdm(paths, desc="reading bags", unit="bag", disable=None)
    for path in it:
        s, state = read_bag(path)
        series.append(s)
        if op is None and state is not None:
            op = dict(state)
    return ensemble_from_series(
        series,
        inputs,
        outputs,
        sources=[str(p) for p in paths],
        substeps=substeps,
        operating_point=op,
        min_samples=min_samples,
    )


def hankel_windows(data: Ensemble, N: int, length: int, past: int = 0):
    """Data matrices of windows grouped by phase.

    For every phase k returns ``U`` (length*m, K_k) and ``Y`` (length*p, K_k) whose columns are
    the stacked inputs/outputs of windows u_t..u_{t+length-1}; with ``past`` > 0 the window
    starts ``past`` samples earlier and the phase is that of sample ``past`` of the window (the
    first "future" sample). Windows never span two runs.

    Returns
    -------
    list of (U, Y) per phase.
    """
    if data.steps_per_rev % N:
        raise ValueError(f"N: {N} must divide the data's steps_per_rev {data.steps_per_rev}")
    total = past + length
    Us: list[list[np.ndarray]] = [[] for _ in range(N)]
    Ys: list[list[np.ndarray]] = [[] for _ in range(N)]
    for run in data.runs:
        T = run.num_samples
        if T < total:
            continue
        wu = np.lib.stride_tricks.sliding_window_view(run.u, total, axis=0)  # (T-total+1, m, total)
        wy = np.lib.stride_tricks.sliding_window_view(run.y, total, axis=0)
        phase = (run.k0 + past + np.arange(T - total + 1)) % N
        for k in range(N):
            sel = phase == k
            if sel.any():
                # (K, m, total) -> (total*m, K) with time-major stacking [u_t; u_{t+1}; ...]
                Us[k].append(wu[sel].transpose(2, 1, 0).reshape(total * data.m, -1))
                Ys[k].append(wy[sel].transpose(2, 1, 0).reshape(total * data.p, -1))
    out = []
    for k in range(N):
        U = np.concatenate(Us[k], axis=1) if Us[k] else np.zeros((total * data.m, 0))
        Y = np.concatenate(Ys[k], axis=1) if Ys[k] else np.zeros((total * data.p, 0))
        out.append((U, Y))
    return out


def revolutions_needed(windows_needed: int, steps_per_rev: int, N: int, length: int) -> int:
    """Revolutions of one long run that give ``windows_needed`` windows at every phase."""
    per_rev = steps_per_rev // N
    return math.ceil(windows_needed / per_rev + (length - 1) / steps_per_rev)
