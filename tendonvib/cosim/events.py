"""The events table of a run: the FMUs' state events (impacts), as their models record them.

An FMU with ``when`` clauses (:mod:`tendonvib.fmus.events`) handles its events inside
``fmi2DoStep``, located to 1e-13 s; what it knows about them reaches the master as outputs that
the model keeps piecewise constant (states with ``der = 0`` set by ``reinit``): a counter, the
time of the last event and any value at it (``Valve.BouncingMass``: ``impact_count``,
``impact_time``, ``impact_v``). A system records them as channels named after one event kind:
``<kind>_count`` and any ``<kind>_<column>``; every record ``<kind>_count`` makes an events
table ``<kind>`` with one row per DAQ sample at which the count rose:

``sample_s``
    the DAQ instant that first saw it (s);
``count``
    the counter there;
``missed``
    events of the kind the DAQ did not see separately (the counter rose by more than one within
    one DAQ period: only the last one's values are in the row);
``<column>``
    the value of record ``<kind>_<column>`` there, in its unit: the exact event time and values,
    as the model recorded them at the last event of the kind.

The run file keeps them as ``/events/<kind>/<column>`` (:mod:`tendonvib.cosim.recorder`), and
:func:`tendonvib.cosim.master.simulate` and :func:`tendonvib.cosim.recorder.read_run` return them
in ``attrs["events"]``. A table is computed from the recorded channels, so a resumed run gets
the same one as an uninterrupted run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tendonvib.errors import ConfigError

__all__ = ["COUNT_SUFFIX", "check_coupling", "columns_of", "event_kinds", "event_tables"]

COUNT_SUFFIX = "_count"


def event_kinds(names) -> list[str]:
    """The event kinds of a run's record names: every ``<kind>_count`` gives ``<kind>``.

    Parameters
    ----------
    names : iterable of str
        Record (channel) names.

    Returns
    -------
    list of str
        The kinds, in the order of their counts.

    Examples
    --------
    >>> event_kinds(["time_s", "impact_count", "impact_v", "_count"])
    ['impact']
    """
    return [n[: -len(COUNT_SUFFIX)] for n in names if n.endswith(COUNT_SUFFIX) and len(n) > len(COUNT_SUFFIX)]


def columns_of(kind: str, names) -> list[str]:
    """The record names that are columns of ``kind``'s table (``<kind>_<column>``, not its count).

    Parameters
    ----------
    kind : str
        An event kind (:func:`event_kinds`).
    names : iterable of str
        Record (channel) names.

    Returns
    -------
    list of str
        The full record names ``<kind>_<column>``.

    Examples
    --------
    >>> columns_of("impact", ["impact_count", "impact_time", "impact_v", "x"])
    ['impact_time', 'impact_v']
    """
    prefix = kind + "_"
    return [n for n in names if n.startswith(prefix) and n != kind + COUNT_SUFFIX and n[len(prefix) :]]


def event_tables(
    channels: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None
) -> dict[str, dict[str, Any]]:
    """The events tables of recorded ``channels`` (name -> samples, with ``time_s``), see the module.

    Columns whose unit is known (``units``) keep it in the returned ``"units"`` entry of each
    table: ``{"sample_s": "s", "count": "1", "missed": "1", column: unit, ...}``.

    Parameters
    ----------
    channels : mapping of str to numpy.ndarray
        Record name -> samples, with ``time_s`` (s).
    units : mapping of str to str, optional
        Record name -> unit.

    Returns
    -------
    dict
        Kind -> table: column -> values at the rows where the count rose, and ``"units"``.

    Examples
    --------
    >>> import numpy as np
    >>> t = event_tables({"time_s": np.array([0.0, 0.1, 0.2]), "hit_count": np.array([0.0, 2.0, 2.0])})
    >>> t["hit"]["sample_s"].tolist(), t["hit"]["missed"].tolist()
    ([0.1], [1.0])
    """
    tables = {}
    names = list(channels)
    for kind in event_kinds(names):
        count = np.asarray(channels[kind + COUNT_SUFFIX], dtype=float)
        previous = np.concatenate([[0.0], count[:-1]])
        rows = np.flatnonzero(count > previous)
        table = {
            "sample_s": np.asarray(channels["time_s"], dtype=float)[rows],
            "count": count[rows],
            "missed": count[rows] - previous[rows] - 1.0,
        }
        table_units = {"sample_s": "s", "count": "1", "missed": "1"}
        for name in columns_of(kind, names):
            column = name[len(kind) + 1 :]
            table[column] = np.asarray(channels[name], dtype=float)[rows]
            table_units[column] = (units or {}).get(name, "")
        tables[kind] = table | {"units": table_units}
    return tables


def check_coupling(fmus, coupling: str) -> None:
    """Refuse the exact coupling for an FMU with event indicators: its exponential-Euler Model
    Exchange stepping (:mod:`tendonvib.cosim.coupling`) does not handle state events, while each
    FMU's Co-Simulation step (``physics.coupling = "explicit"``) locates them.

    Parameters
    ----------
    fmus : iterable of FMUComponent
        The system's FMUs (:class:`~tendonvib.cosim.fmu_component.FMUComponent`).
    coupling : str
        ``physics.coupling``: ``"exact"`` or ``"explicit"``.

    Raises
    ------
    ConfigError
        If the coupling is exact and an FMU declares event indicators.
    """
    if coupling != "exact":
        return
    for component in fmus:
        md = getattr(component, "model_description", None)
        n = int(getattr(md, "numberOfEventIndicators", 0) or 0) if md is not None else 0
        if n:
            raise ConfigError(
                f"component {component.name!r} has {n} event indicators (state events), which the exact coupling "
                'does not handle: set physics.coupling = "explicit" (its Co-Simulation step locates the events)'
            )
