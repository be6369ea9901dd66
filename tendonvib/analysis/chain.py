"""The known response between the plant's displacement and a recorded channel that identification
divides out: the rig's signal path (:class:`tendonvib.cosim.rig.Rig`) in the channel's units.

A :class:`MeasurementChain` is ``H(s) D(z)``: a continuous rational part ``H(s) = num / den``
and an optional discrete part ``D(z)`` (second-order sections at the DAQ rate). The fit then
models the recorded channel as ``G(s) H(s) D(z)`` (with the hold of a DAC-held command
applied to ``G H``; see :mod:`tendonvib.analysis.fit`) and reports the plant G alone.

Chains, from the plant's displacement in the channel's length unit (mm unless given):

``acceleration``
    ``c s^2``: an accelerometer channel (c converts units, e.g. 1 / 9.80665 for g).
``analog``, ``digital``
    The rig's analog or digital path (Fig. 1(c): the conditioning board, then the analog double
    integrator, or the ADC and the section II-D cascade), times the channel's calibration.

The rig is built from a run file's configuration when the recording is one (its ``config``
attribute: component parameters, the integrating block's options, the DAQ rate, the channel's
record scale), and otherwise from the Modelica start values and the paper's integrator, with
the circuit's design calibration (1 V per mm) or an integrator output in the channel's unit.
"""

from __future__ import annotations

from tendonvib.cosim.rig import ANALOG_DESIGN_V_PER_M, MeasurementChain, Rig
from tendonvib.errors import ConfigError

__all__ = [
    "CHAINS",
    "MeasurementChain",
    "acceleration_chain",
    "analog_chain",
    "chain_for",
    "digital_chain",
    "is_chain_file",
]

CHAINS = ("none", "analog", "digital")


def is_chain_file(chain) -> bool:
    """Whether ``chain`` names a chain calibration file (a path, or a name ending in ``.json``)
    rather than one of :data:`CHAINS`.

    Parameters
    ----------
    chain : str, path, dict or MeasurementChain
        The ``chain`` argument of identification (a dict: a calibration's content).

    Returns
    -------
    bool

    Examples
    --------
    >>> is_chain_file("chain.json"), is_chain_file("analog")
    (True, False)
    """
    from pathlib import PurePath

    if isinstance(chain, dict):
        return True
    return isinstance(chain, PurePath) or (isinstance(chain, str) and chain.lower().endswith(".json"))


def acceleration_chain(factor: float = 1.0) -> MeasurementChain:
    """``factor s^2``: an acceleration channel of a displacement plant.

    Parameters
    ----------
    factor : float
        The channel's unit per (displacement unit per s^2).

    Returns
    -------
    MeasurementChain
        The chain ``factor s^2``.

    Examples
    --------
    >>> acceleration_chain(2.0).continuous([1.0])  # -(2 pi)^2 * 2 at 1 Hz
    array([-78.95683521+0.j])
    """
    return MeasurementChain("acceleration", (float(factor), 0.0, 0.0), (1.0,), parameters={"factor": factor})


def _length_factor(unit: str) -> float:
    """Metres per ``unit`` (a length; mm otherwise)."""
    from tendonvib.units import parse_unit

    u = parse_unit(unit)
    return u.to_si if u.kind == "length" else 1e-3


def _design_scale(kind: str, unit: str, per_m: float) -> tuple[float, str]:
    """A channel without a record: the analog integrator's volts at its design calibration (1 V per
    mm) in ``unit``, or the digital integrator's metres in ``unit``."""
    if kind == "analog":
        if unit in ("V", ""):
            return 1.0, "the integrator's volts (no unit given)"
        return (1 / ANALOG_DESIGN_V_PER_M) / per_m, "1 V per mm (the circuit's design)"
    return 1.0 / per_m, f"an integrator output in {unit or 'mm'}"


def chain_for(
    kind: str, fs_hz: float | None, config: dict | None, channel: str, unit: str, file: str | None = None
) -> MeasurementChain:
    """The ``kind`` chain of ``channel``, with the run's configuration if it has one.

    Parameters
    ----------
    kind : str
        ``"analog"`` or ``"digital"``.
    fs_hz : float or None
        Sampling rate of the recording, Hz (None: the analog path, which needs none).
    config : dict or None
        The run's configuration (None: the nominal rig).
    channel : str
        The recorded channel.
    unit : str
        Its displacement unit (a length; mm otherwise).
    file : str, optional
        The file ``config`` is stored in, for messages.

    Returns
    -------
    MeasurementChain
        Plant displacement in ``unit`` -> the channel.

    Raises
    ------
    ConfigError
        If ``kind`` is unknown, or the run's configuration records the channel from another path.
    """
    if kind not in ("analog", "digital"):
        raise ConfigError(f"chain (kind) must be one of {', '.join(CHAINS)}, got {kind!r}")
    rig = Rig.from_config(config, file, fs_hz) if config else Rig.nominal(fs_hz)
    per_m = _length_factor(unit)
    record = rig.records.get(channel)
    if record is None:
        scale, where = _design_scale(kind, unit, per_m)
    else:
        if record.path in ("analog", "digital") and record.path != kind:
            origin = record.path
            raise ConfigError(
                f'in the run\'s configuration {channel!r} comes from the {origin} integrator; give chain="{origin}"'
            )
        if record.path is not None and record.path != kind:
            raise ConfigError(f'{channel!r} is recorded from {record.source}, not through an integrator: chain="none"')
        scale, where = rig.calibration(channel)["scale"], record.provenance
    chain = rig.path(kind).scaled(scale, "scale", where)
    return chain.scaled(per_m, "m_per_unit", f"the displacement in {unit or 'mm'}")


def analog_chain(config: dict | None = None, channel: str = "", unit: str = "mm") -> MeasurementChain:
    """The analog path: plant displacement in ``unit`` (a length; mm by default) -> the channel.

    With a run configuration, the channel's record ``scale`` (its value per volt of the
    integrator's output) is used; without one, the circuit's design of 1 V per mm.

    Parameters
    ----------
    config : dict, optional
        The run's configuration.
    channel : str
        The recorded channel.
    unit : str
        The displacement's unit (a length; mm by default).

    Returns
    -------
    MeasurementChain
        The analog path (:func:`chain_for`).
    """
    return chain_for("analog", None, config, channel, unit)


def digital_chain(fs_hz: float, config: dict | None = None, channel: str = "", unit: str = "mm") -> MeasurementChain:
    """The digital path at ``fs_hz``: plant displacement in ``unit`` -> the channel.

    With a run configuration: the integrating block's order, cut-off and sensitivity, and the
    channel's record scale. Without one: the paper's order 2 and 1 Hz, a sensitivity equal to
    the conditioning's declared gain to the ADC, and an output in ``unit``.

    Parameters
    ----------
    fs_hz : float
        Sampling rate of the recording, Hz.
    config : dict, optional
        The run's configuration.
    channel : str
        The recorded channel.
    unit : str
        The displacement's unit (a length; mm by default).

    Returns
    -------
    MeasurementChain
        The digital path (:func:`chain_for`).
    """
    return chain_for("digital", fs_hz, config, channel, unit)
