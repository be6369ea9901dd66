"""The ``tendonvib`` command as a user runs it: the installed console script in a subprocess
(as FMPy's ``test_command_line.py`` does), every subcommand and option, and the mistakes a new
user makes. Each bad input must give exit code 2 and one line ``tendonvib: error: ...`` that
names the problem, with no traceback, and must leave the folder as it was."""

import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

EXE = Path(sys.executable).with_name("tendonvib")
SMALL = """
name = "small"
description = "speaker alone, a multisine"
duration_s = 0.2
connections = ["source.out -> dac.command", "dac.command -> speaker.u"]
[components.speaker]
fmu = "Vibrator.Speaker"
[components.source]
block = "multisine"
[record]
command_V = { from = "dac.command" }
cone_mm = { from = "speaker.x_cone", scale = 1000.0, unit = "mm" }
"""


def tendonvib(*args, cwd, env=None, timeout=300, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(EXE), *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=None if env is None else os.environ | env,
        **kwargs,
    )


def listing(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in sorted(folder.rglob("*"))}


def refused(proc, *fragments):
    """Exit 2, one line on stderr, no traceback, naming what is wrong."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("tendonvib: error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def channels(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path) as f:
        assert f.attrs["complete"]
        return {name: ds[()] for name, ds in f["channels"].items()}


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.fixture(scope="module")
def compiled_run(tmp_path_factory):
    """``run SMALL --engine compiled --out compiled.h5 --quiet`` (the default engine) in a folder of
    its own, made once: the reference of both engines' comparison and the unclipped run that warns
    of nothing. Returns (the folder, the finished process)."""
    folder = tmp_path_factory.mktemp("compiled")
    (folder / "small.toml").write_text(SMALL)
    proc = tendonvib(
        "run", folder / "small.toml", "--engine", "compiled", "--out", "compiled.h5", "--quiet", cwd=folder
    )
    return folder, proc


def test_help_version_and_every_subcommand_help(tmp_path):
    proc = tendonvib("--help", cwd=tmp_path)
    assert proc.returncode == 0
    for command in ("build-fmus", "summary", "run", "identify", "bench", "reproduce", "sweep"):
        assert command in proc.stdout
        sub = tendonvib(command, "--help", cwd=tmp_path)
        assert sub.returncode == 0 and "--debug" in sub.stdout, command
    assert tendonvib("--version", cwd=tmp_path).stdout.startswith("tendonvib ")
    module = subprocess.run([sys.executable, "-m", "tendonvib", "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert module.returncode == 0 and "identify" in module.stdout


def test_help_and_list_load_only_what_they_use():
    """``--help`` and ``run --list`` import no numerical stack (they answer at once)."""
    code = (
        "import sys, contextlib, io\n"
        "from tendonvib.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main(['run', '--list'])\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'numpy', 'scipy', 'casadi', 'fmpy', 'h5py', 'dask'}))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_run_list_names_every_ready_system(tmp_path):
    proc = tendonvib("run", "--list", cwd=tmp_path)
    assert proc.returncode == 0
    for name in ("multisine-encoder", "multisine-detached", "sweep-encoder", "feedforward"):
        assert name in proc.stdout


def test_run_both_engines_give_identical_files(tmp_path, small, compiled_run):
    folder, compiled = compiled_run
    fmpy = tendonvib("run", small, "--engine", "fmpy", "--out", "fmpy.h5", "--quiet", cwd=tmp_path)
    for engine, proc in (("compiled", compiled), ("fmpy", fmpy)):
        assert proc.returncode == 0, proc.stderr
        assert f"{engine}.h5: 0.2 s at 20000 Hz, 3 channels" in proc.stdout
    a, b = channels(folder / "compiled.h5"), channels(tmp_path / "fmpy.h5")
    assert set(a) == {"time_s", "command_V", "cone_mm"}
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_run_default_name_is_the_system_name_in_the_working_folder(tmp_path):
    (tmp_path / "s.toml").write_text(SMALL.replace('name = "small"', 'name = "small-2.b"'))
    proc = tendonvib("run", "s.toml", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "small-2.b.h5"]


def test_run_refuses_to_replace_a_result_unless_forced(tmp_path, small):
    (tmp_path / "r.h5").write_text("not HDF5, but the user's file")
    before = listing(tmp_path)
    refused(tendonvib("run", small, "--out", "r.h5", cwd=tmp_path), "r.h5 exists", "--force")
    assert listing(tmp_path) == before
    proc = tendonvib("run", small, "--out", "r.h5", "--force", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0 and set(channels(tmp_path / "r.h5")) == {"time_s", "command_V", "cone_mm"}


def test_resume_without_a_partial_and_a_partial_without_resume(tmp_path, small):
    refused(tendonvib("run", small, "--out", "r.h5", "--resume", cwd=tmp_path), "nothing to resume")
    assert list(tmp_path.iterdir()) == [small]
    (tmp_path / "r.h5.partial").write_bytes(b"left over")
    refused(tendonvib("run", small, "--out", "r.h5", cwd=tmp_path), "r.h5.partial exists", "--resume", "--force")
    refused(tendonvib("run", small, "--out", "r.h5", "--resume", cwd=tmp_path), "cannot be opened", "--force")
    assert (tmp_path / "r.h5.partial").read_bytes() == b"left over"  # nothing lost
    assert tendonvib("run", small, "--out", "r.h5", "--force", "--quiet", cwd=tmp_path).returncode == 0
    assert not (tmp_path / "r.h5.partial").exists()


def _start(args, cwd):
    return subprocess.Popen(
        [str(EXE), *map(str, args)], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for(path: Path, size: int, proc, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not (path.exists() and path.stat().st_size >= size):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"{path} did not grow"
        time.sleep(0.01)


@contextlib.contextmanager
def _paused(proc):
    """``proc`` stopped (SIGSTOP) for the block: mid-run, its lock held and its partial file open,
    for as long as the block needs, however slowly the block's own commands start; continued
    (SIGCONT) after it, with any signal sent in the block delivered then."""
    proc.send_signal(signal.SIGSTOP)
    try:
        yield
    finally:
        proc.send_signal(signal.SIGCONT)


# 30 s simulated: a partial file reaches 3 MB after about 3 s simulated (past 2 checkpoints), and
# the run is paused there while the other commands try, so that only the few milliseconds of the
# poll in _wait_for must fit in the 27 s left (0.7 s of CPU at the run's 37x real time here).
LONG = ["multisine-encoder", "--duration", "30", "--checkpoint", "1", "--quiet"]


@pytest.mark.slow
def test_sigint_then_resume_is_bit_identical_and_a_second_writer_harms_nothing(tmp_path):
    """Ctrl-C keeps the partial file and says so (exit 130); --resume finishes it and gives, bit
    for bit, the file of an uninterrupted run. A second run on the same --out while the first
    writes (paused mid-run for it) fails cleanly and leaves the first run's file intact."""
    whole = tendonvib("run", *LONG, "--out", "whole.h5", cwd=tmp_path)
    assert whole.returncode == 0, whole.stderr
    first = _start(["run", *LONG, "--out", "r.h5"], tmp_path)
    _wait_for(tmp_path / "r.h5.partial", 3 << 20, first)  # about 3 s simulated, past 2 checkpoints
    with _paused(first):
        second = tendonvib("run", *LONG, "--out", "r.h5", cwd=tmp_path)
        refused(second, "r.h5 is being written by another run")
        first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    assert "--resume" in err and "keeps the run up to t =" in err and "Traceback" not in err
    assert (tmp_path / "r.h5.partial").exists() and not (tmp_path / "r.h5").exists()
    resumed = tendonvib("run", *LONG, "--out", "r.h5", "--resume", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    a, b = channels(tmp_path / "whole.h5"), channels(tmp_path / "r.h5")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5", "whole.h5"]


def test_force_does_not_discard_a_run_being_written_and_resume_names_what_differs(tmp_path):
    """While a run writes its partial file, a second run with --force is refused (the file is
    locked) and the first finishes untouched; a resume with another duration names the setting
    and both values."""
    first = _start(["run", *LONG, "--out", "r.h5"], tmp_path)
    _wait_for(tmp_path / "r.h5.partial", 1 << 20, first)
    with _paused(first):
        refused(tendonvib("run", *LONG, "--out", "r.h5", "--force", cwd=tmp_path), "being written by another run")
        first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert first.returncode == 130, err
    changed = [a if a != "30" else "15" for a in LONG]
    refused(
        tendonvib("run", *changed, "--out", "r.h5", "--resume", cwd=tmp_path),
        "is a different run (duration_s is 30.0 there and 15.0 here)",
    )


def _file_size_limit(limit_bytes: int):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG, as on a full disk

    return limit


def test_a_full_disk_is_an_error_not_a_crash(tmp_path):
    proc = tendonvib(
        "run", "multisine-encoder", "--duration", "5", "--out", "r.h5", "--quiet", cwd=tmp_path,
        preexec_fn=_file_size_limit(1 << 20),
    )  # fmt: skip
    refused(proc, "cannot write", "r.h5.partial")
    assert list(tmp_path.iterdir()) == []


RUN_MISTAKES = [
    (["run"], "give a system"),
    (["run", "multisine-encdoer"], "did you mean 'multisine-encoder'"),
    (["run", "nothing.toml"], "system file nothing.toml does not exist"),
    (["run", "SYSTEM", "--set", 'components.speaker.parameters.Ka="big"'], "Ka must be a number"),
    (["run", "SYSTEM", "--set", "components.speaker.parameters.Ka=nan"], "Ka must be a finite number"),
    (["run", "SYSTEM", "--set", "components.speaker.parameters.Kaa=1"], "no parameter 'Kaa' (did you mean 'Ka'?)"),
    (["run", "SYSTEM", "--set", "components.speaker.parameters.m_cone=-1"], "m_cone"),
    (["run", "SYSTEM", "--set", "components.speaker.parameters.Ka=1e300"], "Ka must be at most 10 A/V"),
    (["run", "amplitude-control", "--set", "components.load.parameters.F_pre=100"], "F_pre must be at most 10 N"),
    (["run", "SYSTEM", "--set", 'components.speaker.parameters."solver.maxStep"=0'], "solver.maxStep"),
    (["run", "SYSTEM", "--set", 'components.speaker.parameters."solver.maxStep"=1e-300'], "solver.maxStep"),
    (["run", "SYSTEM", "--set", "components.speaker.fmu=3"], "components.speaker.fmu must be a string"),
    (["run", "SYSTEM", "--set", "seed=-1"], "seed must be at least 0"),
    (["run", "SYSTEM", "--set", "duration_s=inf"], "duration_s must be a finite number"),
    (["run", "SYSTEM", "--set", "daq=5"], "daq must be a table"),
    (["run", "SYSTEM", "--set", "daq.rate_hz=true"], "daq.rate_hz must be a number"),
    (["run", "SYSTEM", "--set", "daq.rate_hz=40000"], "above the physics rate"),
    (["run", "SYSTEM", "--set", "daq.adc_noise_V=nan"], "daq.adc_noise_V must be a finite number"),
    (["run", "SYSTEM", "--set", "daq.adc.bitz=3"], "unknown setting 'bitz' (did you mean 'bits'?)"),
    (["run", "SYSTEM", "--set", "physics.stepp=1"], "unknown setting 'stepp' (did you mean 'step_s'?)"),
    (["run", "SYSTEM", "--set", 'physics.coupling="implicit"'], "physics.coupling must be one of exact, explicit"),
    (["run", "SYSTEM", "--set", "record.cone_mm.scale=nan"], "record.cone_mm.scale must be a finite number"),
    (["run", "SYSTEM", "--set", "record.cone_mm.unt=1"], "unknown setting 'unt' (did you mean 'unit'?)"),
    (["run", "SYSTEM", "--set", "components.source.options.amplitude=nan"], "amplitude must be a finite number"),
    (["run", "SYSTEM", "--set", "components.source.options.amplitud=1"], "did you mean 'amplitude'?"),
    (["run", "SYSTEM", "--set", 'noise."speaker.F_ext"=inf'], "must be a finite number"),
    (["run", "SYSTEM", "--duration", "1e-5"], "shorter than one DAQ period"),
    (["run", "SYSTEM", "--checkpoint", "0"], "checkpoint_s must be positive"),
    (["run", "SYSTEM", "--out", "."], "is a folder"),
    (["run", "SYSTEM", "--out", "SYSTEM/inside-a-file.h5"], "small.toml is a file, not a folder"),
    (["run", "."], "system file . is a folder, not a TOML file"),
    (["run", "EMPTY"], "the system has no [components]"),
]


@pytest.mark.parametrize(("args", "message"), RUN_MISTAKES, ids=[" ".join(a) for a, _ in RUN_MISTAKES])
def test_run_mistakes_get_one_line_and_change_nothing(tmp_path, small, args, message):
    (tmp_path / "empty.toml").write_text("")
    args = [str(small) if a == "SYSTEM" else a.replace("SYSTEM", str(small)) for a in args]
    args = [str(tmp_path / "empty.toml") if a == "EMPTY" else a for a in args]
    before = listing(tmp_path)
    refused(tendonvib(*args, cwd=tmp_path), message)
    assert listing(tmp_path) == before


def test_a_clipped_command_is_a_warning_and_in_the_file(tmp_path, small, compiled_run):
    """A 500-V multisine: the 12-bit DAC clips it at +-10 V. The run completes (a saturated DAQ is
    a real experiment) but says so in one warning line, and the file counts the clipped samples;
    the unclipped run (the default engine's, :func:`compiled_run`) warns of nothing."""
    proc = tendonvib(
        "run", small, "--set", "components.source.options.amplitude=500", "--out", "clip.h5", "--quiet", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tendonvib: warning: dac.command was clipped"), proc.stderr
    with h5py.File(tmp_path / "clip.h5") as f:
        clipped = json.loads(f.attrs["clipped_samples"])
    assert 0.9 * 4000 < clipped["dac.command"] <= 4000  # 0.2 s at 20 kHz
    plain = compiled_run[1]
    assert plain.returncode == 0 and plain.stderr == "", plain.stderr


def test_bad_system_files(tmp_path):
    (tmp_path / "broken.toml").write_text("name = \n")
    refused(tendonvib("run", "broken.toml", cwd=tmp_path), "TOML error")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00garbage")
    refused(tendonvib("run", "binary.toml", cwd=tmp_path), "not a UTF-8 TOML text file")


def test_debug_shows_the_traceback(tmp_path):
    proc = tendonvib("run", "no-such-system", "--debug", cwd=tmp_path)
    assert proc.returncode != 0 and "Traceback" in proc.stderr and "ConfigError" in proc.stderr


def test_a_relative_fmu_file_is_found_beside_the_system_file(tmp_path):
    from tendonvib.fmus import build_fmu

    folder = tmp_path / "lab"
    folder.mkdir()
    (folder / "Speaker.fmu").write_bytes(build_fmu("Vibrator.Speaker").read_bytes())
    (folder / "rel.toml").write_text(SMALL.replace('fmu = "Vibrator.Speaker"', 'fmu_file = "Speaker.fmu"'))
    proc = tendonvib("run", "lab/rel.toml", "--out", "r.h5", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr


def test_build_fmus_copies_into_a_folder(tmp_path):
    """The FMUs are copied; a second copy leaves the same files as they are; another file of an
    FMU's name is replaced only with --force; a file where the folder should be is refused."""
    proc = tendonvib("build-fmus", "--out", "fmus", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert {"Speaker.fmu", "EncoderSlide.fmu", "AccelerometerConditioning.fmu"} <= {
        p.name for p in (tmp_path / "fmus").iterdir()
    }
    before = listing(tmp_path)
    assert tendonvib("build-fmus", "--out", "fmus", cwd=tmp_path).returncode == 0
    assert listing(tmp_path) == before
    speaker = tmp_path / "fmus" / "Speaker.fmu"
    speaker.write_bytes(b"a user's own file")
    refused(tendonvib("build-fmus", "--out", "fmus", cwd=tmp_path), "Speaker.fmu exists", "--force")
    assert speaker.read_bytes() == b"a user's own file"
    assert tendonvib("build-fmus", "--out", "fmus", "--force", cwd=tmp_path).returncode == 0
    assert speaker.read_bytes()[:2] == b"PK"
    (tmp_path / "afile").write_text("")
    refused(tendonvib("build-fmus", "--out", "afile", cwd=tmp_path), "afile is a file; give a folder")


def test_summary_prints_both_setups_beside_the_paper(tmp_path):
    proc = tendonvib("summary", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "with encoder (read head)" in proc.stdout and "without encoder (cone)" in proc.stdout
    assert "-0.6789" in proc.stdout and "80.09" in proc.stdout and "237.16" in proc.stdout


SWEEP_MISTAKES = [
    (["sweep"], "give a sweep"),
    (["sweep", "encoder-mas"], "did you mean 'encoder-mass'"),
    (["sweep", "encoder-mass", "--workers", "0"], "workers must be at least 1"),
    (["sweep", "encoder-mass", "--scheduler", "not-an-address"], "not a Dask scheduler address"),
    (["sweep", "NEG"], "range.num must be at least 1"),
    (["sweep", "CHANNEL"], "sweep channel 'cone_mmm' is not recorded"),
    (["sweep", "TYPO"], "unknown setting 'parametrs' (did you mean 'parameters'?)"),
    (["sweep", "."], "sweep file . is a folder, not a TOML file"),
    (["sweep", "encoder-mass", "--out", "AFILE"], "AFILE is a file; give a folder"),
    (["sweep", "encoder-mass", "--out", "AFILE/sub"], "AFILE is a file, not a folder"),
]


@pytest.mark.parametrize(("args", "message"), SWEEP_MISTAKES, ids=[" ".join(a) for a, _ in SWEEP_MISTAKES])
def test_sweep_mistakes(tmp_path, args, message):
    files = {
        "NEG": 'base = "multisine-encoder"\nmetrics = ["zeta"]\nfrf = { input = "command_V", output = "cone_mm" }\n'
        '[[parameters]]\npath = "daq.rate_hz"\nrange = { start = 1, stop = 2, num = -3 }\n',
        "CHANNEL": 'base = "multisine-encoder"\nmetrics = ["zeta"]\n'
        'frf = { input = "command_V", output = "cone_mmm" }\n'
        '[[parameters]]\npath = "components.slide.parameters.d_slide"\nvalues = [4.0]\n',
        "TYPO": 'base = "multisine-encoder"\nmetrics = ["zeta"]\nparametrs = []\n',
    }
    for key, text in files.items():
        (tmp_path / f"{key}.toml").write_text(text)
    (tmp_path / "AFILE").write_text("")
    args = [f"{a}.toml" if a in files else a for a in args]
    before = listing(tmp_path)
    refused(tendonvib(*args, cwd=tmp_path), message)
    assert listing(tmp_path) == before


def test_unreachable_scheduler_is_one_line(tmp_path):
    proc = tendonvib("sweep", "encoder-mass", "--scheduler", "tcp://127.0.0.1:9", "--timeout", "1", cwd=tmp_path)
    refused(proc, "cannot reach the Dask scheduler at tcp://127.0.0.1:9 within 1 s")


def test_reproduce_refuses_a_file_and_a_previous_report(tmp_path):
    (tmp_path / "out").write_text("a file")
    refused(tendonvib("reproduce", "--out", "out", cwd=tmp_path), "is a file")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "report.md").write_text("# an earlier report")
    refused(tendonvib("reproduce", "--out", "old", cwd=tmp_path), "holds a previous reproduction", "--force")
    assert (tmp_path / "old" / "report.md").read_text() == "# an earlier report"
