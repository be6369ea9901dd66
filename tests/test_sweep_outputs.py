"""Sweeps lose nothing: an existing results file is replaced only with --force and only by a
complete one, a second sweep into a folder in use is refused at once, a point file is reused
only for the point it holds, a sweep whose results could not be stored is refused before any
work, and nothing is left in the temp folder or the sweep's folder.

Every case runs the installed console script in a subprocess with ``TENDONVIB_QUICK=1`` and a
temp folder of its own, without the test session's redirection of Dask's scratch space (so a
``dask-scratch-space`` left behind would be seen), and checks the files on disk after it. The
sweeps run the ready multisine-encoder system on copies of its FMU files, so that their points'
keys stay the same during the module even if the FMUs are rebuilt meanwhile."""

import json
import os
import re
import shutil
import signal
import subprocess
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from test_sweeps import EXE, one_error_line

from tendonvib.cosim.system import load_config
from tendonvib.errors import ConfigError, OutputError
from tendonvib.files import output_lock
from tendonvib.sweeps import runner, sweep
from tendonvib.sweeps.spec import point_hash

#: A sweep of 1-s points with an Eq. (1) metric only (no fit): about 0.2 s of work per point.
SWEEP = (
    'base = "BASE"\nduration_s = 1.0\ndiscard_s = 0.5\nmetrics = ["analog_pct"]\n'
    '[percent_error]\nanalog_pct = { estimate = "analog_mm", reference = "encoder_mm" }\n'
    '[[parameters]]\nname = "d_slide"\npath = "components.slide.parameters.d_slide"\nvalues = VALUES\n'
)
SCRATCH = "tendonvib-dask-"  # the prefix of the LocalCluster's scratch folder while it runs


@pytest.fixture(scope="module")
def base(tmp_path_factory, fmus) -> str:
    """The ready multisine-encoder system as a TOML file whose components run copies of the
    FMU files beside it (``fmu_file``); returns its path."""
    folder = tmp_path_factory.mktemp("system")

    def copy(match: re.Match) -> str:
        path = Path(shutil.copy(fmus[match[1]], folder / f"{match[1]}.fmu"))
        return f'fmu_file = "{path}"'

    ready = (resources.files("tendonvib.cosim") / "configs" / "multisine-encoder.toml").read_text()
    (folder / "system.toml").write_text(re.sub(r'fmu = "([\w.]+)"', copy, ready))
    assert "fmu_file" in load_config(str(folder / "system.toml"))["components"]["speaker"]
    return str(folder / "system.toml")


def sweep_file(folder: Path, name: str, values: list[float], base: str) -> str:
    """Write a sweep of ``values`` of the slide's damping d_slide (N s/m) on the system ``base``
    as ``folder/name``."""
    (folder / name).write_text(SWEEP.replace("BASE", base).replace("VALUES", str(values)))
    return name


def start(work: Path, *args) -> subprocess.Popen:
    """Start ``tendonvib sweep ARGS --quiet --workers 1`` in ``work``, in a session of its own,
    with the temp folder ``work/../tmp`` (made if need be) and no Dask settings."""
    tmp = work.parent / "tmp"
    tmp.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}
    env |= {"TMPDIR": str(tmp), "TENDONVIB_QUICK": "1"}
    command = [str(EXE), "sweep", *args, "--quiet", "--workers", "1"]
    return subprocess.Popen(
        command, cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def finish(proc: subprocess.Popen, work: Path) -> subprocess.CompletedProcess:
    """Wait for ``proc``; then the temp folder must be empty."""
    out, err = proc.communicate(timeout=120)
    assert os.listdir(work.parent / "tmp") == [], err
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def tendonvib_sweep(work: Path, *args) -> subprocess.CompletedProcess:
    """Run ``tendonvib sweep ARGS`` (see :func:`start`) to its end."""
    return finish(start(work, *args), work)


def files(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder``, hidden ones too: relative path -> bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def listing(folder: Path) -> list[str]:
    """Everything below ``folder`` (files and folders, hidden ones too), as relative paths."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def assert_only_results(work: Path, out: str, n_points: int) -> None:
    """``work/out`` holds results.nc and ``n_points`` point files, nothing else (no scratch
    space, lock, or temporary file), and nothing is left beside it."""
    inside = listing(work / out)
    points = [p for p in inside if p.startswith("points/")]
    assert sorted(set(inside) - set(points)) == ["points", "results.nc"], inside
    assert len(points) == n_points and all(p.endswith(".json") and "/." not in p for p in points), inside
    assert not [p for p in os.listdir(work) if p.startswith(".")], os.listdir(work)


def results(path: Path) -> xr.Dataset:
    """A sweep's results file, read into memory."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


@pytest.fixture(scope="module")
def finished(tmp_path_factory, base) -> Path:
    """A folder ``work`` with the sweep two.toml (d_slide 4 and 5 N s/m) finished into OUT."""
    work = tmp_path_factory.mktemp("finished") / "work"
    work.mkdir()
    proc = tendonvib_sweep(work, sweep_file(work, "two.toml", [4.0, 5.0], base), "--out", "OUT")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert_only_results(work, "OUT", 2)
    return work


def copied(finished: Path, tmp_path: Path) -> Path:
    """A copy of the finished sweep's folder ``work`` as ``tmp_path/work``."""
    return Path(shutil.copytree(finished, tmp_path / "work"))


REFUSALS = {
    "this sweep": ("two.toml", "OUT", ["OUT/results.nc exists: this sweep has finished there", "--force"]),
    "another sweep": ("other.toml", "OUT", ["OUT/results.nc exists and holds the results of another sweep", "--force"]),
    "not a sweep's": ("two.toml", "NOTES", ["NOTES/results.nc exists and is not a sweep's results", "--force"]),
}


@pytest.mark.parametrize("case", REFUSALS)
def test_an_existing_results_file_is_refused_without_force(finished, base, tmp_path, case):
    """The same sweep finished, another sweep's results, a file that is not a sweep's: one
    line naming the file and --force; every file as it was, byte for byte."""
    work = copied(finished, tmp_path)
    sweep_file(work, "other.toml", [6.0], base)
    (work / "NOTES").mkdir()
    (work / "NOTES" / "results.nc").write_text("a user's notes")
    before = files(work)
    spec, out, fragments = REFUSALS[case]
    one_error_line(tendonvib_sweep(work, spec, "--out", out), *fragments)
    assert files(work) == before
    assert not [p for p in os.listdir(work) if p.startswith(".")]


def test_force_replaces_the_results_and_reuses_the_points_done(finished, tmp_path):
    """--force on the finished sweep writes results.nc again (a new file, the same values)
    from the point files, which stay as they were (nothing runs)."""
    work = copied(finished, tmp_path)
    before = files(work)
    old = work / "OUT" / "results.nc"
    inode = old.stat().st_ino
    proc = tendonvib_sweep(work, "two.toml", "--out", "OUT", "--force")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert old.stat().st_ino != inode  # renamed into place
    after = files(work)
    assert {k: v for k, v in after.items() if "points" in k} == {k: v for k, v in before.items() if "points" in k}
    (tmp_path / "old.nc").write_bytes(before["OUT/results.nc"])
    xr.testing.assert_identical(results(old), results(tmp_path / "old.nc"))
    assert_only_results(work, "OUT", 2)


def wait_for(condition, proc: subprocess.Popen, seconds: float = 60.0) -> None:
    """Poll ``condition`` every 10 ms until it holds (``proc`` must not end meanwhile)."""
    deadline = time.monotonic() + seconds
    while not condition():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.01)


def test_no_scratch_is_left_by_a_finished_failed_or_interrupted_sweep(finished, base, tmp_path):
    """Finished (the fixture), with a failed point (exit 1), and interrupted by Ctrl-C while its
    LocalCluster starts (exit 130): the temp folder is empty after each (no dask-scratch-space),
    the sweep's folder holds its results and points only, and the interrupted --force run left
    the old results.nc byte for byte."""
    assert_only_results(finished, "OUT", 2)
    work = tmp_path / "work"
    work.mkdir()
    proc = tendonvib_sweep(work, sweep_file(work, "bad.toml", [4.0, -50.0, 5.0], base), "--out", "OUT")
    assert proc.returncode == 1 and proc.stderr.startswith("tendonvib: 1 of 3 points failed"), proc.stderr
    assert_only_results(work, "OUT", 3)
    before = files(work)
    proc = start(work, "bad.toml", "--out", "OUT", "--force")  # the failed point is run again
    wait_for(lambda: any(p.startswith(SCRATCH) for p in os.listdir(tmp_path / "tmp")), proc)
    os.killpg(proc.pid, signal.SIGINT)
    done = finish(proc, work)
    assert done.returncode == 130, done.stderr
    assert done.stderr.startswith("tendonvib: interrupted; 2 of 3 points are kept in OUT/points (1 failed")
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert files(work) == before
    assert_only_results(work, "OUT", 3)


def test_a_second_sweep_into_a_folder_in_use_is_refused_at_once(base, tmp_path):
    """While a sweep holds OUT (stopped with SIGSTOP as its LocalCluster starts, after it took
    the lock), two more into OUT, with and without --force, end with one line saying so, the
    first still stopped; the first then finishes, and OUT holds its results and points only."""
    work = tmp_path / "work"
    work.mkdir()
    sweep_file(work, "other.toml", [7.0], base)
    first = start(work, sweep_file(work, "two.toml", [4.0, 5.0], base), "--out", "OUT")
    try:
        wait_for(lambda: any(p.startswith(SCRATCH) for p in os.listdir(tmp_path / "tmp")), first)
        os.kill(first.pid, signal.SIGSTOP)
        assert (work / ".OUT.lock").exists()
        seconds = [start(work, "other.toml", "--out", "OUT", *extra) for extra in ([], ["--force"])]
        for proc in seconds:
            out, err = proc.communicate(timeout=120)
            one_error_line(
                subprocess.CompletedProcess(proc.args, proc.returncode, out, err), "/OUT is being written by another "
            )
        assert first.poll() is None  # refused at once, not after waiting for the first
    finally:
        os.kill(first.pid, signal.SIGCONT)
    proc = finish(first, work)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert_only_results(work, "OUT", 2)
    assert list(results(work / "OUT" / "results.nc")["d_slide"].values) == [4.0, 5.0]


def test_a_point_file_under_another_points_name_is_computed_again(finished, tmp_path):
    """A point's file copied over the other's: the sweep (continued after results.nc is
    removed) says so in one warning, computes that point again and reports each point's own
    result; the copied file is replaced by one holding its point, the other is untouched."""
    work = copied(finished, tmp_path)
    reference = results(work / "OUT" / "results.nc")
    (work / "OUT" / "results.nc").unlink()
    first, second = (work / "OUT" / "points" / f"{key}.json" for key in point_keys(work / "OUT" / "points"))
    kept = first.read_bytes()
    shutil.copyfile(first, second)
    proc = tendonvib_sweep(work, "two.toml", "--out", "OUT")
    assert proc.returncode == 0, proc.stderr
    one_line = proc.stderr.strip().splitlines()
    assert len(one_line) == 1 and one_line[0].startswith(f"tendonvib: warning: point file OUT/points/{second.name} "), (
        one_line
    )
    assert "holds another point (config.components.slide.parameters.d_slide is " in one_line[0], one_line
    assert "its point is computed again" in one_line[0]
    again = results(work / "OUT" / "results.nc")
    np.testing.assert_array_equal(again["analog_pct"].values, reference["analog_pct"].values)
    assert again["analog_pct"].values[0] != again["analog_pct"].values[1]
    assert first.read_bytes() == kept
    assert point_keys(work / "OUT" / "points") == sorted(p.stem for p in (first, second))
    assert_only_results(work, "OUT", 2)


def point_keys(folder: Path) -> list[str]:
    """The keys of the point files in ``folder``, each checked against the point it holds."""
    keys = []
    for path in sorted(folder.glob("*.json")):
        assert point_hash(json.loads(path.read_text(encoding="utf-8"))["content"]) == path.stem
        keys.append(path.stem)
    return keys


PARAMETER = '[[parameters]]\nname = "{name}"\npath = "components.slide.parameters.{path}"\nvalues = {values}\n'
BAD_SPECS = {
    "two names alike": (
        PARAMETER.format(name="x", path="d_slide", values=[4.0])
        + PARAMETER.format(name="x", path="m_slide", values=[0.1]),
        ["parameters 0 and 1 are both named 'x'", "give each parameter its own name"],
    ),
    "two paths alike": (
        PARAMETER.format(name="a", path="d_slide", values=[4.0])
        + PARAMETER.format(name="b", path="d_slide", values=[5.0]),
        ["parameters 0 and 1 both set components.slide.parameters.d_slide"],
    ),
    "named as a metric": (
        PARAMETER.format(name="analog_pct", path="d_slide", values=[4.0]),
        ["parameter 0 is named 'analog_pct', as a metric is"],
    ),
    "named error": (
        PARAMETER.format(name="error", path="d_slide", values=[4.0]),
        ["parameter 0 is named 'error', as the results' error variable is"],
    ),
    "a slash": (PARAMETER.format(name="d/slide", path="d_slide", values=[4.0]), ["'d/slide' holds a '/'"]),
    "mixed values": (
        PARAMETER.format(name="d", path="d_slide", values='[4.0, "high"]'),
        ["parameter 'd': the values mix kinds (number 4.0, string 'high')"],
    ),
    "a table value": (
        PARAMETER.format(name="d", path="d_slide", values="[{ a = 1 }]"),
        ["parameter 'd': {'a': 1} is a dict; a swept value is a number, a string or a boolean"],
    ),
    "an Eq. (1) metric named zeta": (
        'zeta = { estimate = "analog_mm", reference = "encoder_mm" }\n'
        + PARAMETER.format(name="d", path="d_slide", values=[4.0]),
        ["percent_error.zeta: 'zeta' is the name of an Eq. (3) fit metric"],
    ),
    "a name HDF5 refuses": (
        PARAMETER.format(name=".", path="d_slide", values=[4.0, 5.0]),
        ["its results cannot be written to NetCDF"],
    ),
}


@pytest.mark.parametrize("case", BAD_SPECS)
def test_a_sweep_whose_results_could_not_be_stored_is_refused_before_any_work(base, tmp_path, case):
    """Names the results file cannot hold apart, values a coordinate cannot hold: one line
    naming the setting and the reason, at once, and nothing written (no folder, no lock)."""
    body, fragments = BAD_SPECS[case]
    head, table = SWEEP.replace("BASE", base).split("[[parameters]]")[0].split("[percent_error]\n")
    work = tmp_path / "work"
    work.mkdir()
    (work / "bad.toml").write_text(f"{head}[percent_error]\n{table}{body}")
    t0 = time.perf_counter()
    one_error_line(tendonvib_sweep(work, "bad.toml", "--out", "OUT"), *fragments)
    assert time.perf_counter() - t0 < 30
    assert listing(work) == ["bad.toml"]


def test_the_python_api_refuses_a_folder_another_sweep_holds(base, tmp_path, monkeypatch):
    """sweep() into a folder whose lock another holder has: OutputError at once (before the
    FMUs are even looked at), and nothing written; a duplicate name is refused before that."""

    def no_work(configs):
        raise AssertionError("the sweep got as far as its FMUs")

    monkeypatch.setattr(runner, "fingerprints", no_work)
    spec = SWEEP.replace("BASE", base).replace("VALUES", "[4.0]")
    (tmp_path / "one.toml").write_text(spec)
    with output_lock((tmp_path / "OUT").resolve()):  # the sweep locks its folder by its real path
        with pytest.raises(OutputError, match=r"/OUT is being written by another "):
            sweep(tmp_path / "one.toml", tmp_path / "OUT", progress=False)
    (tmp_path / "two.toml").write_text(spec + PARAMETER.format(name="d_slide", path="m_slide", values=[0.1]))
    with pytest.raises(ConfigError, match="parameters 0 and 1 are both named 'd_slide'"):
        sweep(tmp_path / "two.toml", tmp_path / "OUT", progress=False)
    assert listing(tmp_path) == ["one.toml", "two.toml"]
