"""Points per second of the Monte Carlo tolerance sweep: a serial loop in one process, and
``tendonvib.sweeps.sweep`` on LocalClusters of 1 and 2 worker processes.

The method, fixed before any run and the same for every configuration:

* the sweep (``tendonvib/sweeps/specs/monte-carlo-tolerances.toml``) is loaded and checked, and its
  first N points (all 256 with ``--sweep-points 256``) and FMU files are prepared, before any clock runs;
* the serial loop runs all the points as one batch of the sweep's own worker function
  (``run_points``: for each point in turn, simulate, then Eq. (1)), in this process, with one
  BLAS thread, as every Dask worker has (Dask's nanny sets ``OPENBLAS_NUM_THREADS=1``): the
  same floating-point operations in the same order, so the serial and Dask results agree bit
  for bit (``max_difference_from_serial`` is 0);
* a cluster is started as ``tendonvib sweep`` starts its own (``runner._local_cluster``; timed:
  start-up), then every worker runs one warm-up point of 3.2 s (timed: warm-up: imports,
  loading the FMUs and the compiled core); the serial loop runs the same warm-up point in this
  process first, and this process (the sweep's client) imports and exercises its NetCDF writer
  (``check_storable``) before any clock runs;
* the clock then runs around the whole ``sweep()`` call (scattering the FMUs, submitting the
  batches of points, writing each point's file, assembling ``results.nc``) or around the whole
  serial loop;
* points per second = N / that wall time; the configurations are measured in ``rounds`` rounds
  (the benchmark's ``--repeats``), in the order serial, 1 worker, 2 workers in the odd rounds
  and 2 workers, 1 worker, serial in the even ones (ABBA: a drift of the machine's speed that
  is linear over two rounds favours no configuration); a
  configuration's figure is its median round, and the speed-up of n workers is the median over
  the rounds of the ratio of their points per second to the serial loop's in the same round.
  Nothing is retried or discarded.
"""

from __future__ import annotations

import contextlib
import copy
import ctypes
import dataclasses
import logging
import os
import statistics
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.timing import Stopwatch
from tendonvib.errors import ConfigError
from tendonvib.sweeps.spec import SweepSpec

MC_SWEEP = "monte-carlo-tolerances"
#: The Monte Carlo over drawn rigs (``rig.seed``), timed by the same method.
RIG_SWEEP = "drawn-rigs"
WARM_UP_EXTRA_S = 0.2
#: Setter and getter of OpenBLAS's thread count, by the names its builds export (NumPy's, SciPy's, plain).
BLAS_THREADS = (
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


@contextlib.contextmanager
def one_blas_thread():
    """Run the block with one thread in every OpenBLAS this process has loaded (NumPy's and
    SciPy's), as in a Dask worker; yields how many were set (0 where none is found: not Linux,
    another BLAS). Their thread counts are restored after."""
    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        maps = []
    paths = sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and line.split()[-1][:1] == "/"})
    restore = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)  # already loaded: the same library
        except OSError:
            continue
        for set_name, get_name in BLAS_THREADS:
            setter, getter = getattr(lib, set_name, None), getattr(lib, get_name, None)
            if setter is not None and getter is not None:
                restore.append((setter, getter()))
                setter(1)
                break
    try:
        yield len(restore)
    finally:
        for setter, threads in restore:
            setter(threads)


class FirstPoints(SweepSpec):
    """A sweep restricted to its first ``n_first`` points (same settings, same point files)."""

    n_first: int = 0

    def points(self) -> list[dict]:
        """The first ``n_first`` points of the sweep."""
        return super().points()[: self.n_first]


def _subset_spec(spec: SweepSpec, n_points: int) -> FirstPoints:
    sub = FirstPoints(**{f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)})
    sub.n_first = n_points
    return sub


def _summary(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return {"n": 0}
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
        "min": float(a.min()),
        "p5": float(np.percentile(a, 5)),
        "median": float(statistics.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
    }


def load_checked(n_points: int, name: str = MC_SWEEP, flag: str = "--sweep-points") -> SweepSpec:
    """The sweep, loaded and checked, refusing more points than it has (before any run); ``flag``
    names the option in the message."""
    from tendonvib.sweeps.spec import load_sweep

    spec = load_sweep(name)
    total = len(spec.points())
    if not 1 <= n_points <= total:
        raise ConfigError(f"{flag} must be between 0 and {total} (the sweep's size), got {n_points}")
    return spec


def _load() -> float | None:
    """The machine's 1-minute load average: how busy it was with other work around a measurement."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _label(n: int) -> str:
    return "serial" if n == 0 else f"{n} worker{'s' if n > 1 else ''}"


def sweep_scaling(n_points: int = 64, workers: tuple[int, ...] = (1, 2), name: str = MC_SWEEP,
                  progress=print, spec: SweepSpec | None = None, rounds: int = 1) -> dict:  # fmt: skip
    """Run the method above, ``rounds`` times interleaved (in ABBA order, above), and return every
    figure (also what ``--json`` writes): each configuration's median round, and
    each speed-up as the median over the rounds of that round's ratio (a shared machine's speed
    drifts between measurements; configurations measured next to each other share it)."""
    from tendonvib.sweeps.runner import check_storable, fingerprints

    spec = spec if spec is not None else load_checked(n_points, name)
    sub = _subset_spec(spec, n_points)
    configs = [sub.point_config(p) for p in sub.points()]
    blobs, _ = fingerprints(configs)
    warm = copy.deepcopy(configs[0])
    warm["duration_s"] = spec.discard_s + WARM_UP_EXTRA_S
    out = {
        "sweep": name,
        "points": n_points,
        "points_in_sweep": len(spec.points()),
        "simulated_s_per_point": spec.base_config.get("duration_s"),
        "metrics": list(spec.metrics),
        "rounds": rounds,
        "runs": {},
    }
    for log in ("distributed", "distributed.worker", "distributed.scheduler", "distributed.nanny"):
        logging.getLogger(log).setLevel(logging.ERROR)
    check_storable(sub, sub.points())  # the client's NetCDF writer, imported and run once
    measured: dict[str, list[dict]] = {}
    values: dict[str, list[dict]] = {}  # configuration -> each round's metric -> values of the points
    with tempfile.TemporaryDirectory(prefix="tendonvib-bench-") as tmp:
        for r in range(rounds):
            for n in [0, *workers] if r % 2 == 0 else [*reversed(workers), 0]:  # ABBA: a linear drift cancels
                if n == 0:
                    run, metrics = _serial(configs, sub, warm, blobs)
                else:
                    (Path(tmp) / f"round-{r}").mkdir(exist_ok=True)
                    run, metrics = _on_cluster(n, sub, warm, blobs, Path(tmp) / f"round-{r}")
                measured.setdefault(_label(n), []).append(run)
                values.setdefault(_label(n), []).append(metrics)
                where = "serial loop" if n == 0 else f"on {_label(n)}"
                progress(f"  sweep, {where}: {run['points_per_s']:.2f} points/s")
    for n in workers:
        for run, got, reference in zip(measured[_label(n)], values[_label(n)], values["serial"], strict=True):
            gaps = [float(np.nanmax(np.abs(got[m] - reference[m]))) for m in sub.metrics]
            run["max_difference_from_serial"] = max(gaps)
    for label, runs in measured.items():
        speeds = [run["points_per_s"] for run in runs]
        median_run = runs[speeds.index(statistics.median_low(speeds))]
        out["runs"][label] = median_run | {"points_per_s_rounds": speeds}
    per_round = {label: [run["points_per_s"] for run in runs] for label, runs in measured.items()}

    def ratio(a: str, b: str) -> float:
        return float(statistics.median(x / y for x, y in zip(per_round[a], per_round[b], strict=True)))

    if len(workers) >= 2:
        out["speedup_2_over_1"] = ratio(_label(workers[1]), _label(workers[0]))
    for n in workers:
        out[f"speedup_{n}_over_serial"] = ratio(_label(n), "serial")
    out["metric_summary"] = {m: _summary(values["serial"][-1][m]) for m in spec.metrics}
    return out


def _serial(configs: list[dict], sub: FirstPoints, warm: dict, blobs: dict) -> tuple[dict, dict]:
    """Run the warm-up point, then time the serial loop, with one BLAS thread; returns its
    figures and the points' metrics (name -> values)."""
    from tendonvib.sweeps.runner import run_point, run_points

    with one_blas_thread() as blas_libraries:
        with Stopwatch() as w_warm:
            run_point(warm, sub, blobs)
        load = _load()
        with Stopwatch() as w:
            results = run_points(configs, sub, blobs)
    run = {
        "workers": 0,
        "warm_up_s": w_warm.s,
        "wall_s": w.s,
        "points_per_s": len(configs) / w.s,
        "failed": sum(bool(r["error"]) for r in results),
        "load_average_1min": [load, _load()],
        "blas_libraries_at_one_thread": blas_libraries,
    }
    return run, {m: np.asarray([r["metrics"][m] for r in results]) for m in sub.metrics}


def _on_cluster(n: int, sub: FirstPoints, warm: dict, blobs: dict, tmp: Path) -> tuple[dict, dict]:
    """Start a LocalCluster of ``n`` processes as ``tendonvib sweep`` does, warm every worker up,
    then time ``sweep()``; returns its figures and the points' metrics (name -> values)."""
    from distributed import Client

    from tendonvib.sweeps.runner import _local_cluster, _worker_threads, batches, run_point, sweep

    n_points = sub.n_first
    scratch = tmp / f"dask-{n}"
    scratch.mkdir()
    with Stopwatch() as w_start:
        cluster = _local_cluster(n, str(scratch))
        client = Client(cluster)
    try:
        with Stopwatch() as w_warm:
            client.run(run_point, warm, sub, blobs)
        n_batches = len(batches(list(range(n_points)), _worker_threads(client)))
        load = _load()
        with Stopwatch() as w:
            ds = sweep(sub, tmp / f"sweep-{n}", client=client, progress=False)
        load = [load, _load()]
    finally:
        client.close()
        cluster.close()
    flat = {m: np.asarray(ds[m].values).reshape(-1)[:n_points] for m in sub.metrics}
    run = {
        "workers": n,
        "start_up_s": w_start.s,
        "warm_up_s": w_warm.s,
        "wall_s": w.s,
        "points_per_s": n_points / w.s,
        "batches": n_batches,
        "failed": int(np.count_nonzero(np.asarray(ds["error"].values).reshape(-1)[:n_points] != "")),
        "load_average_1min": load,
    }
    return run, flat
