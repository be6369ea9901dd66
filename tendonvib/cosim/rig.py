"""The rig's signal path (Fig. 1(c) of the paper) as one object: what each recorded channel is,
from the cone displacement.

A :class:`Rig` holds the values the sensing is built from, each with its provenance:

* ``conditioning.<parameter>``: every parameter of ``Vibrator.AccelerometerConditioning`` (the
  accelerometers, the AD620 stages, the 0.488 Hz high-pass, the 250 Hz anti-alias low-pass with
  gain -10 and the gain-2 stage);
* ``integrator.<parameter>``: every parameter of ``Vibrator.AnalogDoubleIntegrator`` (three
  0.5 Hz high-passes, two lossy integrators);
* ``digital.order``, ``digital.fc_hz``, ``digital.sensitivity_V_per_mps2``: the section II-D
  integrator's Butterworth order and cut-off, and the ADC volts per m/s^2 it divides by;
* ``daq.rate_hz``: the DAQ rate, where the digital path runs.

For a path, or a recorded channel, it gives the response from the cone displacement x (m; the
base at rest), a :class:`MeasurementChain` ``H(s) D(z)`` with the values it used and their
provenance, and the channel's calibration (its scale factors). The paths:

``cone``
    ``1``: the cone position itself (an FMU's ``x_cone``).
``analog``
    ``s^2 S G_AD620 G_diff HP_c(s) HP(s)^3 LI(s)^2`` (V): accelerometer sensitivity and AD620
    gain ``1 + 2 R_stage1 / RG``, the unity-gain differential AD620, the 0.488 Hz buffered
    high-pass, then the analog double integrator (1 V per mm above its corners).
``adc``
    ``s^2 S G_AD620 G_diff HP_c(s) LP(s) G2`` (V): the conditioning's digital path to the ADC.
``adc_acceleration``
    ``adc / sensitivity`` (m/s^2): the acceleration the ADC measured, as the integrator sees it.
``digital``
    ``adc / sensitivity`` times the section II-D cascade ``D(z)`` at the DAQ rate (m).

The circuits' equations are :mod:`tendonvib.fmus.analytic`'s, the cascade is
:func:`tendonvib.signals.integration.double_integrator_sos`; tests/test_rig.py checks the paths
against the FMUs' linearisation. The cone channel's sensitivity and gain stand for the
differential acceleration (the two accelerometer channels are matched to 20 mV/g; the README's
values agree to 1e-5).

Built by :meth:`Rig.nominal` (the FMUs' start values, with given overrides) or
:meth:`Rig.from_config` (a system's configuration: a system file's, or a run file's stored one).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field, replace
from functools import cache
from typing import Any

import numpy as np

from tendonvib.checks import integer, real, suggestion, text
from tendonvib.cosim.system import Endpoint, System, parse_system
from tendonvib.errors import ConfigError, RecordingError
from tendonvib.fmus import analytic
from tendonvib.signals.integration import double_integrator_sos

__all__ = [
    "ANALOG_DESIGN_V_PER_M",
    "CONDITIONING",
    "INTEGRATING_BLOCKS",
    "INTEGRATOR",
    "PATHS",
    "MeasurementChain",
    "Record",
    "Rig",
    "sos_response",
    "start_values",
]

CONDITIONING = "Vibrator.AccelerometerConditioning"
INTEGRATOR = "Vibrator.AnalogDoubleIntegrator"
PATHS = ("cone", "analog", "adc", "adc_acceleration", "digital")
#: The analog double integrator's design: 1 V at its output per mm of displacement (models/README.md).
ANALOG_DESIGN_V_PER_M = 1e3
#: The blocks that integrate the ADC's acceleration channel (section II-D), and their displacement
#: output: the ``double_integrator`` block and the controllers that integrate it themselves
#: (:mod:`tendonvib.control.sensing`). Their ``acc`` output is the acceleration they divide.
INTEGRATING_BLOCKS = {
    "double_integrator": "out",
    "c_double_integrator": "out",
    "lockin_amplitude": "displacement",
    "c_lockin_amplitude": "displacement",
    "displacement_pid": "displacement",
}
#: The section II-D cascade's defaults, the paper's choice: Butterworth order 2, cut-off 1 Hz.
PAPER_DIGITAL = {k: v.default for k, v in inspect.signature(double_integrator_sos).parameters.items() if k != "fs_hz"}
PAPER_SOURCE = "the paper's integrator (section II-D: order 2, 1 Hz)"

_BOARD_GAIN = ("S_cone", "RG_cone", "ampCone.R_stage1", "RG_diff", "ampDiff.R_stage1", "R_hp", "C_hp")
_BOARD_ADC = ("R_lp_in", "R_lp_f", "C_lp_f", "R_g2_in", "R_g2_f")
_INTEGRATOR = ("R_hp", "C_hp", "R_in", "R_f", "C_f")


def sos_response(sos: np.ndarray, f_hz, fs_hz: float) -> np.ndarray:
    """Frequency response of second-order sections at ``z = exp(j 2 pi f / fs)``, complex.

    Each section is expanded around z = 1 (``w = 1/z - 1 = expm1(-j w T)``), which keeps full
    precision at the low ``w T`` of a 20 kHz loop, where the naive polynomial in z (as
    ``scipy.signal.sosfreqz`` evaluates it) loses up to 7 digits to cancellation.

    Parameters
    ----------
    sos : array_like
        Second-order sections ``[b0, b1, b2, a0, a1, a2]``, one per row.
    f_hz : array_like
        Frequencies, Hz.
    fs_hz : float
        Sampling rate of the sections, Hz.

    Returns
    -------
    numpy.ndarray
        The complex response at each frequency.

    Examples
    --------
    >>> complex(sos_response([[1.0, 1.0, 0.0, 2.0, 0.0, 0.0]], 0.0, 1000.0))
    (1+0j)
    """
    w = np.expm1(-2j * np.pi * np.asarray(f_hz, dtype=float) / fs_hz)[..., None]
    b0, b1, b2, a0, a1, a2 = np.asarray(sos, dtype=float).T
    num = (b0 + b1 + b2) + (b1 + 2 * b2) * w + b2 * w**2
    den = (a0 + a1 + a2) + (a1 + 2 * a2) * w + a2 * w**2
    return np.prod(num / den, axis=-1)


@dataclass(frozen=True)
class MeasurementChain:
    """A known response ``H(s) D(z)`` from a displacement to a recorded quantity.

    Parameters
    ----------
    name : str
        The path (``"analog"``, ``"digital"``, ...; ``"acceleration"`` for an accelerometer's s^2).
    num, den : tuple of float
        ``H(s)``, descending powers of s (s in rad/s).
    sos : array or None
        ``D(z)`` as second-order sections at ``fs_hz`` (None: no discrete part).
    fs_hz : float or None
        Rate of the discrete part, Hz.
    parameters : dict
        The values used, by name (``conditioning.R_hp``, ``digital.fc_hz``, ``scale``, ...).
    provenance : dict
        Where each of them came from, by the same names.
    """

    name: str
    num: tuple
    den: tuple
    sos: np.ndarray | None = None
    fs_hz: float | None = None
    parameters: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)

    @property
    def source(self) -> str:
        """Where the values came from, each origin once."""
        return "; ".join(dict.fromkeys(self.provenance.values()))

    def continuous(self, f_hz) -> np.ndarray:
        """H(j 2 pi f), complex.

        Parameters
        ----------
        f_hz : array_like
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            The continuous part's response, of ``f_hz``'s shape.

        Examples
        --------
        >>> complex(MeasurementChain("gain", (2.0,), (1.0,)).continuous(10.0))
        (2+0j)
        """
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def discrete(self, f_hz) -> np.ndarray:
        """D(exp(j 2 pi f / fs)), complex (1 without a discrete part).

        Parameters
        ----------
        f_hz : array_like
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            The discrete part's response, of ``f_hz``'s shape.
        """
        f = np.asarray(f_hz, dtype=float)
        if self.sos is None:
            return np.ones(f.shape, dtype=complex)
        assert self.fs_hz is not None  # the sections are at fs_hz
        return sos_response(self.sos, f, self.fs_hz)

    def response(self, f_hz) -> np.ndarray:
        """H(j 2 pi f) D(exp(j 2 pi f / fs)): the chain for a band-limited signal.

        Parameters
        ----------
        f_hz : array_like
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            The chain's complex response, of ``f_hz``'s shape.
        """
        return self.continuous(f_hz) * self.discrete(f_hz)

    def scaled(self, factor: float, name: str, where: str) -> MeasurementChain:
        """The chain times a scale factor ``factor``, listed as parameter ``name`` from ``where``.

        Parameters
        ----------
        factor : float
            The scale factor (multiplies ``num``).
        name : str
            Its name in ``parameters``.
        where : str
            Its provenance.

        Returns
        -------
        MeasurementChain
            A new chain.
        """
        return replace(
            self,
            num=tuple(np.asarray(self.num) * factor),
            parameters=self.parameters | {name: factor},
            provenance=self.provenance | {name: where},
        )

    def describe(self) -> dict:
        """For the JSON report."""
        out: dict[str, Any] = {"name": self.name, "source": self.source, "parameters": dict(self.parameters)}
        out["provenance"] = dict(self.provenance)
        if self.sos is not None:
            out["fs_hz"] = self.fs_hz
        return out


@dataclass(frozen=True)
class Record:
    """A recorded channel: ``scale`` times the path's output (None: not the sensing path), from ``source``.

    Parameters
    ----------
    name : str
        The channel, as ``[record]`` names it.
    source : str
        Its source endpoint, ``component.port``.
    path : str or None
        The sensing path it records.
    scale : float
        Channel unit per unit of the path's output.
    unit : str
        The channel's unit.
    provenance : str
        Where the scale came from.
    """

    name: str
    source: str
    path: str | None
    scale: float
    unit: str
    provenance: str


@dataclass(frozen=True)
class _Declared:
    start: float
    minimum: float | None
    maximum: float | None
    unit: str


@cache
def _declared(model: str) -> dict[str, _Declared]:
    """The Real parameters of a model's FMU (built or taken from the cache): start value, range, unit."""
    from fmpy import read_model_description

    from tendonvib.fmus import build_fmu

    def bound(value):
        return None if value is None else float(value)

    md = read_model_description(str(build_fmu(model)))
    return {
        v.name: _Declared(float(v.start), bound(v.min), bound(v.max), v.unit or "")
        for v in md.modelVariables
        if v.causality == "parameter" and v.start is not None and v.type == "Real"
    }


def start_values(model: str) -> dict[str, float]:
    """The parameters' start values of a model's FMU (built or taken from the cache).

    Parameters
    ----------
    model : str
        Modelica class path (``Vibrator.Conditioning``).

    Returns
    -------
    dict of str to float
        Parameter -> start value, SI units.
    """
    return {name: d.start for name, d in _declared(model).items()}


def _component(model: str, prefix: str, overrides, setting: str, where: str) -> tuple[dict, dict]:
    """``prefix.<parameter>`` values of a model: its start values, with ``overrides`` checked
    against the FMU (a known parameter, a number within its declared range)."""
    declared = _declared(model)
    values = {f"{prefix}.{k}": d.start for k, d in declared.items()}
    provenance = dict.fromkeys(values, f"Modelica start value ({model})")
    if overrides is None:
        return values, provenance
    if not isinstance(overrides, dict):
        raise ConfigError(f"{setting} must be a table of parameter values, got {overrides!r}")
    for key, value in overrides.items():
        d = declared.get(key)
        if d is None:
            raise ConfigError(f"{setting}: {key!r} is no parameter of {model}{suggestion(key, declared)}")
        values[f"{prefix}.{key}"] = real(f"{setting}.{key}", value, minimum=d.minimum, maximum=d.maximum, unit=d.unit)
        provenance[f"{prefix}.{key}"] = f"{where}{setting}.{key}"
    return values, provenance


class Rig:
    """The signal path of Fig. 1(c): component values with their provenance, and the responses
    from the cone displacement to each path and recorded channel (see the module's docstring).

    Parameters
    ----------
    values : dict
        ``conditioning.<p>``, ``integrator.<p>`` (SI units), ``digital.order``,
        ``digital.fc_hz`` (Hz), ``digital.sensitivity_V_per_mps2`` (V per m/s^2) and, for the
        digital path, ``daq.rate_hz`` (Hz).
    provenance : dict
        Where each value came from, by the same names.
    records : dict, optional
        Recorded channel name -> :class:`Record`.
    """

    def __init__(self, values: dict, provenance: dict, records: dict[str, Record] | None = None):
        unsourced = sorted(set(values) - set(provenance))
        if unsourced:
            raise ConfigError(f"the rig's values {', '.join(unsourced)} have no provenance")
        self.values = {k: _value(k, v) for k, v in values.items()}
        self.provenance = dict(provenance)
        self.records = dict(records or {})

    # -- construction --

    @classmethod
    def nominal(
        cls, fs_hz: float | None = None, *, conditioning=None, order=None, fc_hz=None, sensitivity=None, setting=""
    ) -> Rig:
        """The rig of the FMUs' start values (the Modelica sources; tendonvib/models/README.md).

        Parameters
        ----------
        fs_hz : float, optional
            DAQ rate of the digital path, Hz (None: no digital path).
        conditioning : dict, optional
            Parameter overrides of ``Vibrator.AccelerometerConditioning`` (FMU names, SI units),
            checked against the FMU: a known parameter, a number within its declared range.
        order, fc_hz : int, float, optional
            The section II-D cascade's Butterworth order and cut-off (Hz); default the paper's
            n = 2 at 1 Hz.
        sensitivity : float, optional
            ADC volts per m/s^2 the digital integration divides by; default the board's declared
            pass-band sensitivity (20 mV/g times 10 and 2).
        setting : str
            Prefix of the settings' names in messages and provenance (a controller's ``sensing``).

        Raises
        ------
        ConfigError
            Naming the setting that is wrong.
        """
        name = (setting + ".") if setting else ""
        values, provenance = _component(CONDITIONING, "conditioning", conditioning, f"{name}conditioning", "option ")
        values_i, provenance_i = _component(INTEGRATOR, "integrator", None, "", "")
        values |= values_i
        provenance |= provenance_i
        given = {"order": order, "fc_hz": fc_hz}
        for key, value in given.items():
            values[f"digital.{key}"] = PAPER_DIGITAL[key] if value is None else value
            provenance[f"digital.{key}"] = PAPER_SOURCE if value is None else f"option {name}{key}"
        _digital_checked(values, {k: f"{name}{k}" for k in given}, fs_hz)
        if sensitivity is None:
            sensitivity, where = _board(values), "the board's declared sensitivity (from its component values)"
        else:
            where = f"option {name}sensitivity_V_per_mps2"
        values["digital.sensitivity_V_per_mps2"] = sensitivity
        provenance["digital.sensitivity_V_per_mps2"] = where
        if fs_hz is not None:
            values["daq.rate_hz"], provenance["daq.rate_hz"] = fs_hz, "the sampling rate given"
        return cls(values, provenance)

    @classmethod
    def from_config(cls, config: dict, file: str | None = None, fs_hz: float | None = None) -> Rig:
        """The rig of a system's configuration: a system file's (:func:`~tendonvib.cosim.system.load_config`)
        or a run file's stored one.

        Every value read is checked: the system's structure (:func:`~tendonvib.cosim.system.parse_system`),
        the conditioning's and the analog integrator's parameters against their FMUs, the
        integrating block's order, cut-off and sensitivity (:data:`INTEGRATING_BLOCKS`; without
        one, the paper's integrator and the board's declared sensitivity).

        Parameters
        ----------
        config : dict
            The system's configuration.
        file : str, optional
            The run file it was stored in, for provenance and messages.
        fs_hz : float, optional
            The recording's sampling rate, Hz, which must be the configured DAQ rate.

        Raises
        ------
        ConfigError
            One, naming the setting that is wrong (without ``file``).
        RecordingError
            One, naming the file and the setting (with ``file``).
        """
        where = f"run configuration ({file}): " if file else "configuration: "
        try:
            return cls._from_system(parse_system(config), where, fs_hz)
        except ConfigError as exc:
            if file is None:
                raise
            raise RecordingError(f"{file}: its stored configuration: {exc}") from None

    @classmethod
    def drawn(cls, seed: int, config: dict | str = "multisine-encoder", fs_hz: float | None = None) -> Rig:
        """The rig that ``seed`` draws (:mod:`tendonvib.cosim.imperfections`) for a system: its
        component values as simulated, each drawn one's provenance ``"drawn, seed N"``.

        Parameters
        ----------
        seed : int
            The rig's seed (``rig = SEED`` in a system file, ``--rig SEED``).
        config : dict or str
            The system's configuration, or a ready system's name; its own ``rig`` is replaced.
        fs_hz : float, optional
            The recording's sampling rate, Hz (must be the configured DAQ rate).
        """
        from tendonvib.cosim.system import load_config

        config = dict(load_config(config) if isinstance(config, str) else config) | {"rig": seed}
        return cls._from_system(parse_system(config), "configuration: ", fs_hz, drawn=True)

    @classmethod
    def _from_system(cls, system: System, where: str, fs_hz: float | None, drawn: bool = False) -> Rig:
        if fs_hz is not None and abs(system.daq_rate_hz - fs_hz) > 1e-6 * fs_hz:
            raise ConfigError(f"the run's DAQ rate {system.daq_rate_hz:g} Hz differs from the recording's {fs_hz:g} Hz")
        names = {model: _only(system, model) for model in (CONDITIONING, INTEGRATOR)}
        _unchanged(system, names.values())
        values: dict[str, float] = {}
        provenance: dict[str, str] = {}
        for model, prefix in ((CONDITIONING, "conditioning"), (INTEGRATOR, "integrator")):
            name = names[model]
            overrides = _known(system, name, drawn) if name else None
            v, p = _component(model, prefix, overrides, f"components.{name}.parameters", where)
            values, provenance = values | v, provenance | p
            if drawn and name:
                assert system.rig is not None  # drawn: the configuration's rig is a seed
                applied = system.rig["applied"]
                provenance |= {f"{prefix}.{k.split('.', 1)[1]}": f"drawn, seed {system.rig['seed']}" for k in applied
                               if k.split(".", 1)[0] == name}  # fmt: skip
        given = "rate_hz" in system.config.get("daq", {})
        values["daq.rate_hz"] = system.daq_rate_hz
        provenance["daq.rate_hz"] = f"{where}daq.rate_hz" if given else f"{where}daq.rate_hz (not given: the default)"
        block = _integrating_block(system)
        _digital_options(system, block, names[CONDITIONING], values, provenance, where)
        records = {n: _record(system, spec, names, block, where) for n, spec in system.record.items()}
        return cls(values, provenance, records)

    # -- what it answers --

    def part(self, name: str) -> dict[str, float]:
        """The values of one part (``conditioning``, ``integrator``, ``digital``, ``daq``) by their own names.

        Parameters
        ----------
        name : str
            The part.

        Returns
        -------
        dict of str to float
            Its values without the ``<part>.`` prefix, SI units.
        """
        return _part(self.values, name)

    @property
    def adc_sensitivity(self) -> float:
        """The board's declared pass-band sensitivity to the ADC, V per m/s^2 (0.0408 for the paper's)."""
        return _board(self.values)

    def integrator_sos(self) -> np.ndarray:
        """The section II-D cascade at the DAQ rate (second-order sections, m/s^2 -> m)."""
        if "daq.rate_hz" not in self.values:
            raise ConfigError("the digital path needs the DAQ rate (give the recording's sampling rate)")
        v = self.values
        return double_integrator_sos(v["daq.rate_hz"], int(v["digital.order"]), v["digital.fc_hz"])

    def path(self, kind: str) -> MeasurementChain:
        """The response of a path from the cone displacement to its output (Fig. 1(c)).

        Parameters
        ----------
        kind : str
            One of :data:`PATHS` (see the module's docstring).

        Returns
        -------
        MeasurementChain
            Per m of cone displacement (base at rest): 1 (``cone``), V (``analog``, ``adc``),
            m/s^2 (``adc_acceleration``) or m (``digital``, with its cascade at the DAQ rate).
        """
        text("path", kind, PATHS)
        if kind == "cone":
            return MeasurementChain("cone", (1.0,), (1.0,))
        board = analytic.conditioning(self.part("conditioning"))
        s2 = (np.array([1.0, 0.0, 0.0]), np.array([1.0]))
        keys = [f"conditioning.{k}" for k in _BOARD_GAIN]
        if kind == "analog":
            integrator = analytic.analog_integrator(self.part("integrator"))
            num, den = analytic.series(s2, board["v_diff"]["a_cone"], integrator)
            return self._chain(kind, num, den, keys + [f"integrator.{k}" for k in _INTEGRATOR])
        num, den = analytic.series(s2, board["v_adc"]["a_cone"])
        keys += [f"conditioning.{k}" for k in _BOARD_ADC]
        if kind == "adc":
            return self._chain(kind, num, den, keys)
        num = num / self.values["digital.sensitivity_V_per_mps2"]
        keys.append("digital.sensitivity_V_per_mps2")
        if kind == "adc_acceleration":
            return self._chain(kind, num, den, keys)
        keys += ["digital.order", "digital.fc_hz", "daq.rate_hz"]
        return self._chain(kind, num, den, keys, self.integrator_sos())

    def record(self, name: str) -> Record:
        """A recorded channel, or a :class:`ConfigError` naming the recorded ones.

        Parameters
        ----------
        name : str
            The channel, as ``[record]`` names it.

        Returns
        -------
        Record
            The channel.

        Raises
        ------
        ConfigError
            If no channel has the name (with the nearest one).
        """
        if name not in self.records:
            known = ", ".join(self.records) or "none"
            raise ConfigError(f"no recorded channel {name!r}{suggestion(name, self.records)} (recorded: {known})")
        return self.records[name]

    def calibration(self, name: str) -> dict[str, float]:
        """A recorded channel's scale factors: ``scale`` (channel unit per unit of its path's
        output) and, for the ADC's acceleration and the digital path, ``sensitivity_V_per_mps2``.

        Parameters
        ----------
        name : str
            The channel, as ``[record]`` names it.

        Returns
        -------
        dict of str to float
            ``scale`` and, where it applies, ``sensitivity_V_per_mps2`` (V per m/s^2).

        Raises
        ------
        ConfigError
            If no channel has the name.
        """
        record = self.record(name)
        out = {"scale": record.scale}
        if record.path in ("adc_acceleration", "digital"):
            out["sensitivity_V_per_mps2"] = self.values["digital.sensitivity_V_per_mps2"]
        return out

    def channel(self, name: str) -> MeasurementChain:
        """A recorded channel's response: its path times its calibration's ``scale``.

        Parameters
        ----------
        name : str
            The channel, as the configuration's ``[record]`` names it.

        Returns
        -------
        MeasurementChain
            Per m of cone displacement, in the channel's unit; its ``parameters`` and
            ``provenance`` list every value used and where it came from.

        Raises
        ------
        ConfigError
            For a channel that is not recorded, or not from the sensing path (the command, the
            encoder).
        """
        record = self.record(name)
        if record.path is None:
            raise ConfigError(f"{name!r} is recorded from {record.source}, which is not on the sensing path")
        return self.path(record.path).scaled(self.calibration(name)["scale"], "scale", record.provenance)

    def _chain(self, kind: str, num, den, keys: list[str], sos=None) -> MeasurementChain:
        return MeasurementChain(
            kind,
            tuple(num),
            tuple(den),
            sos,
            None if sos is None else self.values["daq.rate_hz"],
            {k: self.values[k] for k in keys},
            {k: self.provenance[k] for k in keys},
        )


def _known(system: System, name: str, drawn: bool) -> dict:
    """A component's parameters as the system sets them: with the drawn rig's values (``drawn``),
    or without them (what a lab knows of its rig: the nominal values and its own settings)."""
    parameters = system.components[name].parameters
    if drawn or system.rig is None:
        return parameters
    applied = system.rig["applied"]
    return {k: v for k, v in parameters.items() if f"{name}.{k}" not in applied}


def _value(name: str, value) -> float | int:
    """A rig value checked: the integrator's order a positive integer, rates and the digital path's values positive."""
    if name == "digital.order":
        return integer(name, value, minimum=1)
    return real(name, value, positive=name.startswith(("daq.", "digital.")))


def _part(values: dict, prefix: str) -> dict[str, float]:
    return {k[len(prefix) + 1 :]: v for k, v in values.items() if k.startswith(prefix + ".")}


def _board(values: dict) -> float:
    return analytic.adc_sensitivity(_part(values, "conditioning"))


def _digital_checked(values: dict, settings: dict[str, str], fs_hz: float | None) -> None:
    """The integrator's order (a positive integer) and cut-off (positive, below Nyquist)."""
    values["digital.order"] = integer(settings["order"], values["digital.order"], minimum=1)
    fc = values["digital.fc_hz"] = real(settings["fc_hz"], values["digital.fc_hz"], positive=True, unit="Hz")
    if fs_hz is not None and not fc < fs_hz / 2:
        raise ConfigError(f"{settings['fc_hz']} = {fc:g} Hz must lie below the Nyquist frequency {fs_hz / 2:g} Hz")


def _only(system: System, model: str) -> str | None:
    """The one component of the system that is ``model``'s FMU (None: there is none)."""
    found = [n for n, c in system.components.items() if c.fmu == model]
    if len(found) > 1:
        raise ConfigError(f"the configuration has components {', '.join(found)} of {model}; cannot tell which")
    return found[0] if found else None


def _unchanged(system: System, names) -> None:
    """Refuse a run whose [[changes]] set a sensing component's parameter: it is not one linear path."""
    for change in system.changes:
        for component, parameter in change.parameters:
            if component in names:
                raise ConfigError(
                    f"changes: {component}.{parameter} changes at {change.at_s:g} s; the sensing path is not one "
                    "linear system over the run"
                )


def _integrating_block(system: System) -> str | None:
    """The block that ``adc.accel`` drives and integrates (:data:`INTEGRATING_BLOCKS`), or None."""
    accel = Endpoint("adc", "accel")
    found = sorted(
        {
            dst.component
            for src, dst in system.connections
            if src == accel and system.components.get(dst.component) is not None
            and system.components[dst.component].block in INTEGRATING_BLOCKS
        }
    )  # fmt: skip
    if len(found) > 1:
        raise ConfigError(f"adc.accel drives {' and '.join(found)}: cannot tell which one integrates it")
    return found[0] if found else None


def _digital_options(system: System, block: str | None, conditioning: str | None, values, provenance, where) -> None:
    """``digital.*`` from the integrating block's options (its own, or a controller's ``sensing``
    table), the paper's integrator where they are not given."""
    options, prefix = {}, f"components.{block}.options"
    if block is not None:
        options = system.components[block].options
        if "sensing" in options:
            options, prefix = options["sensing"], f"{prefix}.sensing"
            if not isinstance(options, dict):
                raise ConfigError(f"{prefix} must be a table, got {options!r}")
    for key in ("order", "fc_hz"):
        given = key in options
        values[f"digital.{key}"] = options[key] if given else PAPER_DIGITAL[key]
        provenance[f"digital.{key}"] = f"{where}{prefix}.{key}" if given else PAPER_SOURCE
    _digital_checked(values, {k: f"{prefix}.{k}" for k in ("order", "fc_hz")}, system.daq_rate_hz)
    key = "digital.sensitivity_V_per_mps2"
    values[key], provenance[key] = _sensitivity(system, block, conditioning, _board(values), where)


def _sensitivity(system: System, block: str | None, conditioning: str | None, declared: float, where: str):
    """(value, provenance) of the integrating block's ``sensitivity_V_per_mps2``: a number, or
    ``{ from = "<conditioning>.adc_sensitivity" }``, the board's ``declared`` one; without a
    block, the declared one."""
    if block is None:
        return declared, "the board's declared sensitivity (from its component values)"
    setting = f"components.{block}.options.sensitivity_V_per_mps2"
    given = system.components[block].options.get("sensitivity_V_per_mps2")
    if given is None:
        raise ConfigError(f"{setting} is missing")
    if not isinstance(given, dict):
        return real(setting, given, positive=True, unit="V/(m/s^2)"), f"{where}{setting}"
    output = f"{conditioning}.adc_sensitivity"
    if conditioning is None or set(given) != {"from"} or str(given["from"]).strip() != output:
        raise ConfigError(
            f'{setting} must be a number or {{ from = "<conditioning>.adc_sensitivity" }} naming the '
            f"system's {CONDITIONING} component, got {given!r}"
        )
    return declared, f'{where}{setting} = {{ from = "{output}" }}'


def _record(system: System, spec, names: dict, block: str | None, where: str) -> Record:
    """A record of the configuration, with the path it is taken from."""
    source = spec.source
    if source.component == "adc":  # the FMU output the ADC samples
        source = next((src for src, dst in system.connections if dst == source), source)
    path = None
    if source == Endpoint(str(names[INTEGRATOR]), "v_out"):
        path = "analog"
    elif source == Endpoint(str(names[CONDITIONING]), "v_adc"):
        path = "adc"
    elif block is not None and source.component == block:
        kind = system.components[block].block
        assert kind is not None  # an integrating block (_integrating_block)
        displacement = INTEGRATING_BLOCKS[kind]
        path = {"acc": "adc_acceleration", displacement: "digital"}.get(source.port)
    elif source.port == "x_cone" and source.component in system.components:
        path = "cone" if system.components[source.component].is_fmu else None
    given = "scale" in system.config["record"][spec.name]
    where = f"{where}record.{spec.name}.scale" if given else f"{where}record.{spec.name} (scale 1: not given)"
    return Record(spec.name, str(spec.source), path, spec.scale, spec.unit or "", where)
