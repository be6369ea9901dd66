"""Read recordings: CSV, MAT (scipy.io, as Simulink/QuaRC users save them; v7.3 through h5py),
HDF5, and tendonvib's own run files.

A column is named by its header (or MAT/HDF5 variable name) or by its 0-based index. The
sampling rate comes from a time column or is given; time stamps must be uniform, or be
resampled onto a uniform grid on request.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import scipy.io

from tendonvib.errors import TendonvibError

TIME_NAMES = ("time_s", "time", "t", "Time")


class RecordingError(TendonvibError):
    """A recording cannot be used; the message names the file and the reason."""


@dataclass
class Recording:
    """Columns of one recording (name -> 1-D array) and their units where known."""

    path: Path
    columns: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)

    def column(self, key: str | int) -> tuple[str, np.ndarray]:
        """A column by name, or by index (an int, or a string of digits)."""
        names = list(self.columns)
        if isinstance(key, int) or (isinstance(key, str) and key.isdigit() and key not in self.columns):
            i = int(key)
            if not 0 <= i < len(names):
                raise RecordingError(f"{self.path}: no column {i} (it has {len(names)})")
            return names[i], self.columns[names[i]]
        if key not in self.columns:
            raise RecordingError(f"{self.path}: no column {key!r} (columns: {', '.join(names)})")
        return key, self.columns[key]

    def time_column(self) -> str | None:
        return next((n for n in TIME_NAMES if n in self.columns), None)


def _read_csv(path: Path) -> Recording:
    with open(path, newline="", encoding="utf-8") as f:
        sample = f.read(4096)
        f.seek(0)
        try:
            dialect = csv.Sniffer().sniff(sample, delimiters=",;\t ")
        except csv.Error:
            dialect = csv.excel
        rows = [r for r in csv.reader(f, dialect) if r and any(c.strip() for c in r)]
    if not rows:
        raise RecordingError(f"{path}: the file is empty")

    def numeric(row):
        try:
            [float(c) for c in row]
            return True
        except ValueError:
            return False

    header = None if numeric(rows[0]) else [c.strip() for c in rows[0]]
    body = rows[1:] if header else rows
    width = len(header) if header else len(body[0])
    try:
        data = np.array([[float(c) for c in r] for r in body], dtype=float)
    except ValueError as exc:
        raise RecordingError(f"{path}: a value is not a number ({exc})") from None
    if data.ndim != 2 or data.shape[1] != width:
        raise RecordingError(f"{path}: rows have different numbers of columns")
    names = header or [str(i) for i in range(width)]
    units = {}
    clean = []
    for name in names:  # "name [unit]" or "name (unit)"
        for o, c in ("[]", "()"):
            if name.endswith(c) and o in name:
                base, unit = name[: name.rindex(o)].strip(), name[name.rindex(o) + 1 : -1]
                units[base] = unit
                name = base
                break
        clean.append(name)
    return Recording(path, {n: data[:, i] for i, n in enumerate(clean)}, units)


def _read_mat(path: Path) -> Recording:
    try:
        mat = scipy.io.loadmat(path, squeeze_me=True)
    except NotImplementedError:  # MATLAB v7.3 is HDF5
        return _read_hdf5(path)
    except Exception as exc:
        raise RecordingError(f"{path}: not a readable MAT file ({exc})") from None
    columns = {}
    for name, value in mat.items():
        if name.startswith("__"):
            continue
        arr = np.asarray(value)
        if arr.dtype.kind in "fiu" and arr.ndim == 1:
            columns[name] = arr.astype(float)
        elif arr.dtype.kind in "fiu" and arr.ndim == 2:  # a matrix: one column per signal (QuaRC "To File")
            a = arr if arr.shape[0] >= arr.shape[1] else arr.T
            for i in range(a.shape[1]):
                columns[f"{name}[{i}]"] = a[:, i].astype(float)
    if not columns:
        raise RecordingError(f"{path}: no numeric vectors in the MAT file")
    return Recording(path, columns)


def _read_hdf5(path: Path) -> Recording:
    columns, units = {}, {}
    try:
        with h5py.File(path, "r") as f:
            root = f["channels"] if "channels" in f else f

            def visit(name, obj):
                if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu" and obj.ndim >= 1:
                    data = np.asarray(obj[()], dtype=float)
                    data = data.ravel() if data.ndim > 1 and min(data.shape) == 1 else data
                    if data.ndim == 1:
                        columns[name] = data
                        if "unit" in obj.attrs:
                            units[name] = str(obj.attrs["unit"])

            root.visititems(visit)
    except OSError as exc:
        raise RecordingError(f"{path}: not a readable HDF5 file ({exc})") from None
    if not columns:
        raise RecordingError(f"{path}: no numeric 1-D datasets")
    return Recording(path, columns, units)


def read_recording(path: Path | str) -> Recording:
    """Read a CSV, MAT or HDF5 recording (or a ``tendonvib run`` result file)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: the file does not exist")
    suffix = path.suffix.lower()
    if suffix in (".csv", ".txt", ".tsv"):
        return _read_csv(path)
    if suffix == ".mat":
        return _read_mat(path)
    if suffix in (".h5", ".hdf5", ".hdf", ".nc"):
        return _read_hdf5(path)
    raise RecordingError(f"{path}: unknown file type {suffix!r} (CSV, MAT or HDF5)")


def uniform_signals(
    rec: Recording, names: list[str | int], fs_hz: float | None = None, resample: bool = False, rtol: float = 1e-3
) -> tuple[float, dict[str, np.ndarray]]:
    """The named columns on a uniform time grid, and the sampling rate.

    The rate comes from the recording's time column, or from ``fs_hz`` if it has none.
    Non-uniform time stamps are an error unless ``resample``: then every column is linearly
    interpolated onto a uniform grid at the median sampling interval.
    """
    picked = {}
    for key in names:
        name, data = rec.column(key)
        bad = np.count_nonzero(~np.isfinite(data))
        if bad:
            raise RecordingError(f"{rec.path}: column {name!r} has {bad} NaN or infinite samples")
        picked[name] = data
    tname = rec.time_column()
    if tname is None:
        if fs_hz is None:
            raise RecordingError(f"{rec.path}: no time column ({', '.join(TIME_NAMES)}); give the sampling rate")
        if not fs_hz > 0:
            raise RecordingError(f"sampling rate must be positive, got {fs_hz}")
        return float(fs_hz), picked
    t = rec.columns[tname]
    if not np.all(np.isfinite(t)):
        raise RecordingError(f"{rec.path}: the time column {tname!r} has NaN or infinite values")
    dt = np.diff(t)
    if dt.size == 0 or np.any(dt <= 0):
        raise RecordingError(f"{rec.path}: the time column {tname!r} does not increase")
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > rtol * step:
        if not resample:
            raise RecordingError(
                f"{rec.path}: time stamps are not uniform (steps from {dt.min():.6g} to {dt.max():.6g} s); "
                "use --resample to interpolate onto a uniform grid"
            )
        grid = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step)) + 1)
        picked = {n: np.interp(grid, t, v) for n, v in picked.items()}
    if fs_hz is not None and abs(fs_hz * step - 1) > rtol:
        raise RecordingError(f"{rec.path}: --fs {fs_hz} Hz disagrees with the time column ({1 / step:.6g} Hz)")
    return 1.0 / step, picked
