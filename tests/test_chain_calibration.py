"""The chain calibration (``tendonvib calibrate-chain``) and identification through it
(``identify --chain FILE``), on recordings made with scipy alone: a DAC-held Schroeder multisine
through Eq. (3) (Table II's encoder row), the encoder's 1 um counts, and two sensing channels
through chains whose gains and corners are not the nominal ones:

- the raw acceleration: ``g s^2 s/(s + w_h) w_l/(s + w_l)`` (g = 0.975, 0.47 Hz, 262 Hz) with
  an offset, a linear and a 0.05 Hz drift, white noise and 16-bit quantisation over +-25 g;
- the analog double integrator: the board's high-pass (0.51 Hz), three high-passes (0.46 Hz)
  and two lossy integrators (1.62 Hz), 1030 mm per m above its corners, with white noise.

Each response is exact for the held command (``cont2discrete`` ZOH in state space, each sample
taken before the command of its instant takes effect). The chain is calibrated on one record
and the plant identified on another (another noise draw, 0.7 of the amplitude).
"""

import json

import numpy as np
import pytest
from lab_recordings import K_TRUE, WN_TRUE, ZETA_TRUE, eq3, held_response, run_cli, schroeder, write_csv
from scipy import signal

from tendonvib.analysis.calibration import calibrate_chain, calibrated_chain
from tendonvib.analysis.identify import identify
from tendonvib.errors import ConfigError, RecordingError

FS = 5000.0
ACC = {"gain": 0.975, "high_pass_hz": 0.47, "low_pass_hz": 262.0}
ANALOG = {"mm_per_m": 1030.0, "board_hz": 0.51, "high_pass_hz": 0.46, "integrator_hz": 1.62}
HEADER = "time_s,command_V [V],encoder_mm [mm],accel_diff_mps2 [m/s^2],analog_mm [mm]"
#: Identification through the calibrated chain against the true plant: a quarter of the 2 % a
#: lab needs (the error is a bias of the noisy, quantised calibration, not rounding, so the
#: margin is set by the need). Achieved: 0.12 % (zeta, from the acceleration), the rest 0.015 %
#: or below.
IDENTIFY_TOL = 0.005
#: The calibrated chain's response against the true one over 1-100 Hz, relative and in degrees.
#: Achieved: 0.06 % and 0.14 deg (acceleration; the low-pass corner is fitted 0.7 % low from
#: lines below 100 Hz), 0.004 % and 0.013 deg (analog). About 10x: a noise-limited fit.
RESPONSE_TOL, PHASE_TOL_DEG = 0.005, 1.5


def _acceleration_chain():
    wh, wl = 2 * np.pi * ACC["high_pass_hz"], 2 * np.pi * ACC["low_pass_hz"]
    return np.array([ACC["gain"] * wl, 0.0, 0.0, 0.0]), np.polymul([1.0, wh], [1.0, wl])


def _analog_chain():
    b0, b1, li = (2 * np.pi * ANALOG[k] for k in ("board_hz", "high_pass_hz", "integrator_hz"))
    den = np.polymul(np.polymul([1.0, b0], np.polymul([1.0, b1], np.polymul([1.0, b1], [1.0, b1]))),
                     np.polymul([1.0, li], [1.0, li]))  # fmt: skip
    return np.array([ANALOG["mm_per_m"], 0, 0, 0, 0, 0, 0.0]), den


def _held(num, den, u):
    """``held_response`` in state space (``dlsim``), well conditioned at these orders."""
    A, B, C, D = signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), 1 / FS, method="zoh")
    y = np.ravel(signal.dlsim((Ad, Bd, Cd, np.zeros_like(Dd), 1 / FS), u)[1])
    return y + float(Dd[0, 0]) * np.concatenate([[0.0], u[:-1]])


def record(path, seed: int, amplitude: float, duration_s: float = 30.0):
    rng = np.random.default_rng(seed)
    n = int(duration_s * FS)
    t = np.arange(n) / FS
    u = amplitude * schroeder(FS, 2.0, n)
    g_num, g_den = eq3(K_TRUE * 1e-3)  # m/V
    encoder_mm = np.round(held_response(g_num, g_den, u, FS) / 1e-6) * 1e-3
    a_num, a_den = _acceleration_chain()
    acc = _held(np.polymul(g_num, a_num), np.polymul(g_den, a_den), u)
    acc += 0.02 + 0.004 * t / duration_s + 0.01 * np.sin(2 * np.pi * 0.05 * t) + rng.normal(0, 3e-3 * acc.std(), n)
    lsb = 2 * 25 * 9.80665 / 2**16
    acc = np.round(acc / lsb) * lsb
    b_num, b_den = _analog_chain()
    analog = _held(np.polymul(g_num, b_num), np.polymul(g_den, b_den), u)
    analog += 1e-3 + rng.normal(0, 3e-3 * analog.std(), n)
    write_csv(path, {"t": t, "u": u, "e": encoder_mm, "a": acc, "y": analog}, HEADER)
    return path


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("chain")
    return record(d / "calibration.csv", 1, 1.0), record(d / "identified.csv", 2, 0.7)


@pytest.fixture(scope="module")
def calibration(records):
    return calibrate_chain(records[0])


@pytest.mark.parametrize(
    "channel, true", [("accel_diff_mps2", _acceleration_chain), ("analog_mm", _analog_chain)], ids=["accel", "analog"]
)
def test_the_calibrated_chain_is_the_true_one(calibration, channel, true):
    f = np.geomspace(1.0, 100.0, 40)
    fitted = calibrated_chain(calibration, channel, "m").response(f)
    num, den = true()
    truth = signal.freqs(num, den, 2 * np.pi * f)[1]  # the channel's unit per m
    ratio = fitted / truth
    assert np.max(np.abs(np.abs(ratio) - 1)) < RESPONSE_TOL
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < PHASE_TOL_DEG


def test_the_acceleration_path_gives_its_gain_and_corners(calibration):
    """Two corners decades apart, each identifiable: within 2 % (the analog path's six corners
    trade off against each other, so only its response is checked)."""
    fit = calibration["channels"]["accel_diff_mps2"]
    assert fit["gain"] == pytest.approx(ACC["gain"], rel=0.005)
    assert fit["high_pass_hz"][0] == pytest.approx(ACC["high_pass_hz"], rel=0.02)
    assert fit["low_pass_hz"][0] == pytest.approx(ACC["low_pass_hz"], rel=0.02)
    assert all(e > 0 for e in fit["standard_errors"]["corners_hz"])


def test_calibrate_then_identify_through_the_console_script(records, tmp_path):
    """The lab's procedure: calibrate on one record, identify the other through the chain file."""
    calib, identified = records
    chain = tmp_path / "chain.json"
    proc = run_cli(["calibrate-chain", calib, "--out", chain], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert set(json.loads(chain.read_text())["channels"]) == {"accel_diff_mps2", "analog_mm"}
    for channel in ("accel_diff_mps2", "analog_mm"):
        out = tmp_path / f"{channel}.json"
        proc = run_cli(["identify", identified, "--input", "command_V", "--output", channel, "--chain", chain,
                        "--json", out], tmp_path)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        p = json.loads(out.read_text())
        assert p["K"] == pytest.approx(K_TRUE, rel=IDENTIFY_TOL)
        assert p["zeta"] == pytest.approx(ZETA_TRUE, rel=IDENTIFY_TOL)
        assert p["wn_rad_s"] == pytest.approx(WN_TRUE, rel=IDENTIFY_TOL)


def test_a_calibration_in_python_is_the_file_in_the_cli(records, calibration, tmp_path):
    """``chain=`` takes the calibration's content as the command takes its file: the same fit."""
    chain = tmp_path / "chain.json"
    chain.write_text(json.dumps(calibration))
    by_dict = identify(records[1], "command_V", "analog_mm", chain=calibration)
    by_file = identify(records[1], "command_V", "analog_mm", chain=str(chain))
    assert by_dict.fit.params == by_file.fit.params


def test_bad_chains_are_one_error_naming_them(records, calibration, tmp_path):
    with pytest.raises(ConfigError, match=r"calibrates accel_diff_mps2, analog_mm, not 'encoder_mm'"):
        identify(records[1], "command_V", "encoder_mm", chain=calibration)
    with pytest.raises(ConfigError, match=r"chain \(chain\) must be one of none, analog, digital or a chain file"):
        identify(records[1], "command_V", "analog_mm", chain="analgo")
    with pytest.raises(ConfigError, match=r"missing\.json cannot be read"):
        identify(records[1], "command_V", "analog_mm", chain=str(tmp_path / "missing.json"))
    with pytest.raises(RecordingError, match=r"no column 'u' \(command\)"):
        calibrate_chain(records[0], command="u")
