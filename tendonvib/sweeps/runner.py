"""Run a sweep on Dask distributed: a LocalCluster of processes by default, or any cluster.

Each point is one task. The FMU files are sent to the workers as bytes (scattered once,
broadcast), so remote workers need no shared filesystem; each worker process writes its own
copy and each run extracts its own instance. As a point completes, the client writes its
result to ``DIR/points/<hash>.nc`` (temporary file, then rename), keyed by the hash of the
point's full configuration; running the sweep again skips the points already done. A point
that fails (an FMU error, a bad parameter) is recorded with its message and does not stop
the others; a worker that dies loses no point, because Dask reruns its tasks elsewhere.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from tendonvib.errors import TendonvibError
from tendonvib.sweeps.metrics import UNITS, compute
from tendonvib.sweeps.spec import SweepSpec, load_sweep, point_hash


def _materialise(config: dict, blobs: dict[str, bytes]) -> dict:
    """Point FMU components at this process's own copies of the FMU files."""
    folder = Path(tempfile.gettempdir()) / f"tendonvib-worker-{os.getpid()}"
    folder.mkdir(exist_ok=True)
    config = json.loads(json.dumps(config))
    for spec in config["components"].values():
        name = spec.get("fmu")
        if name is None:
            continue
        data = blobs[name]
        path = folder / f"{hashlib.sha256(data).hexdigest()[:16]}-{name.split('.')[-1]}.fmu"
        if not path.exists():
            tmp = path.with_name(path.name + f".{os.getpid()}.partial")
            tmp.write_bytes(data)
            os.replace(tmp, path)
        spec.pop("fmu")
        spec["fmu_file"] = str(path)
    return config


def run_point(
    config: dict, metrics: list[str], frf: dict, blobs: dict[str, bytes], run_file: str | None = None
) -> dict:
    """Simulate one point and compute its metrics (runs on a worker). Never raises for a bad
    point: the error message is returned instead."""
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import parse_system

    t0 = time.perf_counter()
    try:
        system = parse_system(_materialise(config, blobs))
        run = simulate(system, out=run_file, keep=True)
        return {"metrics": compute(run, metrics, frf), "error": "", "wall_s": time.perf_counter() - t0}
    except Exception as exc:  # recorded, not raised: one bad point must not stop the sweep
        message = f"{type(exc).__name__}: {exc}"
        return {
            "metrics": {m: float("nan") for m in metrics},
            "error": message,
            "traceback": traceback.format_exc(limit=5),
            "wall_s": time.perf_counter() - t0,
        }


def _write_point(folder: Path, key: str, point: dict, result: dict, spec: SweepSpec) -> None:
    import xarray as xr

    data = {m: ((), result["metrics"][m], {"units": UNITS.get(m, "")}) for m in spec.metrics}
    ds = xr.Dataset(
        data,
        attrs={
            "point": json.dumps(point),
            "error": result["error"],
            "hash": key,
            "wall_s": result.get("wall_s", float("nan")),
        },
    )
    target = folder / f"{key}.nc"
    tmp = folder / f".{key}.nc.partial"
    ds.to_netcdf(tmp, engine="h5netcdf")
    os.replace(tmp, target)


def _read_point(path: Path) -> dict | None:
    import xarray as xr

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return {"metrics": {k: float(v) for k, v in ds.data_vars.items()}, "error": str(ds.attrs.get("error", ""))}
    except Exception:  # an unreadable point file is simply redone
        return None


def _client(scheduler: str | None, workers: int, timeout_s: float):
    from distributed import Client, LocalCluster

    for name in ("distributed", "distributed.worker", "distributed.scheduler", "distributed.nanny"):
        logging.getLogger(name).setLevel(logging.ERROR)
    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout_s}s"), None
        except (OSError, TimeoutError) as exc:
            raise TendonvibError(
                f"cannot reach the Dask scheduler at {scheduler} within {timeout_s:g} s: {exc}"
            ) from None
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
    )
    return Client(cluster), cluster


def sweep(
    spec_or_name,
    out: Path | str,
    workers: int = 2,
    scheduler: str | None = None,
    save_runs: bool = False,
    progress: bool = True,
    timeout_s: float = 10.0,
    client=None,
):
    """Run a sweep; returns an xarray Dataset indexed by the swept parameters.

    Parameters
    ----------
    spec_or_name : str, path, dict or SweepSpec
        A ready sweep's name (``encoder-mass``, ``table1-rates``), a TOML file or a dict.
    out : path
        Folder for ``results.nc``, ``points/`` and (with ``save_runs``) ``runs/``.
    workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler`` or ``client``).
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    save_runs : bool
        Also keep each point's HDF5 run file in ``out/runs/<hash>.h5`` (written by the worker).
    client : distributed.Client, optional
        Use this client (and its cluster) instead.
    """
    from tendonvib.fmus import build_fmu

    spec = spec_or_name if isinstance(spec_or_name, SweepSpec) else load_sweep(spec_or_name)
    if workers < 1:
        raise TendonvibError(f"workers must be at least 1, got {workers}")
    out = Path(out)
    points_dir = out / "points"
    points_dir.mkdir(parents=True, exist_ok=True)
    if save_runs:
        (out / "runs").mkdir(exist_ok=True)
    points = spec.points()
    configs = [spec.point_config(p) for p in points]
    keys = [point_hash(c, spec.metrics, spec.frf) for c in configs]
    done = {}
    for key in keys:
        path = points_dir / f"{key}.nc"
        if path.exists():
            result = _read_point(path)
            if result is not None and not result["error"]:
                done[key] = result
    todo = [i for i, k in enumerate(keys) if k not in done]
    names = {s["fmu"] for c in configs for s in c["components"].values() if "fmu" in s}
    blobs = {n: build_fmu(n).read_bytes() for n in sorted(names)}
    failed = 0
    if todo:
        own = client is None
        cluster = None
        if own:
            client, cluster = _client(scheduler, workers, timeout_s)
        bar = None
        try:
            from distributed import as_completed

            blob_future = client.scatter(blobs, broadcast=True)
            futures = {}
            for i in todo:
                run_file = str(out / "runs" / f"{keys[i]}.h5") if save_runs else None
                fut = client.submit(
                    run_point,
                    configs[i],
                    spec.metrics,
                    spec.frf,
                    blob_future,
                    run_file,
                    key=f"tendonvib-point-{keys[i]}",
                    pure=False,
                    retries=2,
                )
                futures[fut] = i
            if progress:
                from tqdm.auto import tqdm

                bar = tqdm(total=len(points), initial=len(done), unit="point", desc=spec.name)
            for fut in as_completed(futures):
                i = futures[fut]
                result = fut.result()
                _write_point(points_dir, keys[i], points[i], result, spec)
                done[keys[i]] = result
                failed += bool(result["error"])
                if bar is not None:
                    bar.set_postfix(done=len(done) - failed, failed=failed, remaining=len(points) - len(done))
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    return _assemble(spec, points, keys, done, out)


def _assemble(spec: SweepSpec, points: list[dict], keys: list[str], done: dict, out: Path):
    import xarray as xr

    dims = [p.name for p in spec.parameters]
    shape = [len(p.values) for p in spec.parameters]
    data = {m: np.full(shape, np.nan) for m in spec.metrics}
    errors = np.full(shape, "", dtype=object)
    for flat, key in enumerate(keys):
        idx = np.unravel_index(flat, shape)
        result = done.get(key)
        if result is None:
            errors[idx] = "not run"
            continue
        for m in spec.metrics:
            data[m][idx] = result["metrics"][m]
        errors[idx] = result["error"]
    coords = {p.name: p.values for p in spec.parameters}
    ds = xr.Dataset({m: (dims, data[m], {"units": UNITS.get(m, "")}) for m in spec.metrics}, coords=coords)
    ds["error"] = (dims, errors.astype(str))
    ds.attrs["sweep"] = json.dumps(spec.config, default=str)
    ds.attrs["points_failed"] = int(np.count_nonzero(errors != ""))
    target = out / "results.nc"
    tmp = out / ".results.nc.partial"
    ds.to_netcdf(tmp, engine="h5netcdf")
    os.replace(tmp, target)
    return ds
