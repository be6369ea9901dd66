"""System descriptions: components, parameters and connections, as data.

A system is a TOML file (or the same structure as a Python dict)::

    name = "multisine-encoder"
    duration_s = 60.0
    seed = 0
    connections = ["speaker.x_cone -> slide.x_cone", "source.out -> dac.command", ...]

    [physics]
    step_s = 5e-5                      # physics communication step, s

    [daq]
    rate_hz = 20000                    # DAQ and controller rate, Hz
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
    cone_mm = { from = "speaker.x_cone", scale = 1000.0, unit = "mm" }

The DAQ is the pseudo-component ``dac`` (channels driven by blocks, held on FMU inputs),
``adc`` (FMU outputs in V, sampled and quantized) and ``encoder`` (FMU outputs in m,
counted at ``encoder_resolution_m``). Ready systems ship in ``tendonvib/cosim/configs``.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from tendonvib.errors import TendonvibError

DAQ_PARTS = ("dac", "adc", "encoder")


class ConfigError(TendonvibError):
    """A system description is malformed; the message names the setting."""


@dataclass(frozen=True)
class Endpoint:
    """``component.port``"""

    component: str
    port: str

    @classmethod
    def parse(cls, text: str) -> Endpoint:
        comp, sep, port = str(text).strip().partition(".")
        if not sep or not comp or not port:
            raise ConfigError(f"{text!r} is not of the form component.port")
        return cls(comp, port)

    def __str__(self) -> str:
        return f"{self.component}.{self.port}"


@dataclass
class ComponentSpec:
    """An FMU (``fmu`` Modelica name or ``fmu_file`` path, with ``parameters``) or a block."""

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
    """A recorded channel: ``source`` scaled by ``scale``, in ``unit`` (default: the source's)."""

    name: str
    source: Endpoint
    scale: float = 1.0
    unit: str | None = None


@dataclass
class System:
    """A parsed system description. ``config`` is the full dict, overrides applied."""

    name: str
    duration_s: float
    seed: int
    physics_step_s: float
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


def _get(table: dict, key: str, kind, default, where: str):
    value = table.get(key, default)
    if value is None:
        raise ConfigError(f"{where}{key} is required")
    try:
        if kind is int and (isinstance(value, bool) or float(value) != int(value)):
            raise ValueError
        return kind(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}{key} must be {kind.__name__}, got {value!r}") from None


def parse_system(config: dict) -> System:
    """Check and parse a system dict (as loaded from TOML)."""
    config = copy.deepcopy(config)
    known = {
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
    }
    for key in config:
        if key not in known:
            raise ConfigError(f"unknown setting {key!r} (known: {', '.join(sorted(known))})")
    physics = config.get("physics", {})
    daq = config.get("daq", {})
    for key in daq:
        if key not in ("rate_hz", "adc", "dac", "encoder_resolution_m", "adc_noise_V"):
            raise ConfigError(f"unknown setting daq.{key}")
    adc, dac = daq.get("adc", {}), daq.get("dac", {})
    system = System(
        name=str(config.get("name", "system")),
        description=str(config.get("description", "")),
        duration_s=_get(config, "duration_s", float, 1.0, ""),
        seed=_get(config, "seed", int, 0, ""),
        physics_step_s=_get(physics, "step_s", float, 5e-5, "physics."),
        daq_rate_hz=_get(daq, "rate_hz", float, 20000.0, "daq."),
        adc_bits=_get(adc, "bits", int, 14, "daq.adc."),
        adc_range_V=_get(adc, "range_V", float, 10.0, "daq.adc."),
        dac_bits=_get(dac, "bits", int, 12, "daq.dac."),
        dac_range_V=_get(dac, "range_V", float, 10.0, "daq.dac."),
        encoder_resolution_m=_get(daq, "encoder_resolution_m", float, 1e-6, "daq."),
        adc_noise_V=_get(daq, "adc_noise_V", float, 0.0, "daq."),
        components={},
        connections=[],
        noise={},
        record={},
        config=config,
    )
    if not system.duration_s > 0:
        raise ConfigError(f"duration_s must be positive, got {system.duration_s} s")
    if not system.physics_step_s > 0:
        raise ConfigError(f"physics.step_s must be positive, got {system.physics_step_s} s")
    if not system.daq_rate_hz > 0:
        raise ConfigError(f"daq.rate_hz must be positive, got {system.daq_rate_hz} Hz")
    if system.daq_rate_hz * system.physics_step_s > 1 + 1e-9:
        raise ConfigError(
            f"daq.rate_hz = {system.daq_rate_hz} Hz is above the physics rate 1/physics.step_s = "
            f"{1 / system.physics_step_s:g} Hz"
        )
    if system.adc_noise_V < 0:
        raise ConfigError("daq.adc_noise_V must not be negative")
    for name, spec in config.get("components", {}).items():
        if name in DAQ_PARTS:
            raise ConfigError(f"component name {name!r} is reserved for the DAQ")
        if not isinstance(spec, dict):
            raise ConfigError(f"components.{name} must be a table")
        extra = set(spec) - {"fmu", "fmu_file", "parameters", "block", "options"}
        if extra:
            raise ConfigError(f"components.{name}: unknown setting(s) {', '.join(sorted(extra))}")
        kinds = [k for k in ("fmu", "fmu_file", "block") if k in spec]
        if len(kinds) != 1:
            raise ConfigError(f"components.{name} needs exactly one of fmu, fmu_file or block")
        system.components[name] = ComponentSpec(
            name=name,
            fmu=spec.get("fmu"),
            fmu_file=spec.get("fmu_file"),
            parameters=dict(spec.get("parameters", {})),
            block=spec.get("block"),
            options=dict(spec.get("options", {})),
        )
    for text in config.get("connections", []):
        src, arrow, dst = str(text).partition("->")
        if not arrow:
            raise ConfigError(f"connection {text!r} is not of the form 'a.port -> b.port'")
        system.connections.append((Endpoint.parse(src), Endpoint.parse(dst)))
    for key, density in config.get("noise", {}).items():
        try:
            value = float(density)
        except (TypeError, ValueError):
            raise ConfigError(f"noise.{key} must be a number (unit/sqrt(Hz))") from None
        if value < 0:
            raise ConfigError(f"noise.{key} must not be negative")
        system.noise[Endpoint.parse(key)] = value
    for name, spec in config.get("record", {}).items():
        if not isinstance(spec, dict) or "from" not in spec:
            raise ConfigError(f"record.{name} needs a 'from' endpoint")
        system.record[name] = RecordSpec(
            name, Endpoint.parse(spec["from"]), float(spec.get("scale", 1.0)), spec.get("unit")
        )
    if "time_s" in system.record:
        raise ConfigError("record.time_s is reserved: the time channel is always recorded")
    return system


def key_path(path: str) -> list[str]:
    """The keys of a dotted path, read as TOML reads dotted keys, so that quoted keys work:
    ``components.slide.parameters."solver.maxStep"`` -> [..., "solver.maxStep"]."""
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
    """Set ``value`` at a dotted path of a config dict, creating tables on the way."""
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
    folder = resources.files("tendonvib.cosim") / "configs"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_config(name_or_path: str | Path) -> dict:
    """The dict of a TOML system file, or of a ready system by name."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"system file {path} does not exist")
        text = path.read_text(encoding="utf-8")
    else:
        if str(name_or_path) not in ready_systems():
            raise ConfigError(f"no ready system named {name_or_path!r} (known: {', '.join(ready_systems())})")
        text = (resources.files("tendonvib.cosim") / "configs" / f"{name_or_path}.toml").read_text(encoding="utf-8")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"system {name_or_path}: TOML error: {exc}") from None


def load_system(
    name_or_path: str | Path | dict, overrides: list[str] | None = None, duration_s: float | None = None
) -> System:
    """Load a system from a TOML file, a ready system's name or a dict, with overrides applied."""
    config = copy.deepcopy(name_or_path) if isinstance(name_or_path, dict) else load_config(name_or_path)
    for assignment in overrides or []:
        set_path(config, assignment)
    if duration_s is not None:
        config["duration_s"] = duration_s
    return parse_system(config)
