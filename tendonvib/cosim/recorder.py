"""Result files: one HDF5 file per run, every channel with its unit, and the run's configuration.

Layout::

    /channels/<name>     float64 [n]   attribute "unit"
    attributes of /      config (JSON), fmu_sha256 (JSON), seed, versions (JSON),
                         daq_rate_hz, physics_step_s, created_utc, complete

Channels stream to disk in blocks (chunked, resizable datasets), so memory stays bounded.
The file is written as ``<name>.partial`` and renamed when the run completes; a failed run
removes it. A run with checkpoints that is interrupted keeps its ``.partial`` file, with the
state of its last checkpoint, so that it can be resumed; nothing else is ever left behind.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from tendonvib.errors import TendonvibError


def partial_path(path: Path) -> Path:
    """The temporary name a result file has while it is written."""
    return path.with_name(path.name + ".partial")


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
    """

    def __init__(self, path: Path | str, units: dict[str, str], attrs: dict, resume: bool = False):
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.units = dict(units)
        self.rows = 0
        self.checkpoint = None
        if resume and self.partial.is_file():
            self._reopen(attrs)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self.partial, "w")
        group = self._file.create_group("channels")
        for name, unit in self.units.items():
            ds = group.create_dataset(name, shape=(0,), maxshape=(None,), dtype="f8", chunks=(65536,))
            ds.attrs["unit"] = unit
        for key, value in attrs.items():
            self._file.attrs[key] = json.dumps(value) if isinstance(value, dict | list) else value
        self._file.attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat()
        self._file.attrs["complete"] = False

    def _reopen(self, attrs: dict) -> None:
        """Open an interrupted run's partial file, check it is the same run, roll back to its checkpoint."""
        self._file = h5py.File(self.partial, "r+")
        for key in ("config", "fmu_sha256", "seed"):
            stored = self._file.attrs.get(key)
            expected = json.dumps(attrs[key]) if isinstance(attrs[key], dict | list) else attrs[key]
            if stored != expected:
                self._file.close()
                raise TendonvibError(f"{self.partial} is a different run ({key} differs); remove it to start afresh")
        if "checkpoint" in self._file:
            blob = self._file["checkpoint"][()]
            self.checkpoint = pickle.loads(blob.tobytes())
            self.rows = int(self.checkpoint["rows"])
        for name in self.units:
            self._file["channels"][name].resize((self.rows,))

    def save_checkpoint(self, state: dict) -> None:
        """Store the run's state with the rows written so far, and flush the file."""
        state = dict(state, rows=self.rows)
        if "checkpoint" in self._file:
            del self._file["checkpoint"]
        self._file.create_dataset("checkpoint", data=np.void(pickle.dumps(state)))
        self._file.flush()
        self.checkpoint = state

    def append(self, block: dict[str, np.ndarray]) -> None:
        """Append equal-length arrays, one per channel."""
        n = len(next(iter(block.values())))
        group = self._file["channels"]
        for name in self.units:
            ds = group[name]
            ds.resize((self.rows + n,))
            ds[self.rows :] = block[name]
        self.rows += n

    def close(self) -> Path:
        """Mark complete, close and rename into place."""
        if "checkpoint" in self._file:
            del self._file["checkpoint"]
        self._file.attrs["complete"] = True
        self._file.close()
        os.replace(self.partial, self.path)
        return self.path

    def abort(self, keep: bool = False) -> None:
        """Close; delete the partial file unless ``keep`` and a checkpoint exists (a run to resume)."""
        try:
            self._file.close()
        finally:
            if not (keep and self.checkpoint is not None):
                self.partial.unlink(missing_ok=True)


@dataclass
class RunData:
    """A run read back: channels (name -> array), their units, and the attributes."""

    channels: dict[str, np.ndarray]
    units: dict[str, str]
    attrs: dict = field(default_factory=dict)

    @property
    def config(self) -> dict:
        return self.attrs.get("config", {})

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]


def read_run(path: Path | str) -> RunData:
    """Read a result file written by :class:`Recorder` (``tendonvib run``)."""
    path = Path(path)
    if not path.is_file():
        raise TendonvibError(f"result file {path} does not exist")
    try:
        with h5py.File(path, "r") as f:
            if "channels" not in f:
                raise TendonvibError(f"{path} is not a tendonvib run file (no /channels group)")
            channels = {name: ds[()] for name, ds in f["channels"].items()}
            units = {name: str(ds.attrs.get("unit", "")) for name, ds in f["channels"].items()}
            attrs = {}
            for key, value in f.attrs.items():
                if isinstance(value, str) and value[:1] in "{[":
                    value = json.loads(value)
                attrs[key] = value.item() if isinstance(value, np.generic) else value
    except OSError as exc:
        raise TendonvibError(f"{path} is not a readable HDF5 file: {exc}") from None
    return RunData(channels, units, attrs)
