"""Read recordings: CSV, MAT (scipy.io, as Simulink/QuaRC users save them; v7.3 through h5py),
HDF5, and tendonvib's own run files, into :class:`~tendonvib.channels.Channels`.

CSV. The delimiter (comma, semicolon, tab or white space) and the header are found from the
first 64 kB; the numbers are parsed by ``numpy.loadtxt`` (its C parser), so reading costs
about what loadtxt costs and the columns share one array. Header rows are optional: a row of
names (``name [unit]`` or ``name (unit)`` give units; a ``#`` comment row of names, as
numpy.savetxt writes it, counts too), optionally followed by a row of units. Text must be
UTF-8 unless another ``encoding`` is given (``--encoding latin-1``).

MAT and HDF5. Every numeric vector is a channel; a matrix is split into ``name[i]`` columns
along its shorter side. HDF5 datasets carry their unit in a ``unit`` attribute; a run file's
root attributes (its ``config`` among them) come along in ``Channels.attrs``. Each dataset's
declared size is checked before it is read: datasets that together need more memory as float64
than this process can have (the machine's memory, or a lower address-space limit) are refused,
naming the dataset and its size, instead of failing to allocate.

Time. A column is the time when it is named so (``time_s``, ``time``, ``t``, ...) or, failing
that, when it is a strictly increasing first column (not one of the signals asked for);
``time_column`` names it, ``"none"`` means there is none and the rate must be given. It is in
s unless its unit says otherwise (ms, µs, min, h: converted) or, without a unit, its name ends
in ``_ms`` or ``_us``. Time stamps must be uniform, or be resampled onto a uniform grid on
request.

Units. The units of the columns used are read by :mod:`tendonvib.units` when they
are used (:func:`uniform_signals`): an unknown one (``furlong``, ``x-axis``) is an error naming
it and the column, a time column's must be a time; a column without a unit has none.

Checks before any work (:func:`uniform_signals`, :func:`check_complete`): no NaN or inf
samples, magnitudes within :data:`MAGNITUDE_RANGE` (:func:`check_magnitude`), and a run file
marked incomplete (an interrupted run's ``.partial`` file) only when asked for.
"""

from __future__ import annotations

import json
import os
import re
import resource
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from tendonvib import units as _units
from tendonvib.channels import TIME_NAMES, Channels
from tendonvib.checks import real
from tendonvib.errors import ConfigError, RecordingError

__all__ = [
    "MAGNITUDE_RANGE",
    "check_complete",
    "check_magnitude",
    "memory_limit",
    "read_recording",
    "uniform_signals",
]

_HEAD_BYTES = 1 << 16
_DELIMITERS = (",", ";", "\t", None)
_HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf", ".nc")
#: The range of a signal's largest magnitude: a signal beyond it is refused before any work.
#: The bounds follow from the narrowest number format of the estimate. The input's period is
#: found from its autocorrelation in single precision (frf.detect_period): the power |X|^2 of
#: an FFT of up to 2^20 samples of amplitude A sums to about 2e12 A^2, which must stay below
#: float32's largest number 3.4e38 (A below about 1e13), and A^2 must stay above its smallest
#: normal number 1.2e-38 (A above about 1e-19); 1e10 and 1e-15 keep three and four decades
#: from those. The double-precision steps are farther from their limits (1.8e308, 2.2e-308):
#: the coherence holds fourth powers of the spectra, at most about 1e76 for 1e9 samples, and
#: the FRF is the ratio of the two signals, at most 1e25.
MAGNITUDE_RANGE = (1e-15, 1e10)


def _split(line: str, delimiter: str | None) -> list[str]:
    """The fields of a line; one empty field after a trailing delimiter (as spreadsheets and
    LabVIEW write rows) is not a field."""
    fields = [c.strip().strip('"').strip("'").strip() for c in (line.split(delimiter) if delimiter else line.split())]
    return fields[:-1] if delimiter and len(fields) > 1 and fields[-1] == "" else fields


def _numeric(fields: list[str]) -> bool:
    if not fields or any(c == "" for c in fields):
        return False
    try:
        for c in fields:
            float(c)
    except ValueError:
        return False
    return True


def _name_and_unit(name: str) -> tuple[str, str]:
    for o, c in ("[]", "()"):
        if name.endswith(c) and o in name:
            return name[: name.rindex(o)].strip(), name[name.rindex(o) + 1 : -1].strip()
    return name, ""


def _decode_head(path: Path, encoding: str) -> list[str]:
    with open(path, "rb") as f:
        head = f.read(_HEAD_BYTES)
    if b"\x00" in head:
        raise RecordingError(f"{path}: not a text file (it holds NUL bytes); give a CSV text, MAT or HDF5 file")
    truncated = len(head) == _HEAD_BYTES
    try:
        text = head.decode(encoding)
    except UnicodeDecodeError as exc:
        if truncated and exc.start >= len(head) - 4:  # a character cut at the end of the sample
            text = head[: exc.start].decode(encoding)
        else:
            raise RecordingError(
                f"{path}: not {encoding} text (byte 0x{head[exc.start]:02x} at offset {exc.start}); "
                'if it is Latin-1 or Windows-1252 text, give encoding="latin-1"'
            ) from None
    except LookupError:
        raise RecordingError(f"unknown text encoding {encoding!r} (encoding)") from None
    lines = text.splitlines()
    if truncated and lines:
        lines = lines[:-1]  # possibly cut
    return lines


def _layout(path: Path, lines: list[str]):
    """(delimiter, index of the first data line, header lines)."""
    best = fallback = None  # fallback: a row of numbers whose next rows do not all follow it
    for delimiter in _DELIMITERS:
        for i, line in enumerate(lines):
            if not line.strip() or line.lstrip()[:1] in "#%":
                continue
            fields = _split(line, delimiter)
            if _numeric(fields):
                if fallback is None or len(fields) > fallback[2]:
                    fallback = (delimiter, i, len(fields))
                following = [ln for ln in lines[i + 1 : i + 6] if ln.strip() and ln.lstrip()[:1] not in "#%"]
                if all(
                    len(_split(ln, delimiter)) == len(fields) and _numeric(_split(ln, delimiter)) for ln in following
                ):
                    if best is None or len(fields) > best[2]:
                        best = (delimiter, i, len(fields))
                break
    best = best or fallback  # then loadtxt names the value that does not fit
    if best is None:
        raise RecordingError(
            f"{path}: no rows of numbers found (delimiters tried: comma, semicolon, tab, space; "
            "decimal commas are not supported)"
        )
    delimiter, first, width = best
    header = []
    for number, line in enumerate(lines[:first], start=1):
        stripped = line.strip()
        if not stripped:
            continue
        comment = stripped[0] in "#%"
        fields = _split(stripped.lstrip("#%").strip(), delimiter)
        if len(fields) != width:
            continue
        if any(_numeric([field]) for field in fields):  # names and units hold no numbers
            if comment:
                continue
            raise RecordingError(
                f"{path}, line {number}: {stripped!r} is neither a row of names or units nor a row of numbers"
            )
        header.append(fields)
    return delimiter, first, width, header


def _file_line(path: Path, encoding: str, first: int, row: int) -> int | None:
    """1-based line of the file holding data row ``row`` (0-based, counted as loadtxt counts
    them: after ``first`` skipped lines, without blank and comment lines)."""
    with open(path, encoding=encoding, errors="replace") as f:
        count = -1
        for number, line in enumerate(f, start=1):
            if number > first and line.split("#", 1)[0].strip():
                count += 1
                if count == row:
                    return number
    return None


def _loadtxt_error(path: Path, encoding: str, first: int, message: str) -> str:
    """loadtxt's error said with the file's line number and without its own advice."""
    bad_value = re.search(r"could not convert string (.*) to float\d* at row (\d+), column (\d+)", message)
    if bad_value:
        line = _file_line(path, encoding, first, int(bad_value[2]))
        return f"{path}, line {line}, column {bad_value[3]}: {bad_value[1]} is not a number"
    width = re.search(r"number of columns changed from (\d+) to (\d+) at row (\d+)", message)
    if width:
        line = _file_line(path, encoding, first, int(width[3]) - 1)  # this row loadtxt counts from 1
        return f"{path}, line {line}: {width[2]} values, where the rows before it have {width[1]}"
    return f"{path}: {message} (a value that is not a number, or a row of another width)"


def _read_csv(path: Path, encoding: str = "utf-8") -> Channels:
    lines = _decode_head(path, encoding)
    if not any(line.strip() for line in lines):
        raise RecordingError(f"{path}: the file is empty")
    delimiter, first, width, header = _layout(path, lines)
    trailing = delimiter is not None and lines[first].rstrip("\r\n ").endswith(delimiter)
    try:
        data = np.loadtxt(
            path,
            delimiter=delimiter,
            skiprows=first,
            comments="#",
            encoding=encoding,
            ndmin=2,
            quotechar='"',
            usecols=range(width) if trailing else None,  # the empty field after a trailing delimiter
        )
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{path}: not {encoding} text ({exc.reason} at byte {exc.start} of a block); "
            'if it is Latin-1 or Windows-1252 text, give encoding="latin-1"'
        ) from None
    except ValueError as exc:
        raise RecordingError(_loadtxt_error(path, encoding, first, str(exc))) from None
    if data.shape[0] == 0:
        raise RecordingError(f"{path}: no data rows")
    units: dict[str, str] = {}
    if header:
        names: list[str] = []
        for raw in header[0]:
            name, unit = _name_and_unit(raw)
            names.append(name or f"column {len(names)}")
            if unit:
                units[names[-1]] = unit
        if len(header) > 1:  # a row of units under the names
            for name, unit in zip(names, header[1], strict=True):
                units.setdefault(name, _name_and_unit(unit)[1] or unit.strip("[]()"))
        seen = set()
        for i, n in enumerate(names):
            if n in seen:
                names[i] = f"{n}[{i}]"
            seen.add(names[i])
    else:
        names = [str(i) for i in range(width)]
    return Channels({n: data[:, i] for i, n in enumerate(names)}, units, attrs={"format": "csv"}, path=path)


def _matrix_columns(name: str, arr: np.ndarray, columns: dict, transpose: bool = False) -> None:
    if arr.ndim == 1:
        columns[name] = arr.astype(float, copy=False)
    elif arr.ndim == 2:
        a = arr.T if transpose else arr
        if min(a.shape) == 1:
            columns[name] = a.ravel().astype(float, copy=False)
            return
        a = a if a.shape[0] >= a.shape[1] else a.T
        for i in range(a.shape[1]):
            columns[f"{name}[{i}]"] = a[:, i].astype(float)


def _read_mat(path: Path) -> Channels:
    import scipy.io

    try:
        mat = scipy.io.loadmat(path, squeeze_me=True)
    except NotImplementedError:  # MATLAB v7.3 is HDF5
        return _read_hdf5(path)
    except Exception as exc:
        raise RecordingError(f"{path}: not a readable MAT file ({exc})") from None
    columns: dict[str, np.ndarray] = {}
    for name, value in mat.items():
        if name.startswith("__"):
            continue
        arr = np.asarray(value)
        if arr.dtype.kind in "fiu":
            _matrix_columns(name, arr, columns)
    if not columns:
        raise RecordingError(f"{path}: no numeric vectors in the MAT file (structs and cells are not read)")
    return Channels(columns, attrs={"format": "mat"}, path=path)


def memory_limit() -> int | None:
    """Bytes this process can allocate at most: the machine's memory, or the address-space
    limit (``ulimit -v``) if it is lower; None where neither is known."""
    limits = []
    try:
        limits.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError):
        pass
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft != resource.RLIM_INFINITY:
        limits.append(soft)
    return min(limits) if limits else None


def _binary_size(n: float) -> str:
    """``7.28 TiB``: a byte count in binary units."""
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB")
    i = 0
    while n >= 1024 and i < len(units) - 1:
        n, i = n / 1024, i + 1
    return f"{n:.0f} B" if i == 0 else f"{n:.3g} {units[i]}"


class _Budget:
    """The memory the channels of one recording may take as float64, spent dataset by dataset."""

    def __init__(self, path: Path):
        self.path, self.limit, self.spent = path, memory_limit(), 0

    def spend(self, name: str, samples: int) -> None:
        """Count a dataset of ``samples`` values, or refuse it before it is read."""
        need = 8 * samples
        if self.limit is not None and self.spent + need > self.limit:
            before = f", {_binary_size(self.spent + need)} with the datasets before it" if need <= self.limit else ""
            raise RecordingError(
                f"{self.path}: dataset {name!r} holds {samples:,} samples ({_binary_size(need)} as float64){before}, "
                f"more than the {_binary_size(self.limit)} of memory this process can use; identify reads whole "
                "channels into memory: give a recording of fewer samples"
            )
        self.spent += need


def _read_hdf5(path: Path) -> Channels:
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    attrs: dict[str, Any] = {}
    budget = _Budget(path)
    try:
        with h5py.File(path, "r") as f:
            matlab = f.userblock_size > 0 or any("MATLAB_class" in obj.attrs for obj in f.values())
            root = f["channels"] if "channels" in f else f
            for key, value in f.attrs.items():
                if isinstance(value, bytes):
                    value = value.decode("utf-8", "replace")
                if isinstance(value, str) and value[:1] in "{[":
                    try:
                        value = json.loads(value)
                    except ValueError:
                        pass
                attrs[key] = value.item() if isinstance(value, np.generic) else value

            def visit(name, obj):
                if name.startswith("#") or not isinstance(obj, h5py.Dataset):
                    return
                cls = obj.attrs.get("MATLAB_class", b"")
                if (cls.decode() if isinstance(cls, bytes) else str(cls)) in ("char", "logical", "cell", "struct"):
                    return
                if obj.dtype.kind in "fiu" and obj.ndim >= 1:
                    budget.spend(name, int(obj.size))
                    before = len(columns)
                    try:
                        data = np.asarray(obj[()], dtype=float)
                    except MemoryError:
                        raise RecordingError(
                            f"{path}: dataset {name!r} ({int(obj.size):,} samples) does not fit in memory"
                        ) from None
                    _matrix_columns(name, data, columns, transpose=matlab)
                    if "unit" in obj.attrs and len(columns) == before + 1:
                        unit = obj.attrs["unit"]
                        units[name] = unit.decode() if isinstance(unit, bytes) else str(unit)

            root.visititems(visit)
    except OSError as exc:
        raise RecordingError(f"{path}: not a readable HDF5 file ({exc})") from None
    if not columns:
        raise RecordingError(f"{path}: no numeric 1-D datasets")
    attrs.setdefault("format", "hdf5")
    return Channels(columns, units, attrs=attrs, path=path)


def read_recording(path: Path | str, encoding: str = "utf-8") -> Channels:
    """Read a CSV, MAT or HDF5 recording (or a ``tendonvib run`` result file).

    Parameters
    ----------
    path : path
        The file; its format from its content and suffix.
    encoding : str
        Text encoding of a CSV file (e.g. ``"latin-1"``).

    Returns
    -------
    Channels
        Its columns by name, their units, and a run's configuration.

    Raises
    ------
    RecordingError
        A file that cannot be read, naming it and the line or column.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: the file does not exist" if not path.exists() else f"{path}: not a file")
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt", ".tsv", ".dat"):
        return _read_csv(path, encoding)
    if suffix == ".mat":
        return _read_mat(path)
    if suffix in _HDF5_SUFFIXES or (suffix == ".partial" and Path(path.stem).suffix.lower() in _HDF5_SUFFIXES):
        return _read_hdf5(path)  # a .partial file: the run file of a run under way or interrupted
    raise RecordingError(f"{path}: unknown file type {suffix!r} (CSV, TXT, MAT or HDF5)")


def check_complete(rec: Channels, allow_incomplete: bool = False) -> str | None:
    """Refuse a run file marked incomplete (its ``complete`` attribute false: a run interrupted
    or still under way) unless ``allow_incomplete``.

    Parameters
    ----------
    rec : Channels
        The recording (:func:`read_recording`).
    allow_incomplete : bool
        Accept an incomplete run.

    Returns
    -------
    str or None
        For an incomplete run that is allowed, a note saying how much of the run it holds (its
        samples against the configured duration); None for a complete run or a recording that
        is no run file.

    Raises
    ------
    RecordingError
        If the run is incomplete and ``allow_incomplete`` is false.
    """
    if "complete" not in rec.attrs or bool(rec.attrs["complete"]):
        return None
    where = str(rec.path) if rec.path is not None else "the data"
    extent = _extent(rec)
    if not allow_incomplete:
        raise RecordingError(
            f"{where} is an incomplete run (its 'complete' attribute is false: the run was interrupted or is under "
            f"way); it holds {extent}. Continue the run with tendonvib run --resume, or identify what there is with "
            "allow_incomplete=True"
        )
    return f"an incomplete run: the file holds {extent}"


def _extent(rec: Channels) -> str:
    """``12,000 of the 1,200,000 samples configured (0.6 of 60 s, 1 %)``: how much of its run a run file holds."""
    rows = min((x.size for x in rec.data.values()), default=0)
    config = rec.config if isinstance(rec.config, dict) else {}
    duration = config.get("duration_s", 1.0)  # the default of a system without one
    rate: Any = rec.attrs.get("daq_rate_hz")  # checked below
    try:
        duration, rate = float(duration), float(rate)
        expected = int(duration * rate + 1e-9)
    except (TypeError, ValueError, OverflowError):
        return f"{rows:,} samples (its configured duration is not known)"
    if not expected > 0:
        return f"{rows:,} samples (its configured duration is not known)"
    return (
        f"{rows:,} of the {expected:,} samples configured ({rows / rate:.4g} of {duration:.4g} s, "
        f"{100 * rows / expected:.3g} %)"
    )


def find_time_column(rec: Channels, exclude=(), time_column: str | int | None = None) -> str | None:
    """The time column: ``time_column`` if given (``"none"``: no time column), else one named as
    time, else a strictly increasing first column that is not in ``exclude``."""
    if time_column is not None:
        if str(time_column).lower() == "none":
            return None
        try:
            return rec.column(time_column)[0]
        except RecordingError as exc:
            raise RecordingError(f"{exc} (time_column)") from None
    named = rec.time_column()
    if named is None:
        lower = {n.lower(): n for n in rec.data}
        named = next((lower[n.lower()] for n in TIME_NAMES if n.lower() in lower), None)
    if named is not None:
        return named
    first = next(iter(rec.data), None)
    if first is None or first in exclude or len(rec.data) < 2:
        return None
    t = rec.data[first]
    if t.size > 1 and np.all(np.isfinite(t[:2])) and np.all(np.diff(t) > 0):
        return first
    return None


def _column_unit(rec: Channels, name: str, advice: str = "") -> _units.Unit:
    """The unit of column ``name`` as the recording gives it, or a RecordingError naming it and
    the column (and ending with ``advice``)."""
    try:
        return _units.parse_unit(rec.units.get(name, ""))
    except ConfigError as exc:
        raise RecordingError(f"{rec.path}: column {name!r}: {exc}{advice}") from None


def _time_factor(rec: Channels, name: str) -> float:
    """Seconds per unit of the time column ``name``: from its unit, else from a name ending in
    ``_ms`` or ``_us``, else 1."""
    unit = _column_unit(rec, name)
    if unit.known:
        if unit.kind != "time":
            raise RecordingError(
                f"{rec.path}: the time column {name!r} is in {unit.name}, a unit of {unit.kind}, not of time "
                '(s, ms, µs, min, h); give time_column to name the time column, or time_column="none"'
            )
        return unit.to_si
    for suffix, factor in (("_ms", 1e-3), ("_us", 1e-6)):
        if name.lower().endswith(suffix):
            return factor
    return 1.0


def check_magnitude(name: str, data: np.ndarray, where: str = "") -> None:
    """Refuse the signal ``name`` if its largest magnitude is outside :data:`MAGNITUDE_RANGE`
    (an all-zero signal passes), with the magnitude found.

    Parameters
    ----------
    name : str
        The column's name, for the message.
    data : numpy.ndarray
        Its samples, in its unit.
    where : str
        Where it comes from (a file), to start the message; empty: nothing.

    Raises
    ------
    RecordingError
        Naming the column, its largest magnitude and the bound it is beyond.
    """
    peak = max(float(data.max()), -float(data.min())) if data.size else 0.0  # no copy of the column
    low, high = MAGNITUDE_RANGE
    if peak > high:
        beyond, advice = f"above {high:g}: its spectra would overflow", "a larger unit (m rather than nm)"
    elif 0 < peak < low:
        beyond, advice = f"below {low:g}: its spectra would underflow", "a smaller unit (µm rather than m)"
    else:
        return
    raise RecordingError(
        f"{where + ': ' if where else ''}column {name!r} reaches {peak:.3g} at most in magnitude, {beyond}; give it "
        f"in {advice} or scaled by a power of ten"
    )


def _check_signal(rec: Channels, name: str, data: np.ndarray, declared: str | None) -> None:
    """Refuse a signal with NaN or inf samples, magnitudes outside :data:`MAGNITUDE_RANGE`, or
    (unless its unit is ``declared``) a unit in the recording that is not read."""
    bad = np.count_nonzero(~np.isfinite(data))
    if bad:
        raise RecordingError(f"{rec.path}: column {name!r} has {bad} NaN or infinite samples")
    if declared is None:
        _column_unit(rec, name, "; or declare its unit (input_unit, output_unit)")
    check_magnitude(name, data, str(rec.path) if rec.path is not None else "")


def uniform_signals(
    rec: Channels,
    names: list[str | int],
    fs_hz: float | None = None,
    resample: bool = False,
    rtol: float = 1e-3,
    time_column: str | int | None = None,
    declared_units: dict[str, str | None] | None = None,
) -> tuple[float, dict[str, np.ndarray]]:
    """The named columns on a uniform time grid (contiguous float arrays), and the sampling rate.

    Each column is checked first (:func:`_check_signal`): finite samples, magnitudes within
    :data:`MAGNITUDE_RANGE`, and a unit that is read.

    Parameters
    ----------
    rec : Channels
        The recording.
    names : list of str or int
        The columns, by name or 0-based index.
    fs_hz : float, optional
        Sampling rate, Hz, when the recording has no time column (:func:`find_time_column`).
    resample : bool
        Interpolate non-uniform time stamps (else an error) linearly onto a uniform grid at
        the median sampling interval.
    rtol : float
        Largest relative spread of the time steps taken as uniform.
    time_column : str or int, optional
        The time column (``"none"``: there is none); default: found by name or order.
    declared_units : dict, optional
        Column name -> unit replacing the recording's (None: the recording's).
    """
    if fs_hz is not None:
        fs_hz = real("sampling rate (fs_hz)", fs_hz, positive=True, unit="Hz")
    picked = {}
    for key in names:
        name, data = rec.column(key)
        _check_signal(rec, name, data, (declared_units or {}).get(name))
        picked[name] = np.ascontiguousarray(data, dtype=float)
    tname = find_time_column(rec, exclude=set(picked), time_column=time_column)
    if tname is not None and tname in picked:
        raise RecordingError(
            f'{rec.path}: column {tname!r} is the time column; give time_column to name another (or time_column="none")'
        )
    if tname is None:
        if fs_hz is None:
            raise RecordingError(
                f"{rec.path}: no time column (none named {', '.join(TIME_NAMES[:4])}, ... and the first column "
                "does not increase); give the sampling rate with fs_hz, or the time column with time_column"
            )
        return fs_hz, picked
    t = rec.data[tname]
    factor = _time_factor(rec, tname)
    if not np.all(np.isfinite(t)):
        raise RecordingError(f"{rec.path}: the time column {tname!r} has NaN or infinite values (time_column)")
    dt = np.diff(t)
    if factor != 1.0:
        dt *= factor
    if dt.size == 0 or not dt.min() > 0:
        raise RecordingError(
            f"{rec.path}: the time column {tname!r} does not increase; give time_column to name another column, "
            'or time_column="none" with fs_hz'
        )
    step = float(np.median(dt))
    if max(dt.max() - step, step - dt.min()) > rtol * step:
        if not resample:
            raise RecordingError(
                f"{rec.path}: time stamps are not uniform (steps from {dt.min():.6g} to {dt.max():.6g} s); "
                "use resample=True to interpolate onto a uniform grid"
            )
        ts = t * factor
        grid = ts[0] + step * np.arange(int(np.floor((ts[-1] - ts[0]) / step)) + 1)
        picked = {n: np.interp(grid, ts, v) for n, v in picked.items()}
    if fs_hz is not None and abs(fs_hz * step - 1) > rtol:
        raise RecordingError(
            f"{rec.path}: fs_hz={fs_hz:g} Hz disagrees with the time column {tname!r} ({1 / step:.6g} Hz); "
            'leave out fs_hz, or give time_column="none" if that column is not time'
        )
    return 1.0 / step, picked
