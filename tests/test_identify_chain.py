"""Chain-compensated identification: the chains' values from the FMUs and from a run file, the
plant recovered from analytically filtered, noise-free data, and a run file whose stored
configuration is wrong.

The chains are the rig's paths (tendonvib.cosim.rig; their responses against the linearised
FMUs are in tests/test_rig.py). Independent references here: ``linearize_fmu`` (the compiled
FMUs' own Jacobians) for the circuits; scipy's ZOH discretisation of the whole series system for
the data; the section II-D digital integrator rebuilt here from scipy.signal.butter and the
trapezoid rule.
"""

import json

import control
import h5py
import numpy as np
import pytest
from lab_recordings import K_TRUE, WN_TRUE, ZETA_TRUE, run_cli, schroeder
from scipy import signal

from tendonvib.analysis import chain as C
from tendonvib.analysis.fit import fit_second_order
from tendonvib.analysis.identify import identify_signals
from tendonvib.analysis.linearize import linearize_fmu
from tendonvib.cosim.rig import CONDITIONING, INTEGRATOR, start_values
from tendonvib.errors import ConfigError
from tendonvib.fmus import build_fmu

TRUTH = {"K": K_TRUE, "zeta": ZETA_TRUE, "wn_rad_s": WN_TRUE}
SENSITIVITY = 0.04  # V/(m/s^2): a run configured off the board's nominal 0.0408, so the chain must read it


@pytest.fixture(scope="module")
def linearised():
    """The conditioning board (a_cone, a_base -> v_diff, v_adc) and the analog integrator
    (v_in -> v_out), linearised from their FMUs."""
    cond = linearize_fmu(build_fmu(CONDITIONING), ["a_cone", "a_base"], ["v_diff", "v_adc"])
    integ = linearize_fmu(build_fmu(INTEGRATOR), ["v_in"], ["v_out"])
    return cond, integ


def test_chain_values_come_from_the_fmus_and_from_a_run_configuration():
    """Without a configuration the chain uses the FMUs' start values; a run configuration's
    parameters override them: the overridden chain equals the FMU linearised with those values
    (to 1e-6: the FMU's 3.8e-8 of rounding, tests/test_rig.py)."""
    values = start_values(CONDITIONING)
    assert values["R_hp"] == pytest.approx(326.1e3) and values["C_lp_f"] == pytest.approx(6.3662e-9)
    assert C.digital_chain(20000.0, None, "x").parameters["conditioning.R_hp"] == values["R_hp"]
    config = {"components": {"cond": {"fmu": CONDITIONING, "parameters": {"R_hp": 100e3, "C_lp_f": 1e-8}}}}
    chain = C.digital_chain(20000.0, config, "x", "mm")
    assert chain.parameters["conditioning.R_hp"] == 100e3
    assert chain.provenance["conditioning.R_hp"] == "configuration: components.cond.parameters.R_hp"
    lin = linearize_fmu(build_fmu(CONDITIONING), ["a_cone"], ["v_adc"], start_values={"R_hp": 100e3, "C_lp_f": 1e-8})
    s = 2j * np.pi * np.geomspace(0.2, 1000, 100)
    # x in mm -> a in m/s^2 (1e-3 s^2) -> v_adc -> / sensitivity -> (integrated later) m -> x 1000 mm
    expected = np.squeeze(lin(s)) * s**2 / chain.parameters["digital.sensitivity_V_per_mps2"]
    assert np.max(np.abs(chain.continuous(s.imag / (2 * np.pi)) / expected - 1)) < 1e-6
    with pytest.raises(ConfigError, match="'R_typo' is no parameter of Vibrator.AnalogDoubleIntegrator"):
        C.analog_chain({"components": {"i": {"fmu": INTEGRATOR, "parameters": {"R_typo": 1.0}}}}, "x")


def _scipy_hold(num, den, fs, f):
    A, B, Cm, D = signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, Cm, D), 1 / fs, method="zoh")
    z = np.exp(2j * np.pi * f / fs)
    X = np.linalg.solve(z[:, None, None] * np.eye(Ad.shape[0]) - Ad, np.broadcast_to(Bd, (z.size, *Bd.shape)))
    return (Cd @ X)[:, 0, 0]


@pytest.mark.parametrize("fs", [2000.0, 20000.0])
@pytest.mark.parametrize("kind", ["analog", "digital"])
@pytest.mark.parametrize("intersample", ["zoh", "bl"])
def test_chain_compensated_fit_recovers_the_plant_noise_free(fs, kind, intersample):
    """G H_chain (held by a DAC: scipy's ZOH of the series system; or band-limited) with the 1-100
    Hz, 6:1 fit: the plant to 2e-9 relative (measured 1.8e-11, the rounding left at IPOPT's stop;
    the requirement is 1e-4, the bound 100 times what is achieved so that any approximation in the
    chain's model shows)."""
    f = np.arange(1, 164) * fs / 2 ** round(np.log2(fs / 0.61))
    chain = C.chain_for(kind, fs, None, "x", "mm")
    num = np.polymul([K_TRUE * WN_TRUE**2], chain.num)
    den = np.polymul([1, 2 * ZETA_TRUE * WN_TRUE, WN_TRUE**2], chain.den)
    if intersample == "zoh":
        H = _scipy_hold(num, den, fs, f) * chain.discrete(f)
    else:
        H = np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f) * chain.discrete(f)
    fit = fit_second_order((f, H), intersample=intersample, chain=chain, fs_hz=fs, check=True)
    for name, true in TRUTH.items():
        assert fit.params[name] == pytest.approx(true, rel=2e-9), name


def _plant_acceleration():
    """Eq. (3) in m/V, differentiated twice: the cone acceleration per volt (m/s^2 / V)."""
    return control.tf([K_TRUE * 1e-3 * WN_TRUE**2, 0, 0], [1, 2 * ZETA_TRUE * WN_TRUE, WN_TRUE**2])


def _simulate_held(system: control.StateSpace, u: np.ndarray, fs: float) -> np.ndarray:
    """Exact samples of a continuous system driven by the DAC-held u (scipy ZOH, state recursion)."""
    sysd = signal.cont2discrete((system.A, system.B, system.C, system.D), 1 / fs, method="zoh")
    _, y, _ = signal.dlsim(sysd[:4] + (1 / fs,), u)
    return np.ravel(y)


def _paper_digital_integrator(x: np.ndarray, fs: float, order: int, fc: float) -> np.ndarray:
    """HPF -> trapezoid -> HPF -> trapezoid -> HPF, from the paper's description (section II-D)."""
    hpf = signal.butter(order, fc, btype="highpass", fs=fs, output="sos")
    for stage in range(3):
        x = signal.sosfilt(hpf, x)
        if stage < 2:
            x = signal.lfilter([0.5 / fs, 0.5 / fs], [1.0, -1.0], x)
    return x


def test_analog_chain_through_the_pipeline(linearised):
    """The cone acceleration through the linearised conditioning and integrator FMUs, DAC-held
    multisine at 2 kHz, steady state: identify with chain "analog" recovers the plant to 5e-6
    (measured 3.8e-8: the gain by which the conditioning FMU's linearisation and the chain's
    ideal-op-amp formulas differ, tests/test_rig.py)."""
    cond, integ = linearised
    fs, period = 2000.0, 4000
    u = schroeder(fs, 2.0, 16 * period)
    path = control.series(control.ss(_plant_acceleration()), cond[0, 0], integ)  # -> v_out, V (1 V per mm)
    y = _simulate_held(path, u, fs)
    keep = slice(5 * period, None)  # 10 s of start transient dropped (slowest pole: 0.326 s, triple)
    result = identify_signals(u[keep], y[keep], fs, input_unit="V", output_unit="mm", chain="analog")
    for name, true in TRUTH.items():
        assert result.fit.params[name] == pytest.approx(true, rel=5e-6), name
    assert result.units == "mm/V" and result.frf.method == "periodic"


def _run_config(fs: float, options: dict) -> dict:
    """A run's configuration: the conditioning FMU, the ADC and a digital integrator block."""
    return {
        "daq": {"rate_hz": fs},
        "components": {
            "conditioning": {"fmu": CONDITIONING},
            "digital": {"block": "double_integrator", "options": options},
        },
        "connections": ["conditioning.v_adc -> adc.accel", "adc.accel -> digital.in"],
        "record": {"digital_mm": {"from": "digital.out", "scale": 1000.0, "unit": "mm"}},
    }


def _write_run(path, config: dict, u: np.ndarray, digital_mm: np.ndarray, fs: float):
    """A run file of the command and the digital channel, with ``config`` stored."""
    with h5py.File(path, "w") as f:
        g = f.create_group("channels")
        for name, values, unit in (
            ("time_s", np.arange(u.size) / fs, "s"),
            ("command_V", u, "V"),
            ("digital_mm", digital_mm, "mm"),
        ):
            g.create_dataset(name, data=values).attrs["unit"] = unit
        f.attrs["config"] = json.dumps(config)
    return path


def test_digital_chain_from_a_run_file(tmp_path, linearised):
    """A run file whose configuration sets the digital integrator to order 2, 0.5 Hz: the ADC
    channel from the linearised conditioning FMU, the integrator built here. ``tendonvib identify
    --chain digital`` takes the integrator from the file and recovers the plant to 5e-6 (measured
    3.8e-8, as above); the paper's 1 Hz integrator assumed instead would be off by more than 1e-3."""
    cond, _ = linearised
    fs, period = 2000.0, 4000
    u = schroeder(fs, 2.0, 16 * period)
    v_adc = _simulate_held(control.series(control.ss(_plant_acceleration()), cond[1, 0]), u, fs)
    digital_mm = 1000 * _paper_digital_integrator(v_adc / SENSITIVITY, fs, 2, 0.5)
    keep = slice(5 * period, None)
    config = _run_config(fs, {"order": 2, "fc_hz": 0.5, "sensitivity_V_per_mps2": SENSITIVITY})
    run = _write_run(tmp_path / "run.h5", config, u[keep], digital_mm[keep], fs)
    out = tmp_path / "id.json"
    proc = run_cli(
        ["identify", run, "--input", "command_V", "--output", "digital_mm", "--chain", "digital", "--json", out],
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    for name, true in TRUTH.items():
        assert report[name] == pytest.approx(true, rel=5e-6), name
    assert report["chain"]["parameters"]["digital.fc_hz"] == 0.5
    paper = identify_signals(u[keep], digital_mm[keep], fs, output_unit="mm", chain="digital", max_residual=1.0)
    assert max(abs(paper.fit.params[k] / v - 1) for k, v in TRUTH.items()) > 1e-3
    wrong = run_cli(["identify", run, "--input", "command_V", "--output", "digital_mm", "--chain", "analog"], tmp_path)
    assert wrong.returncode == 2 and "give --chain digital" in wrong.stderr


def test_a_bad_stored_configuration_is_one_error_naming_the_setting_and_the_file(tmp_path):
    """``identify --chain digital`` on a run file whose stored integrator has a cut-off that is no
    number: one error (exit 2) naming the file and the setting, no traceback."""
    fs = 2000.0
    u = schroeder(fs, 2.0, 4096)
    run = _write_run(tmp_path / "run.h5", _run_config(fs, {"fc_hz": "one", "sensitivity_V_per_mps2": 0.04}), u, u, fs)
    proc = run_cli(["identify", run, "--input", "command_V", "--output", "digital_mm", "--chain", "digital"], tmp_path)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == (
        f"tendonvib: error: {run}: its stored configuration: components.digital.options.fc_hz must be a number in Hz, "
        "got 'one'"
    )
