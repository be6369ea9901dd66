"""Result files: one HDF5 file per run, every channel with its unit, and the run's configuration.

Layout::

    /channels/<name>     float64 [n]   attribute "unit"
    /checkpoint          (while the run is under way) engine/, blocks/<block>/ datasets, attributes
    attributes of /      config (JSON), fmu_sha256 (JSON), seed, versions (JSON), daq_rate_hz,
                         physics_step_s, coupling, created_utc, complete

Channels stream to disk in whole HDF5 chunks of ``CHUNK`` samples (buffered, then written
with HDF5's chunk cache off, so that a write error such as a full disk surfaces at once as one
error), so memory stays bounded.

What a run leaves behind (the result is locked with :func:`tendonvib.files.output_lock` while
it is written, and created exclusively as ``<name>.partial``):

- a run that completes renames its partial file into place;
- a run interrupted (Ctrl-C) or stopped by a write error (a full disk) after a checkpoint
  keeps its partial file, if it still reads back as resumable; otherwise nothing is left;
- a run that fails for another reason leaves nothing;
- a resumed run works on a copy (``.<name>.resuming``): a failure leaves the partial file
  byte-identical to what it was; Ctrl-C replaces it by the copy only when the copy holds a
  later checkpoint that reads back.

Checkpoints are plain datasets and attributes (the FMU states as opaque bytes); nothing is
unpickled. A checkpoint is written beside the last one and marked ``written`` before the last
one is removed, so a failure in between leaves one of the two.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import gc
import io
import json
import os
import shutil
from contextlib import ExitStack
from pathlib import Path

import h5py
import numpy as np

from tendonvib.channels import Channels
from tendonvib.cosim.events import COUNT_SUFFIX, columns_of, event_kinds, event_tables
from tendonvib.errors import OutputError
from tendonvib.files import check_output, os_reason, output_lock

__all__ = ["Recorder", "config_difference", "read_run"]

#: Root attributes that must agree for a partial file to be resumed by the same run.
SAME_RUN = ("config", "fmu_sha256", "seed")
CHUNK = 65536  # samples per HDF5 chunk and per write
CHECKPOINTS = ("checkpoint", "checkpoint.new")  # the last one, and one being written
ADVICE = "remove it, or give --force (force=True in Python) without --resume to start again"


def partial_path(path: Path) -> Path:
    """The temporary name a result file has while it is written."""
    return path.with_name(path.name + ".partial")


def resuming_path(path: Path) -> Path:
    """The copy a resumed run writes until it completes (the partial file stays as it was)."""
    return path.with_name(f".{path.name}.resuming")


def config_difference(key: str, stored, wanted) -> str:
    """What differs between a partial file's ``key`` attribute and this run's: for the
    configuration, the first dotted setting that differs and both values.

    Parameters
    ----------
    key : str
        The root attribute (one of ``SAME_RUN``).
    stored
        The partial file's value (JSON text for ``config``).
    wanted
        This run's value (a dict for ``config``).

    Returns
    -------
    str
        What differs, for a message.

    Examples
    --------
    >>> config_difference("config", '{"daq": {"rate_hz": 500}}', {"daq": {"rate_hz": 1000}})
    'daq.rate_hz is 500 there and 1000 here'
    """
    if key != "config":
        return f"{key} differs"
    try:
        stored = json.loads(stored)
    except (TypeError, ValueError):
        return "config differs"

    def flat(tree, prefix=""):
        if isinstance(tree, dict):
            return {k: v for key_, sub in tree.items() for k, v in flat(sub, f"{prefix}{key_}.").items()}
        return {prefix.rstrip("."): tree}

    a, b = flat(stored), flat(wanted)
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            return f"{name} is {a.get(name)!r} there and {b.get(name)!r} here"
    return "config differs"


def _attr(value):
    return json.dumps(value) if isinstance(value, dict | list) else value


def _write_tree(group: h5py.Group, tree: dict) -> None:
    for key, value in tree.items():
        if isinstance(value, dict):
            _write_tree(group.create_group(key), value)
        else:
            group.create_dataset(key, data=np.asarray(value))


def _read_tree(group: h5py.Group) -> dict:
    return {k: _read_tree(v) if isinstance(v, h5py.Group) else v[()] for k, v in group.items()}


def _latest_checkpoint(f: h5py.File) -> h5py.Group | None:
    """The checkpoint with the most rows among the last one and a completely written new one."""
    groups = [f[k] for k in CHECKPOINTS if k in f and (k == "checkpoint" or f[k].attrs.get("written", False))]
    return max(groups, key=lambda g: _row_counter(g.attrs.get("rows"), -1), default=None)


def _row_counter(value, otherwise=None):
    """A stored row counter as an int (an integer scalar, or a one-element array of one), else ``otherwise``."""
    if isinstance(value, np.ndarray | np.generic):
        value = value.item() if value.size == 1 else None
    return int(value) if isinstance(value, int) and not isinstance(value, bool) else otherwise


def read_checkpoint(f: h5py.File, units: dict[str, str], total_rows: int | None = None) -> dict:
    """The latest checkpoint of partial file ``f`` as a dict (datasets and attributes), its row
    counter checked against the channels on disk and the run's ``total_rows``.

    Raises
    ------
    OutputError
        No checkpoint, or a counter, a channel or a shape that does not fit (naming it).
    """
    group = _latest_checkpoint(f)
    if group is None:
        raise OutputError(f"{f.filename} holds no checkpoint to resume from; {ADVICE}")
    checkpoint = _read_tree(group) | {k: group.attrs[k] for k in group.attrs}
    rows = _row_counter(checkpoint.get("rows"))
    if rows is None:
        stored = checkpoint.get("rows")
        raise OutputError(
            f"{f.filename} is damaged: its checkpoint's row counter {stored!r} is not an integer; {ADVICE}"
        )
    limit = f"below the run's {total_rows} rows" if total_rows is not None else "positive"
    if rows < 1 or (total_rows is not None and rows >= total_rows):
        raise OutputError(f"{f.filename} is damaged: its checkpoint's row counter is {rows}, not {limit}; {ADVICE}")
    channels = f.get("channels")
    for name in units:
        ds = channels.get(name) if isinstance(channels, h5py.Group) else None
        if not isinstance(ds, h5py.Dataset) or ds.ndim != 1 or ds.dtype != np.float64:
            raise OutputError(f"{f.filename} is damaged: channel {name!r} is missing or not a float64 vector; {ADVICE}")
        if ds.shape[0] < rows:
            raise OutputError(
                f"{f.filename} is damaged: channel {name!r} holds {ds.shape[0]} rows, fewer than its checkpoint's "
                f"{rows}; {ADVICE}"
            )
    checkpoint["rows"] = rows
    return checkpoint


def _resumable(path: Path, units: dict[str, str], total_rows: int | None) -> bool:
    """Whether ``path`` reads back with a checkpoint that fits (after a failure while writing it)."""
    try:
        with h5py.File(path, "r") as f:
            read_checkpoint(f, units, total_rows)
    except Exception:  # any failure to read it back means it cannot be resumed
        return False
    return True


class Recorder:
    """Streams channels into an HDF5 file.

    Parameters
    ----------
    path : path
        Final file name.
    units : dict
        Channel name -> unit, in recording order.
    attrs : dict
        Root attributes; dicts and lists are stored as JSON.
    resume : bool
        Continue the run of ``<path>.partial`` from its checkpoint (it must exist and be the same run).
    force : bool
        Replace an existing result file (a regular file or a link, never a device or a folder), or
        discard a leftover partial file.
    total_rows : int, optional
        Rows of the complete run, against which a checkpoint's row counter is checked.
    """

    def __init__(
        self,
        path: Path | str,
        units: dict[str, str],
        attrs: dict,
        resume: bool = False,
        force: bool = False,
        total_rows: int | None = None,
    ):
        self.path = check_output(path, force)
        self.partial = partial_path(self.path)
        self.units = dict(units)
        self.total_rows = total_rows
        self.resumed = resume
        self.writing = resuming_path(self.path) if resume else self.partial  # the file open for writing
        self.rows = 0  # rows on disk
        self._pending: list[dict[str, np.ndarray]] = []  # rows appended, not yet written
        self._pending_rows = 0
        self.checkpoint: dict | None = None
        self._start_rows = 0  # the checkpoint a resumed run started from
        self._file: h5py.File | None = None
        self._lock = ExitStack()
        try:
            self._lock.enter_context(output_lock(self.path))
            check_output(self.path, force)  # again, under the lock
            if resume:
                self._reopen(attrs)
            else:
                self._create(attrs, force)
        except BaseException:
            self._lock.close()
            raise

    def _create(self, attrs: dict, force: bool) -> None:
        check_output(self.partial, force=True)  # a device or a folder by that name is refused
        if self.partial.exists():
            if not force:
                raise OutputError(
                    f"{self.partial} exists: a run was interrupted; continue it with --resume (resume=True in Python), "
                    "or give --force (force=True in Python) to discard it and start again"
                )
            self.partial.unlink()
        try:
            self._file = h5py.File(self.partial, "x", rdcc_nbytes=0)  # exclusive: never truncates another run's file
        except (FileExistsError, BlockingIOError) as exc:
            raise OutputError(f"{self.partial} is being written by another run; nothing was changed ({exc})") from None
        except OSError as exc:
            self.partial.unlink(missing_ok=True)  # ours: HDF5 created it before its first write failed
            raise OutputError(f"cannot create {self.partial}: {os_reason(exc)}") from None
        try:
            group = self._file.create_group("channels", track_order=True)  # read back in recorded order
            for name, unit in self.units.items():
                ds = group.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8", chunks=(CHUNK,))
                ds.attrs["unit"] = unit
            for key, value in attrs.items():
                self._file.attrs[key] = _attr(value)
            self._file.attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat()
            self._file.attrs["complete"] = False
            self._file.flush()
        except (OSError, RuntimeError) as exc:
            self.abort("error")
            raise self._write_failed(exc) from None
        except BaseException:
            self.abort("error")
            raise

    def _reopen(self, attrs: dict) -> None:
        """Check an interrupted run's partial file (the same run, a checkpoint that fits), then
        copy it and roll the copy back to the checkpoint; the partial file itself is only read."""
        if not self.partial.exists():
            raise OutputError(f"nothing to resume: {self.partial} does not exist; run without --resume to start")
        check_output(self.partial, force=True)
        self.checkpoint = self._checked_partial(attrs)
        self.rows = self._start_rows = self.checkpoint["rows"]
        self.writing.unlink(missing_ok=True)  # the copy of an earlier resume that was killed (we hold the lock)
        try:
            shutil.copyfile(self.partial, self.writing)
            self._file = h5py.File(self.writing, "r+", rdcc_nbytes=0)
            for name in self.units:
                self._file["channels"][name].resize((self.rows,))
        except (OSError, RuntimeError) as exc:
            self.abort("error")
            raise OutputError(
                f"cannot resume {self.partial}: copying it to continue failed ({os_reason(exc)}); it is kept as it "
                "was (a resumed run needs free space for a copy of it)"
            ) from None

    def _checked_partial(self, attrs: dict) -> dict:
        """The checkpoint of the partial file, after checking it is the same run."""
        try:
            f = h5py.File(self.partial, "r")
        except OSError as exc:
            raise OutputError(
                f"{self.partial} cannot be opened ({os_reason(exc)}): it was interrupted before its first checkpoint "
                f"and is damaged; {ADVICE}"
            ) from None
        try:
            with f:
                for key in SAME_RUN:
                    if f.attrs.get(key) != _attr(attrs[key]):
                        differs = config_difference(key, f.attrs.get(key), attrs[key])
                        raise OutputError(f"{self.partial} is a different run ({differs}); {ADVICE}")
                return read_checkpoint(f, self.units, self.total_rows)
        except OutputError:
            raise
        except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
            raise OutputError(f"{self.partial} is damaged ({exc}); {ADVICE}") from None

    def _write_failed(self, exc: Exception) -> OutputError:
        return OutputError(f"cannot write {self.partial}: {os_reason(exc)} (is the disk full?)")

    def _guarded(self, write, *args) -> None:
        """Run the HDF5 ``write``; a failure becomes one :class:`OutputError`, raised only after
        the h5py objects of the failed call are released: h5py prints a traceback for each object
        of a file whose write failed, which is silenced here (the error line says it all)."""
        with contextlib.redirect_stderr(io.StringIO()):
            try:
                write(*args)
                return
            except (OSError, RuntimeError) as exc:
                failure = self._write_failed(exc)
            gc.collect()
        raise failure

    def save_checkpoint(self, arrays: dict, attrs: dict) -> None:
        """Store the run's state (nested dict of arrays, and scalar/JSON attributes) with the rows
        written so far, and flush. The new checkpoint replaces the old one only once it is written.

        Parameters
        ----------
        arrays : dict
            Nested dict of arrays, stored as groups and datasets.
        attrs : dict
            Scalar or JSON-text attributes of the checkpoint.

        Raises
        ------
        OutputError
            If the file cannot be written (a full disk).
        """
        self._write()
        self._guarded(self._save_checkpoint, arrays, attrs)
        self.checkpoint = {"rows": self.rows}

    def _save_checkpoint(self, arrays: dict, attrs: dict) -> None:
        f = self._file
        assert f is not None  # open until close()
        if "checkpoint.new" in f:
            del f["checkpoint.new"]
        group = f.create_group("checkpoint.new")
        _write_tree(group, arrays)
        for key, value in (attrs | {"rows": self.rows}).items():
            group.attrs[key] = value
        f.flush()
        group.attrs["written"] = True
        f.flush()
        if "checkpoint" in f:
            del f["checkpoint"]
        f.move("checkpoint.new", "checkpoint")
        f.flush()

    def append(self, block: dict[str, np.ndarray]) -> None:
        """Append equal-length arrays, one per channel; they reach the disk in whole chunks.

        Parameters
        ----------
        block : dict of str to numpy.ndarray
            Channel -> samples (every channel of ``units``), in the channel's unit.

        Raises
        ------
        OutputError
            If the file cannot be written (a full disk).
        """
        self._pending.append({name: np.asarray(block[name], dtype=float) for name in self.units})
        self._pending_rows += len(next(iter(block.values())))
        if self._pending_rows >= CHUNK:
            self._write(flush_all=False)

    def _write(self, flush_all: bool = True) -> None:
        """Write the pending rows: whole chunks only, or everything (``flush_all``)."""
        if not self._pending_rows:
            return
        data = {name: np.concatenate([b[name] for b in self._pending]) for name in self.units}
        n = self._pending_rows if flush_all else (self._pending_rows // CHUNK) * CHUNK
        self._guarded(self._write_rows, data, n)
        self.rows += n
        rest = self._pending_rows - n
        self._pending = [{name: data[name][n:] for name in self.units}] if rest else []
        self._pending_rows = rest

    def _write_rows(self, data: dict[str, np.ndarray], n: int) -> None:
        assert self._file is not None  # open until close()
        group = self._file["channels"]
        for name in self.units:
            ds = group[name]
            ds.resize((self.rows + n,))
            ds[self.rows :] = data[name][:n]
        self._file.flush()

    def _finish(self, attrs: dict) -> None:
        f = self._file
        assert f is not None  # open until close()
        for key in CHECKPOINTS:
            if key in f:
                del f[key]
        _write_events(f, self.units)
        for key, value in attrs.items():
            f.attrs[key] = _attr(value)
        f.attrs["complete"] = True
        f.close()

    def close(self, force: bool = False, attrs: dict | None = None) -> Path:
        """Add the run's closing ``attrs``, mark complete, close and rename into place.

        Parameters
        ----------
        force : bool
            Replace a result file that appeared while the run was written.
        attrs : dict, optional
            Root attributes to add; dicts and lists are stored as JSON.

        Returns
        -------
        Path
            The result file.

        Raises
        ------
        OutputError
            If the file cannot be written, does not read back whole, or its place is taken.
        """
        self._write()
        self._guarded(self._finish, attrs or {})
        try:
            self._read_back()
            check_output(self.path, force)  # appeared while the run was written, or became a device
            os.replace(self.writing, self.path)
        except OutputError:
            raise
        except (OSError, RuntimeError) as exc:
            raise self._write_failed(exc) from None
        if self.resumed:
            self.partial.unlink(missing_ok=True)
        self._lock.close()
        return self.path

    def _read_back(self) -> None:
        """Check the closed file reads back whole (a write error HDF5 did not report shows here)."""
        try:
            with h5py.File(self.writing, "r") as f:
                lengths = {name: f["channels"][name].shape[0] for name in self.units}
                complete = bool(f.attrs.get("complete", False))
        except (OSError, KeyError, RuntimeError) as exc:
            raise OutputError(f"cannot write {self.partial}: it does not read back ({os_reason(exc)})") from None
        wrong = {name: n for name, n in lengths.items() if n != self.rows}
        if wrong or not complete:
            raise OutputError(
                f"cannot write {self.partial}: it does not read back whole (channels {sorted(wrong)} hold other than "
                f"{self.rows} rows, or it is not marked complete)"
            )

    def abort(self, why: str = "error") -> None:
        """Close after a failure and decide what stays.

        ``why`` is ``"interrupted"`` (Ctrl-C), ``"io"`` (a write error, such as a full disk) or
        ``"error"`` (anything else). A new run keeps its partial file when interrupted or stopped
        by a write error after a checkpoint that reads back; a resumed run keeps the partial file
        as it was, or, when interrupted after a later checkpoint, its copy in its place.

        Parameters
        ----------
        why : str
            ``"interrupted"``, ``"io"`` or ``"error"``.
        """
        with contextlib.redirect_stderr(io.StringIO()), contextlib.suppress(Exception):
            if self._file is not None:  # closing a file whose disk is full can fail
                self._file.close()
        self._file = None
        with contextlib.redirect_stderr(io.StringIO()):
            gc.collect()  # release its h5py objects now, their complaints silenced
        try:
            self._settle(why)
        finally:
            self._lock.close()

    def _settle(self, why: str) -> None:
        ahead = self.checkpoint is not None and self.checkpoint["rows"] > self._start_rows
        if self.resumed:
            if why == "interrupted" and ahead and _resumable(self.writing, self.units, self.total_rows):
                os.replace(self.writing, self.partial)
            else:
                self.writing.unlink(missing_ok=True)
        elif not (why in ("interrupted", "io") and ahead and _resumable(self.partial, self.units, self.total_rows)):
            self.partial.unlink(missing_ok=True)

    @property
    def kept_rows(self) -> int | None:
        """Rows of the checkpoint the partial file holds after :meth:`abort` (None: no partial file)."""
        if self.partial.exists():
            with contextlib.suppress(Exception), h5py.File(self.partial, "r") as f:
                return read_checkpoint(f, self.units, self.total_rows)["rows"]
        return None


def _memory_bytes() -> int:
    """Physical memory of this machine, bytes."""
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _read_channels(f: h5py.File, path: Path) -> tuple[dict, dict]:
    """The channel vectors and units of a run file, each checked before it is read."""
    if not isinstance(f.get("channels"), h5py.Group):
        raise OutputError(f"{path} is not a tendonvib run file (no /channels group)")
    data, units, total = {}, {}, 0
    for name, ds in f["channels"].items():
        if not isinstance(ds, h5py.Dataset) or ds.ndim != 1 or ds.dtype.kind not in "fiu":
            raise OutputError(f"{path} is damaged: channel {name!r} is not a vector of numbers")
        total += ds.size * ds.dtype.itemsize
        if total > _memory_bytes() // 2:
            raise OutputError(
                f"{path}: channel {name!r} declares {ds.size:,} samples; the channels would need "
                f"{total / 2**30:.3g} GiB, more than half this machine's memory (is the file damaged?)"
            )
        data[name], units[name] = ds[()], str(ds.attrs.get("unit", ""))
    return data, units


def _write_events(f: h5py.File, units: dict[str, str]) -> None:
    """The events tables (:mod:`tendonvib.cosim.events`) of the channels on disk, as
    ``/events/<kind>/<column>`` with a ``unit`` attribute (computed at the end, so that a resumed
    run writes the same tables)."""
    kinds = event_kinds(units)
    if not kinds:
        return
    names = {"time_s", *(n for kind in kinds for n in (kind + COUNT_SUFFIX, *columns_of(kind, units)))}
    channels = {name: f["channels"][name][()] for name in units if name in names}
    if "events" in f:
        del f["events"]
    group = f.create_group("events")
    for kind, table in event_tables(channels, units).items():
        sub = group.create_group(kind)
        for column, values in table.items():
            if column != "units":
                sub.create_dataset(column, data=values).attrs["unit"] = table["units"][column]


def _read_events(f: h5py.File) -> dict:
    """The events tables of a run file, as :func:`tendonvib.cosim.events.event_tables` gives them."""
    tables = {}
    for kind, group in f["events"].items() if isinstance(f.get("events"), h5py.Group) else ():
        tables[kind] = {column: ds[()] for column, ds in group.items()}
        tables[kind]["units"] = {column: str(ds.attrs.get("unit", "")) for column, ds in group.items()}
    return tables


def read_run(path: Path | str) -> Channels:
    """Read a result file written by :class:`Recorder` (``tendonvib run``) as :class:`~tendonvib.channels.Channels`.

    Parameters
    ----------
    path : path
        The HDF5 result file.

    Returns
    -------
    Channels
        Its channels with their units, and its root attributes (JSON ones decoded), with
        ``events`` when it holds events tables (:mod:`tendonvib.cosim.events`).

    Raises
    ------
    OutputError
        If the file does not exist, is not a readable run file, or is damaged.
    """
    path = Path(path)
    if not path.is_file():
        raise OutputError(f"result file {path} " + ("is a folder" if path.is_dir() else "does not exist"))
    try:
        with h5py.File(path, "r") as f:
            data, units = _read_channels(f, path)
            attrs = {}
            for key, value in f.attrs.items():
                if isinstance(value, str) and value[:1] in "{[":
                    value = json.loads(value)
                attrs[key] = value.item() if isinstance(value, np.generic) else value
            events = _read_events(f)
            if events:
                attrs["events"] = events
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"{path} is not a readable HDF5 file: {exc}") from None
    except ValueError as exc:
        raise OutputError(f"{path} is damaged: an attribute is not valid JSON ({exc})") from None
    return Channels(data, units, attrs, path)
