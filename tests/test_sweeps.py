"""Parameter sweeps on Dask: results, resume, failed points, lost workers, bad input."""

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tendonvib.cosim.system import ConfigError
from tendonvib.errors import OutputError, TendonvibError
from tendonvib.fmus import build_fmu, cache_dir
from tendonvib.sweeps import failure_message, load_sweep, runner, sweep
from tendonvib.sweeps.runner import _materialise

EXE = Path(sys.executable).with_name("tendonvib")

MASS = {
    "name": "mass-small",
    "base": "multisine-encoder",
    "duration_s": 3.5,
    "metrics": ["resonance_hz", "zeta", "bandwidth_hz"],
    "frf": {"input": "command_V", "output": "cone_mm"},
    "parameters": [
        {
            "name": "encoder_mass_kg",
            "path": "components.slide.parameters.m_slide",
            "values": [0.0, 0.05, 0.137, 0.27],
            "remove_at": 0.0,
        }
    ],
}


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": ":0"},
    )
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_encoder_mass_sweep_and_resume(client, tmp_path):
    ds = sweep(MASS, tmp_path, client=client, progress=False)
    assert (tmp_path / "results.nc").exists()
    assert set(ds.data_vars) >= {"resonance_hz", "zeta", "bandwidth_hz", "error"}
    res = ds["resonance_hz"].values
    assert np.all(np.diff(res) < 0)  # heavier encoder, lower resonance
    assert res[0] == pytest.approx(37.7, abs=2.0) and res[2] == pytest.approx(12.0, abs=1.0)
    files = sorted((tmp_path / "points").glob("*.json"))
    assert len(files) == 4
    stamps = {f.name: f.stat().st_mtime_ns for f in files}
    files[1].unlink()
    with pytest.raises(OutputError, match=r"results\.nc exists: this sweep has finished there with 1 of its 4 points"):
        sweep(MASS, tmp_path, client=client, progress=False)
    again = sweep(MASS, tmp_path, client=client, progress=False, force=True)  # only the missing point runs
    np.testing.assert_allclose(again["resonance_hz"].values, res)
    after = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "points").glob("*.json")}
    changed = [name for name in after if stamps.get(name) != after[name]]
    assert changed == [files[1].name]


def test_ctrl_c_counts_the_points_kept_wherever_it_lands(client, tmp_path, monkeypatch):
    """Ctrl-C before or after the points are known says how many are kept in the folder (not
    "nothing was written" while it holds some); with none there, it says so."""
    sweep(MASS, tmp_path / "a", client=client, progress=False)
    next(iter((tmp_path / "a" / "points").glob("*.json"))).unlink()
    (tmp_path / "a" / "results.nc").unlink()  # as an interrupted sweep leaves its folder

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_run_todo", interrupt)  # the points are known: counted for this sweep
    with pytest.raises(KeyboardInterrupt, match=r"^3 of 4 points are kept in .*run the same command again"):
        sweep(MASS, tmp_path / "a", client=client, progress=False)
    monkeypatch.setattr(runner, "fingerprints", interrupt)  # not yet known: the folder's point files
    with pytest.raises(KeyboardInterrupt, match=r"^3 point files are kept in "):
        sweep(MASS, tmp_path / "a", client=client, progress=False)
    with pytest.raises(KeyboardInterrupt, match=r"^no point was completed"):
        sweep(MASS, tmp_path / "b", client=client, progress=False)


def test_failed_point_is_recorded_and_others_complete(client, tmp_path):
    spec = dict(
        MASS,
        parameters=[{"name": "d_slide", "path": "components.slide.parameters.d_slide", "values": [4.0, -50.0, 5.0]}],
    )
    ds = sweep(spec, tmp_path, client=client, progress=False)
    errors = list(ds["error"].values)
    assert errors[0] == "" and errors[2] == ""
    assert "d_slide must be at least 0" in errors[1]  # the slide's declared range: no negative friction
    assert np.isnan(ds["zeta"].values[1]) and np.all(np.isfinite(ds["zeta"].values[[0, 2]]))
    assert ds.attrs["points_failed"] == 1 and ds.attrs["points_total"] == 3
    message = failure_message(ds)
    assert message.startswith(f"1 of 3 points failed; see {tmp_path / 'results.nc'}'s error variable (first: ")
    assert "d_slide must be at least 0" in message and "\n" not in message
    assert failure_message(ds.isel(d_slide=[0, 2])) == ""


def point_files(folder: Path) -> dict[str, tuple[dict, dict]]:
    """Each point file in ``folder``: name -> (metric values, the rest but the wall time)."""
    out = {}
    for path in sorted(folder.glob("*.json")):
        record = json.loads(path.read_text(encoding="utf-8"))
        rest = {k: v for k, v in record.items() if k not in ("wall_s", "metrics")}
        out[path.name] = ({k: v["value"] for k, v in record["metrics"].items()}, rest)
    return out


def test_batched_points_are_the_points_run_one_by_one_bit_for_bit(client, tmp_path):
    """Points run in batches of 3 (each submitted as one call, its points in turn on a worker)
    give the results of points submitted one by one bit for bit, in the results and in every
    point file; a sweep continued
    with a point of a batch missing runs that point alone and gives the same results again."""
    one = sweep(MASS, tmp_path / "one", client=client, progress=False, points_per_batch=1)
    three = sweep(MASS, tmp_path / "three", client=client, progress=False, points_per_batch=3)
    for name in ("resonance_hz", "zeta", "bandwidth_hz"):
        np.testing.assert_array_equal(three[name].values, one[name].values)
    assert list(three["error"].values) == [""] * 4
    assert point_files(tmp_path / "three" / "points") == point_files(tmp_path / "one" / "points")
    stamps = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "three" / "points").glob("*.json")}
    second = next(name for name, (_, attrs) in point_files(tmp_path / "three" / "points").items()
                  if attrs["point"] == {"encoder_mass_kg": 0.05})  # fmt: skip
    (tmp_path / "three" / "points" / second).unlink()  # the middle of the first batch (points 0-2)
    (tmp_path / "three" / "results.nc").unlink()
    again = sweep(MASS, tmp_path / "three", client=client, progress=False, points_per_batch=3)
    after = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "three" / "points").glob("*.json")}
    assert [name for name in after if stamps.get(name) != after[name]] == [second]
    for name in ("resonance_hz", "zeta", "bandwidth_hz"):
        np.testing.assert_array_equal(again[name].values, one[name].values)


def test_a_failing_point_of_a_batch_is_recorded_and_the_batch_goes_on(client, tmp_path, monkeypatch):
    """One batch of three points, the second of which fails: it is recorded with its message,
    the first and the third complete, as when each point is submitted on its own; the progress
    bar counts the batch's three points."""
    import tqdm.auto

    counted = []

    class Bar:
        def __init__(self, total, initial, **kwargs):
            counted.append((total, initial))

        def set_postfix(self, **kwargs):
            counted.append(kwargs)

        def update(self, n):
            counted.append(n)

        def close(self):
            pass

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    spec = dict(
        MASS,
        parameters=[{"name": "d_slide", "path": "components.slide.parameters.d_slide", "values": [4.0, -50.0, 5.0]}],
    )
    ds = sweep(spec, tmp_path / "batch", client=client, progress=True, points_per_batch=3)
    assert counted == [(3, 0), {"done": 2, "failed": 1, "remaining": 0}, 3]
    errors = list(ds["error"].values)
    assert errors[0] == "" and errors[2] == "" and "d_slide must be at least 0" in errors[1]
    assert np.isnan(ds["zeta"].values[1]) and ds.attrs["points_failed"] == 1
    alone = sweep(spec, tmp_path / "alone", client=client, progress=False, points_per_batch=1)
    np.testing.assert_array_equal(ds["zeta"].values, alone["zeta"].values)
    assert list(alone["error"].values) == errors


@pytest.mark.parametrize(("n", "threads"), [(1, 1), (4, 2), (6, 2), (64, 1), (64, 2), (256, 2), (1000, 8)])
def test_batches_cover_the_points_in_order_and_shrink_towards_the_end(n, threads):
    """The batches hold every point to do once, in order, at most MAX_POINTS_PER_BATCH each, never
    growing; the last ones hold one point; a few points per thread are submitted one by one."""
    todo = list(range(3, 3 + n))
    sizes = [len(b) for b in runner.batches(todo, threads)]
    assert [i for b in runner.batches(todo, threads) for i in b] == todo
    assert all(1 <= s <= runner.MAX_POINTS_PER_BATCH for s in sizes)
    assert sizes == sorted(sizes, reverse=True) and sizes[-1] == 1
    if n <= runner.BATCH_SHARE * threads:
        assert sizes == [1] * n
    assert [len(b) for b in runner.batches(todo, threads, points_per_batch=5)] == [5] * (n // 5) + [n % 5] * (n % 5 > 0)


def test_the_sweeps_own_workers_keep_mallocs_defaults(tmp_path):
    """The LocalCluster a sweep starts does not set Dask's MALLOC_TRIM_THRESHOLD_ for its
    workers (it fixes glibc's thresholds: every point's arrays mapped afresh), and keeps one
    BLAS thread per worker."""
    cluster = runner._local_cluster(1, str(tmp_path))
    try:
        for nanny in cluster.workers.values():
            assert "MALLOC_TRIM_THRESHOLD_" not in nanny.env
            assert nanny.env["OPENBLAS_NUM_THREADS"] == "1"
    finally:
        cluster.close()


def test_points_per_batch_is_checked_before_anything_runs(tmp_path):
    with pytest.raises(ConfigError, match="points_per_batch must be at least 1, got 0"):
        sweep(MASS, tmp_path / "out", progress=False, points_per_batch=0)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("values", "error"),
    [
        ((37.7, 0.1 + 0.2, 1e-300), ""),
        ((5e-324, -0.0, 1.7976931348623157e308), ""),
        ((float("nan"), float("inf"), -0.0), "MetricError: metric zeta is NaN: — non-ASCII, 'quoted'\nsecond line"),
    ],
)
def test_a_point_file_is_strict_json_and_reads_back_bit_for_bit(tmp_path, values, error):
    """A point file is strict JSON (no NaN or Infinity tokens: a value that is not finite is
    null), with each metric's units; what the sweep reads back from it is the result written,
    bit for bit for every finite value (float64's repr round-trips exactly), NaN for the rest."""
    spec = load_sweep(MASS)
    content = json.dumps({"config": {"é": 1}, "measured": {"metrics": list(spec.metrics)}})
    result = {"metrics": dict(zip(spec.metrics, values, strict=True)), "error": error, "wall_s": 1.25}
    runner._write_point(tmp_path, "k", content, {"encoder_mass_kg": 0.137}, result, spec)

    def refuse(token):
        raise AssertionError(f"{token} is not JSON")

    record = json.loads((tmp_path / "k.json").read_text(encoding="utf-8"), parse_constant=refuse)
    assert record["point"] == {"encoder_mass_kg": 0.137} and record["hash"] == "k" and record["wall_s"] == 1.25
    assert {m: v["units"] for m, v in record["metrics"].items()} == spec.units
    back, wrong = runner._read_point(tmp_path / "k.json", content)
    assert wrong == "" and back["error"] == error
    for m, value in result["metrics"].items():
        expected = np.float64(value) if np.isfinite(value) else np.float64(np.nan)
        assert np.float64(back["metrics"][m]).tobytes() == expected.tobytes() or np.isnan(expected), m


def test_a_killed_worker_loses_no_point(client, tmp_path):
    spec = dict(
        MASS,
        duration_s=6.0,
        parameters=[MASS["parameters"][0] | {"values": [0.04, 0.06, 0.08, 0.1, 0.12, 0.14]}],
    )
    pids = list(client.run(os.getpid).values())
    killed = []

    def killer():
        deadline = time.time() + 60
        while time.time() < deadline:
            if any(Path(tmp_path, "points").glob("*.json")):
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
                return
            time.sleep(0.05)

    thread = threading.Thread(target=killer)
    thread.start()
    ds = sweep(spec, tmp_path, client=client, progress=False)
    thread.join()
    assert killed, "no worker was killed"
    assert list(ds["error"].values) == [""] * 6
    assert np.all(np.isfinite(ds["resonance_hz"].values))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"parameters": [{"name": "x", "path": "components.slide.parameters.m_slidee", "values": [0.1]}]},
            "no parameter 'm_slidee'",
        ),
        (
            {"parameters": [{"name": "x", "path": "components.nobody.parameters.m", "values": [0.1]}]},
            "unknown parameter",
        ),
        (
            {"parameters": [{"name": "x", "path": "daq.rate_hz", "range": {"start": 1, "stop": 2, "num": 0}}]},
            "range.num must be at least 1",
        ),
        (
            {
                "parameters": [
                    {
                        "name": "x",
                        "path": "daq.rate_hz",
                        "distribution": {"kind": "uniform", "low": 500, "high": 1000, "n": 3},
                    }
                ]
            },
            "needs a 'seed'",
        ),
        ({"metrics": ["nonsense"]}, "unknown metric"),
        (
            {
                "parameters": [
                    MASS["parameters"][0],
                    MASS["parameters"][0] | {"path": "components.slide.parameters.d_slide"},
                ]
            },
            "parameters 0 and 1 are both named 'encoder_mass_kg'",
        ),
        ({"metrics": "zeta"}, "metrics must be a list of metric names, got 'zeta'"),
        ({"parameters": MASS["parameters"][0]}, r"parameters must be a list of tables \[\[parameters\]\]"),
        ({"frf": {"input": "command_V", "outptu": "cone_mm"}}, r"frf: unknown setting 'outptu' \(did you mean"),
        ({"percent_error": {"pct": "analog_mm"}}, r"percent_error\.pct must be a table \{ estimate = CHANNEL"),
    ],
)
def test_bad_sweeps_are_refused_before_anything_runs(tmp_path, change, match):
    with pytest.raises((ConfigError, TendonvibError), match=match):
        sweep(dict(MASS, **change), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_a_sweep_file_is_read_by_the_system_files_reader(tmp_path):
    """Sweep and system files share one TOML reader: the same errors, naming the kind of file,
    the file, and a syntax error's line and column; anything but a file, a name or a dict is refused."""
    (tmp_path / "broken.toml").write_text('base = "multisine-encoder"\nmetrics = [\n')
    with pytest.raises(ConfigError, match=r"^sweep file \S+broken\.toml, at the end: TOML error: "):
        load_sweep(tmp_path / "broken.toml")
    (tmp_path / "broken.toml").write_text('base = "multisine-encoder"\nseed = 0x\n')
    with pytest.raises(ConfigError, match=r"^sweep file \S+, line 2 \('seed = 0x'\), column 9: TOML error: Expected"):
        load_sweep(tmp_path / "broken.toml")
    with pytest.raises(ConfigError, match=r"^sweep file \S+missing\.toml does not exist$"):
        load_sweep(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match=r"^no ready sweep named 'encoder-mas' \(did you mean 'encoder-mass'\?\)"):
        load_sweep("encoder-mas")
    with pytest.raises(ConfigError, match="a sweep is a TOML file, a ready sweep's name or a dict, got 5"):
        load_sweep(5)


def test_a_sweep_over_drawn_rigs_keeps_its_seeds_whole_numbers():
    """rig.seed takes whole numbers (a TOML list of integers stays integers; 2.0 is 2), and a
    fractional or negative seed is refused, naming the parameter; each point runs the rig its
    seed draws (``rig = { seed = N }``)."""
    spec = load_sweep("drawn-rigs")
    points = spec.points()
    assert len(points) == 64 and points[0] == {"rig_seed": 1} and isinstance(points[-1]["rig_seed"], int)
    assert spec.point_config(points[1])["rig"] == {"seed": 2}
    base = {"name": "rigs", "base": "multisine-encoder", "duration_s": 3.5, "discard_s": 3.0,
            "metrics": ["digital_pct"], "percent_error": {"digital_pct": {"estimate": "digital_mm",
                                                                          "reference": "encoder_mm"}}}  # fmt: skip
    whole = load_sweep(base | {"parameters": [{"name": "rig_seed", "path": "rig.seed", "values": [2.0, 3]}]})
    assert [p["rig_seed"] for p in whole.points()] == [2, 3]
    for bad in (1.5, -1):
        with pytest.raises(ConfigError, match=r"parameter 'rig_seed'"):
            load_sweep(base | {"parameters": [{"name": "rig_seed", "path": "rig.seed", "values": [bad]}]})


def test_unreachable_scheduler_fails_fast(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(TendonvibError, match="cannot reach the Dask scheduler"):
        sweep(MASS, tmp_path, scheduler="tcp://127.0.0.1:9", timeout_s=2.0, progress=False)
    assert time.perf_counter() - t0 < 15


def test_fmu_bytes_reach_a_worker_without_a_shared_filesystem(fmus):
    """The worker gets the FMU as bytes and writes its own copy; the config then names it."""
    config = load_sweep(MASS).point_config({"encoder_mass_kg": 0.1})
    blobs = {
        name: fmus[name].read_bytes()
        for name in (
            "Vibrator.Speaker",
            "Vibrator.EncoderSlide",
            "Vibrator.AccelerometerConditioning",
            "Vibrator.AnalogDoubleIntegrator",
        )
    }
    local = _materialise(config, blobs)
    for spec in local["components"].values():
        if "fmu_file" in spec:
            assert Path(spec["fmu_file"]).read_bytes() in blobs.values()
            assert Path(spec["fmu_file"]).parent == cache_dir().parent / "received"  # the worker's cache, not /tmp


def test_a_worker_replaces_a_damaged_fmu_copy_and_waits_for_another_writer(tmp_path):
    """A received FMU file that does not hold the bytes sent is written again; while another
    worker of the machine holds the file's lock, it waits for it (0.3 s here) and then finds or
    writes the bytes, never failing its point for it."""
    from tendonvib.files import output_lock

    path, data = tmp_path / "x.fmu", b"the FMU's bytes"
    path.write_bytes(b"damaged")
    runner._receive(path, data)
    assert path.read_bytes() == data
    path.unlink()
    with output_lock(path):
        t0 = time.perf_counter()
        worker = threading.Thread(target=runner._receive, args=(path, data))
        worker.start()
        time.sleep(0.3)
        assert worker.is_alive() and not path.exists()
    worker.join(timeout=10)
    assert path.read_bytes() == data and time.perf_counter() - t0 >= 0.3
    assert sorted(os.listdir(tmp_path)) == ["x.fmu"]


def test_distribution_with_seed_is_reproducible():
    spec = dict(
        MASS,
        seed=4,
        parameters=[
            {
                "name": "x",
                "path": "components.slide.parameters.d_slide",
                "distribution": {"kind": "uniform", "low": 4, "high": 5, "n": 3},
            }
        ],
    )
    a, b = load_sweep(spec), load_sweep(spec)
    assert a.parameters[0].values == b.parameters[0].values
    assert all(4 <= v <= 5 for v in a.parameters[0].values)


def test_zip_design_of_relative_draws(client, tmp_path):
    """design = "zip": point i takes the i-th draw of every parameter (a Monte Carlo of
    independent draws, not their combinations); relative = true scales the FMU's nominal value."""
    from tendonvib.cosim.fmu_component import FMUComponent

    spec = {
        "base": "multisine-encoder",
        "duration_s": 3.5,
        "seed": 3,
        "design": "zip",
        "metrics": ["analog_pct"],
        "percent_error": {"analog_pct": {"estimate": "analog_mm", "reference": "encoder_mm"}},
        "parameters": [
            {
                "name": "S_cone",
                "path": "components.conditioning.parameters.S_cone",
                "distribution": {"kind": "normal", "mean": 1.0, "std": 0.01, "n": 3},
                "relative": True,
            },
            {
                "name": "C_f",
                "path": "components.integrator.parameters.C_f",
                "distribution": {"kind": "uniform", "low": 0.95, "high": 1.05, "n": 3},
                "relative": True,
            },
        ],
    }
    loaded = load_sweep(spec)
    points = loaded.points()
    nominal = FMUComponent("c", build_fmu("Vibrator.AccelerometerConditioning")).start_values["S_cone"]
    draws = np.random.default_rng([3, 0]).normal(1.0, 0.01, 3)
    assert len(points) == 3
    np.testing.assert_allclose([p["S_cone"] for p in points], nominal * draws, rtol=1e-15)
    ds = sweep(spec, tmp_path, client=client, progress=False)
    assert ds["analog_pct"].dims == ("point",) and ds["S_cone"].dims == ("point",)
    assert np.all(np.isfinite(ds["analog_pct"].values))
    with pytest.raises(ConfigError, match='design = "zip" needs the same number of values'):
        one = {k: v for k, v in spec["parameters"][1].items() if k != "distribution"} | {"values": [1.0]}
        load_sweep(spec | {"parameters": [spec["parameters"][0], one]})


def tendonvib(*args, cwd, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run([str(EXE), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def one_error_line(proc, *fragments) -> str:
    """Exit 2 and one line ``tendonvib: error: ...`` naming every fragment, no traceback."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("tendonvib: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


SPEC_HEAD = 'base = "multisine-encoder"\nmetrics = ["zeta"]\nfrf = { input = "command_V", output = "cone_mm" }\n'
D_SLIDE = '[[parameters]]\npath = "components.slide.parameters.d_slide"\n'
LIMITS = {
    "discard": (
        ["sweep", "DISCARD.toml"],
        'base = "multisine-encoder"\nduration_s = 2.0\ndiscard_s = 5.0\nmetrics = ["analog_pct"]\n'
        '[percent_error]\nanalog_pct = { estimate = "analog_mm", reference = "encoder_mm" }\n'
        f"{D_SLIDE}values = [4.0, 5.0]\n",
        ["discard_s = 5 s is not shorter than duration_s = 2 s"],
    ),
    "range": (
        ["sweep", "RANGE.toml"],
        f"{SPEC_HEAD}{D_SLIDE}range = {{start=100.0, stop=200.0, num=100000000}}\n",
        ["range.num must be at most 100000, got 100000000"],
    ),
    "grid": (
        ["sweep", "GRID.toml"],
        f"{SPEC_HEAD}{D_SLIDE}range = {{start=4.0, stop=5.0, num=1000}}\n"
        '[[parameters]]\npath = "components.slide.parameters.m_slide"\nrange = {start=0.1, stop=0.2, num=1000}\n',
        ["the sweep has 1000000 points", "at most 100000 points"],
    ),
    "workers": (["sweep", "encoder-mass", "--workers", "100000"], None, ["workers must be at most", "per CPU"]),
    "timeout": (
        ["sweep", "encoder-mass", "--scheduler", "tcp://127.0.0.1:1", "--timeout", "1e300"],
        None,
        ["timeout", "must be at most 3600 s"],
    ),
    "port": (
        ["sweep", "encoder-mass", "--scheduler", "tcp://127.0.0.1:99999"],
        None,
        ["--scheduler", "port 99999 is not from 1 to 65535"],
    ),
}


@pytest.mark.parametrize("case", LIMITS)
def test_limits_are_refused_at_once_through_the_cli(tmp_path, case):
    """A discard not shorter than the duration, a grid of more than 100000 points, more workers
    than 4 per CPU, a timeout over 3600 s, a port outside 1-65535: one error line naming the
    setting and the limit, within seconds (not a hang, not a wait for the timeout), and nothing
    written."""
    args, text, fragments = LIMITS[case]
    if text is not None:
        (tmp_path / args[1]).write_text(text)
    before = sorted(tmp_path.rglob("*"))
    t0 = time.perf_counter()
    one_error_line(tendonvib(*args, "--out", "OUT", "--quiet", cwd=tmp_path, timeout=60), *fragments)
    assert time.perf_counter() - t0 < 30
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"workers": 100000}, "workers must be at most"),
        ({"timeout_s": 1e300, "scheduler": "tcp://127.0.0.1:1"}, "must be at most 3600 s"),
        ({"scheduler": "tcp://127.0.0.1:0"}, "port 0 is not from 1 to 65535"),
        ({"scheduler": "tcp://127.0.0.1:8786x"}, "not a Dask scheduler address"),
    ],
)
def test_the_python_api_checks_the_limits_before_anything_runs(tmp_path, options, match):
    """sweep() refuses out-of-range options itself (the CLI only passes them on), before the
    sweep is even loaded."""
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=match):
        sweep(MASS, tmp_path / "out", progress=False, **options)
    assert time.perf_counter() - t0 < 5 and not (tmp_path / "out").exists()


#: The reference recorded 1e306 times too large (its norm overflows): the sensitivity, swept with
#: the scale, says so, so that the record's unit (mm) still follows from the encoder's (m).
NAN_SWEEP = (
    'base = "multisine-encoder"\nduration_s = 3.5\ndesign = "zip"\nmetrics = ["analog_pct"]\n'
    '[percent_error]\nanalog_pct = { estimate = "analog_mm", reference = "encoder_mm" }\n'
    '[[parameters]]\nname = "scale"\npath = "record.encoder_mm.scale"\nvalues = [1000.0, 1e306]\n'
    '[[parameters]]\nname = "sensitivity"\npath = "record.encoder_mm.sensitivity"\n'
    'values = ["1 m/m", "1e-303 m/m"]\n'
)


def test_a_nan_metric_fails_its_point_quietly_and_the_sweep_exits_1(tmp_path):
    """A metric that comes out NaN (here the reference's norm overflows) fails its point with the
    reason in ``error``; numpy's RuntimeWarnings do not reach stderr. A sweep with failed points
    exits 1 with one line saying how many failed."""
    import xarray as xr

    (tmp_path / "nan.toml").write_text(NAN_SWEEP)
    proc = tendonvib("sweep", "nan.toml", "--out", "N", "--quiet", cwd=tmp_path)
    assert "Traceback" not in proc.stderr, proc.stderr  # and no warning line: the one line below is all
    with xr.open_dataset(tmp_path / "N" / "results.nc", engine="h5netcdf") as ds:
        errors, values = list(ds["error"].values), ds["analog_pct"].values
    assert errors[0] == "" and np.isfinite(values[0])
    assert errors[1].startswith("MetricError: metric analog_pct is NaN: ") and "RuntimeWarning" in errors[1]
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("tendonvib: 1 of 2 points failed; see ") and "results.nc's error variable" in lines[0]


def test_ctrl_c_through_the_cli_is_one_line_counting_the_points_kept(tmp_path):
    """Ctrl-C reaching the whole process group (as a terminal's does, workers included) gives
    exit 130 and one line counting the points kept, no worker or nanny traceback; a second run
    interrupted before it completes a point counts the points the first one kept."""
    spec = dict(MASS, parameters=[MASS["parameters"][0] | {"values": [0.04, 0.06, 0.08, 0.1, 0.12, 0.14]}])
    lines = [f"{k} = {v!r}".replace("'", '"') for k, v in spec.items() if k not in ("frf", "parameters")]
    lines += ['frf = { input = "command_V", output = "cone_mm" }', "[[parameters]]"]
    lines += [f"{k} = {v!r}".replace("'", '"') for k, v in spec["parameters"][0].items()]
    (tmp_path / "six.toml").write_text("\n".join(lines) + "\n")
    args = [str(EXE), "sweep", "six.toml", "--out", "S", "--quiet"]

    def interrupted(wait_for_a_point: bool) -> str:
        proc = subprocess.Popen(args, cwd=tmp_path, stderr=subprocess.PIPE, text=True, start_new_session=True)
        deadline = time.monotonic() + 120
        while wait_for_a_point and not any((tmp_path / "S" / "points").glob("*.json")):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.01)
        if not wait_for_a_point:
            time.sleep(1.5)  # inside the command (started in 0.3 s), before three rounds of points complete
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 130, err
        assert len(err.strip().splitlines()) == 1 and err.startswith("tendonvib: interrupted; "), err
        return err

    err = interrupted(True)
    points = sorted((tmp_path / "S" / "points").glob("*.json"))
    assert 1 <= len(points) < 6 and f"; {len(points)} of 6 points are kept in " in err, err
    for extra in points[1:]:  # five points left to do: the second run cannot finish them in 1.5 s
        extra.unlink()
    err = interrupted(False)
    assert re.search(r"; 1 (of 6 points|point files) (is|are) kept in ", err), err
