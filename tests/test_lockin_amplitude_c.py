"""The lock-in amplitude controller in C (tendonvib/control/realtime/lockin_amplitude.c, the
``c_lockin_amplitude`` block of tendonvib/control/digital_chain.py): the plain C99 source
compiled outside any FMU and stepped against the Python block, its FMU in a co-simulation of
``amplitude-control`` in place of the Python block, and the closed loop exported as an SSP
package and run by libcosim. The C code performs the Python block's floating-point operations
in their order (numpy's complex arithmetic included), so every comparison with tendonvib's
Python block is exact; the libcosim run differs by its coupling, with the tolerances stated."""

import ctypes
import subprocess

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from tendonvib.control.digital_chain import c_lockin_amplitude_block, lockin_values, source_folder
from tendonvib.control.lockin_amplitude import LockInAmplitudeBlock
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.errors import ConfigError
from tendonvib.signals.demodulation import demodulate
from tendonvib.signals.sources import FrequencyProfile

FS = 20_000.0
OPTIONS = {  # amplitude-control.toml's controller, with the unity-gain board's sensitivity (V per m/s^2)
    "amplitude_m": 1e-3,
    "model": {"K_m_per_V": -6.789e-4, "zeta": 0.17707, "wn_rad_s": 237.16},
    "profile": {"times_s": [0.0, 1.0, 9.0, 10.0], "freqs_hz": [20.0, 20.0, 100.0, 100.0]},
    "sensitivity_V_per_mps2": 0.020394324259558566,
}
C_BLOCK = ['components.control.block="c_lockin_amplitude"']
PORTS = ("out", "acc", "displacement", "amplitude", "gain", "phase")
_D = ctypes.POINTER(ctypes.c_double)


class _Config(ctypes.Structure):
    """``tv_lockin_config`` of lockin_amplitude.h, field for field."""

    _fields_ = [
        ("fs_hz", ctypes.c_double), ("update_periods", ctypes.c_int), ("alpha", ctypes.c_double),
        ("beta", ctypes.c_double), ("lockin_periods", ctypes.c_int), ("lockin_stages", ctypes.c_int),
        ("amplitude_m", ctypes.c_double), ("u_max_V", ctypes.c_double), ("K_m_per_V", ctypes.c_double),
        ("zeta", ctypes.c_double), ("wn_rad_s", ctypes.c_double), ("n_points", ctypes.c_int),
        ("times_s", _D), ("freqs_hz", _D), ("n_sections", ctypes.c_int), ("sos", _D),
        ("sensitivity_V_per_mps2", ctypes.c_double), ("n_num", ctypes.c_int), ("n_den", ctypes.c_int),
        ("num", _D), ("den", _D), ("n_response_sections", ctypes.c_int), ("response_sos", _D),
    ]  # fmt: skip


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    """The C source and tests/lockin_driver.c compiled with warnings as errors, loaded by ctypes."""
    library = tmp_path_factory.mktemp("lockin") / "lockin_driver.so"
    c = source_folder()
    command = ["gcc", "-std=c99", "-Wall", "-Werror", "-Wextra", "-pedantic", "-O2", "-ffp-contract=off", "-fPIC"]
    command += ["-shared", f"-I{c}", str(c / "digital_chain.c"), str(c / "lockin_amplitude.c")]
    command += [str(__file__).replace("test_lockin_amplitude_c.py", "lockin_driver.c"), "-lm", "-o", str(library)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lib = ctypes.CDLL(str(library))
    lib.driver_run.restype = ctypes.c_long
    return lib


def _c_run(driver, block: LockInAmplitudeBlock, t: np.ndarray, adc: np.ndarray) -> np.ndarray:
    """The C controller built from ``block``'s coefficients, stepped over the record: one row per
    sample (command, acc, displacement, amplitude, gain, phase)."""
    v = lockin_values(block)
    arrays = [np.ascontiguousarray(v[k], dtype=float) for k in ("times", "freqs", "sos", "num", "den", "response_sos")]
    times, freqs, sos, num, den, rsos = (a.ctypes.data_as(_D) for a in arrays)
    config = _Config(
        v["fs"], v["update_periods"], v["alpha"], v["beta"], v["lockin_periods"], v["lockin_stages"],
        v["amplitude"], v["u_max"], v["K"], v["zeta"], v["wn"], len(v["times"]), times, freqs, len(v["sos"]),
        sos, v["sensitivity"], len(v["num"]), len(v["den"]), num, den, len(v["response_sos"]), rsos,
    )  # fmt: skip
    assert driver.driver_init(ctypes.byref(config)) == 0
    t, adc = np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(adc, dtype=float)
    out = np.zeros((len(t), 7))
    done = driver.driver_run(len(t), t.ctypes.data_as(_D), adc.ctypes.data_as(_D), out.ctypes.data_as(_D))
    assert done == len(t)
    return out[:, :6]


def _python_run(block: LockInAmplitudeBlock, t: np.ndarray, adc: np.ndarray) -> np.ndarray:
    """The Python block as the master runs it: commands, then the measurements, chunk by chunk."""
    rows = []
    for i in range(0, len(t), block.latency):
        tk = t[i : i + block.latency]
        sent = block.command(tk)["out"]
        seen = block.process(tk, {"accel": adc[i : i + block.latency]})
        rows.append(np.column_stack([sent, *(seen[p] for p in PORTS[1:])]))
    return np.concatenate(rows)


@pytest.mark.parametrize("u_max", [9.9, 1.0])
def test_the_c_controller_steps_as_the_python_block(driver, u_max):
    """3 s of an acceleration record along Fig. 5's profile (a 1-mm sine at the reference's
    phase, modulated by 20 %, with noise), the loop open: every command and every output equal,
    with the command free (9.9 V) and saturated (1 V)."""
    rng = np.random.default_rng(0)
    t = np.arange(int(3 * FS)) / FS
    profile = FrequencyProfile(OPTIONS["profile"]["times_s"], OPTIONS["profile"]["freqs_hz"])
    acc = 1e-3 * (2 * np.pi * profile.frequency(t)) ** 2 * np.sin(profile.phase(t) + 0.3)
    adc = OPTIONS["sensitivity_V_per_mps2"] * acc * (1 + 0.2 * np.sin(2 * np.pi * 0.7 * t))
    adc += 1e-4 * rng.normal(size=t.size)
    c = _c_run(driver, LockInAmplitudeBlock(FS, **OPTIONS, u_max_V=u_max), t, adc)
    python = _python_run(LockInAmplitudeBlock(FS, **OPTIONS, u_max_V=u_max), t, adc)
    assert np.max(np.abs(python[:, 0])) <= u_max * (1 + 1e-12)
    for i, port in enumerate(PORTS):
        np.testing.assert_array_equal(c[:, i], python[:, i], err_msg=port)


def test_the_c_controller_calls_only_libm_and_the_chain(tmp_path):
    """The object file's undefined symbols: a few libm functions and digital_chain.c's step
    functions (no allocation, no I/O)."""
    obj = tmp_path / "lockin_amplitude.o"
    flags = ["-std=c99", "-Wall", "-Werror", "-O2", "-ffp-contract=off", "-fno-builtin", f"-I{source_folder()}"]
    subprocess.run(["gcc", *flags, "-c", str(source_folder() / "lockin_amplitude.c"), "-o", str(obj)], check=True)
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    libm = {"sqrt", "fma", "sin", "cos", "atan2", "hypot", "pow", "fabs"}
    chain = {"tv_integrator_init", "tv_integrator_step", "tv_feedforward_init", "tv_feedforward_frequency", "tv_pow2"}
    assert set(undefined[1::2]) <= libm | chain | {"tv_feedforward_phase"}, undefined


def test_the_c_controller_fmu_is_valid_and_refuses_what_it_cannot_hold():
    """The FMU passes fmpy's validation; a third lock-in stage or a window longer than the C
    history (a 5-Hz profile at 20 kHz: 4000 samples) is refused before anything is built."""
    block = c_lockin_amplitude_block(FS, **OPTIONS)
    assert validate_fmu(str(block.fmu)) == []
    assert block.latency == 100
    with pytest.raises(ConfigError, match="lockin_stages 3"):
        c_lockin_amplitude_block(FS, **OPTIONS, lockin_stages=3)
    low = OPTIONS | {"profile": {"times_s": [0.0, 1.0], "freqs_hz": [5.0, 100.0]}}
    with pytest.raises(ConfigError, match="spans 4000 DAQ samples"):
        c_lockin_amplitude_block(FS, **low)


def _bit_identical(duration_s: float) -> None:
    python = simulate(load_system("amplitude-control", duration_s=duration_s))
    c = simulate(load_system("amplitude-control", C_BLOCK, duration_s=duration_s))
    assert list(c) == list(python)
    for name in python:
        np.testing.assert_array_equal(c[name], python[name], err_msg=name)


def test_a_3_s_amplitude_control_run_with_the_c_controller_is_bit_identical():
    """amplitude-control (the triceps load, Fig. 5's profile) with the C FMU in place of the
    Python block: every channel equal over 3 s (the 11-s run is the slow test below)."""
    _bit_identical(3.0)


@pytest.mark.slow
def test_an_11_s_amplitude_control_run_with_the_c_controller_is_bit_identical():
    """The same over 11 s (220 000 DAQ samples, 2200 updates of the law): every state the
    controller reaches in a 60-s run (measured on the Python block): the first measurement taken
    whole (its command at 0.105 s), the adaptation along the 20 -> 100 Hz sweep (1-9 s), the
    corner at 9 s and the hold at 100 Hz, and 1 s past the profile's last point (10 s), where the
    profile's frequency and phase take their branch for times after it, which a 10-s run never
    reaches (200 updates, 16 of the law's 0.06-s memories: the correction there is the 60-s run's,
    its gain constant within 1e-5 from 10 s to 60 s). The command is never limited in the 60-s
    run (its largest demand 8.40 V, below u_max_V = 9.9 V), so no saturation is left out (the
    open-loop test above saturates it at 1 V). What 60 s adds is only more of that steady hold."""
    _bit_identical(11.0)


def _libcosim(package, n: int) -> dict[str, np.ndarray]:
    """libcosim's run of a package to its end, at its step: the cone (mm) and the speaker's
    command (V) on tendonvib's DAQ grid (NaN where libcosim has no sample)."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    execution = CosimExecution.from_ssp_file(str(package))
    observer = CosimObserver.create_time_series(buffer_size=n + 8)
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {}
    for name, component, variable in (("cone_mm", "speaker", "x_cone"), ("command_V", "speaker", "u")):
        vr = next(v.reference for v in execution.slave_variables(index[component]) if v.name.decode() == variable)
        refs[name] = (index[component], vr)
        observer.start_time_series(index[component], vr, CosimVariableType.REAL)
    assert execution.simulate_until(n * 50_000)
    out = {}
    for name, (slave, vr) in refs.items():
        times, _, values = observer.time_series_real_samples(slave, vr, 0, n + 1)
        i = np.rint(np.asarray(times) / 50_000).astype(int)
        # the sample at t_i: the cone at t_i; the command the controller sent for instant i - 1
        i = i if name == "cone_mm" else i - 1
        keep = (i >= 1) & (i < n)
        out[name] = np.full(n, np.nan)
        out[name][i[keep]] = np.asarray(values)[keep] * (1e3 if name == "cone_mm" else 1.0)
    assert np.isfinite(out["cone_mm"][-1]), "libcosim stopped before the end"
    return out


def _closed_loop_in_libcosim(tmp_path, duration_s: float, after_s: float) -> dict[str, float]:
    """amplitude-control from rest with the C controller, as an SSP package: tendonvib's run of
    it (bit for bit the system's) and libcosim's; the cone's envelope (the lock-in amplitude at
    the reference's phase, mm) against the 1-mm target and each other, the command's amplitude
    against each other, after ``after_s``."""
    from tendonvib.cosim.ssp import SSD_NAME, export_package, load_package, validate_package

    sets = [*C_BLOCK, 'physics.start="rest"']  # libcosim starts from the FMUs' start values
    package = export_package("amplitude-control", tmp_path / "loop.ssp", duration_s=duration_s, overrides=sets)
    assert validate_package(package)[0] == SSD_NAME
    run = simulate(load_package(package))
    system = simulate(load_system("amplitude-control", sets, duration_s=duration_s))
    for name in system:
        np.testing.assert_array_equal(run[name], system[name], err_msg=name)
    t = run["time_s"]
    other = _libcosim(package, len(t))
    profile = FrequencyProfile(OPTIONS["profile"]["times_s"], OPTIONS["profile"]["freqs_hz"])
    first = int(np.flatnonzero(np.isfinite(other["command_V"]))[0])  # libcosim's first sample
    last = int(np.flatnonzero(np.isfinite(other["command_V"]))[-1]) + 1
    phase, w = profile.phase(t[first:last]), t[first:last] >= after_s
    ours = {k: demodulate(phase, run[k][first:last])[w] for k in ("cone_mm", "command_V")}
    theirs = {k: demodulate(phase, other[k][first:last])[w] for k in ("cone_mm", "command_V")}
    return {
        "tendonvib": float(np.max(np.abs(np.abs(ours["cone_mm"]) - 1.0))),
        "libcosim": float(np.max(np.abs(np.abs(theirs["cone_mm"]) - 1.0))),
        "envelopes": float(np.max(np.abs(np.abs(theirs["cone_mm"]) - np.abs(ours["cone_mm"])))),
        "command": float(np.max(np.abs(np.abs(theirs["command_V"]) / np.abs(ours["command_V"]) - 1.0))),
    }


def test_the_closed_loop_runs_in_libcosim(tmp_path):
    """amplitude-control's plant FMUs and the C controller's FMU (the DAQ's paths direct
    connections: conditioning.v_adc -> control.accel, control.u -> speaker.u), 1 s of it at
    the package's step, 50 us (the DAQ period, which the controller's FMU requires), at 20 Hz.

    libcosim's coupling holds each FMU's inputs over a step (an h/2 lag per connection, and the
    command one DAQ period later than tendonvib's DAC gives it) and leaves out the DAC's and the
    ADC's quantization. Tolerances (measured): the cone's envelope over 0.3-1 s, after the
    start from rest, within 3 % of the 1-mm target in libcosim (1.1 %; tendonvib 2.7 %) and of
    tendonvib's envelope (1.5 %); the command's amplitude within 3 % of tendonvib's (1.7 %)."""
    got = _closed_loop_in_libcosim(tmp_path, 1.0, 0.3)
    assert got["libcosim"] <= 0.03 and got["tendonvib"] <= 0.03, got
    assert got["envelopes"] <= 0.03 and got["command"] <= 0.03, got


@pytest.mark.slow
def test_the_whole_closed_loop_runs_in_libcosim(tmp_path):
    """The whole 10-s profile (20 -> 100 Hz), after 0.5 s. Tolerances (measured, the README's
    numbers): the cone's envelope within 1 % of 1 mm in both runs (libcosim 0.46 %, tendonvib
    0.38 %) and within 0.6 % of each other (0.31 %); the command's amplitude within 6 % of
    tendonvib's (3.9 %, mid-sweep: the controller compensates libcosim's extra lag)."""
    got = _closed_loop_in_libcosim(tmp_path, 10.0, 0.5)
    assert got["libcosim"] <= 0.01 and got["tendonvib"] <= 0.01, got
    assert got["envelopes"] <= 0.006 and got["command"] <= 0.06, got
