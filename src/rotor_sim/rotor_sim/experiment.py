"""Identification experiments: ensembles of independent runs from a trimmed state, written as bags.

The work unit :func:`simulate_run` is a top-level function of one picklable ``dict`` (rotor
configuration, saved state, excitation spec, seed, length) that *returns* the run's data; the
client writes every bag. So any ``concurrent.futures.Executor`` runs an ensemble - a local process
pool, or a Dask cluster (:func:`ensemble_executor` with a scheduler address), whose workers need
no shared file system. Every run starts from the same trimmed periodic state at psi = 0, step 0.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import os
import threading
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
import yaml
from rotor_core.config import config_to_mapping
from rotor_io.bag import LoadSeries, write_bag

from .config import RotorConfig, rotor_config
from .excitation import Excitation, excitation_from_mapping, flap_schedule
from .simulation import RotorSimulation, StepOutput

MANIFEST_NAME = "manifest.yaml"
MANIFEST_FORMAT = "rotor_sim.experiment/1"


def series_from_run(sim: RotorSimulation, out: Mapping[str, np.ndarray]) -> LoadSeries:
    """The :class:`rotor_io.bag.LoadSeries` of a :meth:`RotorSimulation.run` result."""
    step_ns = 2.0 * math.pi / (sim.omega * sim.steps_per_rev) * 1e9
    stamps = np.round((out["step"] + 1) * step_ns).astype(np.int64)
    return LoadSeries(
        steps_per_rev=sim.steps_per_rev,
        step=out["step"],
        azimuth_index=out["azimuth_index"],
        stamp_ns=stamps,
        blade_loads=out["blade_loads"],
        flap_angle=out["flap_angle"],
        hub_loads=out["hub_loads"],
    )


def series_from_steps(sim: RotorSimulation, steps: Sequence[StepOutput]) -> LoadSeries:
    """The :class:`rotor_io.bag.LoadSeries` of steps taken one by one with :meth:`RotorSimulation.step`."""
    fields = ("step", "azimuth_index", "blade_loads", "flap_angle", "hub_loads")
    return series_from_run(sim, {f: np.array([getattr(o, f) for o in steps]) for f in fields})


_LOCAL = threading.local()


def _worker_simulation(config: RotorConfig) -> RotorSimulation:
    """One simulation per configuration and worker thread/process (modes and tables are built once)."""
    cache = getattr(_LOCAL, "sims", None)
    if cache is None:
        cache = _LOCAL.sims = {}
    sim = cache.get(config)
    if sim is None:
        if len(cache) >= 2:
            cache.clear()
        sim = cache[config] = RotorSimulation(config)
    return sim


def simulate_run(task: Mapping[str, Any]) -> dict[str, Any]:
    """Run one experiment and return its data (the client writes the bag).

    Parameters
    ----------
    task : dict
        ``config`` (RotorConfig or its YAML-layout dict), ``state`` (from
        :meth:`RotorSimulation.save_state`), ``spec`` (excitation), ``seed`` (int), ``num_steps``
        (int), ``run`` (int index); optionally ``path`` and ``storage``: the worker writes the bag
        there itself (a file system it shares with the caller) instead of returning the data.

    Returns
    -------
    dict
        ``entry`` (the manifest entry without the path), ``rotor_state`` (RotorState fields) and
        ``series`` (:class:`rotor_io.bag.LoadSeries`), or ``path`` when the worker wrote the bag.
    """
    config = task["config"]
    sim = _worker_simulation(config if isinstance(config, RotorConfig) else rotor_config(config))
    sim.restore_state(task["state"])  # resets every dynamic quantity, so a cached instance is clean
    sim.reseed(int(task["seed"]) + 1_000_003)
    flaps = flap_schedule(
        task["spec"], int(task["num_steps"]), sim.steps_per_rev, sim.num_blades, seed=int(task["seed"])
    )
    out = sim.run(flaps)
    entry = {
        "run": int(task["run"]),
        "seed": int(task["seed"]),
        "steps": int(task["num_steps"]),
        "revolutions": task["num_steps"] / sim.steps_per_rev,
        "flap_rms_deg": np.degrees(np.sqrt(np.mean(flaps**2, axis=0))).round(6).tolist(),
        "flap_peak_deg": np.degrees(np.max(np.abs(flaps), axis=0)).round(6).tolist(),
    }
    series, rotor_state = series_from_run(sim, out), sim.rotor_state()
    if task.get("path") is None:
        return {"entry": entry, "series": series, "rotor_state": rotor_state}
    path = write_bag(task["path"], series, rotor_state=rotor_state, storage=task["storage"])
    return {"entry": entry, "rotor_state": rotor_state, "path": str(path)}


@contextlib.contextmanager
def ensemble_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[cf.Executor]:
    """The executor of an ensemble: a local process pool, or a Dask cluster.

    Parameters
    ----------
    workers : int, optional
        Process-pool workers (default: the machine's cores). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); its workers need rotor_sim
        installed, not the output directory.
    """
    if scheduler:
        from distributed import Client

        with Client(scheduler) as client:
            yield client.get_executor()
    else:
        with cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count()) as ex:
            yield ex


def run_ensemble(
    sim: RotorSimulation,
    spec: Excitation | Mapping[str, Any],
    runs: int,
    revolutions: float,
    out_dir: str | Path,
    *,
    executor: cf.Executor | None = None,
    storage: str = "mcap",
    seed: int = 0,
    progress: bool = True,
    workers_write: bool = False,
) -> dict[str, Any]:
    """Write ``runs`` independent runs of ``revolutions`` each from the current (trimmed) state of ``sim``.

    Parameters
    ----------
    sim : RotorSimulation
        Its current state (normally trimmed, psi = 0) is the initial state of every run.
    spec : Excitation or mapping
        Excitation spec (:mod:`rotor_sim.excitation`); run i uses seed ``seed + i``.
    executor : concurrent.futures.Executor, optional
        Where the runs are simulated (e.g. from :func:`ensemble_executor`); default: a local
        process pool with all cores.
    storage : {"mcap", "sqlite3"}
    workers_write : bool
        The workers write the bags into ``out_dir`` themselves (it must be on a file system they
        share with the caller, as for a local process pool); by default the workers return the
        run data and the caller writes every bag, which needs no shared file system (Dask).

    Returns
    -------
    dict
        The manifest (also written to ``out_dir/manifest.yaml``).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    num_steps = int(round(revolutions * sim.steps_per_rev))
    if num_steps < 1:
        raise ValueError(f"revolutions must give at least one step, got {revolutions}")
    if storage not in ("mcap", "sqlite3"):
        raise ValueError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")
    spec = excitation_from_mapping(spec)
    flap_schedule(spec, num_steps, sim.steps_per_rev, sim.num_blades, seed=seed)  # validate before spawning
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if (out_dir / MANIFEST_NAME).exists():
        raise FileExistsError(f"{out_dir / MANIFEST_NAME} exists; choose a new output directory")
    base = {"config": sim.config, "state": sim.save_state(), "spec": spec, "num_steps": num_steps}
    tasks = [
        dict(base, seed=seed + i, run=i, storage=storage, path=str(out_dir / f"run_{i:03d}") if workers_write else None)
        for i in range(runs)
    ]
    with contextlib.ExitStack() as stack:
        ex = executor if executor is not None else stack.enter_context(ensemble_executor())
        futures = [ex.submit(simulate_run, t) for t in tasks]
        it: Any = cf.as_completed(futures)
        if progress:
            from tqdm import tqdm

            it = tqdm(it, total=len(futures), desc="runs", unit="run")
        entries: list[dict[str, Any]] = []
        for fut in it:
            data = fut.result()
            entry = data["entry"]
            path = data.get("path") or write_bag(
                out_dir / f"run_{entry['run']:03d}", data["series"], rotor_state=data["rotor_state"], storage=storage
            )
            entries.append({"run": entry["run"], "path": os.path.basename(str(path)), **entry})
    entries.sort(key=lambda e: e["run"])
    manifest = {
        "format": MANIFEST_FORMAT,
        "runs": entries,
        "excitation": config_to_mapping(spec),
        "steps_per_rev": sim.steps_per_rev,
        "samples_per_step": sim.samples_per_step,
        "num_blades": sim.num_blades,
        "storage": storage,
        "base_seed": seed,
        "rotor_state": sim.rotor_state(),
        "config": sim.config.to_dict(),
    }
    (out_dir / MANIFEST_NAME).write_text(yaml.safe_dump(manifest, sort_keys=False))
    return manifest
