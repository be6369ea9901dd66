"""The digital chain in C: the double integrator, the feedforward and the lock-in amplitude controller as FMUs.

``tendonvib/control/realtime/digital_chain.c`` is the chain in plain C99 (a documented step
function per block, no dynamic allocation, only ``<math.h>``), operation for operation the
Python blocks' arithmetic: :class:`tendonvib.signals.integration.DigitalDoubleIntegrator`
(scipy's ``sosfilt`` over the same second-order sections) and
:class:`tendonvib.control.feedforward.Feedforward`. :func:`chain_fmu` generates, from the
Python blocks' own coefficients (:func:`~tendonvib.signals.integration.double_integrator_sos`,
the model and profile options), a ``chain_config.h``, and compiles it with
``realtime/fmi2_chain.c`` into an FMI 2.0 Co-Simulation FMU whose step is the DAQ's sample
period; FMUs are cached by the SHA-256 of what they are built from.

The block types ``c_double_integrator`` and ``c_feedforward`` take the options of
``double_integrator`` and ``feedforward`` and run the FMU in their place, one ``fmi2DoStep``
per DAQ sample: a co-simulation with them gives the Python blocks' numbers bit for bit
(``tests/test_digital_chain.py``).

``realtime/lockin_amplitude.c`` is :class:`tendonvib.control.lockin_amplitude.LockInAmplitudeBlock`
(section III's closed-loop amplitude control) in the same way, numpy's complex arithmetic
included; :func:`lockin_values` takes its coefficients from the Python block, and the
``c_lockin_amplitude`` block (:class:`ChainController`, a controller of latency
``update_periods``) runs its FMU in the block's place, bit for bit
(``tests/test_lockin_amplitude_c.py``).
"""

from __future__ import annotations

import ctypes
import hashlib
import subprocess
import tempfile
import uuid
import weakref
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

from tendonvib.checks import real
from tendonvib.control.lockin_amplitude import LockInAmplitudeBlock
from tendonvib.cosim.blocks import Block, Controller, profile_option
from tendonvib.errors import ConfigError, FMUError, OutputError
from tendonvib.files import atomic_output
from tendonvib.signals.integration import double_integrator_sos

__all__ = [
    "FEEDFORWARD",
    "INTEGRATOR",
    "LOCKIN",
    "ChainBlock",
    "ChainController",
    "c_double_integrator_block",
    "c_feedforward_block",
    "c_lockin_amplitude_block",
    "chain_fmu",
    "lockin_values",
    "source_folder",
]

#: The C sources, beside this module.
SOURCES = ("digital_chain.h", "digital_chain.c", "lockin_amplitude.h", "lockin_amplitude.c", "fmi2_chain.c")
#: The C files compiled into every chain FMU.
COMPILED = ("digital_chain.c", "lockin_amplitude.c", "fmi2_chain.c")
#: gcc flags: contraction off, so that ``a * b + c`` is not fused where numpy and scipy do not fuse it.
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-ffp-contract=off", "-Wall", "-Werror")
#: The kinds of chain FMU (:func:`chain_fmu`): the double integrator, the feedforward, the lock-in controller.
INTEGRATOR, FEEDFORWARD, LOCKIN = 1, 2, 3
#: (model name, kind, variables: (name, value reference, causality, unit, description)).
MODELS = {
    INTEGRATOR: (
        "DigitalDoubleIntegrator",
        [
            ("v_in", 0, "input", "V", "ADC value of the acceleration channel"),
            ("acc", 1, "output", "m/s2", "the acceleration it measures (v_in / sensitivity)"),
            ("out", 2, "output", "m", "its double integral (section II-D)"),
        ],
    ),
    FEEDFORWARD: ("Feedforward", [("u", 0, "output", "V", "command of the DAQ instant (section III-B-3)")]),
    LOCKIN: (
        "LockInAmplitude",
        [
            ("accel", 0, "input", "V", "ADC value of the acceleration channel"),
            ("u", 1, "output", "V", "command of the DAQ instant (closed-loop amplitude control)"),
            ("acc", 2, "output", "m/s2", "the acceleration it measures (accel / sensitivity)"),
            ("displacement", 3, "output", "m", "the sensed displacement (section II-D)"),
            ("amplitude", 4, "output", "m", "the sensed amplitude at the last update of the law"),
            ("gain", 5, "output", "1", "gain of the feedforward's correction at the last update"),
            ("phase", 6, "output", "rad", "phase of the feedforward's correction at the last update"),
        ],
    ),
}
UNITS = {"V": 'kg="1" m="2" s="-3" A="-1"', "m/s2": 'm="1" s="-2"', "m": 'm="1"', "1": "", "rad": 'rad="1"'}


def source_folder() -> Path:
    """The folder of the C sources (``tendonvib/control/realtime``).

    Returns
    -------
    pathlib.Path
        The folder.
    """
    return Path(str(resources.files("tendonvib.control") / "realtime"))


def _array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def chain_config(kind: int, period_s: float, guid: str, values: dict) -> str:
    """``chain_config.h``: the block's coefficients as C constants, each written as Python's
    shortest repr of the double, which C reads back to the same double."""
    name = MODELS[kind][0]
    lines = [
        "/* Generated by tendonvib.control.digital_chain: do not edit. */",
        f"#define TV_CHAIN_KIND {kind}",
        f'#define TV_MODEL_NAME "{name}"',
        f'#define TV_GUID "{guid}"',
        f"#define TV_SAMPLE_PERIOD_S {period_s!r}",
        f'#define TV_PERIOD_TEXT "{period_s!r}"',
    ]
    if kind == INTEGRATOR:
        sos = values["sos"]
        lines += [
            f"#define TV_N_SECTIONS {len(sos)}",
            f"#define TV_SENSITIVITY {values['sensitivity']!r}",
            "static const double TV_SOS[][6] = {" + ", ".join(_array(row) for row in sos) + "};",
        ]
    elif kind == LOCKIN:
        lines += _lockin_config(values)
    else:
        lines += [
            f"#define TV_N_POINTS {len(values['times'])}",
            f"static const double TV_TIMES[] = {_array(values['times'])};",
            f"static const double TV_FREQS[] = {_array(values['freqs'])};",
            *(f"#define TV_{key.upper()} {float(values[key])!r}" for key in ("K", "zeta", "wn", "amplitude")),
            f"#define TV_COMPENSATE {int(values['compensate'])}",
        ]
    return "\n".join(lines) + "\n"


def _lockin_config(values: dict) -> list[str]:
    """The lock-in controller's constants (:func:`lockin_values`) as C definitions."""
    lines = [
        f"#define TV_N_POINTS {len(values['times'])}",
        f"static const double TV_TIMES[] = {_array(values['times'])};",
        f"static const double TV_FREQS[] = {_array(values['freqs'])};",
        f"#define TV_N_SECTIONS {len(values['sos'])}",
        "static const double TV_SOS[][6] = {" + ", ".join(_array(row) for row in values["sos"]) + "};",
        f"#define TV_N_RESPONSE_SECTIONS {len(values['response_sos'])}",
        "static const double TV_RESPONSE_SOS[][6] = {"
        + ", ".join(_array(row) for row in values["response_sos"])
        + "};",
        f"#define TV_N_NUM {len(values['num'])}",
        f"static const double TV_NUM[] = {_array(values['num'])};",
        f"#define TV_N_DEN {len(values['den'])}",
        f"static const double TV_DEN[] = {_array(values['den'])};",
    ]
    for key in ("update_periods", "lockin_periods", "lockin_stages"):
        lines.append(f"#define TV_{key.upper()} {int(values[key])}")
    for key in ("fs", "alpha", "beta", "amplitude", "u_max", "K", "zeta", "wn", "sensitivity"):
        lines.append(f"#define TV_{key.upper()} {float(values[key])!r}")
    return lines


def _start(variable: str) -> str:
    """An output's value before the first step: the chain at rest (the lock-in's gain is 1)."""
    return "1.0" if variable == "gain" else "0.0"


def model_description(kind: int, period_s: float, guid: str) -> str:
    """``modelDescription.xml`` of a chain FMU (FMI 2.0, Co-Simulation, discrete outputs)."""
    name, variables = MODELS[kind]
    units = sorted({unit for *_, unit, _ in variables})
    scalars, outputs = [], []
    for i, (var, vr, causality, unit, text) in enumerate(variables, start=1):
        if causality == "input":
            scalars.append(
                f'    <ScalarVariable name="{var}" valueReference="{vr}" causality="input" variability="continuous"'
                f' description="{text}"><Real unit="{unit}" start="0.0"/></ScalarVariable>'
            )
        else:
            scalars.append(
                f'    <ScalarVariable name="{var}" valueReference="{vr}" causality="output" variability="discrete"'
                f' initial="exact" description="{text}"><Real unit="{unit}" start="{_start(var)}"/></ScalarVariable>'
            )
            outputs.append(f'      <Unknown index="{i}" dependencies=""/>')
    unit_defs = "\n".join(f'    <Unit name="{u}"><BaseUnit {UNITS[u]}/></Unit>' for u in units)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}" generationTool="tendonvib.control.digital_chain"
  description="The digital chain's {name} in C, sampled every {period_s!r} s (one fmi2DoStep per sample)"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="false"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">
    <SourceFiles>
{chr(10).join(f'      <File name="{s}"/>' for s in COMPILED)}
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{unit_defs}
  </UnitDefinitions>
  <LogCategories><Category name="logStatusError"/></LogCategories>
  <DefaultExperiment startTime="0.0" stepSize="{period_s!r}"/>
  <ModelVariables>
{chr(10).join(scalars)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{chr(10).join(outputs)}
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def _fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def chain_fmu(kind: int, fs_hz: float, values: dict) -> Path:
    """The chain FMU of ``kind``, built with gcc or taken from the cache.

    The cache entry is ``$TENDONVIB_CACHE/chain/<sha256>/<Model>.fmu``, the hash of the kind, the
    period, the values, the C sources, the flags and this module.

    Parameters
    ----------
    kind : int
        :data:`INTEGRATOR`, :data:`FEEDFORWARD` or :data:`LOCKIN`.
    fs_hz : float
        DAQ rate, Hz: the FMU's step is ``1 / fs_hz``.
    values : dict
        The block's coefficients, SI units: ``sos`` and ``sensitivity`` (V per m/s^2) for the
        integrator; ``times``, ``freqs``, ``K``, ``zeta``, ``wn``, ``amplitude`` and ``compensate``
        for the feedforward; :func:`lockin_values` for the lock-in.

    Returns
    -------
    pathlib.Path
        The FMU file.

    Raises
    ------
    FMUError
        If gcc fails.
    OutputError
        If the cache cannot be written.
    """
    from tendonvib.fmus import cache_dir

    period = 1.0 / float(fs_hz)
    sources = {name: (source_folder() / name).read_text() for name in SOURCES}
    generator = Path(__file__).read_text()  # the model description and the configuration are written here
    key = hashlib.sha256(repr((kind, period, values, sources, CFLAGS, generator)).encode()).hexdigest()
    guid = "{" + str(uuid.UUID(key[:32])) + "}"
    name = MODELS[kind][0]
    target = cache_dir().parent / "chain" / key / f"{name}.fmu"
    if target.is_file():
        return target
    config = chain_config(kind, period, guid, values)
    with tempfile.TemporaryDirectory(prefix="tendonvib-chain-") as tmp:
        work = Path(tmp)
        (work / "chain_config.h").write_text(config)
        library = work / f"{name}.so"
        command = ["gcc", *CFLAGS, f"-I{_fmi_headers()}", f"-I{source_folder()}", f"-I{work}"]
        command += [*(str(source_folder() / source) for source in COMPILED), "-lm"]
        done = subprocess.run([*command, "-o", str(library)], capture_output=True, text=True)
        if done.returncode != 0:
            raise FMUError(f"cannot compile the {name} FMU: {done.stderr.strip() or done.returncode}")
        files = {"modelDescription.xml": model_description(kind, period, guid).encode()}
        files[f"binaries/linux64/{name}.so"] = library.read_bytes()
        files |= {f"sources/{source}": text.encode() for source, text in sources.items()}
        files["sources/chain_config.h"] = config.encode()
    _publish(target, files)
    return target


def _publish(target: Path, files: dict[str, bytes]) -> None:
    """Write the FMU archive into the cache atomically; a process writing the same entry at the
    same time (the same FMU) is waited for, up to a minute."""
    import time

    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the FMU cache folder {target.parent}: {exc.strerror or exc}") from None
    for _ in range(600):
        try:
            with atomic_output(target, force=True) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
                for member, data in files.items():
                    archive.writestr(member, data)
            return
        except OutputError as exc:
            if "being written by another run" not in str(exc):
                raise
            time.sleep(0.1)
            if target.is_file():
                return
    raise OutputError(f"{target} has been written by another process for a minute; try again")


class ChainBlock(Block):
    """A chain FMU run as a block of the co-simulation, one ``fmi2DoStep`` per DAQ sample.

    The FMU is called through its fmi2 functions with preallocated arguments (fmpy loads it).

    Parameters
    ----------
    fmu : pathlib.Path
        The chain FMU (:func:`chain_fmu`).
    fs_hz : float
        DAQ rate, Hz: one step of ``1 / fs_hz`` per sample.
    inputs, outputs : dict
        The block's input and output ports -> their units.
    ports : dict
        The block's ports -> the FMU's variables (``{"in": "v_in", ...}``).
    """

    def __init__(self, fmu: Path, fs_hz: float, inputs: dict, outputs: dict, ports: dict):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        from tendonvib.cosim.fmu_component import extracted
        from tendonvib.fmus.build import file_sha256

        self.inputs, self.outputs, self.period = inputs, outputs, 1.0 / fs_hz
        self.fmu, self.ports = fmu, ports  # what an SSP package holds for this block (tendonvib.cosim.ssp)
        md = read_model_description(str(fmu))
        vrs = {v.name: v.valueReference for v in md.modelVariables}
        folder = extracted(fmu, file_sha256(fmu))
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c"
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self._free = weakref.finalize(self, _free_slave, self.slave)
        self.in_vr = [(port, (ctypes.c_uint * 1)(vrs[ports[port]])) for port in inputs]
        self.out_vr = [(port, (ctypes.c_uint * 1)(vrs[ports[port]])) for port in outputs]
        self.value = (ctypes.c_double * 1)()
        self.dll, self.component = self.slave.dll, self.slave.component

    def process(self, t, inputs):
        """Step the FMU once per DAQ instant of ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            The chunk's DAQ instants, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            Input port -> its samples at ``t``, in the port's unit.

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> the FMU's values after each step, in the port's unit.

        Raises
        ------
        FMUError
            If ``fmi2SetReal`` or ``fmi2DoStep`` fails.
        """
        n = len(t)
        out = {port: np.empty(n) for port in self.outputs}
        do_step, set_real, get_real = self.dll.fmi2DoStep, self.dll.fmi2SetReal, self.dll.fmi2GetReal
        c, value, h = self.component, self.value, ctypes.c_double(self.period)
        series = [(ref, np.asarray(inputs[port], dtype=float)) for port, ref in self.in_vr]
        for k in range(n):
            for ref, x in series:
                value[0] = x[k]
                if set_real(c, ref, 1, value):
                    raise FMUError(f"{MODELS[INTEGRATOR][0]}: fmi2SetReal failed at t = {t[k]:g} s ({x[k]!r})")
            if do_step(c, ctypes.c_double(float(t[k])), h, 1):
                raise FMUError(f"chain FMU: fmi2DoStep failed at t = {t[k]:g} s")
            for port, ref in self.out_vr:
                get_real(c, ref, 1, value)
                out[port][k] = value[0]
        return out

    def state(self):
        """The FMU's serialised state.

        Returns
        -------
        dict of str to numpy.ndarray
            ``fmu_state``: the bytes of ``fmi2SerializeFMUstate``, uint8.
        """
        state = self.slave.getFMUstate()
        try:
            return {"fmu_state": np.frombuffer(bytes(self.slave.serializeFMUstate(state)), dtype=np.uint8).copy()}
        finally:
            self.slave.freeFMUstate(state)

    def set_state(self, state):
        """Continue from :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        restored = self.slave.deSerializeFMUstate(bytes(np.asarray(state["fmu_state"], dtype=np.uint8)))
        self.slave.setFMUstate(restored)
        self.slave.freeFMUstate(restored)


def _free_slave(slave) -> None:
    slave.terminate()
    slave.freeInstance()


def c_double_integrator_block(
    fs_hz: float, *, sensitivity_V_per_mps2: float, order: int = 2, fc_hz: float = 1.0
) -> ChainBlock:
    """The ``c_double_integrator`` block: ``double_integrator``'s options, its C FMU in its place.

    Input ``in`` in V; outputs ``acc`` in m/s^2 and ``out`` in m.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz.
    sensitivity_V_per_mps2 : float
        ADC volts per m/s^2 the acceleration is divided by.
    order : int
        Butterworth order of each high-pass stage (paper: 2).
    fc_hz : float
        Their cut-off, Hz (paper: 1).

    Returns
    -------
    ChainBlock
        The block.

    Raises
    ------
    ConfigError
        If an option is invalid or the cascade needs more than the C chain's 32 sections.
    FMUError
        If the FMU cannot be compiled.
    """
    sensitivity = real(
        "c_double_integrator sensitivity_V_per_mps2", sensitivity_V_per_mps2, positive=True, unit="V/(m/s^2)"
    )
    sos = double_integrator_sos(fs_hz, order, real("c_double_integrator fc_hz", fc_hz, positive=True))
    if len(sos) > 32:
        raise ConfigError(f"c_double_integrator: order {order} needs {len(sos)} sections; the C chain holds 32")
    fmu = chain_fmu(INTEGRATOR, fs_hz, {"sos": sos.tolist(), "sensitivity": sensitivity})
    ports = {"in": "v_in", "acc": "acc", "out": "out"}
    return ChainBlock(fmu, fs_hz, {"in": "V"}, {"acc": "m/s2", "out": "m"}, ports)


def c_feedforward_block(
    fs_hz: float, *, model=None, profile=None, amplitude_m: float = 1e-3, compensate_phase: bool = False
) -> ChainBlock:
    """The ``c_feedforward`` block: ``feedforward``'s options, its C FMU in its place.

    Output ``out``, the command in V.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz.
    model : dict
        The plant model table, Eq. (3) in m/V (:func:`~tendonvib.control.feedforward.model_option`).
    profile : dict
        Reference frequency profile, ``times_s`` and ``freqs_hz`` (at most 64 points).
    amplitude_m : float
        Displacement amplitude X, m.
    compensate_phase : bool
        Also remove the model's phase.

    Returns
    -------
    ChainBlock
        The block.

    Raises
    ------
    ConfigError
        If an option is invalid or the profile has more than 64 points.
    FMUError
        If the FMU cannot be compiled.
    """
    from tendonvib.control.feedforward import Feedforward, model_option

    ff = Feedforward(model_option(model), profile_option(profile), amplitude_m, compensate_phase)
    if ff.profile.times_s.size > 64:
        raise ConfigError(f"c_feedforward: the profile has {ff.profile.times_s.size} points; the C chain holds 64")
    values = {
        "times": ff.profile.times_s.tolist(),
        "freqs": ff.profile.freqs_hz.tolist(),
        "K": ff.model.K,
        "zeta": ff.model.zeta,
        "wn": ff.model.wn_rad_s,
        "amplitude": ff.amplitude_m,
        "compensate": bool(ff.compensate_phase),
    }
    return ChainBlock(chain_fmu(FEEDFORWARD, fs_hz, values), fs_hz, {}, {"out": "V"}, {"out": "u"})


def lockin_values(block) -> dict:
    """The coefficients of a lock-in controller block that its C step function needs.

    The very arrays the Python block computes with, so that the C controller gives its numbers.

    Parameters
    ----------
    block : LockInAmplitudeBlock
        The Python block (:class:`~tendonvib.control.lockin_amplitude.LockInAmplitudeBlock`).

    Returns
    -------
    dict
        ``tv_lockin_config``'s values, SI units (rates in Hz, times in s, the command in V).
    """
    chain = block.sensing.model
    response_sos = [[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]] if chain.sos is None else np.asarray(chain.sos).tolist()
    return {
        "fs": block.fs_hz,
        "update_periods": block.latency,
        "alpha": block.alpha,
        "beta": block.beta,
        "lockin_periods": block.lockin.periods,
        "lockin_stages": len(block.lockin.stages),
        "amplitude": block.amplitude,
        "u_max": block.u_max,
        "K": block.model.K,
        "zeta": block.model.zeta,
        "wn": block.model.wn_rad_s,
        "times": block.profile.times_s.tolist(),
        "freqs": block.profile.freqs_hz.tolist(),
        "sos": block.sensing.integrator.sos.tolist(),
        "sensitivity": block.sensing.sensitivity,
        "num": [float(v) for v in chain.num],
        "den": [float(v) for v in chain.den],
        "response_sos": response_sos,
    }


#: The C controller's limits (lockin_amplitude.h, digital_chain.h).
LOCKIN_LIMITS = {"history": 2048, "stages": 2, "coefficients": 16, "sections": 32, "points": 64}


def _check_lockin(values: dict) -> None:
    """Refuse, naming the option, what the compiled-in sizes of the C controller cannot hold."""
    limits = LOCKIN_LIMITS
    if values["lockin_stages"] > limits["stages"]:
        raise ConfigError(f"c_lockin_amplitude: lockin_stages {values['lockin_stages']}; the C controller holds 2")
    if len(values["times"]) > limits["points"]:
        raise ConfigError(f"c_lockin_amplitude: the profile has {len(values['times'])} points; the C chain holds 64")
    if max(len(values["num"]), len(values["den"])) > limits["coefficients"]:
        raise ConfigError(
            "c_lockin_amplitude: the sensing chain's polynomials exceed the C controller's 16 coefficients"
        )
    if max(len(values["sos"]), len(values["response_sos"])) > limits["sections"]:
        raise ConfigError("c_lockin_amplitude: the sensing cascade exceeds the C chain's 32 sections")
    window = values["fs"] * values["lockin_periods"] / min(values["freqs"])
    if window + 2.0 >= limits["history"]:
        raise ConfigError(
            f"c_lockin_amplitude: a lock-in window at {min(values['freqs']):g} Hz spans {window:.0f} DAQ samples; "
            f"the C controller keeps {limits['history'] - 3} (raise the profile's lowest frequency)"
        )


class ChainController(ChainBlock, Controller):
    """The lock-in controller's C FMU run as a controller block: :meth:`command` gives the
    commands of the next ``latency`` DAQ instants from the FMU stepped ahead on a copy of its
    state (the command of an instant depends only on the samples before the last update, so the
    copy's inputs do not matter), :meth:`process` steps the FMU on the measurements and checks
    that it sends those same commands.

    Parameters
    ----------
    fmu : pathlib.Path
        The lock-in controller's chain FMU (:func:`chain_fmu` of :data:`LOCKIN`).
    fs_hz : float
        DAQ rate, Hz.
    latency : int
        DAQ periods per call (the block's ``update_periods``).
    inputs, outputs : dict
        The block's input and output ports -> their units (``out`` the command).
    ports : dict
        The block's ports -> the FMU's variables.
    """

    def __init__(self, fmu: Path, fs_hz: float, latency: int, inputs: dict, outputs: dict, ports: dict):
        super().__init__(fmu, fs_hz, inputs, outputs, ports)
        self.latency = latency
        vrs = dict(self.in_vr + self.out_vr)
        self.u_vr = vrs["out"]
        self.recorded = [port for port in outputs if port != "out"]
        self.many = (ctypes.c_uint * len(self.recorded))(*(vrs[port][0] for port in self.recorded))
        self.values = (ctypes.c_double * len(self.recorded))()
        self.ahead = np.zeros(0)

    def command(self, t):
        """The commands of the DAQ instants ``t``, from the FMU stepped ahead on a copy of its state.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``, ``n`` the latency.

        Returns
        -------
        dict of str to numpy.ndarray
            ``out``: the commands, V.

        Raises
        ------
        FMUError
            If a step fails.
        """
        state = self.slave.getFMUstate()
        try:
            self.ahead = self._steps(np.asarray(t, dtype=float), None)[0]
        finally:
            self.slave.setFMUstate(state)
            self.slave.freeFMUstate(state)
        return {"out": self.ahead.copy()}

    def process(self, t, inputs):
        """Step the FMU on the measurements of the periods at ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            ``accel``: the ADC's acceleration channel, V.

        Returns
        -------
        dict of str to numpy.ndarray
            The outputs but ``out``, in their units.

        Raises
        ------
        FMUError
            If a step fails, or the FMU sends other commands than :meth:`command` announced.
        """
        t = np.asarray(t, dtype=float)
        sent, out = self._steps(t, np.asarray(inputs["accel"], dtype=float))
        if not np.array_equal(sent, self.ahead[: len(t)]):
            raise FMUError(
                "c_lockin_amplitude: the FMU sent other commands than it announced (a chunk across an update)"
            )
        return out

    def _steps(self, t: np.ndarray, accel: np.ndarray | None) -> tuple[np.ndarray, dict]:
        """Step the FMU once per instant of ``t``: its commands and (with ``accel``) its other outputs."""
        n, c, value, h = len(t), self.component, self.value, ctypes.c_double(self.period)
        do_step, set_real, get_real = self.dll.fmi2DoStep, self.dll.fmi2SetReal, self.dll.fmi2GetReal
        in_ref, u_ref, many, values = self.in_vr[0][1], self.u_vr, self.many, self.values
        sent, recorded = np.empty(n), np.empty((n, len(self.recorded)))
        for k in range(n):
            value[0] = 0.0 if accel is None else accel[k]
            if set_real(c, in_ref, 1, value):
                raise FMUError(f"LockInAmplitude: fmi2SetReal failed at t = {t[k]:g} s ({value[0]!r})")
            if do_step(c, ctypes.c_double(float(t[k])), h, 1):
                raise FMUError(f"LockInAmplitude: fmi2DoStep failed at t = {t[k]:g} s")
            get_real(c, u_ref, 1, value)
            sent[k] = value[0]
            if accel is not None:
                get_real(c, many, len(self.recorded), values)
                recorded[k] = values[:]
        return sent, {port: recorded[:, i].copy() for i, port in enumerate(self.recorded)}


def c_lockin_amplitude_block(fs_hz: float, **options) -> ChainController:
    """The ``c_lockin_amplitude`` block: ``lockin_amplitude``'s options, its C FMU in its place.

    Input ``accel`` in V; outputs ``out`` in V, ``acc`` in m/s^2, ``displacement`` and
    ``amplitude`` in m, ``gain`` in 1, ``phase`` in rad.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz.
    **options
        The options of :class:`~tendonvib.control.lockin_amplitude.LockInAmplitudeBlock`.

    Returns
    -------
    ChainController
        The block, of latency ``update_periods``.

    Raises
    ------
    ConfigError
        If an option is invalid or exceeds the C controller's compiled-in sizes.
    FMUError
        If the FMU cannot be compiled.
    """
    try:
        block = LockInAmplitudeBlock(fs_hz, **options)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("lockin_amplitude", "c_lockin_amplitude", 1)) from None
    values = lockin_values(block)
    _check_lockin(values)
    outputs = dict(LockInAmplitudeBlock.outputs)
    ports = {"accel": "accel", "out": "u", **{port: port for port in outputs if port != "out"}}
    return ChainController(chain_fmu(LOCKIN, fs_hz, values), fs_hz, block.latency, {"accel": "V"}, outputs, ports)


c_lockin_amplitude_block.__dict__["options"] = LockInAmplitudeBlock.options  # lockin_amplitude's options
