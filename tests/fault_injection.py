"""Fault injection for the ``tendonvib`` console command: the LD_PRELOAD shim ``faults.c``, running
a command under it, and what a failed command must leave behind.

The shim (its header comment is the reference for its environment variables) counts the file
calls that touch a target folder, in a counter shared by the command's whole process tree, and
makes chosen ones fail with a chosen errno, in one of two ways:

- *n-th call* (``Shim.run(..., n=N)``): a fresh process tree whose N-th countable call (of the
  classes given) fails, as SQLite's I/O-error tests do;
- *fork mode* (``Shim.run(..., fork_at=...)``): one command that, at each chosen call, forks a
  child which gets the failure and runs to its end, while the parent waits, records what the
  child left under the target, restores the folder exactly (same inodes and bytes) and carries
  on with the call succeeding. One run explores many failure points for the price of one run
  plus each child's way out, and the parent is itself a run that never failed.

A child's failure can be replayed in a fresh process (:func:`replay_line`): its index within its
class (``FAULT_CLASSES=<class> FAULT_N=<index>``), or, for a failure that persists, its number
among all countable calls, name the same call, a command's file calls being deterministic.
"""

from __future__ import annotations

import errno
import os
import shlex
import struct
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

SHIM_SOURCE = Path(__file__).with_name("faults.c")
EXE = Path(sys.executable).with_name("tendonvib")
CLASSES = ("open", "write", "sync", "truncate", "rename", "mkdir")
ERRNO_NAMES = {errno.ENOSPC: "ENOSPC", errno.EIO: "EIO", errno.EACCES: "EACCES"}
#: Every call of every class but write, and the spread of the writes.
ALL_BUT_WRITES = "open:*,sync:*,truncate:*,rename:*,mkdir:*,spread"
#: Every call of every class.
EVERY_CALL = ",".join(f"{c}:*" for c in CLASSES)
# struct shared of faults.c: total, per_class[6], fired, root_pid, forks, first_fired[1024]
_STATE = struct.Struct("<Q6QQii1024s")


def build_shim(folder: Path) -> Path:
    """Compile ``faults.c`` with gcc.

    Parameters
    ----------
    folder : Path
        Where to put the library.

    Returns
    -------
    Path
        ``folder/libfaults.so``.
    """
    library = Path(folder) / "libfaults.so"
    subprocess.run(
        ["gcc", "-O2", "-Wall", "-Wextra", "-Wno-format-truncation", "-Werror", "-shared", "-fPIC"]
        + ["-o", str(library), str(SHIM_SOURCE), "-ldl", "-lpthread"],
        check=True,
        capture_output=True,
        text=True,
    )
    return library


@dataclass(frozen=True)
class Call:
    """One countable call, as the shim's log (``FAULT_LOG``) records it."""

    index: int  # among every countable call of the process tree, from 1
    cls: str
    class_index: int  # among the calls of its class, from 1
    pid: int
    threads: int  # of the calling process
    size: int  # bytes written; -1 for a call that is not a write
    path: str  # "old -> new" for a rename


@dataclass
class Child:
    """A fork-mode child: the call it failed and how it ended."""

    k: int  # children of the run are numbered from 1
    cls: str
    n: int  # among every countable call of the process tree
    index: int  # within its class
    folder: str  # the folder key of the spread selection
    err: int
    persist: bool  # every later countable call failed too
    path: str
    returncode: int | None  # None when killed by a signal
    signal: int | None
    hung: bool  # killed at the time limit
    seconds: float
    left: dict  # snapshot (see :func:`snapshot`) of the target folder as the child left it
    stdout: str
    stderr: str
    kept: Path | None  # copy of the files it left (``keep=True``)
    target: str  # the target folder (FAULT_DIR)

    @property
    def what(self) -> str:
        """The failed call, e.g. ``write #13 (EIO) on DIR/r.h5.partial``."""
        persistent = ", and every later call" if self.persist else ""
        return f"{self.cls} #{self.index} ({errno_name(self.err)}{persistent}) on {short(self.path, self.target)}"


@dataclass
class Outcome:
    """A finished command under the shim."""

    args: list[str]
    env: dict[str, str]  # the FAULT_* variables and LD_PRELOAD it ran with
    cwd: Path
    returncode: int  # negative: killed by that signal
    stdout: str
    stderr: str
    seconds: float
    total: int  # countable calls of the classes counted
    per_class: dict[str, int]
    fired: int  # failures injected (n-th-call mode)
    first_fired: str  # "class index pid path" of the first one
    calls: list[Call] = field(default_factory=list)  # with ``log=True``
    children: list[Child] = field(default_factory=list)  # fork mode

    def count(self, cls: str) -> int:
        """How many calls of class ``cls`` the command made."""
        return self.per_class[cls]


def chunk_write_groups(calls: list[Call], large: int = 65536) -> list[int]:
    """Where each group of a run's chunk writes starts: the data of its channels, written at each
    checkpoint and at the end (``tendonvib.cosim.recorder``).

    Parameters
    ----------
    calls : list of Call
        A logged command's countable calls (:attr:`Outcome.calls`).
    large : int
        Bytes from which a write is a chunk write (64 KiB: one channel's second of samples at
        20 kHz is 160,000 bytes, a new chunk 524,288; HDF5's metadata writes are a few KiB, and
        the few rows that complete a chunk are counted with them).

    Returns
    -------
    list of int
        The index (:attr:`Call.index`) of the first write of each run of consecutive large
        writes, in order.
    """
    groups, previous = [], False
    for call in calls:
        if call.cls != "write":
            continue
        is_large = call.size >= large
        if is_large and not previous:
            groups.append(call.index)
        previous = is_large
    return groups


def errno_name(value: int) -> str:
    """The symbolic name of an errno value (``ENOSPC`` for 28)."""
    return ERRNO_NAMES.get(value, errno.errorcode.get(value, str(value)))


def short(text: str, folder) -> str:
    """``text`` with the target ``folder`` written ``DIR``."""
    return text.replace(str(folder), "DIR")


def crc32_file(path: Path) -> str:
    """CRC-32 of a file's bytes, as the shim's manifest writes it (8 hex digits)."""
    crc = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            crc = zlib.crc32(chunk, crc)
    return f"{crc:08x}"


def snapshot(folder: Path) -> dict[str, tuple[str, int, str]]:
    """What a folder holds, in the form of the shim's manifests.

    Parameters
    ----------
    folder : Path
        The folder (an empty dict if it does not exist).

    Returns
    -------
    dict
        Relative path (``"."`` for the folder itself) -> (type, size, CRC-32): type ``d`` (size
        0, CRC ``00000000``), ``f``, ``l`` (size 0, the link's target instead of a CRC) or ``o``.
    """
    folder = Path(folder)
    if not folder.exists():
        return {}
    found = {".": ("d", 0, "00000000")}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(root, name)
            rel = str(path.relative_to(folder))
            if path.is_symlink():
                found[rel] = ("l", 0, os.readlink(path))
            elif path.is_dir():
                found[rel] = ("d", 0, "00000000")
            elif path.is_file():
                found[rel] = ("f", path.stat().st_size, crc32_file(path))
            else:
                found[rel] = ("o", 0, "00000000")
    return found


def describe_difference(expected: dict, left: dict, allowed=lambda rel: False) -> list[str]:
    """How a folder's snapshot differs from the one expected.

    Parameters
    ----------
    expected, left : dict
        Snapshots (:func:`snapshot`): what should be there, and what is.
    allowed : callable
        ``allowed(rel)`` is true for an entry that may be added (with what it holds).

    Returns
    -------
    list of str
        One note per entry added, removed or changed; empty when they agree.
    """
    notes = []
    added = set(left) - set(expected)
    for rel in sorted(added):
        if not allowed(rel) and not any(rel.startswith(f"{a}/") for a in added if allowed(a)):
            kind, size, _ = left[rel]
            notes.append(f"left {rel}" + (f" ({size} bytes)" if kind == "f" else " (folder)" if kind == "d" else ""))
    for rel in sorted(set(expected) - set(left)):
        notes.append(f"removed {rel}")
    for rel in sorted(set(expected) & set(left)):
        if expected[rel] != left[rel]:
            (k0, s0, _), (k1, s1, _) = expected[rel], left[rel]
            change = f"{s0} -> {s1} bytes" if k0 == k1 == "f" and s0 != s1 else f"{k0} -> {k1}" if k0 != k1 else "bytes"
            notes.append(f"changed {rel} ({change})")
    return notes


def _error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith("tendonvib: warning:")]


def error_line_problems(returncode: int | None, stderr: str, signal: int | None = None, hung: bool = False) -> list:
    """What is wrong with the way a failed command ended.

    It must exit with code 2 and write one line ``tendonvib: error: ...`` on stderr
    (``tendonvib: warning:`` lines aside), without a traceback.

    Parameters
    ----------
    returncode : int or None
        Its exit code.
    stderr : str
        What it wrote on stderr.
    signal : int, optional
        The signal that killed it.
    hung : bool
        It was killed at the time limit.

    Returns
    -------
    list of str
        The problems; empty when it ended as it should.
    """
    problems = []
    if hung:
        problems.append("still running after the time limit (killed)")
    elif signal is not None:
        problems.append(f"killed by signal {signal}")
    elif returncode != 2:
        problems.append(f"exit code {returncode}")
    lines = _error_lines(stderr)
    if "Traceback (most recent call last)" in stderr:
        first = next((line for line in lines if "Error" in line), lines[-1] if lines else "")
        problems.append(f"traceback on stderr ({len(lines)} lines; {first.strip()[:160]!r})")
    elif len(lines) != 1 or not lines[0].startswith("tendonvib: error:"):
        shown = " | ".join(line[:160] for line in lines[:3])
        problems.append(f"stderr is {len(lines)} line(s), not one 'tendonvib: error:' line: {shown!r}")
    return problems


def stderr_line(stderr: str, folder) -> str:
    """The error line of a failed command (its last line that is not a warning), with the target
    ``folder`` written ``DIR``."""
    lines = _error_lines(stderr)
    return short(lines[-1][:400], folder) if lines else "(nothing on stderr)"


def _read_manifest(lines: list[str]) -> dict[str, tuple[str, int, str]]:
    found = {}
    for line in lines:
        if not line.startswith("entry "):
            continue
        _, kind, _mode, size, crc, rel = line.split(" ", 5)
        if kind == "l":
            rel, target = rel.split(" -> ", 1)
            found[rel] = ("l", 0, target)
        else:
            found[rel] = (kind, int(size) if kind == "f" else 0, crc if kind == "f" else "00000000")
    return found


def _read_child(folder: Path, k: int, target: str) -> Child:
    lines = (folder / f"{k}.txt").read_text().splitlines()
    fields = dict(line.split(" ", 1) for line in lines if not line.startswith("entry ") and " " in line)
    kept = folder / f"{k}.left"

    def text(name):
        return (folder / name).read_text(errors="replace") if (folder / name).exists() else ""

    return Child(
        k=k,
        cls=fields["class"],
        n=int(fields["n"]),
        index=int(fields["index"]),
        folder=fields["folder"],
        err=int(fields["errno"]),
        persist=fields["persist"] == "1",
        path=fields["path"],
        returncode=int(fields["exit"]) if "exit" in fields else None,
        signal=int(fields["signal"]) if "signal" in fields else None,
        hung=fields["hung"] == "1",
        seconds=float(fields["seconds"]),
        left=_read_manifest(lines),
        stdout=text(f"{k}.out"),
        stderr=text(f"{k}.err"),
        kept=kept if kept.is_dir() else None,
        target=target,
    )


class Running:
    """A command started in the background by :meth:`Shim.start`."""

    def __init__(self, proc: subprocess.Popen, work: Path, args: list[str], env: dict, cwd: Path, t0: float):
        self.proc, self.work, self.args, self.env, self.cwd, self.t0 = proc, work, args, env, cwd, t0

    def wait(self, timeout: float | None = None) -> Outcome:
        """Wait for the command (killing it after ``timeout`` seconds) and read what the shim
        recorded."""
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        seconds = time.monotonic() - self.t0
        total, *rest = _STATE.unpack((self.work / "state").read_bytes()[: _STATE.size])
        per_class, (fired, _root, forks, first) = dict(zip(CLASSES, rest[:6], strict=True)), rest[6:]
        calls = []
        if (self.work / "log").exists():
            for line in (self.work / "log").read_text().splitlines():
                n, cls, ci, pid, threads, size, path = line.split(" ", 6)
                calls.append(Call(int(n), cls, int(ci), int(pid), int(threads), int(size), path))
        return Outcome(
            args=self.args,
            env=self.env,
            cwd=self.cwd,
            returncode=self.proc.returncode,
            stdout=(self.work / "stdout").read_text(errors="replace"),
            stderr=(self.work / "stderr").read_text(errors="replace"),
            seconds=seconds,
            total=total,
            per_class=per_class,
            fired=fired,
            first_fired=first.split(b"\0", 1)[0].decode(errors="replace"),
            calls=calls,
            children=[_read_child(self.work / "forks", k, self.env["FAULT_DIR"]) for k in range(1, forks + 1)],
        )


#: Shim.start's options -> the environment variable each sets.
_FORK_OPTIONS = {
    "fork_max_threads": "FAULT_FORK_MAX_THREADS",
    "fork_skip": "FAULT_FORK_SKIP",
    "fork_persist": "FAULT_FORK_PERSIST",
}


class Shim:
    """Runs ``tendonvib`` commands under the fault-injection shim.

    Parameters
    ----------
    library : Path
        The compiled shim (:func:`build_shim`).
    scratch : Path
        A folder outside every target; each run keeps its state file, log, output and fork
        reports in a folder of its own there.
    """

    def __init__(self, library: Path, scratch: Path):
        self.library, self.scratch = Path(library), Path(scratch)
        self._runs = 0

    def environment(self, target: Path, **options) -> dict[str, str]:
        """The LD_PRELOAD and FAULT_* variables of a run (``options`` as :meth:`start`'s)."""
        env = {"LD_PRELOAD": str(self.library), "FAULT_DIR": str(Path(target).resolve())}
        env["FAULT_ERRNO"] = options.get("errno_name", "ENOSPC")
        if options.get("n"):
            env["FAULT_N"] = str(options["n"])
        if options.get("classes"):
            env["FAULT_CLASSES"] = options["classes"]
        if options.get("persist"):
            env["FAULT_PERSIST"] = "1"
        if options.get("signal_at"):
            env["FAULT_SIGNAL_AT"] = "{}:{}".format(*options["signal_at"])
        if options.get("fork_at"):
            env["FAULT_FORK_AT"] = options["fork_at"]
            env["FAULT_FORK_TIMEOUT"] = str(options.get("fork_timeout", 60))
            env |= {var: str(options[key]) for key, var in _FORK_OPTIONS.items() if options.get(key)}
            if options.get("keep"):
                env["FAULT_FORK_KEEP"] = "1"
        return env

    def start(self, args: list, target: Path, cwd: Path, *, log: bool = False, extra_env=None, **options) -> Running:
        """Start ``tendonvib *args`` with ``TENDONVIB_QUICK=1``, counting the calls under ``target``.

        Parameters
        ----------
        args : list
            The command's arguments (paths are converted to strings).
        target : Path
            The folder whose calls are counted and failed.
        cwd : Path
            Its working folder.
        log : bool
            Record every countable call (:attr:`Outcome.calls`).
        extra_env : dict, optional
            More environment variables (e.g. ``TMPDIR``).
        **options
            ``n`` (fail the n-th countable call), ``classes`` (comma-separated classes counted),
            ``errno_name`` (``ENOSPC``, ``EIO``, ``EACCES``), ``persist`` (every later call fails
            too), ``signal_at`` ((n, signal): send it to itself before the n-th call);
            fork mode: ``fork_at`` (the choices, FAULT_FORK_AT), ``fork_max_threads``,
            ``fork_skip``, ``fork_persist``, ``fork_timeout`` (s), ``keep`` (copy what each
            child left).

        Returns
        -------
        Running
            The command; :meth:`Running.wait` gives its :class:`Outcome`.
        """
        self._runs += 1
        work = self.scratch / f"run-{self._runs}"
        work.mkdir(parents=True)
        env = self.environment(target, **options) | {"FAULT_STATE": str(work / "state")}
        (work / "state").write_bytes(bytes(4096))
        if log:
            env["FAULT_LOG"] = str(work / "log")
        if options.get("fork_at"):
            (work / "forks").mkdir()
            env["FAULT_FORK"] = str(work / "forks")
        full = os.environ | {"TENDONVIB_QUICK": "1"} | (extra_env or {}) | env
        for key in [k for k in full if k.startswith("FAULT_") and k not in env]:
            full.pop(key)
        args = [str(a) for a in args]
        t0 = time.monotonic()
        with open(work / "stdout", "wb") as out, open(work / "stderr", "wb") as err:
            proc = subprocess.Popen([str(EXE), *args], cwd=cwd, env=full, stdout=out, stderr=err)
        return Running(proc, work, args, env, Path(cwd), t0)

    def run(self, args: list, target: Path, cwd: Path, *, timeout: float = 300, **options) -> Outcome:
        """:meth:`start` the command and wait for it (at most ``timeout`` seconds)."""
        return self.start(args, target, cwd, **options).wait(timeout)


def replay_line(outcome: Outcome, cls: str, index: int, err: int, persist: bool = False, n: int = 0) -> str:
    """A shell line that makes the same call fail in a fresh process (n-th-call mode).

    Parameters
    ----------
    outcome : Outcome
        The command (its arguments, working folder and target).
    cls : str
        The class of the call.
    index : int
        Its index within its class.
    err : int
        The errno.
    persist : bool
        Every later countable call fails too; the call is then named by ``n``.
    n : int
        Its number among all countable calls.

    Returns
    -------
    str
        ``cd CWD && VAR=... tendonvib ARGS``, to be run where the folder is as it was.
    """
    env = {"TENDONVIB_QUICK": "1", "LD_PRELOAD": outcome.env["LD_PRELOAD"], "FAULT_DIR": outcome.env["FAULT_DIR"]}
    env["FAULT_STATE"] = "$(mktemp -u)"
    env |= {"FAULT_N": str(n), "FAULT_PERSIST": "1"} if persist else {"FAULT_CLASSES": cls, "FAULT_N": str(index)}
    env["FAULT_ERRNO"] = errno_name(err)
    words = [f"{k}={v if v.startswith('$(') else shlex.quote(v)}" for k, v in env.items()]
    words += ["tendonvib", *(shlex.quote(a) for a in outcome.args)]
    return f"cd {shlex.quote(str(outcome.cwd))} && " + " ".join(words)


@dataclass
class Finding:
    """A failed check: the command, the call that failed, and what was observed."""

    command: str
    call: str
    observed: list[str]
    stderr: str
    replay: str = ""

    def __str__(self) -> str:
        text = f"{self.command}: {self.call}: {'; '.join(self.observed)}\n    stderr: {self.stderr}"
        return text + (f"\n    replay: {self.replay}" if self.replay else "")


def report(findings: list[Finding], title: str) -> str:
    """All findings of a test as one failure message."""
    return f"{title}: {len(findings)} failed check(s)\n" + "\n".join(f"  {f}" for f in findings)
