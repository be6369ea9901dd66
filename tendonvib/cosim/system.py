"""System descriptions: components, parameters and connections, as data.

A system is a TOML file (or the same structure as a Python dict)::

    name = "multisine-encoder"
    duration_s = 60.0
    seed = 0
    rig = "ideal"                      # or a seed: the rig it draws (tendonvib.cosim.imperfections)
    connections = ["speaker.x_cone -> slide.x_cone", "source.out -> dac.command", ...]

    [physics]
    step_s = 5e-5                      # physics step, s (1e-7 to 1e-2)
    coupling = "exact"                 # or "explicit" (tendonvib.cosim.coupling)
    start = "rest"                     # or "equilibrium": static equilibrium at 0 V (a preloaded load)

    [daq]
    rate_hz = 20000                    # DAQ and controller rate, Hz (up to 1 / step_s)
    adc = { bits = 14, range_V = 10.0 }
    dac = { bits = 12, range_V = 10.0 }
    encoder_resolution_m = 1e-6
    adc_noise_V = 0.0                  # rms, added before quantization

    [components.speaker]               # an FMU built from the Modelica library ...
    fmu = "Vibrator.Speaker"
    parameters = { Ka = -0.13483 }
    [components.source]                # ... or a Python block (tendonvib.cosim.blocks)
    block = "multisine"
    options = { amplitude = 2.0 }

    [noise]                            # additive white noise on FMU inputs, unit/sqrt(Hz)
    "conditioning.a_cone" = 0.0

    [record]                           # channels of the result file, sampled at the DAQ rate
    cone_mm = { from = "speaker.x_cone", scale = 1000.0, unit = "mm" }   # the source in m
    analog_mm = { from = "adc.analog", unit = "mm", sensitivity = "1 V/mm" }

    [[changes]]                        # tunable FMU parameters changed during the run
    at_s = 5.0                         # from the first DAQ instant at or after this time (a change
                                       # after the end of a shortened run never applies)
    parameters = { "load.k_skin" = 7500.0 }

The DAQ is the pseudo-component ``dac`` (channels driven by blocks, held on FMU inputs),
``adc`` (FMU outputs in V, sampled and quantized) and ``encoder`` (FMU outputs in m,
counted at ``encoder_resolution_m``). Ready systems ship in ``tendonvib/cosim/configs``.

A record is its source's values times ``scale`` (default 1), in ``unit``, which must follow
from the source's unit (the FMU variable's declared unit, the block port's, V for the DAC and
ADC, m for the encoder) and the scale: 1 m is 1000 mm, so ``scale = 1000.0, unit = "mm"`` on
a source in m is right and ``scale = 1.0, unit = "mm"`` is refused, naming the scale that
would fit (the sign of ``scale`` is free). A source of another kind than the record, such as
an ADC channel in V that measures a displacement, needs its ``sensitivity``, source units per
unit measured (``"1 V/mm"``). Without ``unit`` the record is in the source's unit, or with a
scale that is a power of ten, in the source's unit with the matching prefix (m and 1000: mm);
any other scale asks for the unit. Units are read by :mod:`tendonvib.units`: an
unknown one (``furlong``) is refused. :func:`load_system` checks the records of the DAQ's
channels; :meth:`RecordSpec.unit_from` checks any record against its source's unit.

Every setting is checked before anything runs: an unknown key is refused with the nearest
valid name, numbers must be finite and in range (booleans are not numbers), the ``seed`` is a
64-bit unsigned integer, and a relative ``fmu_file`` is resolved against the folder of the file
that names it. Names follow the grammar of :mod:`tendonvib.checks`: the system's ``name`` is a
system name (``multisine-encoder``), an ``fmu`` a Modelica class path (``Vibrator.Speaker``),
component and record names are identifiers (``cone_mm``), so none of them can name a path.

System files and sweep files (:mod:`tendonvib.sweeps.spec`) are read by one reader,
:func:`read_toml`, whose errors name the file and, for a syntax error, the line and column; their
tables and lists are checked by :func:`table` (with the unknown keys) and :func:`array`.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from tendonvib import units
from tendonvib.checks import class_path, identifier, integer, real, reject_unknown, suggestion, system_name, text
from tendonvib.errors import ConfigError

__all__ = [
    "DAQ_PARTS",
    "DAQ_UNITS",
    "Change",
    "ComponentSpec",
    "Endpoint",
    "RecordSpec",
    "System",
    "array",
    "describe_ready_systems",
    "key_path",
    "load_config",
    "load_system",
    "parse_system",
    "read_toml",
    "ready_names",
    "ready_systems",
    "safe_file_name",
    "set_path",
    "set_value",
    "table",
]

DAQ_PARTS = ("dac", "adc", "encoder")
#: The units of the DAQ's channels: volts at the DAC and the ADC, metres at the encoder.
DAQ_UNITS = {"dac": "V", "adc": "V", "encoder": "m"}
COUPLINGS = ("exact", "explicit")  # physics.coupling, see tendonvib.cosim.coupling
STARTS = ("rest", "equilibrium")  # physics.start
TOP_KEYS = (
    "changes",
    "name",
    "description",
    "duration_s",
    "seed",
    "connections",
    "physics",
    "daq",
    "components",
    "noise",
    "record",
    "rig",
)
MAX_DURATION_S = 1e6
#: Largest seed: the result file stores it as an HDF5 64-bit unsigned integer.
MAX_SEED = 2**64 - 1
STEP_RANGE_S = (1e-7, 1e-2)
#: The folder of the ready systems in the package.
_READY_SYSTEMS = resources.files("tendonvib.cosim") / "configs"


@dataclass(frozen=True)
class Endpoint:
    """``component.port``

    Parameters
    ----------
    component : str
        A component's name, or ``dac``, ``adc``, ``encoder``.
    port : str
        Its port (an FMU variable, a block port, a DAQ channel).
    """

    component: str
    port: str

    @classmethod
    def parse(cls, value) -> Endpoint:
        """Read ``"component.port"``.

        Parameters
        ----------
        value : str
            ``"component.port"`` (split at the first dot).

        Returns
        -------
        Endpoint
            The endpoint.

        Raises
        ------
        ConfigError
            If ``value`` is not a string of that form.

        Examples
        --------
        >>> str(Endpoint.parse("speaker.x_cone"))
        'speaker.x_cone'
        """
        comp, sep, port = str(value).strip().partition(".")
        if not isinstance(value, str) or not sep or not comp or not port:
            raise ConfigError(f"{value!r} is not of the form component.port")
        return cls(comp, port)

    def __str__(self) -> str:
        return f"{self.component}.{self.port}"


@dataclass
class ComponentSpec:
    """An FMU (``fmu`` Modelica name or ``fmu_file`` path, with ``parameters``) or a block.

    Parameters
    ----------
    name : str
        The component's name in the system.
    fmu : str, optional
        Modelica class path of an FMU built from the library (``Vibrator.Speaker``).
    fmu_file : str, optional
        Path of an ``.fmu`` file.
    parameters : dict
        FMU parameter -> start value, in the FMU's units.
    block : str, optional
        Block type (:func:`tendonvib.cosim.blocks.make_block`).
    options : dict
        The block's options.
    """

    name: str
    fmu: str | None = None
    fmu_file: str | None = None
    parameters: dict = field(default_factory=dict)
    block: str | None = None
    options: dict = field(default_factory=dict)

    @property
    def is_fmu(self) -> bool:
        return self.block is None


@dataclass
class RecordSpec:
    """A recorded channel: ``source`` times ``scale``, in ``unit`` (see the module docstring).

    ``sensitivity`` (``"1 V/mm"``) relates a source of another kind than ``unit`` to the
    quantity recorded; ``unit`` None: from the source's unit (:meth:`unit_from`).

    Parameters
    ----------
    name : str
        The channel's name.
    source : Endpoint
        What it records.
    scale : float
        Factor from the source's unit to the channel's (not zero).
    unit : str, optional
        The channel's unit.
    sensitivity : str, optional
        Source units per unit measured (``"1 V/mm"``).
    """

    name: str
    source: Endpoint
    scale: float = 1.0
    unit: str | None = None
    sensitivity: str | None = None

    def unit_from(self, source_unit: str) -> str:
        """The channel's unit, given its source's (``""``: the source declares none).

        Parameters
        ----------
        source_unit : str
            The source's unit (the FMU variable's, the block port's, V or m for the DAQ).

        Returns
        -------
        str
            ``unit`` as given, once checked against ``source_unit``, ``scale`` and
            ``sensitivity``; without ``unit``, the source's unit, prefixed for a scale that is
            a power of ten (a source in m and a scale of 1000: ``"mm"``).

        Raises
        ------
        ConfigError
            Naming the record, the source's unit and the scale that would fit; or asking for
            ``unit`` (a scale that names no prefix, a sensitivity) or ``sensitivity`` (a source
            of another kind).
        """
        if not source_unit:
            return self.unit or ""  # nothing to check against
        where, of = f"record.{self.name}", f"its source {self.source} (in {source_unit})"
        if self.unit is None and self.sensitivity is None and self.scale == 1:
            return source_unit
        try:
            source = units.parse_unit(source_unit)
        except ConfigError:
            raise ConfigError(
                f"{where}: {of} has a unit tendonvib does not read; record it without scale, unit and sensitivity"
            ) from None
        if self.unit is None:
            derived = units.prefixed(source_unit, abs(self.scale)) if self.sensitivity is None else None
            if derived is None:
                raise ConfigError(f'{where}: scale = {self.scale:g} on {of}: give the channel\'s unit (unit = "...")')
            return derived
        return self._checked_unit(source_unit, source, of)

    def _checked_unit(self, source_unit: str, source: units.Unit, of: str) -> str:
        """``unit`` if ``scale`` is the factor from ``source_unit`` to it, else a ConfigError."""
        assert self.unit is not None  # called for a record with a unit
        where, target = f"record.{self.name}", units.user_unit(f"record.{self.name}.unit", self.unit)
        fit = units.scale_between(source_unit, self.unit, self.sensitivity)
        if fit is None:
            advice = (
                f"sensitivity = {self.sensitivity!r} does not relate them"
                if self.sensitivity is not None
                else f'give the sensitivity that relates them, e.g. sensitivity = "1 {source.name}/{target.name}"'
            )
            raise ConfigError(
                f"{where}: {of} is in a unit of {source.kind} and {self.unit!r} is a unit of {target.kind}: no scale "
                f"turns one into the other; {advice}"
            )
        if abs(abs(self.scale) / fit - 1) > 1e-9:
            through = f" at the sensitivity {self.sensitivity}" if self.sensitivity is not None else ""
            raise ConfigError(
                f"{where}: scale = {self.scale:g} does not turn {of} into {self.unit}: 1 {source.name} is "
                f"{fit:.12g} {target.name}{through}, so scale = {math.copysign(fit, self.scale):.12g} would fit"
            )
        return self.unit


@dataclass
class Change:
    """Parameters of FMUs set to new values from ``at_s`` on: ``{(component, parameter): value}``.

    Parameters
    ----------
    at_s : float
        Time of the change, s (from the first DAQ instant at or after it).
    parameters : dict
        ``(component, parameter) -> value``, in the parameter's unit.
    """

    at_s: float
    parameters: dict[tuple[str, str], float]


@dataclass
class System:
    """A parsed, checked system description. ``config`` is the full dict, overrides applied.

    Parameters
    ----------
    name : str
        The system's name.
    duration_s : float
        Simulated time, s.
    seed : int
        Seed of the run's noise, 0 to 2**64 - 1.
    physics_step_s : float
        Physics step h, s.
    coupling : str
        ``"exact"`` or ``"explicit"`` (:mod:`tendonvib.cosim.coupling`).
    start : str
        ``"rest"`` or ``"equilibrium"``.
    daq_rate_hz : float
        DAQ and controller rate, Hz.
    adc_bits, dac_bits : int
        Converter resolutions, bits.
    adc_range_V, dac_range_V : float
        Converter full scales, V.
    encoder_resolution_m : float
        Encoder count, m.
    adc_noise_V : float
        Rms noise added before the ADC's quantization, V.
    components : dict of str to ComponentSpec
        The FMUs and blocks by name.
    connections : list of tuple
        ``(source, target)`` endpoints.
    noise : dict of Endpoint to float
        Additive white noise density on FMU inputs, unit/sqrt(Hz).
    record : dict of str to RecordSpec
        The recorded channels by name.
    config : dict
        The full configuration.
    description : str
        One line about the system.
    changes : list of Change
        Parameter changes during the run, in time order.
    rig : dict, optional
        The drawn rig, None for the ideal one.
    """

    name: str
    duration_s: float
    seed: int
    physics_step_s: float
    coupling: str
    start: str
    daq_rate_hz: float
    adc_bits: int
    adc_range_V: float
    dac_bits: int
    dac_range_V: float
    encoder_resolution_m: float
    adc_noise_V: float
    components: dict[str, ComponentSpec]
    connections: list[tuple[Endpoint, Endpoint]]
    noise: dict[Endpoint, float]
    record: dict[str, RecordSpec]
    config: dict
    description: str = ""
    changes: list[Change] = field(default_factory=list)
    #: The drawn rig (``rig = SEED``: :func:`tendonvib.cosim.imperfections.apply_rig`), None for the ideal one.
    rig: dict | None = None

    @property
    def n_instants(self) -> int:
        """DAQ instants in the run: floor(duration x rate)."""
        return int(self.duration_s * self.daq_rate_hz + 1e-9)


# -- TOML files and their tables: the one reader and the type checks of system and sweep files --


def table(where: str, value, known: Iterable[str] | None = None, form: str = "") -> dict:
    """``value`` if it is a table (a dict) whose keys are all in ``known`` (None: any key), else a
    :class:`ConfigError` naming ``where``, what it got and, given ``form``, the form it takes
    (``"{ input = CHANNEL, output = CHANNEL }"``); an unknown key is named with the nearest valid one.

    Parameters
    ----------
    where : str
        The table's dotted name, for the message.
    value
        What the file holds there.
    known : iterable of str, optional
        The valid keys (None: any key).
    form : str
        The form the table takes, for the message.

    Returns
    -------
    dict
        ``value``.

    Raises
    ------
    ConfigError
        If ``value`` is not a dict or has an unknown key.

    Examples
    --------
    >>> table("daq.adc", {"bits": 14}, ("bits", "range_V"))
    {'bits': 14}
    """
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a table{f' {form}' if form else ''}, got {value!r}")
    if known is not None:
        reject_unknown(where, value, known)
    return value


def array(where: str, value, form: str) -> list:
    """``value`` if it is a list (a TOML array), else a :class:`ConfigError` naming ``where``,
    what it got and what its items are (``form``: ``"'a.port -> b.port' strings"``).

    Parameters
    ----------
    where : str
        The list's dotted name, for the message.
    value
        What the file holds there.
    form : str
        What its items are, for the message.

    Returns
    -------
    list
        ``value``.

    Raises
    ------
    ConfigError
        If ``value`` is not a list.
    """
    if not isinstance(value, list):
        raise ConfigError(f"{where} must be a list of {form}, got {value!r}")
    return value


def ready_names(folder: Traversable) -> list[str]:
    """The names of the ``.toml`` files in a folder of the package (ready systems, ready sweeps).

    Parameters
    ----------
    folder : Traversable
        A package folder (:func:`importlib.resources.files`).

    Returns
    -------
    list of str
        The file names without ``.toml``, sorted.
    """
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def _decode_error(exc: tomllib.TOMLDecodeError, text: str) -> str:
    """``"line 3 ('name ='), column 8: TOML error: Invalid value"`` from a TOML syntax error
    (Python's tomllib says where as ``(at line 3, column 8)`` at the end of its message)."""
    message = str(exc)
    at = re.fullmatch(r"(?s)(.*) \(at (?:line (\d+), column (\d+)|end of document)\)", message)
    if at is None:
        return f"TOML error: {message}"
    reason, line = at.group(1), at.group(2)
    if line is None:
        return f"at the end: TOML error: {reason}"
    lines = text.splitlines()
    shown = lines[int(line) - 1].strip() if int(line) <= len(lines) else ""
    shown = f" ({shown[:60]!r}{'...' if len(shown) > 60 else ''})" if shown else ""
    return f"line {line}{shown}, column {at.group(3)}: TOML error: {reason}"


def read_toml(name_or_path: str | Path, what: str, ready: Traversable) -> tuple[dict, Path | None]:
    """The dict of a TOML file, or of a ready one by name, and the folder its relative paths start
    from (None for a ready one). The one reader of system and sweep files.

    ``what`` names the kind of file in the errors (``"system"``, ``"sweep"``); ``ready`` is the
    package folder of the ready ones (:func:`ready_names`). A name ending in ``.toml``, holding
    a ``/`` or naming an existing file is a file. A :class:`ConfigError` names the file and the
    reason: missing, a folder, not UTF-8 text, unreadable, or a TOML syntax error with its line
    (its text) and column; an unknown ready name is answered with the nearest one and the list.

    Parameters
    ----------
    name_or_path : str or Path
        A TOML file, or the name of a ready one.
    what : str
        The kind of file, for the messages.
    ready : Traversable
        The package folder of the ready files.

    Returns
    -------
    dict
        The file's contents.
    Path or None
        The folder of the file (None for a ready one).

    Raises
    ------
    ConfigError
        As above.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists() or "/" in str(name_or_path):
        where = f"{what} file {path}"
        if not path.is_file():
            raise ConfigError(f"{where} {'is a folder, not a TOML file' if path.is_dir() else 'does not exist'}")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise ConfigError(f"{where} is not a UTF-8 TOML text file") from None
        except OSError as exc:
            raise ConfigError(f"{where} cannot be read: {exc.strerror or exc}") from None
        base = path.resolve().parent
    else:
        names = ready_names(ready)
        if str(name_or_path) not in names:
            raise ConfigError(
                f"no ready {what} named {name_or_path!r}{suggestion(str(name_or_path), names)} "
                f"(ready {what}s: {', '.join(names)}; or give a .toml file)"
            )
        where, text, base = f"ready {what} {name_or_path}", (ready / f"{name_or_path}.toml").read_text("utf-8"), None
    try:
        return tomllib.loads(text), base
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}, {_decode_error(exc, text)}") from None


# -- system descriptions --


def _converter(where: str, value, default_bits: int) -> tuple[int, float]:
    table(where, value, ("bits", "range_V"))
    bits = integer(f"{where}.bits", value.get("bits", default_bits), minimum=1, maximum=32)
    return bits, real(f"{where}.range_V", value.get("range_V", 10.0), positive=True, unit="V")


def _component(name: str, spec, base_dir: Path | None) -> ComponentSpec:
    where = f"components.{name}"
    identifier("component name", name)
    if name in DAQ_PARTS:
        raise ConfigError(f"component name {name!r} is reserved for the DAQ")
    table(where, spec, ("fmu", "fmu_file", "parameters", "block", "options"))
    kinds = [k for k in ("fmu", "fmu_file", "block") if k in spec]
    if len(kinds) != 1:
        raise ConfigError(f"{where} needs exactly one of fmu, fmu_file or block")
    fmu_file = spec.get("fmu_file")
    if fmu_file is not None:
        fmu_file = Path(text(f"{where}.fmu_file", fmu_file)).expanduser()
        if not fmu_file.is_absolute() and base_dir is not None:
            fmu_file = base_dir / fmu_file
        fmu_file = str(fmu_file)
    parameters = table(f"{where}.parameters", spec.get("parameters", {}))
    for key, value in parameters.items():
        real(f"{where}.parameters.{key}", value)
    return ComponentSpec(
        name=name,
        fmu=class_path(f"{where}.fmu", spec["fmu"]) if "fmu" in spec else None,
        fmu_file=fmu_file,
        parameters=dict(parameters),
        block=text(f"{where}.block", spec["block"]) if "block" in spec else None,
        options=dict(table(f"{where}.options", spec.get("options", {}))),
    )


def _record(name: str, spec) -> RecordSpec:
    """A record, its unit and sensitivity read (an unknown unit refused); checked against its
    source's unit later (:meth:`RecordSpec.unit_from`)."""
    where = f"record.{name}"
    identifier("record name", name)
    table(where, spec, ("from", "scale", "unit", "sensitivity"))
    if "from" not in spec:
        raise ConfigError(f"{where} needs a 'from' endpoint, e.g. from = \"speaker.x_cone\"")
    scale = real(f"{where}.scale", spec.get("scale", 1.0))
    if scale == 0:
        raise ConfigError(f"{where}.scale must not be zero")
    unit = text(f"{where}.unit", spec["unit"]) if "unit" in spec else None
    if unit is not None:
        units.user_unit(f"{where}.unit", unit)
    sensitivity = spec.get("sensitivity")
    if sensitivity is not None:
        units.check_quantity(f"{where}.sensitivity", text(f"{where}.sensitivity", sensitivity))
    return RecordSpec(name, Endpoint.parse(spec["from"]), scale, unit, sensitivity)


def parse_system(config: dict, base_dir: Path | str | None = None) -> System:
    """Check and parse a system dict (as loaded from TOML) into a :class:`System`; ``base_dir`` resolves relative paths.

    Parameters
    ----------
    config : dict
        The system's structure (see the module); not modified.
    base_dir : path, optional
        The folder relative ``fmu_file`` paths start from.

    Raises
    ------
    ConfigError
        For an unknown key (with the nearest valid name), a value of the wrong kind or out of range.
    """
    config = copy.deepcopy(table("the system", config))
    base_dir = Path(base_dir) if base_dir is not None else None
    reject_unknown("system", config, TOP_KEYS)
    physics = table("physics", config.get("physics", {}), ("step_s", "coupling", "start"))
    daq = table("daq", config.get("daq", {}), ("rate_hz", "adc", "dac", "encoder_resolution_m", "adc_noise_V"))
    step = real("physics.step_s", physics.get("step_s", 5e-5), minimum=STEP_RANGE_S[0], maximum=STEP_RANGE_S[1])
    rate = real("daq.rate_hz", daq.get("rate_hz", 20000.0), positive=True, unit="Hz")
    if rate * step > 1 + 1e-9:
        raise ConfigError(
            f"daq.rate_hz = {rate:g} Hz is above the physics rate 1/physics.step_s = {1 / step:g} Hz; "
            "lower the rate or the step"
        )
    adc_bits, adc_range = _converter("daq.adc", daq.get("adc", {}), 14)
    dac_bits, dac_range = _converter("daq.dac", daq.get("dac", {}), 12)
    system = System(
        name=system_name("name", config.get("name", "system")),
        description=text("description", config.get("description", "")),
        duration_s=real("duration_s", config.get("duration_s", 1.0), positive=True, maximum=MAX_DURATION_S, unit="s"),
        seed=_seed(config.get("seed", 0)),
        physics_step_s=step,
        coupling=text("physics.coupling", physics.get("coupling", "exact"), COUPLINGS),
        start=text("physics.start", physics.get("start", "rest"), STARTS),
        daq_rate_hz=rate,
        adc_bits=adc_bits,
        adc_range_V=adc_range,
        dac_bits=dac_bits,
        dac_range_V=dac_range,
        encoder_resolution_m=real(
            "daq.encoder_resolution_m", daq.get("encoder_resolution_m", 1e-6), positive=True, unit="m"
        ),
        adc_noise_V=real("daq.adc_noise_V", daq.get("adc_noise_V", 0.0), nonnegative=True, unit="V"),
        components={},
        connections=[],
        noise={},
        record={},
        config=config,
    )
    if system.n_instants < 1:
        raise ConfigError(
            f"duration_s = {system.duration_s:g} s is shorter than one DAQ period (1/{rate:g} Hz); nothing would run"
        )
    for name, spec in table("components", config.get("components", {})).items():
        system.components[name] = _component(name, spec, base_dir)
    for item in array("connections", config.get("connections", []), "'a.port -> b.port' strings"):
        src, arrow, dst = str(item).partition("->")
        if not isinstance(item, str) or not arrow:
            raise ConfigError(f"connection {item!r} is not of the form 'a.port -> b.port'")
        system.connections.append((Endpoint.parse(src.strip()), Endpoint.parse(dst.strip())))
    for key, density in table("noise", config.get("noise", {})).items():
        system.noise[Endpoint.parse(key)] = real(f"noise.{key}", density, nonnegative=True, unit="unit/sqrt(Hz)")
    for name, spec in table("record", config.get("record", {})).items():
        system.record[name] = _record(name, spec)
    if "time_s" in system.record:
        raise ConfigError("record.time_s is reserved: the time channel is always recorded")
    system.changes = _changes(config.get("changes", []))
    if "rig" in config:
        from tendonvib.cosim.imperfections import apply_rig

        system.rig = apply_rig(config["rig"], system)
    if not system.components:
        raise ConfigError("the system has no [components]: nothing to simulate (see tendonvib run --list for examples)")
    return system


def _seed(value) -> int:
    """The run's seed: an integer from 0 to :data:`MAX_SEED`, or a :class:`ConfigError` saying so."""
    try:
        return integer("seed", value, minimum=0, maximum=MAX_SEED)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (a seed is a 64-bit unsigned integer: 0 to 2**64 - 1)") from None


def _changes(items) -> list[Change]:
    changes = []
    for i, item in enumerate(array("changes", items, "tables [[changes]] with at_s and parameters")):
        where = f"changes[{i}]"
        table(where, item, ("at_s", "parameters"))
        at = real(f"{where}.at_s", item.get("at_s"), positive=True, unit="s")  # after the end: never applied
        values = {}
        for key, value in table(f"{where}.parameters", item.get("parameters", {})).items():
            ep = Endpoint.parse(key)
            values[(ep.component, ep.port)] = real(f"{where}.parameters.{key}", value)
        if not values:
            raise ConfigError(f"{where} changes no parameter")
        changes.append(Change(at, values))
    return sorted(changes, key=lambda c: c.at_s)


def safe_file_name(name: str, suffix: str = ".h5") -> str:
    """A single file name for the working folder made from a system's name (no path, no leading dot).

    Parameters
    ----------
    name : str
        The system's name.
    suffix : str
        The file's suffix.

    Returns
    -------
    str
        The file name, its stem at most 100 characters.

    Examples
    --------
    >>> safe_file_name("../multisine encoder")
    'multisine_encoder.h5'
    """
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name)).strip("._") or "run"
    return stem[:100] + suffix


def key_path(path: str) -> list[str]:
    """The keys of a dotted path, read as TOML reads dotted keys, so that quoted keys work:
    ``components.slide.parameters."solver.maxStep"`` -> [..., "solver.maxStep"].

    Parameters
    ----------
    path : str
        A dotted key path.

    Returns
    -------
    list of str
        Its keys.

    Raises
    ------
    ConfigError
        If ``path`` is not a dotted key path.

    Examples
    --------
    >>> key_path('components.slide.parameters."solver.maxStep"')
    ['components', 'slide', 'parameters', 'solver.maxStep']
    """
    try:
        tree = tomllib.loads(f"{path.strip()} = 0")
    except tomllib.TOMLDecodeError:
        raise ConfigError(f"{path.strip()!r} is not a dotted key path") from None
    keys = []
    while isinstance(tree, dict):
        ((key, tree),) = tree.items()
        keys.append(key)
    return keys


def set_value(config: dict, path: str, value) -> None:
    """Set ``value`` at a dotted path of a config dict, creating tables on the way.

    Parameters
    ----------
    config : dict
        The configuration, changed in place.
    path : str
        A dotted key path (:func:`key_path`).
    value
        The value to set.

    Raises
    ------
    ConfigError
        If a key on the way holds a value that is not a table.

    Examples
    --------
    >>> config = {}
    >>> set_value(config, "daq.rate_hz", 500.0)
    >>> config
    {'daq': {'rate_hz': 500.0}}
    """
    keys = key_path(path)
    node = config
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise ConfigError(f"setting {path!r}: {key!r} is not a table")
    node[keys[-1]] = value


def set_path(config: dict, assignment: str) -> None:
    """Apply one ``dotted.path=VALUE`` override in place; VALUE is read as TOML, else as a string.

    The path follows TOML's dotted keys: ``components.slide.parameters."solver.maxStep"=5e-5``.

    Parameters
    ----------
    config : dict
        The configuration, changed in place.
    assignment : str
        ``dotted.path=VALUE``.

    Raises
    ------
    ConfigError
        If ``assignment`` is not of that form, or the path crosses a value that is not a table.

    Examples
    --------
    >>> config = {"physics": {"step_s": 5e-5}}
    >>> set_path(config, 'physics.coupling="explicit"')
    >>> config
    {'physics': {'step_s': 5e-05, 'coupling': 'explicit'}}
    """
    path, eq, text = assignment.partition("=")
    if not eq or not path.strip():
        raise ConfigError(f"override {assignment!r} is not of the form path=value")
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    set_value(config, path, value)


def ready_systems() -> list[str]:
    """Names of the ready-made systems shipped with tendonvib."""
    return ready_names(_READY_SYSTEMS)


def describe_ready_systems() -> str:
    """One line per ready system: its name and description."""
    return "\n".join(f"{name:22s} {load_config(name).get('description', '')}" for name in ready_systems())


def load_config(name_or_path: str | Path) -> dict:
    """The dict of a TOML system file, or of a ready system by name (:func:`read_toml`).

    Parameters
    ----------
    name_or_path : str or Path
        A TOML system file, or a ready system's name (:func:`ready_systems`).

    Returns
    -------
    dict
        The system's structure, unchecked.

    Raises
    ------
    ConfigError
        If the file cannot be read or is not TOML, or no ready system has the name.
    """
    return read_toml(name_or_path, "system", _READY_SYSTEMS)[0]


def load_system(
    name_or_path: str | Path | dict, overrides: list[str] | None = None, duration_s: float | None = None
) -> System:
    """Load a system from a TOML file, a ready system's name or a dict, with overrides applied.

    ``overrides`` are ``dotted.path=VALUE`` strings (VALUE in TOML syntax), as ``tendonvib run --set``.
    The records of the DAQ's channels are checked against the channels' units (:data:`DAQ_UNITS`,
    :meth:`RecordSpec.unit_from`), and those without a unit get theirs.

    Parameters
    ----------
    name_or_path : str, Path or dict
        A TOML system file, a ready system's name, or the structure as a dict (not modified).
    overrides : list of str, optional
        ``dotted.path=VALUE`` settings applied in order.
    duration_s : float, optional
        Replaces ``duration_s``, s.

    Returns
    -------
    System
        The checked system, for :func:`tendonvib.cosim.master.simulate`.

    Raises
    ------
    ConfigError
        For a file that cannot be read, an override of the wrong form, or a setting refused.
    """
    if isinstance(name_or_path, dict):
        config, base = copy.deepcopy(name_or_path), None
    elif isinstance(name_or_path, str | Path):
        config, base = read_toml(name_or_path, "system", _READY_SYSTEMS)
    else:
        raise ConfigError(
            f"a system is a TOML file, a ready system's name or a dict, got {name_or_path!r} (see tendonvib run --list)"
        )
    if isinstance(overrides, str):
        raise ConfigError(f"overrides must be a list of 'path=VALUE' strings, got the string {overrides!r}")
    for assignment in overrides or []:
        set_path(config, assignment)
    if duration_s is not None:
        config["duration_s"] = duration_s
    system = parse_system(config, base)
    for spec in system.record.values():
        if spec.source.component in DAQ_UNITS:
            spec.unit = spec.unit_from(DAQ_UNITS[spec.source.component])
    return system
