"""Run a sweep on Dask distributed: a LocalCluster of processes by default, or any cluster.

The points are submitted to Dask in batches (:func:`batches`): a batch is submitted as one
call that runs its points in turn on one worker (:func:`run_points`), so that what a submission
costs (scheduling it, sending the sweep and the results, receiving the FMU files) is spread over
its points; the first batches are the
largest, the last ones a point each, so that the workers finish together. The results do not
depend on the batches, bit for bit. The FMU files are sent to the workers as bytes
(scattered once, broadcast), so remote workers need no shared filesystem; each worker keeps
them in its own tendonvib cache, by SHA-256, checked once a batch. The LocalCluster's
workers run as plain processes do (``CLUSTER_SETTINGS``: no trimming of every freed block,
no profiler). The LocalCluster's scratch space (Dask's
``dask-scratch-space``) is a temporary folder of its own, removed when the cluster closes, so
nothing is left in the temp folder, whether the sweep succeeds, fails or is interrupted.

The sweep's folder is locked while the sweep runs (:func:`tendonvib.files.output_lock`): a
second sweep into it is refused at once. As a batch completes, the client writes each of its
points' results to ``DIR/points/<hash>.json`` (through :func:`tendonvib.files.atomic_output`), named by the hash
of the point's full configuration, of what is measured on it and of the FMUs and Modelica
sources it runs, and holding that description itself: running the sweep again reuses a point
file only if the description it holds is this point's, so a changed model, or a file copied
under another point's name, is never mistaken for a point done (such a file is computed
again, with one warning). An existing ``DIR/results.nc`` is replaced only with ``force``, and
only by a complete one. A point that fails (an FMU error, a bad parameter) is recorded with
its message and does not stop the others, of its batch or not; a worker that dies loses no
point, because Dask runs its batches again elsewhere. Ctrl-C stops the sweep and keeps every
point of the batches completed (a batch under way is run again by the next run); the
LocalCluster's workers ignore SIGINT (only this process handles it) and its logs are
silenced, so Ctrl-C gives one message. A point whose metric is not finite fails, with the
reason. The options are bounded (``MAX_TIMEOUT_S``, ``MAX_WORKERS_PER_CPU``; ports 1 to
65535), and they and the sweep (down to the results file it will write) are checked before
anything starts.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import re
import signal
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import numpy as np

from tendonvib import interrupts
from tendonvib.checks import integer, real
from tendonvib.errors import ConfigError, MetricError, OutputError
from tendonvib.files import atomic_output, check_folder, check_output, lock_path, output_lock
from tendonvib.sweeps.metrics import compute
from tendonvib.sweeps.spec import SweepSpec, load_sweep, point_content, point_hash

__all__ = [
    "batches",
    "dask_setup",
    "failure_message",
    "fingerprints",
    "point_record",
    "run_point",
    "run_points",
    "sweep",
]

#: Longest --timeout (timeout_s) to reach a scheduler, s.
MAX_TIMEOUT_S = 3600.0
#: Most LocalCluster worker processes per CPU of this machine.
MAX_WORKERS_PER_CPU = 4
#: Most points in one batch (one submission to Dask) when the sweep sizes its batches itself (:func:`batches`).
MAX_POINTS_PER_BATCH = 16
#: A batch sized by the sweep takes about 1/(this x worker threads) of the points left.
BATCH_SHARE = 2
#: The Dask settings of the LocalCluster: glibc's trim threshold not set for the workers, no
#: statistical profiler sampling their threads every 10 ms, their monitors polling less often,
#: and the event loops' watchdog (which only times how late a loop runs, for a log that is
#: silenced here) ticking every second instead of every 20 ms: idle, that tick alone costs the
#: client 2.6 % of a CPU and each worker 1.3 %.
CLUSTER_SETTINGS = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.tick.interval": "1s",
}
SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
_ADDRESS = re.compile(rf"(?:{'|'.join(SCHEMES)})://(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+)(?::(\d+))?")
#: Longest a worker waits for another worker of its machine to finish writing an FMU file it needs, s.
RECEIVE_WAIT_S = 120.0


def _materialise(config: dict, blobs: dict[str, bytes], files: dict[str, Path] | None = None) -> dict:
    """Point FMU components at this process's copies of the FMU files, kept in its own cache by
    SHA-256. ``files`` (Modelica name -> copy) holds the copies already received (by the points
    before, in a batch); those received here are added to it."""
    from tendonvib.fmus import cache_dir

    files = {} if files is None else files
    config = json.loads(json.dumps(config))
    for spec in config["components"].values():
        name = spec.get("fmu")
        if name is None:
            continue
        if name not in files:
            data = blobs[name]
            folder = cache_dir().parent / "received"
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"{hashlib.sha256(data).hexdigest()}-{name.split('.')[-1]}.fmu"
            _receive(path, data)
            files[name] = path
        spec.pop("fmu")
        spec["fmu_file"] = str(files[name])
    return config


def _holds(path: Path, data: bytes) -> bool:
    """Whether the file ``path`` holds exactly ``data``."""
    try:
        return path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        return False


def _receive(path: Path, data: bytes) -> None:
    """Keep ``data`` in the file ``path`` (written atomically unless it holds them already; a
    damaged copy is replaced). Another worker of this machine writing the same file meanwhile
    is waited for, at most ``RECEIVE_WAIT_S``."""
    deadline = time.monotonic() + RECEIVE_WAIT_S
    while not _holds(path, data):
        try:
            with atomic_output(path, force=True) as tmp:
                tmp.write_bytes(data)
        except OutputError:
            if not lock_path(path).exists() or time.monotonic() > deadline:
                raise  # not another writer's lock: a real error
            time.sleep(0.05)


def run_points(
    configs: list[dict], spec: SweepSpec, blobs: dict[str, bytes], run_files: list[str | None] | None = None
) -> list[dict]:
    """Simulate a batch of points in turn and compute their metrics (one submission, on a worker):
    :func:`run_point` for each, the FMU files received once for the batch. A failing point is
    recorded and the next one goes on; never raises for a bad point.

    Parameters
    ----------
    configs : list of dict
        The points' full system configurations (:meth:`~tendonvib.sweeps.spec.SweepSpec.point_config`).
    spec : SweepSpec
        The sweep (its metrics and their channels).
    blobs : dict
        Modelica name -> FMU file bytes (:func:`fingerprints`), written to this process's cache.
    run_files : list of str or None, optional
        Also write each point's HDF5 run file there (None: none).

    Returns
    -------
    list of dict
        Each point's result (:func:`run_point`), in the order of ``configs``.
    """
    files: dict[str, Path] = {}
    run_files = [None] * len(configs) if run_files is None else run_files
    return [run_point(c, spec, blobs, f, files) for c, f in zip(configs, run_files, strict=True)]


def run_point(
    config: dict,
    spec: SweepSpec,
    blobs: dict[str, bytes],
    run_file: str | None = None,
    files: dict[str, Path] | None = None,
) -> dict:
    """Simulate one point and compute its metrics (runs on a worker). Never raises for a bad
    point: the error message is returned instead.

    Parameters
    ----------
    config : dict
        The point's full system configuration (:meth:`~tendonvib.sweeps.spec.SweepSpec.point_config`).
    spec : SweepSpec
        The sweep (its metrics and their channels).
    blobs : dict
        Modelica name -> FMU file bytes (:func:`fingerprints`), written to this process's cache.
    run_file : str or None, optional
        Also write the point's HDF5 run file there.
    files : dict, optional
        The FMU files this process has received already (:func:`_materialise`), e.g. by the
        points before in a batch; those received for this point are added to it.

    Returns
    -------
    dict
        ``metrics`` (name -> value, NaN for a failed point), ``error`` (``""``, or the message),
        ``wall_s`` (s), and for a failed point ``traceback``.
    """
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import parse_system

    t0 = time.perf_counter()
    try:
        # numpy's warnings (an overflow in a diverging run) would go to the worker's stderr: they
        # are caught, and a metric they spoil fails the point, with them as its reason
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            system = parse_system(_materialise(config, blobs, files))
            # a point run again replaces its file; no second thread: a worker has a core, not two
            run = simulate(system, out=run_file, keep=True, force=True, noise_thread=False)
            metrics = compute(run, spec.metrics, spec.frf, spec.percent, spec.discard_s)
            _require_finite(metrics, run, spec, caught)
        return {"metrics": metrics, "error": "", "wall_s": time.perf_counter() - t0}
    except Exception as exc:  # recorded, not raised: one bad point must not stop the sweep
        message = f"{type(exc).__name__}: {exc}"
        return {
            "metrics": {m: float("nan") for m in spec.metrics},
            "error": message,
            "traceback": traceback.format_exc(limit=5),
            "wall_s": time.perf_counter() - t0,
        }


def _require_finite(metrics: dict, run, spec: SweepSpec, caught: list) -> None:
    """Fail the point on a metric that is NaN or infinite, with the reason: which of its channels
    are not finite (or how large they are), and the warnings the run gave."""
    bad = [m for m, v in metrics.items() if not math.isfinite(v)]
    if not bad:
        return
    name = bad[0]
    if name in spec.percent:
        channels = [spec.percent[name]["estimate"], spec.percent[name]["reference"]]
    else:
        channels = [spec.frf["input"], spec.frf["output"]]
    with np.errstate(all="ignore"):
        samples = {c: np.asarray(run[c], dtype=float) for c in channels}
        spoilt = [c for c, x in samples.items() if not np.all(np.isfinite(x))]
        peak = max(float(np.max(np.abs(x), initial=0.0)) for x in samples.values())
    if spoilt:
        reasons = [f"channel {', '.join(spoilt)} holds non-finite samples (the run diverged?)"]
    else:
        reasons = [f"channels {' and '.join(channels)} are finite (largest |value| {peak:.3g})"]
    reasons += sorted({f"{w.category.__name__}: {w.message}" for w in caught})[:2]
    reason = "; ".join(reasons)
    value = "NaN" if math.isnan(metrics[name]) else f"{metrics[name]}"
    others = f" (also {', '.join(bad[1:])})" if bad[1:] else ""
    raise MetricError(f"metric {name} is {value}{others}: {reason}")


def _write_point(folder: Path, key: str, content: str, point: dict, result: dict, spec: SweepSpec) -> None:
    """Write one point's result to ``folder/<key>.json`` (:func:`point_record`)."""
    data = json.dumps(point_record(key, content, point, result, spec), allow_nan=False, indent=1)
    with atomic_output(folder / f"{key}.json", force=True) as tmp:
        tmp.write_text(data + "\n", encoding="utf-8")


def point_record(key: str, content: str, point: dict, result: dict, spec: SweepSpec) -> dict:
    """What a point file holds: strict JSON (a value that is not finite, as in a failed point,
    is ``null``), each metric's value with its units, written exactly (``repr`` of a float64
    reads back bit for bit), and the description of the point it was computed for
    (:func:`~tendonvib.sweeps.spec.point_content`), whose hash is its name. Written by the
    sweep's client for every point while the workers run: a fifth of what a NetCDF file costs.

    Parameters
    ----------
    key : str
        The point's hash (:func:`~tendonvib.sweeps.spec.point_hash`).
    content : str
        The point's description, as hashed.
    point : dict
        The swept parameters' values.
    result : dict
        The point's result (:func:`run_point`).
    spec : SweepSpec
        The sweep (its metrics' units).

    Returns
    -------
    dict
        ``hash``, ``point``, ``error`` (``""`` or the message), ``wall_s`` (s), ``metrics``
        (name -> ``value`` and ``units``) and ``content``.
    """
    return {
        "hash": key,
        "point": point,
        "error": result["error"],
        "wall_s": _finite(result.get("wall_s")),
        "metrics": {m: {"value": _finite(result["metrics"][m]), "units": spec.units[m]} for m in spec.metrics},
        "content": content,
    }


def _finite(value) -> float | None:
    """``value`` as a float, or None (JSON's null) when it is missing or not finite."""
    return float(value) if value is not None and math.isfinite(value) else None


def _write_netcdf(ds, path: Path, force: bool) -> None:
    """Write ``ds`` as NetCDF to ``path``: made in memory, then written as plain bytes through
    :func:`tendonvib.files.atomic_output`, so that a failing disk meets a plain write (one clean
    error) and never HDF5 in the middle of a file."""
    import dask

    with dask.config.set(scheduler="synchronous"):  # in memory: no distributed lock for a buffer
        data = bytes(ds.to_netcdf(engine="h5netcdf"))
    with atomic_output(path, force) as tmp:
        tmp.write_bytes(data)


def _read_point(path: Path, content: str) -> tuple[dict | None, str]:
    """The result in point file ``path`` if it was computed for the point ``content``
    describes; else None and what is wrong with the file ("" when there is none)."""
    from tendonvib.cosim.recorder import config_difference

    if not path.exists():
        return None, ""
    try:
        record = json.loads(path.read_bytes())
        stored = record.get("content")
        result = {
            "metrics": {k: math.nan if v["value"] is None else float(v["value"]) for k, v in record["metrics"].items()},
            "error": str(record.get("error", "")),
        }
    except Exception as exc:  # an unreadable point file is computed again
        return None, f"cannot be read ({type(exc).__name__})"
    if stored is None:
        return None, "does not say which point it holds (written by an older tendonvib)"
    if stored != content:
        return None, f"holds another point ({config_difference('config', stored, json.loads(content))})"
    missing = sorted(set(json.loads(content)["measured"]["metrics"]) - set(result["metrics"]))
    if missing:
        return None, f"lacks the metric {', '.join(missing)}"
    return result, ""


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def check_options(workers, scheduler: str | None, timeout_s) -> tuple[int, float]:
    """Check the cluster options before anything starts: ``workers`` from 1 to
    ``MAX_WORKERS_PER_CPU`` per CPU, ``timeout_s`` up to ``MAX_TIMEOUT_S``, and a scheduler
    address with a port from 1 to 65535. Returns (workers, timeout_s)."""
    limit = MAX_WORKERS_PER_CPU * _cpus()
    workers = integer("workers", workers, minimum=1)
    if workers > limit:
        raise ConfigError(
            f"workers must be at most {limit} ({MAX_WORKERS_PER_CPU} per CPU, {_cpus()} CPUs here), got {workers}"
        )
    timeout_s = real("timeout (timeout_s)", timeout_s, positive=True, maximum=MAX_TIMEOUT_S, unit="s")
    if scheduler is not None:
        match = _ADDRESS.fullmatch(scheduler) if isinstance(scheduler, str) else None
        if match is None:
            raise ConfigError(
                f"--scheduler {scheduler!r} is not a Dask scheduler address; give e.g. tcp://10.0.0.5:8786"
            )
        if match[2] is not None and not 1 <= int(match[2]) <= 65535:
            raise ConfigError(f"--scheduler {scheduler!r}: port {int(match[2])} is not from 1 to 65535")
    return workers, timeout_s


def dask_setup(worker) -> None:
    """Worker preload (the LocalCluster's): ignore SIGINT, which only the client handles.

    Dask calls it by this name in each worker process of a cluster started with this module as
    its ``preload``.

    Parameters
    ----------
    worker : distributed.Worker
        The worker (not used).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _quiet_logs(level: int) -> None:
    for name in ("distributed", "distributed.worker", "distributed.scheduler", "distributed.nanny"):
        logging.getLogger(name).setLevel(level)


def _local_cluster(workers: int, scratch: str):
    """A LocalCluster of ``workers`` processes that ignore SIGINT, its scheduler's and workers'
    scratch space in the folder ``scratch``. SIGINT is blocked while they start (the processes
    inherit the mask; multiprocessing's resource tracker, which would unblock it in the thread
    that spawns them, is started first), a Ctrl-C meanwhile is taken when it is unblocked, and
    the workers' preload (``dask_setup``) then ignores SIGINT for good.

    The workers (``CLUSTER_SETTINGS``) allocate memory as this process does: Dask's nanny would
    set ``MALLOC_TRIM_THRESHOLD_=65536`` for them, which fixes glibc's thresholds so that the
    NumPy arrays of every point are mapped and unmapped afresh (4x the page faults, 1.3-1.4x
    the CPU time of a Monte Carlo point). Nor are they profiled every 10 ms: a worker's idle
    load is halved (from about 3.6 % of a CPU to 1.9 %)."""
    from multiprocessing import resource_tracker

    import dask
    from distributed import LocalCluster

    block = hasattr(signal, "pthread_sigmask") and interrupts.in_main_thread()
    cluster = None
    if block:
        resource_tracker.ensure_running()
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        with dask.config.set(CLUSTER_SETTINGS):  # read as the scheduler and the nannies start
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                # its HTTP server on a free port (no warning if 8787 is taken); its scratch space not in the temp folder
                scheduler_kwargs={"dashboard_address": ":0", "local_directory": scratch},
                local_directory=scratch,
                silence_logs=logging.CRITICAL,  # e.g. a busy worker's heartbeat to the scheduler closed on Ctrl-C
                preload=[__name__],
            )
    except RuntimeError as exc:  # most often: a script without a main guard, which each worker process re-runs
        raise ConfigError(
            f"the sweep's worker processes did not start ({exc}); in a script, call sweep() under "
            "'if __name__ == \"__main__\":' (each worker process imports the script again)"
        ) from None
    finally:
        if block:
            try:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a pending Ctrl-C is raised here
            except KeyboardInterrupt:
                if cluster is not None:
                    _quiet_logs(logging.CRITICAL)
                    cluster.close()
                raise
    return cluster


def _scheduler_client(scheduler: str, timeout_s: float):
    """A client of the Dask scheduler at ``scheduler``, reached within ``timeout_s``, s."""
    from distributed import Client

    try:
        return Client(scheduler, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError, TypeError, RuntimeError) as exc:
        hint = " (a tls:// scheduler also needs Dask's TLS security settings)" if scheduler.startswith("tls") else ""
        raise ConfigError(
            f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s: {exc}{hint}"
        ) from None


@contextlib.contextmanager
def _own_client(scheduler: str | None, workers: int, timeout_s: float):
    """A client of the given scheduler, or of a new LocalCluster of ``workers`` processes whose
    scratch space is a temporary folder of its own. When the block ends the client and the
    cluster are closed and the folder is removed (a Ctrl-C meanwhile is taken after); on an
    error or Ctrl-C, Dask's complaints about the cancelled points are silenced first."""
    from distributed import Client

    _quiet_logs(logging.ERROR)
    stack = contextlib.ExitStack()
    try:
        if scheduler:
            client = stack.enter_context(_scheduler_client(scheduler, timeout_s))
        else:
            scratch = stack.enter_context(
                tempfile.TemporaryDirectory(prefix="tendonvib-dask-", ignore_cleanup_errors=True)
            )
            cluster = stack.enter_context(_local_cluster(workers, scratch))
            client = stack.enter_context(Client(cluster))
        yield client
    except BaseException:
        _quiet_logs(logging.CRITICAL)
        raise
    finally:
        with interrupts.deferred():
            stack.close()


def fingerprints(configs: list[dict]) -> tuple[dict[str, bytes], dict[str, str]]:
    """The FMU files the points use (Modelica name -> bytes), and the SHA-256 of every FMU (by name
    or file) and of the Modelica sources each was built from (:func:`point_fingerprints` picks a
    point's).

    Parameters
    ----------
    configs : list of dict
        The points' full system configurations.

    Returns
    -------
    blobs : dict
        Modelica name -> FMU file bytes (built or fetched from the cache).
    prints : dict
        SHA-256 (hex) by Modelica name, by ``"<name> sources"`` and by FMU file.
    """
    from tendonvib.fmus import build_fmu
    from tendonvib.fmus.build import file_sha256, source_hash

    names = sorted({s["fmu"] for c in configs for s in c["components"].values() if "fmu" in s})
    files = sorted({s["fmu_file"] for c in configs for s in c["components"].values() if "fmu_file" in s})
    blobs = {n: build_fmu(n).read_bytes() for n in names}
    prints = {n: hashlib.sha256(b).hexdigest() for n, b in blobs.items()}
    prints |= {f"{n} sources": source_hash(n) for n in names}
    prints |= {f: file_sha256(f) for f in files if Path(f).is_file()}
    return blobs, prints


def point_fingerprints(config: dict, prints: dict[str, str]) -> dict[str, str]:
    """The fingerprints (of :func:`fingerprints`) of the FMUs one point's system runs."""
    used = {}
    for spec in config["components"].values():
        for name in (spec.get("fmu"), f"{spec.get('fmu')} sources", spec.get("fmu_file")):
            if name in prints:
                used[name] = prints[name]
    return used


def _done_points(points_dir: Path, expected: dict[str, str]) -> tuple[dict[str, dict], dict[str, str]]:
    """The points of ``expected`` (key -> :func:`~tendonvib.sweeps.spec.point_content`) whose
    file in ``points_dir`` holds their successful result; and the keys whose file holds no
    result of theirs (another point's, unreadable), with what is wrong with it."""
    done, rejected = {}, {}
    for key, content in expected.items():
        result, wrong = _read_point(points_dir / f"{key}.json", content)
        if wrong:
            rejected[key] = wrong
        elif result is not None and not result["error"]:
            done[key] = result
    return done, rejected


def _note_rejected(points_dir: Path, rejected: dict[str, str]) -> None:
    """Say in one warning which point files are computed again because they do not hold
    their points' results."""
    if not rejected:
        return
    key, wrong = next(iter(rejected.items()))
    if len(rejected) == 1:
        note = f"point file {points_dir / key}.json {wrong}; its point is computed again"
    else:
        note = (
            f"{len(rejected)} point files in {points_dir} do not hold their points' results and are computed "
            f"again (the first, {key}.json, {wrong})"
        )
    warnings.warn(note, stacklevel=3)


def batches(todo: list[int], threads: int, points_per_batch: int | None = None) -> list[list[int]]:
    """The points to do, in batches (each submitted to Dask as one call), in their order.

    With ``points_per_batch`` every batch has that many points (the last one what is left).
    Without, the batches are sized from the points left (guided self-scheduling): each takes
    ``1/(BATCH_SHARE x threads)`` of them, from 1 to ``MAX_POINTS_PER_BATCH`` points, so that
    the first batches spread a submission's overhead over many points and the last ones, of a
    point or two, let the workers finish together; a sweep of a few points per thread submits
    its points one by one.

    Parameters
    ----------
    todo : list of int
        Indices of the points to run.
    threads : int
        Worker threads of the cluster (at least 1 is assumed).
    points_per_batch : int, optional
        Points in every batch.

    Returns
    -------
    list of list of int
        The batches; together, ``todo`` in order.

    Examples
    --------
    >>> [len(b) for b in batches(list(range(40)), threads=2)]
    [10, 8, 6, 4, 3, 3, 2, 1, 1, 1, 1]
    >>> batches([0, 1, 2, 3, 4], threads=2, points_per_batch=2)
    [[0, 1], [2, 3], [4]]
    """
    out: list[list[int]] = []
    start, share = 0, BATCH_SHARE * max(1, threads)
    while start < len(todo):
        size = points_per_batch or min(MAX_POINTS_PER_BATCH, max(1, -(-(len(todo) - start) // share)))
        out.append(todo[start : start + size])
        start += size
    return out


def _worker_threads(client) -> int:
    """Threads of the workers the client's scheduler has now (at least 1: a cluster whose
    workers are still to come is sized as one thread)."""
    return max(1, sum(client.nthreads().values()))


def _run_points(client, spec, plan: tuple, blobs, done, out: Path, progress: bool, points_per_batch=None) -> None:
    """Submit the points still to do in batches (:func:`batches`, one call each) and write each
    point's result as its batch completes; ``plan`` = (points, configs, keys, contents, todo)."""
    from distributed import as_completed

    points, configs, keys, contents, todo = plan
    points_dir = out / "points"
    blob_future = client.scatter(blobs, broadcast=True) if blobs else {}  # Dask cannot scatter nothing
    futures = {}
    for batch in batches(todo, _worker_threads(client), points_per_batch):
        runs = [str(out / "runs" / f"{keys[i]}.h5") for i in batch] if (out / "runs").is_dir() else None
        name = hashlib.sha256("\n".join(keys[i] for i in batch).encode()).hexdigest()[:32]  # what the batch computes
        fut = client.submit(
            run_points, [configs[i] for i in batch], spec, blob_future, runs, key=f"tendonvib-points-{name}",
            pure=False, retries=2,
        )  # fmt: skip
        futures[fut] = batch
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(points), initial=len(done), unit="point", desc=spec.name)
    failed = 0
    try:
        # Ctrl-C is taken between batches: raised inside h5py's or Dask's weakref callbacks it
        # would be printed and dropped (tendonvib.interrupts); a second one stops at once
        with interrupts.deferred():
            for fut in as_completed(futures):
                batch = futures[fut]
                for i, result in zip(batch, fut.result(), strict=True):
                    _write_point(points_dir, keys[i], contents[i], points[i], result, spec)
                    done[keys[i]] = result
                    failed += bool(result["error"])
                if bar is not None:
                    bar.set_postfix(done=len(done) - failed, failed=failed, remaining=len(points) - len(done))
                    bar.update(len(batch))
                interrupts.check()
    finally:
        if bar is not None:
            bar.close()


def sweep(
    spec_or_name,
    out: Path | str,
    workers: int = 2,
    scheduler: str | None = None,
    save_runs: bool = False,
    progress: bool = True,
    timeout_s: float = 10.0,
    client=None,
    max_duration_s: float | None = None,
    force: bool = False,
    points_per_batch: int | None = None,
):
    """Run a sweep; returns an xarray Dataset indexed by the swept parameters.

    Parameters
    ----------
    spec_or_name : str, path, dict or SweepSpec
        A ready sweep's name (``encoder-mass``, ``table1-rates``), a TOML file or a dict.
    out : path
        Folder for ``results.nc``, ``points/`` and (with ``save_runs``) ``runs/``, locked while
        the sweep runs; the same sweep into it again continues it (the points done are reused).
    workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler`` or ``client``).
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    save_runs : bool
        Also keep each point's HDF5 run file in ``out/runs/<hash>.h5`` (written by the worker).
    progress : bool
        Show a progress bar.
    timeout_s : float
        Longest wait for ``scheduler`` to answer, s.
    client : distributed.Client, optional
        Use this client (and its cluster) instead.
    max_duration_s : float, optional
        Cap every point's simulated duration, s (smoke tests).
    force : bool
        Replace an existing ``out/results.nc`` (this sweep's or another's) once the new one is
        complete; without it, an existing one is refused before any point runs.
    points_per_batch : int, optional
        Points in each batch, run in turn by one worker (default: :func:`batches`); the results
        are the same, bit for bit, whatever the batches.

    Returns
    -------
    xarray.Dataset
        One variable per metric (with its units) and ``error`` (``""`` or the point's message).

    Raises
    ------
    ConfigError
        A bad option or sweep, checked before anything runs.
    OutputError
        ``out`` is locked by another sweep, or its ``results.nc`` exists (without ``force``) or
        cannot be written.
    """
    workers, timeout_s = check_options(workers, scheduler, timeout_s)
    batch = None if points_per_batch is None else integer("points_per_batch", points_per_batch, minimum=1)
    out = check_folder(out)
    expected: dict[str, str] = {}
    try:
        spec = _load(spec_or_name, max_duration_s)
        points = spec.points()
        check_storable(spec, points)
        with output_lock(_lock_target(out)):
            configs = [spec.point_config(p) for p in points]
            blobs, prints = fingerprints(configs)
            contents = [point_content(c, spec, point_fingerprints(c, prints)) for c in configs]
            keys = [point_hash(c) for c in contents]
            expected = dict(zip(keys, contents, strict=True))
            done, rejected = _done_points(out / "points", expected)
            _check_results(out / "results.nc", force, spec, keys, done)
            _note_rejected(out / "points", rejected)
            todo = [i for i, k in enumerate(keys) if k not in done]
            if todo:
                _run_todo(client, (scheduler, workers, timeout_s), spec, (points, configs, keys, contents, todo), blobs,
                          done, out, progress=progress, save_runs=save_runs, points_per_batch=batch)  # fmt: skip
            return _assemble(spec, points, keys, done, out, force)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(kept_message(out, expected)) from None


def _load(spec_or_name, max_duration_s: float | None) -> SweepSpec:
    """The sweep, loaded and checked, its points' durations capped at ``max_duration_s``, s."""
    spec = spec_or_name if isinstance(spec_or_name, SweepSpec) else load_sweep(spec_or_name)
    if max_duration_s is not None and spec.base_config.get("duration_s", 1.0) > max_duration_s:
        spec = load_sweep(spec.config | {"base": spec.base_config, "duration_s": max_duration_s})
    return spec


def _lock_target(out: Path) -> Path:
    """The sweep folder ``out`` by its real path, so that every name of it takes one lock."""
    real_path = out.resolve()
    if not real_path.name:
        raise OutputError(f"{out} cannot hold a sweep (its lock file goes beside it); give a folder inside it")
    return real_path


def _run_todo(
    client, cluster_options: tuple, spec, plan: tuple, blobs, done, out, *, progress, save_runs, points_per_batch=None
) -> None:
    """Run the points still to do on ``client``, or on a client of its own (closed after);
    ``cluster_options`` = (scheduler, workers, timeout_s), ``plan`` = (points, configs, keys,
    contents, todo), in batches of ``points_per_batch`` (None: :func:`batches` sizes them)."""
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(_own_client(*cluster_options))
        (out / "points").mkdir(parents=True, exist_ok=True)
        if save_runs:
            (out / "runs").mkdir(exist_ok=True)
        _run_points(client, spec, plan, blobs, done, out, progress, points_per_batch)


def kept_message(out: Path, expected: dict[str, str]) -> str:
    """What an interrupted sweep keeps in ``out/points``: the points of this sweep done there (of
    how many; ``expected`` = key -> point content), or, before the points are known, how many
    point files the folder holds."""
    folder = out / "points"
    files = {p.stem for p in folder.glob("*.json")} if folder.is_dir() else set()
    if expected:
        kept, _ = _done_points(folder, expected)
        failed = sum(1 for k in expected if k in files and k not in kept)
        note = f" ({failed} failed, retried on the next run)" if failed else ""
        count = f"{len(kept)} of {len(expected)} points are kept in {folder}{note}"
    elif files:
        count = f"{len(files)} point files are kept in {folder}"
    else:
        return f"no point was completed ({folder} holds none); run the same command again to start the sweep"
    return f"{count}; run the same command again to continue the sweep"


def failure_message(ds) -> str:
    """One line saying how many points of a sweep's result failed, or "" when none did (the
    CLI's exit status 1). The failed points' messages are in ``ds["error"]``.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep's result (:func:`sweep`).

    Returns
    -------
    str
        The line, with the first failed point's message (at most 200 characters).
    """
    errors = [str(e) for e in np.ravel(ds["error"].values)]
    failed = [e for e in errors if e]
    if not failed:
        return ""
    where = ds.encoding.get("source", "results.nc")
    first = " ".join(failed[0].split())
    first = first if len(first) <= 200 else first[:197] + "..."
    return f"{len(failed)} of {len(errors)} points failed; see {where}'s error variable (first: {first})"


def sweep_digest(keys: list[str]) -> str:
    """What names a sweep's set of points: the SHA-256 of their keys, in order (``results.nc``
    holds it as ``points_sha256``)."""
    return hashlib.sha256("\n".join(keys).encode()).hexdigest()


def results_dataset(spec: SweepSpec, points: list[dict], results: list[dict | None]):
    """The sweep's results: one variable per metric (with its units) and ``error``, indexed by
    the swept parameters (by ``point`` with ``design = "zip"``); a point without a result is NaN,
    with the error "not run"."""
    import xarray as xr

    zipped = spec.design == "zip"
    dims = ["point"] if zipped else [p.name for p in spec.parameters]
    shape = [len(points)] if zipped else [len(p.values) for p in spec.parameters]
    data = {m: np.reshape([np.nan if r is None else r["metrics"][m] for r in results], shape) for m in spec.metrics}
    errors = np.reshape(np.array(["not run" if r is None else r["error"] for r in results], dtype=object), shape)
    coords = {p.name: (dims, [pt[p.name] for pt in points]) if zipped else p.values for p in spec.parameters}
    ds = xr.Dataset({m: (dims, data[m], {"units": spec.units[m]}) for m in spec.metrics}, coords=coords)
    ds["error"] = (dims, errors.astype(str))
    ds.attrs["sweep"] = json.dumps(spec.config, default=str)
    ds.attrs["points_failed"] = int(np.count_nonzero(errors != ""))
    ds.attrs["points_total"] = len(results)
    return ds


def check_storable(spec: SweepSpec, points: list[dict]) -> None:
    """Refuse a sweep whose results file could not be written, before any work: its results,
    none computed, are written to memory."""
    import dask

    try:
        with dask.config.set(scheduler="synchronous"):  # a Dask client's lock cannot be named by a memory buffer
            results_dataset(spec, points, [None] * len(points)).to_netcdf(engine="h5netcdf")
    except Exception as exc:  # whatever xarray or h5netcdf refuses, said in one line
        raise ConfigError(
            f"sweep {spec.name!r}: its results cannot be written to NetCDF: {' '.join(str(exc).split())}"
        ) from None


def _check_results(path: Path, force: bool, spec: SweepSpec, keys: list[str], done: dict) -> None:
    """Refuse to replace the results file ``path`` without ``force``, saying what it holds (this
    sweep's results, finished, or from FMUs since changed; another sweep's; not a sweep's);
    refuse a folder, device, FIFO or socket in its place even with ``force``."""
    if path.is_dir() and not path.is_symlink():
        raise OutputError(f"{path} is a folder, where the sweep writes its results; remove it, or give another --out")
    check_output(path, force=True)  # a regular file or a symbolic link, if anything
    if force or not os.path.lexists(path):
        return
    held, fix = _held(path, spec, keys, done)
    raise OutputError(f"{path} exists{held}; give --force (force=True in Python) {fix}, or another --out")


def _held(path: Path, spec: SweepSpec, keys: list[str], done: dict) -> tuple[str, str]:
    """What the existing results file ``path`` holds, said after "exists", and what --force does."""
    import xarray as xr

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            attrs = dict(ds.attrs)
    except Exception as exc:  # not a file a sweep could have written
        return f" and is not a sweep's results ({type(exc).__name__})", "to replace it"
    if attrs.get("points_sha256") == sweep_digest(keys):
        left = len(set(keys) - set(done))
        if left:
            held = f": this sweep has finished there with {left} of its {len(set(keys))} points failed or missing"
            return held, "to run them again and replace it"
        return ": this sweep has finished there", "to write it again from the points done"
    if attrs.get("sweep") == json.dumps(spec.config, default=str):
        return ": this sweep's results, from FMUs or model sources changed since", "to run it again and replace them"
    try:
        name = repr(json.loads(attrs["sweep"])["name"])
    except (KeyError, TypeError, ValueError):
        name = "unnamed"
    return f" and holds the results of another sweep ({name}, {attrs.get('points_total', '?')} points)", "to replace it"


def _assemble(spec: SweepSpec, points: list[dict], keys: list[str], done: dict, out: Path, force: bool):
    """Write ``out/results.nc`` (replacing an existing one only with ``force``) and return it."""
    ds = results_dataset(spec, points, [done.get(k) for k in keys])
    ds.attrs["points_sha256"] = sweep_digest(keys)
    target = out / "results.nc"
    _write_netcdf(ds, target, force)
    ds.encoding["source"] = str(target)  # where failure_message() points to
    return ds
