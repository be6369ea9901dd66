"""The digital chain in C (tendonvib/control/realtime, tendonvib/control/digital_chain.py): the
plain C99 source compiled outside any FMU and stepped against the Python blocks, the FMUs it
makes, and co-simulations with the C blocks in place of the Python ones. Every comparison is
exact: the C code performs the Python blocks' floating-point operations in their order."""

import ctypes
import subprocess

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from tendonvib.control.digital_chain import (
    FEEDFORWARD,
    INTEGRATOR,
    c_double_integrator_block,
    chain_fmu,
    source_folder,
)
from tendonvib.control.feedforward import Feedforward
from tendonvib.cosim.fmu_component import extracted
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.fmus.build import file_sha256
from tendonvib.signals.integration import DigitalDoubleIntegrator
from tendonvib.signals.second_order import SecondOrder
from tendonvib.signals.sources import FrequencyProfile

FS = 20_000.0
N = 1_200_000  # 60 s at the DAQ rate
PROFILE = FrequencyProfile([0.0, 1.0, 9.0, 10.0], [20.0, 20.0, 100.0, 100.0])  # Fig. 5
MODEL = SecondOrder(-6.789e-4, 0.17707, 237.16)  # the detached plant of feedforward.toml
SENSITIVITY = 0.40788648519117133  # V per m/s^2: the board's 20 mV/g x 10 x 2


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    """The C source and tests/chain_driver.c compiled as a plain program, with warnings as errors."""
    exe = tmp_path_factory.mktemp("chain") / "chain_driver"
    c = source_folder()
    command = ["gcc", "-std=c99", "-Wall", "-Werror", "-Wextra", "-pedantic", "-O2", "-ffp-contract=off"]
    command += [f"-I{c}", str(c / "digital_chain.c"), str(__file__).replace("test_digital_chain.py", "chain_driver.c")]
    done = subprocess.run([*command, "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return exe


def _run(driver, values) -> np.ndarray:
    done = subprocess.run([str(driver)], input=np.asarray(values, dtype=float).tobytes(), capture_output=True)
    assert done.returncode == 0, done.stderr
    return np.frombuffer(done.stdout, dtype=float)


def test_the_c_integrator_steps_as_the_python_block_for_60_s(driver):
    """A 14-bit ADC's record of a sine with noise and an offset, 60 s: every sample equal."""
    rng = np.random.default_rng(0)
    t = np.arange(N) / FS
    lsb = 20.0 / 2**14
    adc = np.round((3.0 * np.sin(2 * np.pi * 12.0 * t) + 0.05 + rng.normal(0.0, 0.2, N)) / lsb) * lsb
    python = DigitalDoubleIntegrator(FS)
    want = np.concatenate([python.process(block / SENSITIVITY) for block in np.array_split(adc, 7)])
    got = _run(driver, [0, len(python.sos), SENSITIVITY, *python.sos.ravel(), N, *adc])
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("compensate", [False, True])
def test_the_c_feedforward_steps_as_the_python_block_for_60_s(driver, compensate):
    """Fig. 5's profile (and 50 s held at 100 Hz after it), at every DAQ instant: equal."""
    t = np.arange(N) / FS
    want = Feedforward(MODEL, PROFILE, 1e-3, compensate)(t)
    model = [MODEL.K, MODEL.zeta, MODEL.wn_rad_s, 1e-3, float(compensate)]
    got = _run(driver, [1, 4, *PROFILE.times_s, *PROFILE.freqs_hz, *model, N, *t])
    np.testing.assert_array_equal(got, want)


def test_the_c_source_allocates_nothing_and_calls_only_libm(tmp_path):
    """The object file's undefined symbols: the six libm functions it uses, and nothing else
    (no malloc, free, printf: it runs on a target without an operating system's heap)."""
    obj = tmp_path / "digital_chain.o"
    flags = ["-std=c99", "-Wall", "-Werror", "-O2", "-ffp-contract=off", "-fno-builtin"]
    subprocess.run(["gcc", *flags, "-c", str(source_folder() / "digital_chain.c"), "-o", str(obj)], check=True)
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    assert set(undefined[1::2]) <= {"sqrt", "fma", "sin", "atan2", "pow", "fabs"}, undefined


@pytest.fixture(scope="module")
def fmus():
    sos = DigitalDoubleIntegrator(FS).sos.tolist()
    values = {"times": [0.0, 1.0], "freqs": [20.0, 100.0], "K": MODEL.K, "zeta": MODEL.zeta, "wn": MODEL.wn_rad_s}
    return {
        "integrator": chain_fmu(INTEGRATOR, FS, {"sos": sos, "sensitivity": SENSITIVITY}),
        "feedforward": chain_fmu(FEEDFORWARD, FS, values | {"amplitude": 1e-3, "compensate": False}),
    }


@pytest.mark.parametrize("name", ["integrator", "feedforward"])
def test_the_chain_fmus_validate_and_refuse_another_step(fmus, name):
    """fmpy's validation finds no problem; a step that is not the sample period is refused."""
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    assert float(md.defaultExperiment.stepSize) == 1 / FS
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(extracted(fmus[name], file_sha256(fmus[name]))),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="check",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    try:
        slave.doStep(0.0, 1 / FS)
        assert slave.dll.fmi2DoStep(slave.component, ctypes.c_double(1 / FS), ctypes.c_double(2 / FS), 1) == 3
    finally:
        slave.terminate()
        slave.freeInstance()


C_BLOCKS = ['components.digital.block="c_double_integrator"', 'components.source.block="c_feedforward"']


def test_a_cosimulation_with_the_c_blocks_is_bit_identical():
    """Fig. 5's feedforward run with both C FMUs in place of the Python blocks: every channel
    equal, 3 s of it (the 10-s multisine run is the slow test below)."""
    python = simulate(load_system("feedforward", duration_s=3.0))
    c = simulate(load_system("feedforward", C_BLOCKS, duration_s=3.0))
    assert list(c) == list(python)
    for name in python:
        np.testing.assert_array_equal(c[name], python[name], err_msg=name)


def test_a_c_block_checkpoints_and_resumes_bit_identically():
    """The FMU's state (its serialised struct) is the block's checkpoint: restored into a fresh
    block, it continues as the first one does."""
    rng = np.random.default_rng(1)
    x, t = rng.normal(0.0, 1.0, 2000), np.arange(2000) / FS
    first = c_double_integrator_block(FS, sensitivity_V_per_mps2=SENSITIVITY)
    whole = first.process(t, {"in": x})["out"]
    second = c_double_integrator_block(FS, sensitivity_V_per_mps2=SENSITIVITY)
    second.process(t[:1000], {"in": x[:1000]})
    third = c_double_integrator_block(FS, sensitivity_V_per_mps2=SENSITIVITY)
    third.set_state(second.state())
    np.testing.assert_array_equal(third.process(t[1000:], {"in": x[1000:]})["out"], whole[1000:])


@pytest.mark.slow
def test_a_10_s_multisine_cosimulation_with_the_c_integrator_is_bit_identical():
    """The identification multisine (Table II) with the C integrator in place of the Python one:
    every channel equal, over its first 10 s (of 60): the start from rest, the cascade's 1-Hz
    high-passes settling, six periods of the 1.6384-s multisine and ten of the master's 1-s
    chunks. The integrator's FMU has no state a longer run reaches: it is a linear,
    time-invariant filter that ignores the step's time (fmi2DoStep only checks the step size),
    and its recursion over 1.2 million samples, 60 s, is checked against the Python block by
    test_the_c_integrator_steps_as_the_python_block_for_60_s."""
    sets = ['components.digital.block="c_double_integrator"']
    python = simulate(load_system("multisine-encoder", duration_s=10.0))
    c = simulate(load_system("multisine-encoder", sets, duration_s=10.0))
    for name in python:
        np.testing.assert_array_equal(c[name], python[name], err_msg=name)


def test_the_c_chain_exported_as_an_ssp_package_runs_in_libcosim(tmp_path):
    """Fig. 5's feedforward system with both C blocks, exported as an SSP package: the blocks
    are FMU components, the DAQ's paths direct connections (feedforward.u -> speaker.u,
    conditioning.v_adc -> digital.v_in). tendonvib runs it as the Python-block system, bit for
    bit; libcosim runs it alone, nothing driven from Python, to its stop time.

    libcosim sets each step's inputs from the outputs of the step before, as the DAQ does: the
    command of instant k reaches the speaker one period later in both. Tolerances (of each
    signal's peak): the command within the DAC's half LSB, 2.44 mV (tendonvib's DAC quantizes
    it to 12 bits, libcosim's connection does not; measured 2.437 mV); the cone 1e-3 (measured
    1.8e-4, from that quantization); the digital displacement 1 % (measured 0.25 %: the ADC's
    14 bits, and the conditioning board's h/2 lag on its held input, 0.31 % at 20 Hz, that
    libcosim's Jacobi coupling adds).
    """
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    from tendonvib.cosim.ssp import SSD_NAME, export_package, load_package, validate_package

    package = export_package("feedforward", tmp_path / "chain.ssp", duration_s=1.0, overrides=C_BLOCKS)
    assert validate_package(package)[0] == SSD_NAME
    run = simulate(load_package(package))
    python = simulate(load_system("feedforward", duration_s=1.0))
    for name in python:
        np.testing.assert_array_equal(run[name], python[name], err_msg=name)
    n = len(run["time_s"])
    execution = CosimExecution.from_ssp_file(str(package))
    observer = CosimObserver.create_time_series(buffer_size=n + 8)
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    probes = {
        "command_V": ("speaker", "u", 1.0),
        "cone_mm": ("speaker", "x_cone", 1e3),
        "digital_mm": ("digital", "out", 1e3),
    }
    refs = {}
    for name, (component, variable, _) in probes.items():
        vr = next(v.reference for v in execution.slave_variables(index[component]) if v.name.decode() == variable)
        refs[name] = (index[component], vr)
        observer.start_time_series(index[component], vr, CosimVariableType.REAL)
    execution.simulate_until(int(round(run["time_s"][-1] * 1e9)) + 50_000)
    # the sample at t_i: the speaker's command of period i - 1 (run index i - 1), its cone at t_i
    # (index i), the integrator's output of instant i - 1 (index i - 1)
    shift = {"command_V": 1, "cone_mm": 0, "digital_mm": 1}
    tolerance = {"command_V": 2.45e-3, "cone_mm": 1e-3, "digital_mm": 1e-2}
    for name, (slave, vr) in refs.items():
        times, _, values = observer.time_series_real_samples(slave, vr, 0, n + 1)
        i = np.rint(np.asarray(times) / 50_000).astype(int)[2:n]
        got, want = np.asarray(values)[2:n] * probes[name][2], run[name][i - shift[name]]
        bound = tolerance[name] if name == "command_V" else tolerance[name] * np.max(np.abs(want))
        assert np.max(np.abs(got - want)) <= bound, (name, np.max(np.abs(got - want)))
