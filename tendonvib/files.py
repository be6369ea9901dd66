"""Writing output files safely: nothing half-written, nothing replaced unasked, nothing lost.

Every output of tendonvib (results, JSON, figures, reports, sweep results, FMUs) goes through
this module, by one rule:

- an output is written under a temporary name beside its target (:func:`atomic_output`, or
  :func:`atomic_outputs` for several that belong together) and renamed into place only when complete, so an error,
  a full disk or Ctrl-C leaves the previous state exactly as it was;
- an existing target is replaced only with ``force``, and only if it is a regular file or a
  symbolic link (the link itself is replaced, never its target); a device, FIFO, socket or
  folder in its place is refused, even with ``force`` (:func:`check_output`);
- a target is locked while it is written (:func:`output_lock`), so a second writer of the same
  output is refused at once instead of racing the first.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import ExitStack
from pathlib import Path

from tendonvib.errors import ConfigError, OutputError

__all__ = [
    "atomic_output",
    "atomic_outputs",
    "check_distinct",
    "check_folder",
    "check_output",
    "lock_path",
    "os_reason",
    "output_lock",
    "publish",
    "remove_empty_folders",
    "to_json",
    "write_json",
    "write_text",
]


def os_reason(exc: BaseException) -> str:
    """The short reason of an OS error (``No space left on device``), for one-line messages.

    Parameters
    ----------
    exc : BaseException
        The error; its ``errno`` when it has one, else the first line of its text.

    Returns
    -------
    str
        The reason.

    Examples
    --------
    >>> import errno
    >>> os_reason(OSError(errno.ENOSPC, "ignored"))
    'No space left on device'
    """
    code = getattr(exc, "errno", None)
    if code:
        return os.strerror(code)
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _kind(mode: int) -> str | None:
    """What a non-regular file is, or None for a regular file or a symbolic link."""
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return None


def check_parents(path: Path) -> None:
    """The nearest existing folder above ``path`` must be a folder, not a file."""
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot write {path}: {parent} is a file, not a folder")
            return


def check_folder(path: Path | str) -> Path:
    """Refuse an output folder that is a file or lies below one.

    Parameters
    ----------
    path : Path or str
        The output folder (it need not exist).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        ``path``, or the nearest existing path above it, is a file.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path} is a file; give a folder")
    check_parents(path)
    return path


def check_distinct(outputs: dict[str, Path | str | None]) -> None:
    """Refuse two options naming one file.

    Parameters
    ----------
    outputs : dict
        Option -> output path (``{"--json": path, ...}``), None for an option not given.

    Raises
    ------
    ConfigError
        Two options resolve to the same file.
    """
    seen: dict[Path, str] = {}
    for option, path in outputs.items():
        if path is None:
            continue
        resolved = Path(path).resolve()
        if resolved in seen:
            raise ConfigError(f"{seen[resolved]} and {option} name the same file {path}; give two names")
        seen[resolved] = option


def check_output(path: Path | str, force: bool = False) -> Path:
    """Refuse to write ``path`` if something that is not a regular file or a symbolic link is
    there (a folder, a device, a FIFO, a socket: even with ``force``), or if it exists and
    ``force`` is not given.

    Parameters
    ----------
    path : Path or str
        The output file.
    force : bool, optional
        Allow replacing an existing regular file or symbolic link.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        ``path`` cannot be written, or exists and ``force`` is not given.
    """
    path = Path(path)
    if not path.name:
        raise OutputError(f"{path} is a folder; give a file name")
    check_parents(path)
    try:
        mode = path.lstat().st_mode
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {os_reason(exc)}") from None
    kind = _kind(mode)
    if kind == "a folder":
        raise OutputError(f"{path} is a folder; give a file name")
    if kind is not None:
        raise OutputError(f"{path} is {kind}, not a regular file; tendonvib never replaces one, even with --force")
    if not force:
        raise OutputError(f"{path} exists; give --force (force=True in Python) to replace it, or another name")
    return path


def lock_path(path: Path | str) -> Path:
    """The lock file of an output ``path`` (a file or a folder): ``.<name>.lock`` beside it.

    Parameters
    ----------
    path : Path or str
        The output file or folder.

    Returns
    -------
    Path
        The lock file's path.

    Examples
    --------
    >>> lock_path("results/run.h5").as_posix()
    'results/.run.h5.lock'
    """
    path = Path(path)
    return path.with_name(f".{path.name}.lock")


@contextlib.contextmanager
def output_lock(path: Path | str) -> Iterator[Path]:
    """Hold the lock of output ``path`` (file or folder) while the block runs; another process
    holding it is refused at once with one :class:`~tendonvib.errors.OutputError`.

    The lock is an advisory ``flock`` on ``.<name>.lock`` beside ``path``, removed on release
    (a killed process leaves the file, whose lock the kernel has already released).

    Parameters
    ----------
    path : Path or str
        The output file or folder.

    Yields
    ------
    Path
        The lock file (:func:`lock_path`).

    Raises
    ------
    OutputError
        Another process holds the lock, or the lock file cannot be made.
    """
    path = Path(path)
    lock = lock_path(path)
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder of {path}: {os_reason(exc)}") from None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot lock {path}: {os_reason(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EACCES):
                raise OutputError(
                    f"{path} is being written by another run right now; nothing was changed: wait for it to "
                    "finish, or give another name"
                ) from None
            raise OutputError(f"cannot lock {path}: {os_reason(exc)}") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino  # not a file another releaser just removed
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield lock
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def _new_mode(path: Path) -> None:
    """Give a file made by mkstemp the mode open() would have given it (not owner-only)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


@contextlib.contextmanager
def atomic_output(path: Path | str, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` when the block succeeds.

    ``path`` is checked (:func:`check_output`) and locked (:func:`output_lock`) first, and the
    temporary files a killed writer left beside it are removed. On any exception (including
    KeyboardInterrupt) the temporary file is removed and ``path`` is exactly as it was. OS
    errors (a read-only folder, a full disk) become one :class:`~tendonvib.errors.OutputError`
    naming the file.

    Parameters
    ----------
    path : Path or str
        The output file.
    force : bool, optional
        Allow replacing an existing regular file or symbolic link.

    Yields
    ------
    Path
        The temporary file to write.

    Raises
    ------
    OutputError
        ``path`` is refused by :func:`check_output`, is locked, or cannot be written.
    """
    with atomic_outputs([path], force) as (tmp,):
        yield tmp


def _remove_stale_partials(path: Path) -> None:
    """Remove the temporary files a killed writer of ``path`` left beside it (``.NAME.*.partial``);
    called with ``path``'s lock held, so no live writer owns one."""
    for stale in path.parent.glob(f".{_glob_escape(path.name)}.*.partial"):
        with contextlib.suppress(OSError):
            if stale.is_file() and not stale.is_symlink():
                stale.unlink()


def _glob_escape(name: str) -> str:
    """``name`` with the characters glob gives a meaning to escaped."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def publish(pairs: list[tuple[Path, Path]]) -> None:
    """Move each complete temporary file onto its target, all or none: a target to be replaced
    is first kept under a second name (a hard link), and if any move fails, every target is put
    back as it was before the error is raised (one :class:`~tendonvib.errors.OutputError`).

    Parameters
    ----------
    pairs : list of (Path, Path)
        (complete temporary file, its target) for each output.

    Raises
    ------
    OutputError
        A move failed; every target is as it was.
    """
    done: list[tuple[Path, Path | None]] = []
    try:
        for tmp, target in pairs:
            aside = None
            if os.path.lexists(target):
                aside = target.with_name(f".{target.name}.{os.getpid()}.old.partial")
                _keep(target, aside)
            done.append((target, aside))
            os.replace(tmp, target)
    except OSError as exc:
        _roll_back(done)
        failed = done[-1][0] if done else pairs[0][1]
        raise OutputError(f"cannot write {failed}: {os_reason(exc)}; every output is as it was") from None
    for _, aside in done:
        if aside is not None:
            with contextlib.suppress(OSError):
                os.unlink(aside)


def _keep(target: Path, aside: Path) -> None:
    """Give ``target`` the second name ``aside`` (a hard link; a rename where links fail)."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(aside)
    try:
        os.link(target, aside, follow_symlinks=False)
    except OSError:
        os.replace(target, aside)


def _roll_back(done: list[tuple[Path, Path | None]]) -> None:
    """Put the targets :func:`publish` replaced back as they were, the last first: by a rename,
    or, where renames fail, by removing the new file and linking the old one again."""
    for target, aside in reversed(done):
        with contextlib.suppress(OSError):
            if aside is None:
                if os.path.lexists(target):
                    os.unlink(target)
                continue
            try:
                os.replace(aside, target)
            except OSError:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(target)
                os.link(aside, target, follow_symlinks=False)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(aside)


@contextlib.contextmanager
def atomic_outputs(paths: list[Path | str], force: bool = False) -> Iterator[list[Path]]:
    """:func:`atomic_output` for several files that belong together (a JSON result and its
    figure, a set of FMUs): all are checked and locked first, written to temporary files, and
    renamed into place together by :func:`publish` only when the block succeeds.

    Parameters
    ----------
    paths : list of Path or str
        The output files.
    force : bool, optional
        Allow replacing existing regular files or symbolic links.

    Yields
    ------
    list of Path
        The temporary files to write, in the order of ``paths``.

    Raises
    ------
    OutputError
        An output is refused by :func:`check_output`, is locked, or cannot be written.
    """
    targets = [check_output(path, force) for path in paths]
    with ExitStack() as stack:
        for target in sorted(targets):
            stack.enter_context(output_lock(target))
        temps = []
        try:
            for target in targets:
                check_output(target, force)
                _remove_stale_partials(target)
                fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent)
                os.close(fd)
                temps.append(Path(tmp))
                _new_mode(temps[-1])
            yield temps
            for target in targets:
                check_output(target, force)
            publish(list(zip(temps, targets, strict=True)))
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            names = ", ".join(map(str, targets))
            raise OutputError(f"cannot write {names}: {os_reason(exc)}") from None
        finally:
            for temp in temps:
                temp.unlink(missing_ok=True)


def write_text(text: str, path: Path | str, force: bool = False) -> Path:
    """Write a text file atomically (UTF-8).

    Parameters
    ----------
    text : str
        The content.
    path : Path or str
        The output file.
    force : bool, optional
        Allow replacing an existing file.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        As :func:`atomic_output`.
    """
    with atomic_output(path, force) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def to_json(data) -> str:
    """Strict JSON text: NaN and inf are refused (they are not JSON), numpy scalars are converted.

    Parameters
    ----------
    data : object
        JSON-serialisable data; numpy scalars and arrays are converted by their ``tolist``.

    Returns
    -------
    str
        The JSON text, indented by 2, ending in a newline.

    Raises
    ------
    OutputError
        ``data`` holds NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> print(to_json({"gain": np.float64(2.5)}), end="")
    {
      "gain": 2.5
    }
    """

    def default(value):
        if hasattr(value, "tolist"):
            return value.tolist()
        raise TypeError(f"{type(value).__name__} is not JSON-serialisable")

    try:
        return json.dumps(data, indent=2, allow_nan=False, default=default) + "\n"
    except ValueError as exc:
        raise OutputError(f"refusing to write a non-finite number (NaN or inf) as JSON: {exc}") from None


def write_json(data, path: Path | str, force: bool = False) -> Path:
    """Write ``data`` as strict JSON, atomically.

    Parameters
    ----------
    data : object
        JSON-serialisable data (see :func:`to_json`).
    path : Path or str
        The output file.
    force : bool, optional
        Allow replacing an existing file.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        ``data`` holds NaN or inf, or as :func:`atomic_output`.
    """
    return write_text(to_json(data), path, force)


def remove_empty_folders(folders: Iterable[Path | str]) -> None:
    """Remove ``folders`` (an iterable of paths, innermost first) while each is empty: the first
    that cannot be removed (it holds something, is gone, or may not be removed) ends the walk,
    silently, and nothing in or above it is touched. For undoing the folders a failed call
    created: a folder that holds a file, another process's included, is never removed.

    Parameters
    ----------
    folders : iterable of Path or str
        The folders, innermost first.
    """
    for folder in dict.fromkeys(Path(f) for f in folders):
        try:
            folder.rmdir()
        except OSError:
            return
