"""Channels with units: what a simulation returns, what a run file holds and what a lab
recording is read into. One kind of object for all three.

``Channels`` is a read-only mapping from a channel name to a 1-D float array, with the unit
of every channel and the attributes the data came with (for a run: its configuration, the
FMUs' SHA-256, the versions; for a recording: the file it was read from).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tendonvib.checks import suggestion
from tendonvib.errors import RecordingError

__all__ = ["TIME_NAMES", "Channels"]

#: Names by which a time column is recognised, s.
TIME_NAMES = ("time_s", "time", "t", "Time", "TIME", "t_s")


@dataclass
class Channels(Mapping):
    """Named channels (name -> 1-D array), their units and attributes.

    The parameters are kept as attributes of the same names.

    Parameters
    ----------
    data : dict
        Channel name -> array, in recording order.
    units : dict, optional
        Channel name -> unit string (``""`` where unknown).
    attrs : dict, optional
        Where the data came from: for a run, ``config``, ``fmu_sha256``, ``seed``, ``versions``,
        ``daq_rate_hz``, ``physics_step_s``, ``created_utc``, ``complete``, ``wall_s``.
    path : Path or None, optional
        The file the channels were read from or written to.

    Examples
    --------
    >>> import numpy as np
    >>> ch = Channels({"time_s": np.array([0.0, 0.1]), "x_m": np.array([1.0, 2.0])}, {"x_m": "m"})
    >>> ch.time_column(), ch.units["x_m"], len(ch)
    ('time_s', 'm', 2)
    """

    data: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    path: Path | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(
                f"no channel {name!r}{suggestion(name, self.data)} (channels: {', '.join(self.data)})"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.data)

    def __len__(self) -> int:
        return len(self.data)

    @property
    def config(self) -> dict:
        """The configuration the data were made with (a run's system), or {}."""
        return self.attrs.get("config", {})

    def column(self, key: str | int) -> tuple[str, np.ndarray]:
        """A channel by name, or by 0-based index.

        Parameters
        ----------
        key : str or int
            A channel name, or a 0-based column index (an int, or a string of digits that is
            not a name).

        Returns
        -------
        name : str
            The channel's name.
        values : numpy.ndarray
            The channel's samples, in the channel's unit (``units[name]``).

        Raises
        ------
        RecordingError
            There is no such channel, or the index is out of range.
        """
        names = list(self.data)
        where = str(self.path) if self.path is not None else "the data"
        if isinstance(key, int) or (isinstance(key, str) and key.isdigit() and key not in self.data):
            i = int(key)
            if not 0 <= i < len(names):
                raise RecordingError(f"{where}: no column {i} (it has {len(names)}: {', '.join(names)})")
            return names[i], self.data[names[i]]
        if key not in self.data:
            raise RecordingError(f"{where}: no column {key!r}{suggestion(key, names)} (columns: {', '.join(names)})")
        return key, self.data[key]

    def time_column(self) -> str | None:
        """The name of the time column, if the data have one by name.

        Returns
        -------
        str or None
            The first of :data:`TIME_NAMES` that is a channel, or None.
        """
        return next((n for n in TIME_NAMES if n in self.data), None)
