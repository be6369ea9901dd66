"""I/O-error injection into every ``tendonvib`` command that writes, as SQLite tests its I/O errors.

The commands run as console scripts under the LD_PRELOAD shim ``tests/faults.c``, compiled with
gcc into a pytest temp folder (harness: ``tests/fault_injection.py``). The shim sees the C library
calls of the whole process tree (HDF5 through h5py and h5netcdf, matplotlib, Dask's worker
processes) and counts only those that touch the test's target folder, in a counter shared by
every process of the tree (an mmap'ed file). The calls covered, by class:

- open: ``open``, ``open64``, ``openat``, ``openat64``, ``creat``, ``creat64`` and the fortified
  ``__open_2``, ``__open64_2``, ``__openat_2``, ``__openat64_2``, when the flags ask for writing
  (``O_WRONLY``, ``O_RDWR``, ``O_CREAT``, ``O_TRUNC``, ``O_TMPFILE``) and the real call would not
  fail first (ENOENT: no such file and no ``O_CREAT``, or no such folder; EEXIST: ``O_EXCL``);
- write: ``write``, ``pwrite``, ``pwrite64``, ``writev``, ``pwritev``, ``pwritev64``,
  ``pwritev2``, ``pwritev64v2``, ``sendfile``, ``sendfile64``, ``copy_file_range``;
- sync: ``fsync``, ``fdatasync``;
- truncate: ``ftruncate``, ``ftruncate64``, ``truncate``, ``truncate64``;
- rename: ``rename``, ``renameat``, ``renameat2`` (either name in the target folder);
- mkdir: ``mkdir``, ``mkdirat`` of a name that does not exist yet, in a folder that does.

Never counted nor failed: ``unlink``, ``rmdir``, ``close``, reads, ``link``, ``chmod``, stdio's
internal writes (``fwrite``, ``fflush``) and stores into mmap'ed memory. A failed call does
nothing and returns -1 with the errno.

The n-th call is failed in one of two ways (see the harness): in a fresh process tree
(``FAULT_N``, for ``sweep``'s calls made while its Dask cluster runs, and two cross-checks of
``run``), or in *fork mode*: one command forks at each chosen call a child that gets the failure
and runs to its end, while the parent waits, records what the child left, restores the folder
exactly (same inodes and bytes) and goes on as if the call had succeeded. The parent is thus a run
that never failed, and its result is compared with an independent run's. After every injected
failure the test checks:

- exit code 2 and one ``tendonvib: error:`` line on stderr (``tendonvib: warning:`` lines aside),
  no traceback; a command that completes although its call failed must have recovered (the
  standard library retries a failed ``sendfile`` with ``write``, ``shutil.move`` a failed rename
  with a copy): it left exactly what the parent left (for ``run``: the same channels);
- the target folder exactly as it was (the previous result byte-identical, no temporary, partial
  or lock file), except what the command documents it keeps: a ``run`` stopped by a write error
  after a checkpoint keeps ``<out>.partial``, which must hold a checkpoint (the last such file of
  a scenario is resumed, and must give the reference channels); a sweep keeps its
  completed ``points/*.json`` and ``runs/*.h5`` (checked to read back, run files complete);
- the working folder of the command stays empty;
- a rerun without the fault completes with the result of a run that never failed. Where the child
  left the folder as it was, that rerun is the fork-mode parent itself (same state, same command
  line); where it left anything else, the command is run again from a copy of what it left, for
  the first such child of each scenario (``--resume`` for a kept partial file).

Sampling, deterministic. "Spread": per class and per folder of the file (of the new name for a
rename; a temporary folder counts as one), the calls numbered 1, 2, 3, 5, 8, 13, ... (Fibonacci),
``spread:N`` those up to N. Failing calls of class open, rename and mkdir get ENOSPC, EACCES, EIO
in turn, writes ENOSPC, EIO in turn, sync and truncate EIO; each failure is transient (the later
calls succeed) unless it says "and every later call" (a full disk).

- ``build-fmus --out DIR``, into a new folder (spread:3) and with ``--force`` over seven other
  files of the FMUs' names (spread:5);
- ``identify FILE --json J --plot P --force`` over previous files: spread:3 (the figure's open,
  writes and rename, then the JSON file's);
- ``run --force`` over a previous result (a 4-s run): every open, sync, truncate, rename and mkdir, the
  spread of the writes, the last three writes, a full disk from the middle write on; and, in
  fresh processes, the first open (ENOSPC) and the last write (EIO);
- ``run --resume`` of a partial file made by SIGKILL (sent by the shim) just before the first
  chunk write after the first checkpoint: every open, sync, truncate, rename and mkdir, and the
  spread of the writes;
- ``sweep --save-runs`` (two points, one worker): spread:3 of the client's calls outside its
  cluster (fork mode, at most four threads); in fresh process trees, the first write of a
  worker's run file (EIO: that point fails, exit 1 with one line, and a rerun with ``--force``
  computes it) and the first rename of a point file (ENOSPC), each followed by a rerun in the
  folder it left;
- ``reproduce --out DIR --force`` over a previous report and a file of the user's: spread:5, the
  renames failing for good (``shutil.move`` would retry as a copy), the staging folder's mkdir
  with a full disk; none in the staged Dask sweep's folder (``sweep``'s calls).

``reproduce`` starts in the background with the first test and runs while the others do. The
module uses about 4 CPU-minutes, two thirds of them ``reproduce --quick`` and its children, most
of the rest the five sweeps' Dask clusters: about two and a half minutes of wall time on an
otherwise idle 2-CPU machine, more on a shared one.
"""

from __future__ import annotations

import errno
import json
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from fault_injection import (
    ALL_BUT_WRITES,
    Child,
    Finding,
    Outcome,
    Shim,
    build_shim,
    chunk_write_groups,
    describe_difference,
    error_line_problems,
    replay_line,
    report,
    short,
    snapshot,
    stderr_line,
)

pytestmark = pytest.mark.slow(cpu_s=230)  # reproduce --quick under the shim, in the background

SYSTEM = "multisine-encoder"
#: The shortest run with every kind of write a run makes (chunks, checkpoints, the final flush and
#: rename): 4 s, checkpoints every second (the shortest interval allowed), a file of 7.4 MB to back
#: up at each fork (11 MB for 8 s). Its writes (about 120) are a few less than an 8-s run's; the
#: spread of them is the same Fibonacci numbers.
RUN = ["run", SYSTEM, "--duration", "4", "--checkpoint", "1", "--quiet"]
IGNORED_ATTRS = re.compile(r"utc|wall|resum", re.IGNORECASE)  # timestamps, wall time, resume notes
EMPTY = {".": ("d", 0, "00000000")}  # snapshot of an empty folder
SWEEP_SPEC = """\
name = "faults"
base = "multisine-encoder"
duration_s = 2.0
metrics = ["analog_pct"]
discard_s = 1.0

[percent_error]
analog_pct = { estimate = "analog_mm", reference = "encoder_mm" }

[[parameters]]
name = "d_slide"
path = "components.slide.parameters.d_slide"
values = [4.0, 5.0]
"""


@pytest.fixture(scope="module")
def shim(tmp_path_factory) -> Shim:
    """The shim, compiled once for the module, and a folder for its runs' records."""
    folder = tmp_path_factory.mktemp("fault-shim")
    return Shim(build_shim(folder), folder / "runs")


@pytest.fixture(scope="module")
def reproduce_started(shim, tmp_path_factory):
    """``reproduce --force`` over a previous report, in fork mode, started by the first test that
    asks for it so that it runs while the others do, with a TMPDIR of its own (checked empty at the
    end). Yields (the running command, its target folder, the folder's snapshot before, TMPDIR,
    working folder), or the exception that stopped it before it started (``test_reproduce`` raises
    it, the other tests go on)."""
    try:
        from tendonvib.reproduction.run import outputs

        names = outputs()
    except Exception as exc:
        yield exc
        return
    area = tmp_path_factory.mktemp("reproduce")
    (area / "report").mkdir()
    for name in names:
        (area / "report" / name).write_text(f"previous {name}\n")
    (area / "report" / "notes.txt").write_text("a file of the user's, kept\n")
    tmp, cwd = tmp_path_factory.mktemp("reproduce-tmp"), tmp_path_factory.mktemp("reproduce-cwd")
    before = snapshot(area)
    running = shim.start(
        ["reproduce", "--out", area / "report", "--force"],
        area,
        cwd,
        fork_at="mkdir:1p@ENOSPC,spread:5",
        fork_persist="rename",
        fork_skip="sweep-encoder-mass",
        fork_timeout=20,
        keep=True,
        extra_env={"TMPDIR": str(tmp)},
    )
    yield running, area, before, tmp, cwd
    if running.proc.poll() is None:
        running.proc.kill()
        running.proc.wait()


@pytest.fixture(scope="module")
def reference_run(shim, tmp_path_factory) -> tuple[Outcome, Path]:
    """A run that never failed, every countable call logged: the reference result."""
    area, cwd = tmp_path_factory.mktemp("run-reference"), tmp_path_factory.mktemp("run-reference-cwd")
    out = shim.run([*RUN, "--out", area / "r.h5"], area, cwd, log=True)
    assert out.returncode == 0, out.stderr
    assert out.count("write") > 20 and out.count("rename") >= 1, out.per_class
    return out, area / "r.h5"


# -- checks --


def check_children(
    outcome: Outcome,
    command: str,
    expected: dict,
    findings: list,
    *,
    final: dict,
    allowed=lambda rel: False,
    extra=None,
    recovered=None,
) -> list[Child]:
    """Check every fork-mode child of ``outcome`` against the snapshot ``expected`` of the folder
    before the command; returns the children that left something else, for reruns.

    A child that completes (exit 0) although its call failed passes only if it recovered: it left
    what the parent left (``final``), or ``recovered(child)`` says so.
    """
    if not outcome.children:
        how = f"exit code {outcome.returncode}, {outcome.total} countable calls"
        findings.append(
            Finding(command, "no call was failed", [how], stderr_line(outcome.stderr, outcome.env["FAULT_DIR"]))
        )
        return []
    differing = []
    for child in outcome.children:
        completed = child.returncode == 0 and child.signal is None and not child.hung
        if completed and (child.left == final or (recovered is not None and recovered(child))):
            continue
        observed = error_line_problems(child.returncode, child.stderr, child.signal, child.hung)
        if child.hung:
            tail = (child.stdout.strip().splitlines() or ["nothing"])[-1]
            observed.append(f"its last output: {tail[:120]!r}")
        if completed:
            observed.append("it completed, but not with the result of a run that never failed")
        observed += describe_difference(expected, child.left, allowed)
        if extra is not None:
            observed += extra(child)
        if observed:
            replay = replay_line(outcome, child.cls, child.index, child.err, child.persist, child.n)
            findings.append(Finding(command, child.what, observed, stderr_line(child.stderr, child.target), replay))
        if child.left != expected:
            differing.append(child)
    return differing


def check_fresh(outcome: Outcome, command: str, what: str, expected: dict, area: Path, findings: list, allowed):
    """Check a command whose n-th call failed in a fresh process tree: how it ended and what it left
    in ``area``."""
    killed = outcome.returncode < 0
    observed = error_line_problems(outcome.returncode, outcome.stderr, -outcome.returncode if killed else None)
    if outcome.fired == 0:
        observed.append("the chosen call was never made")
    observed += describe_difference(expected, snapshot(area), allowed)
    if observed:
        line = stderr_line(outcome.stderr, area)
        err = getattr(errno, outcome.env["FAULT_ERRNO"])
        replay = replay_line(outcome, outcome.env["FAULT_CLASSES"], int(outcome.env["FAULT_N"]), err)
        findings.append(Finding(command, f"{what} (fresh process)", observed, line, replay))


def check_success(outcome: Outcome, command: str, findings: list) -> bool:
    """A command that must complete: exit code 0 and no traceback."""
    if outcome.returncode == 0 and "Traceback" not in outcome.stderr:
        return True
    line = stderr_line(outcome.stderr, outcome.env["FAULT_DIR"])
    findings.append(Finding(command, "no failure injected", [f"exit code {outcome.returncode}"], line))
    return False


def check_cwd(cwd: Path, command: str, findings: list) -> None:
    """The commands' working folder stays empty."""
    left = sorted(p.name for p in cwd.iterdir())
    if left:
        findings.append(Finding(command, "working folder", [f"left {', '.join(left)}"], ""))


def restore_tree(kept: Path | None, area: Path) -> None:
    """Make ``area`` hold what a child left (its kept copy, or nothing), and nothing else."""
    for entry in area.iterdir():
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()
    if kept is not None:
        shutil.copytree(kept, area, dirs_exist_ok=True, symlinks=True)


def rerun(shim: Shim, args: list, area: Path, cwd: Path, child: Child, command: str, differences) -> list[Finding]:
    """Run ``args`` without a fault from what ``child`` left; ``differences()`` says how the
    result differs from the reference afterwards."""
    restore_tree(child.kept, area)
    again = shim.run(args, area, cwd)
    notes = [f"exit code {again.returncode}"] if again.returncode else differences()
    return [Finding(command, f"rerun after {child.what}", [n], stderr_line(again.stderr, area)) for n in notes]


def run_differences(path: Path, reference: Path) -> list[str]:
    """How a result file differs from the reference: channels (names, order, units, every value)
    and root attributes other than timestamps and wall times."""
    notes = []
    try:
        with h5py.File(path, "r") as a, h5py.File(reference, "r") as b:
            ca, cb = a["channels"], b["channels"]
            if list(ca) != list(cb):
                notes.append(f"channels {list(ca)} instead of {list(cb)}")
            for name in set(ca) & set(cb):
                if ca[name].attrs.get("unit") != cb[name].attrs.get("unit"):
                    notes.append(f"unit of {name} differs")
                x, y = ca[name][()], cb[name][()]
                if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                    notes.append(f"channel {name} differs ({x.shape[0]} samples, the reference {y.shape[0]})")
            for key in sorted(set(a.attrs) | set(b.attrs)):
                if IGNORED_ATTRS.search(key):
                    continue
                va, vb = a.attrs.get(key), b.attrs.get(key)
                if not np.array_equal(np.asarray(va, dtype=object), np.asarray(vb, dtype=object)):
                    notes.append(f"attribute {key} is {va!r:.80} instead of {vb!r:.80}")
    except (OSError, KeyError) as exc:
        notes.append(f"{path.name} cannot be read as a run file: {str(exc)[:120]}")
    return notes


def not_resumable(path: Path) -> list[str]:
    """Why a kept partial file cannot be resumed (empty: it opens, is not marked complete, and holds
    a checkpoint)."""
    try:
        with h5py.File(path, "r") as f:
            if not any(key.startswith("checkpoint") for key in f):
                return [f"the kept {path.name} holds no checkpoint"]
            if bool(f.attrs.get("complete", False)):
                return [f"the kept {path.name} is marked complete"]
    except OSError as exc:
        return [f"the kept {path.name} cannot be opened: {str(exc)[:120]}"]
    return []


# -- build-fmus --out --


@pytest.mark.usefixtures("reproduce_started")  # runs in the background meanwhile
def test_build_fmus_out(shim, tmp_path):
    """``build-fmus --out DIR`` into a new folder, and with ``--force`` over other files."""
    cwd, ref_area = tmp_path / "cwd", tmp_path / "ref"
    cwd.mkdir()
    ref_area.mkdir()
    ref = shim.run(["build-fmus", "--out", ref_area / "fmus"], ref_area, cwd)
    assert ref.returncode == 0, ref.stderr
    reference = snapshot(ref_area)
    findings = []
    for scenario, spread in (("new folder", "spread:3"), ("--force over other files", "spread:5")):
        area = tmp_path / ("new" if scenario == "new folder" else "force")
        area.mkdir()
        args = ["build-fmus", "--out", area / "fmus"]
        if scenario != "new folder":
            args.append("--force")
            (area / "fmus").mkdir()
            for path in (ref_area / "fmus").iterdir():
                (area / "fmus" / path.name).write_bytes(b"an older FMU of that name\n")
        before = snapshot(area)
        out = shim.run(args, area, cwd, fork_at=spread, keep=True)
        command = f"build-fmus --out DIR ({scenario})"
        differing = check_children(out, command, before, findings, final=reference)
        if check_success(out, command, findings) and snapshot(area) != reference:
            findings.append(Finding(command, "no failure injected", describe_difference(reference, snapshot(area)), ""))
        for child in differing[:1]:
            findings += rerun(
                shim, args, area, cwd, child, command, lambda a=area: describe_difference(reference, snapshot(a))
            )
    check_cwd(cwd, "build-fmus --out DIR", findings)
    assert not findings, report(findings, "build-fmus --out")


# -- identify --json --plot --


@pytest.mark.usefixtures("reproduce_started")  # runs in the background meanwhile
def test_identify_json_plot(shim, tmp_path, reference_run):
    """``identify FILE --json J --plot P --force`` over previous files."""
    _, recording = reference_run
    area, cwd = tmp_path / "area", tmp_path / "cwd"
    area.mkdir()
    cwd.mkdir()
    (area / "id.json").write_text('{"previous": true}\n')
    (area / "id.png").write_bytes(b"previous figure\n")
    args = ["identify", recording, "--input", "command_V", "--output", "encoder_mm"]
    args += ["--json", area / "id.json", "--plot", area / "id.png", "--force"]
    before = snapshot(area)
    out = shim.run(args, area, cwd, fork_at="spread:3", keep=True)
    command = "identify --json --plot --force (previous files present)"
    findings = []
    reference = snapshot(area)
    differing = check_children(out, command, before, findings, final=reference)
    if check_success(out, command, findings):
        assert (area / "id.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        result = json.loads((area / "id.json").read_text())
        assert abs(result["K"] + 0.6789) < 0.01, result["K"]  # Table II's encoder row
        for child in differing[:1]:
            findings += rerun(
                shim, args, area, cwd, child, command, lambda: describe_difference(reference, snapshot(area))
            )
    check_cwd(cwd, command, findings)
    assert not findings, report(findings, "identify")


# -- run --


def _completed_run(reference: Path):
    """Whether a child that completed left just the reference result."""

    def recovered(child: Child) -> bool:
        return set(child.left) == {".", "r.h5"} and not run_differences(child.kept / "r.h5", reference)

    return recovered


@pytest.mark.usefixtures("reproduce_started")  # runs in the background meanwhile
def test_run_force(shim, tmp_path, reference_run):
    """``run --force`` over a previous result; and two calls failed in fresh processes."""
    ref, reference = reference_run
    writes = ref.count("write")
    area, cwd = tmp_path / "area", tmp_path / "cwd"
    area.mkdir()
    cwd.mkdir()
    shutil.copy(reference, area / "r.h5")
    args = [*RUN, "--out", area / "r.h5", "--force"]
    before = snapshot(area)
    last = [f"write:{writes - i}@{('EIO', 'ENOSPC')[i % 2]}" for i in range(3)]
    choices = [ALL_BUT_WRITES, *last, f"write:{writes // 2}p@ENOSPC"]
    out = shim.run(args, area, cwd, fork_at=",".join(choices), keep=True)
    command = "run --force (previous result present)"
    findings = []

    def kept_partial(child):
        return not_resumable(child.kept / "r.h5.partial") if "r.h5.partial" in child.left else []

    differing = check_children(
        out,
        command,
        before,
        findings,
        final={},
        allowed=lambda rel: rel == "r.h5.partial",
        extra=kept_partial,
        recovered=_completed_run(reference),
    )
    if check_success(out, command, findings):
        findings += [
            Finding(command, "no failure injected", [n], "") for n in run_differences(area / "r.h5", reference)
        ]
    resumable = [c for c in differing if "r.h5.partial" in c.left and not kept_partial(c)]
    for child in resumable[-1:]:  # the kept partial file resumes
        findings += rerun(
            shim, [*args, "--resume"], area, cwd, child, command, lambda: run_differences(area / "r.h5", reference)
        )
    for child in [c for c in differing if "r.h5.partial" not in c.left][:1]:
        findings += rerun(shim, args, area, cwd, child, command, lambda: run_differences(area / "r.h5", reference))
    for cls, n, err in (("open", 1, "ENOSPC"), ("write", writes, "EIO")):  # fresh processes, as a check of fork mode
        restore_tree(None, area)
        shutil.copy(reference, area / "r.h5")
        fresh = shim.run(args, area, cwd, classes=cls, n=n, errno_name=err)
        check_fresh(fresh, command, f"{cls} #{n} ({err})", before, area, findings, lambda rel: rel == "r.h5.partial")
    check_cwd(cwd, command, findings)
    assert not findings, report(findings, "run --force")


def _kill_point(ref: Outcome) -> int:
    """The call before which a run is SIGKILLed to leave a resumable partial file: the first chunk
    write (64 KiB or more) of the second group of them, which follows the first checkpoint."""
    groups = chunk_write_groups(ref.calls)
    assert len(groups) >= 2, "the reference run wrote fewer than two groups of chunks"
    return groups[1]


@pytest.mark.usefixtures("reproduce_started")  # runs in the background meanwhile
def test_run_resume(shim, tmp_path, reference_run):
    """``run --resume`` of a run SIGKILLed after its first checkpoint."""
    ref, reference = reference_run
    area, cwd = tmp_path / "area", tmp_path / "cwd"
    area.mkdir()
    cwd.mkdir()
    args = [*RUN, "--out", area / "r.h5", "--resume"]
    killed = shim.run(args[:-1], area, cwd, signal_at=(_kill_point(ref), 9))
    assert killed.returncode == -9, killed.stderr
    for lock in area.glob(".*.lock"):  # what SIGKILL leaves beside a result (its flock is gone)
        lock.unlink()
    assert sorted(p.name for p in area.iterdir()) == ["r.h5.partial"], list(area.iterdir())
    assert not not_resumable(area / "r.h5.partial"), not_resumable(area / "r.h5.partial")
    before = snapshot(area)
    out = shim.run(args, area, cwd, fork_at=ALL_BUT_WRITES, keep=True)
    command = "run --resume (partial file of a run killed after its first checkpoint)"
    findings = []
    differing = check_children(out, command, before, findings, final={}, recovered=_completed_run(reference))
    if check_success(out, command, findings):
        findings += [
            Finding(command, "no failure injected", [n], "") for n in run_differences(area / "r.h5", reference)
        ]
        if (area / "r.h5.partial").exists():
            findings.append(Finding(command, "no failure injected", ["the partial file is left"], ""))
    for child in differing[:1]:
        findings += rerun(shim, args, area, cwd, child, command, lambda: run_differences(area / "r.h5", reference))
    check_cwd(cwd, command, findings)
    assert not findings, report(findings, "run --resume")


# -- sweep --


def _sweep_allowed(rel: str) -> bool:
    """What a failed sweep may keep: its folders and completed point and run files."""
    kept = r"S/(points/[0-9a-f]+\.json|runs/[0-9a-f]+\.h5)"
    return rel in ("S", "S/points", "S/runs") or bool(re.fullmatch(kept, rel))


def _incomplete_points(area: Path) -> list[str]:
    """Kept point and run files that do not read back, or run files not marked complete."""
    notes = []
    for path in sorted(area.glob("S/points/*.json")):
        try:
            json.loads(path.read_text(encoding="utf-8"))["metrics"]
        except (OSError, ValueError, KeyError) as exc:
            notes.append(f"the kept {path.relative_to(area)} cannot be read: {str(exc)[:100]}")
    for path in sorted(area.glob("S/runs/*.h5")):
        try:
            with h5py.File(path, "r") as f:
                if not bool(f.attrs.get("complete", False)):
                    notes.append(f"the kept {path.relative_to(area)} is not complete")
        except OSError as exc:
            notes.append(f"the kept {path.relative_to(area)} cannot be read: {str(exc)[:100]}")
    return notes


def _results(path: Path) -> dict:
    """A sweep's results.nc as plain values: its variables (metrics, error strings) and coordinates."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return {name: ds[name].values.tolist() for name in [*ds.data_vars, *ds.coords]}


@pytest.mark.usefixtures("reproduce_started")  # runs in the background meanwhile
def test_sweep(shim, tmp_path):
    """``sweep --save-runs`` (two points, one worker): fork mode outside the cluster, and a worker's
    write and a point file's rename failed in fresh process trees, each followed by a rerun."""
    spec, cwd = tmp_path / "faults.toml", tmp_path / "cwd"
    spec.write_text(SWEEP_SPEC)
    cwd.mkdir()
    findings = []
    command = "sweep --save-runs (new folder)"

    def args(area):
        return ["sweep", spec, "--out", area / "S", "--quiet", "--workers", "1", "--save-runs"]

    ref_area = tmp_path / "ref"
    ref_area.mkdir()
    ref = shim.run(args(ref_area), ref_area, cwd, log=True, fork_at="spread:3", fork_max_threads=4, keep=True)
    assert ref.returncode == 0, ref.stderr
    reference = _results(ref_area / "S" / "results.nc")
    final = snapshot(ref_area)

    def recovered(child):
        kept = child.kept / "S" / "results.nc" if child.kept else None
        return sorted(child.left) == sorted(final) and kept.exists() and _results(kept) == reference

    check_children(ref, command, EMPTY, findings, final=final, allowed=_sweep_allowed, recovered=recovered)
    findings += [Finding(command, "no failure injected", [n], "") for n in _incomplete_points(ref_area)]
    root = ref.calls[0].pid
    worker_write = next(c for c in ref.calls if c.cls == "write" and c.pid != root and "/S/runs/" in c.path)
    point_rename = next(c for c in ref.calls if c.cls == "rename" and "/S/points/" in c.path)
    for call, err in ((worker_write, "EIO"), (point_rename, "ENOSPC")):
        area = tmp_path / f"{call.cls}-{call.class_index}"
        area.mkdir()
        out = shim.run(args(area), area, cwd, classes=call.cls, n=call.class_index, errno_name=err)
        what = f"{call.cls} #{call.class_index} ({err}) on {short(call.path, ref_area)}"
        rerun = args(area)
        if call is worker_write:  # the point fails (exit 1, recorded in results.nc); --force runs it again
            lines = out.stderr.strip().splitlines()
            if out.returncode != 1 or len(lines) != 1 or "1 of 2 points failed" not in lines[0]:
                findings.append(Finding(command, what, [f"exit code {out.returncode}"], out.stderr[-300:]))
            rerun = [*rerun, "--force"]
        else:
            check_fresh(out, command, what, EMPTY, area, findings, _sweep_allowed)
        findings += [Finding(command, what, [note], "") for note in _incomplete_points(area)]
        again = shim.run(rerun, area, cwd)
        if again.returncode != 0:
            line = stderr_line(again.stderr, area)
            findings.append(Finding(command, f"rerun after {what}", [f"exit code {again.returncode}"], line))
        elif _results(area / "S" / "results.nc") != reference:
            findings.append(Finding(command, f"rerun after {what}", ["results.nc differs from the reference"], ""))
    check_cwd(cwd, command, findings)
    assert not findings, report(findings, "sweep")


# -- reproduce --


def test_reproduce(reproduce_started):
    """``reproduce --out DIR --force`` over a previous report (started in the background)."""
    if isinstance(reproduce_started, Exception):
        raise reproduce_started
    from tendonvib.reproduction.run import outputs

    running, area, before, tmp, cwd = reproduce_started
    out = running.wait(timeout=900)
    command = "reproduce --out DIR --force (previous report present)"
    findings = []
    final = snapshot(area)
    check_children(out, command, before, findings, final=final)
    if check_success(out, command, findings):
        names = sorted(p.name for p in (area / "report").iterdir())
        if names != sorted([*outputs(), "notes.txt"]):
            findings.append(Finding(command, "no failure injected", [f"the folder holds {names}"], ""))
        if sorted(p.name for p in area.iterdir()) != ["report"]:
            findings.append(Finding(command, "no failure injected", [f"beside it: {sorted(area.iterdir())}"], ""))
        for name in outputs():
            if name.endswith(".json"):
                json.loads((area / "report" / name).read_text())
        if (area / "report" / "notes.txt").read_text() != "a file of the user's, kept\n":
            findings.append(Finding(command, "no failure injected", ["notes.txt changed"], ""))
    if list(tmp.iterdir()):
        findings.append(Finding(command, "its TMPDIR", [f"left {sorted(p.name for p in tmp.iterdir())}"], ""))
    check_cwd(cwd, command, findings)
    assert not findings, report(findings, "reproduce")
