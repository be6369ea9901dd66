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

Two more pairs of records add to both sensing channels what a real encoder-attached record has:

- the attached set-up: the accelerometers measure the cone relative to the speaker's base,
  which the reaction of 0.16 kg of cone and slide moves on its mount (a 0.45 kg base on
  1.4 MN/m, 281 Hz, damping ratio 0.15), ``A(s) = 1 + (m / k) s^2 / (1 + 2 zeta s / w_m +
  (s / w_m)^2)``: the differential acceleration 5.1 % short of the encoder's at 100 Hz (not
  the calibration's own mass ratio and damping, 0.31 and 0.2);
- and, with it, the accelerometers' resonance at 1 kHz, damping ratio 0.7.
"""

import json

import numpy as np
import pytest
from lab_recordings import K_TRUE, WN_TRUE, ZETA_TRUE, eq3, held_response, run_cli, schroeder, write_csv
from scipy import linalg, signal

from tendonvib.analysis.calibration import (
    calibrate_chain,
    calibrated_chain,
    chain_parts,
    load_calibration,
    sensing_calibration,
)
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
#: The same with the attached set-up, for the sensing chain without it (the board alone, what
#: the controllers sense with): the low-pass corner trades against the set-up's term, both
#: shaping the high band, and the set-up's true mass ratio and damping are not the
#: calibration's. Achieved: 0.48 % and 0.52 deg (acceleration), 0.01 % and 0.04 deg (analog);
#: 2x, as the acceleration's is a model error, not noise.
ATTACHED_RESPONSE_TOL = 0.01
#: The attached set-up: the moving mass (cone and slide), the base's, the mount's stiffness
#: and damping ratio; kg, kg, N/m, -.
MOUNT = {"moving_kg": 0.16, "base_kg": 0.45, "stiffness_N_per_m": 1.4e6, "zeta": 0.15}
#: The accelerometers' resonance of the resonant records, Hz, and its damping ratio.
RESONANCE_HZ, RESONANCE_ZETA = 1000.0, 0.7
#: The fitted resonance's time constant tau = 2 zeta / w_n against the true 222.8 us. Achieved:
#: 0.23 % (standard error 0.12 %): the analog path, with no 250 Hz low-pass whose lag the
#: resonance's could trade for, pins it for both channels. 3 %: 13x achieved, 0.24 deg of
#: phase at 100 Hz.
TAU_TOL = 0.03


def _acceleration_chain():
    wh, wl = 2 * np.pi * ACC["high_pass_hz"], 2 * np.pi * ACC["low_pass_hz"]
    return np.array([ACC["gain"] * wl, 0.0, 0.0, 0.0]), np.polymul([1.0, wh], [1.0, wl])


def _mount():
    """``A(s)``: the differential acceleration over the encoder's with the base on its mount."""
    m, mb, k, zeta = (MOUNT[key] for key in ("moving_kg", "base_kg", "stiffness_N_per_m", "zeta"))
    wm = np.sqrt(k / mb)
    den = np.array([1 / wm**2, 2 * zeta / wm, 1.0])
    return np.polyadd(den, [m / k, 0.0, 0.0]), den


def _resonance():
    wn = 2 * np.pi * RESONANCE_HZ
    return np.array([wn**2]), np.array([1.0, 2 * RESONANCE_ZETA * wn, wn**2])


def _with(chain, *factors):
    num, den = chain
    for f_num, f_den in factors:
        num, den = np.polymul(num, f_num), np.polymul(den, f_den)
    return num, den


def _analog_chain():
    b0, b1, li = (2 * np.pi * ANALOG[k] for k in ("board_hz", "high_pass_hz", "integrator_hz"))
    den = np.polymul(np.polymul([1.0, b0], np.polymul([1.0, b1], np.polymul([1.0, b1], [1.0, b1]))),
                     np.polymul([1.0, li], [1.0, li]))  # fmt: skip
    return np.array([ANALOG["mm_per_m"], 0, 0, 0, 0, 0, 0.0]), den


#: Samples per block of :func:`_held`'s lifted recursion.
BLOCK = 512


def _held(num, den, u):
    """``held_response`` in state space, well conditioned at these orders: the ZOH equivalent
    ``x_(k+1) = Ad x_k + Bd u_k``, ``y_k = Cd x_k + Dd u_(k-1)`` from rest, the recursion
    ``scipy.signal.dlsim`` runs sample by sample, run a block of L = BLOCK samples at a time
    (its lifted form): ``y = O x_0 + T u`` over the block, O's rows ``Cd Ad^i`` and T the
    lower-triangular Toeplitz matrix of the Markov parameters ``Cd Ad^(i-1) Bd``, and the next
    block's state ``Ad^L x_0 + sum_m Ad^(L-1-m) Bd u_m``. The same sums in another order: it
    differs from ``dlsim`` by at most 3e-14 of the signal's standard deviation (below the 10
    digits the records keep), at a twentieth of the cost (numpy products, not a Python loop
    over 150 000 samples)."""
    A, B, C, D = signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((A, B, C, D), 1 / FS, method="zoh")
    n = Ad.shape[0]
    powers = np.empty((BLOCK + 1, n, n))  # Ad^i, i = 0..L
    powers[0] = np.eye(n)
    for i in range(BLOCK):
        powers[i + 1] = Ad @ powers[i]
    free = (Cd @ powers[:BLOCK])[:, 0, :]  # O: row i is Cd Ad^i
    driven = (powers[:BLOCK] @ Bd)[:, :, 0]  # row i is Ad^i Bd
    forced = linalg.toeplitz(np.concatenate([[0.0], free[:-1] @ Bd[:, 0]]), np.zeros(BLOCK))  # T
    blocks = np.concatenate([u, np.zeros(-u.size % BLOCK)]).reshape(-1, BLOCK)
    starts, x = np.empty((blocks.shape[0], n)), np.zeros(n)
    for j, block in enumerate(blocks):
        starts[j] = x
        x = powers[BLOCK] @ x + block[::-1] @ driven
    y = (starts @ free.T + blocks @ forced.T).ravel()[: u.size]
    return y + float(Dd[0, 0]) * np.concatenate([[0.0], u[:-1]])


def record(path, seed: int, amplitude: float, duration_s: float = 30.0, factors=()):
    """A record; ``factors``: (num, den) pairs both sensing channels are multiplied by."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * FS)
    t = np.arange(n) / FS
    u = amplitude * schroeder(FS, 2.0, n)
    g_num, g_den = eq3(K_TRUE * 1e-3)  # m/V
    encoder_mm = np.round(held_response(g_num, g_den, u, FS) / 1e-6) * 1e-3
    a_num, a_den = _with(_acceleration_chain(), *factors)
    acc = _held(np.polymul(g_num, a_num), np.polymul(g_den, a_den), u)
    acc += 0.02 + 0.004 * t / duration_s + 0.01 * np.sin(2 * np.pi * 0.05 * t) + rng.normal(0, 3e-3 * acc.std(), n)
    lsb = 2 * 25 * 9.80665 / 2**16
    acc = np.round(acc / lsb) * lsb
    b_num, b_den = _with(_analog_chain(), *factors)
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


@pytest.fixture(scope="module")
def mounted(tmp_path_factory):
    d = tmp_path_factory.mktemp("mounted")
    factors = (_mount(),)
    return record(d / "calibration.csv", 1, 1.0, factors=factors), record(d / "identified.csv", 2, 0.7, factors=factors)


@pytest.fixture(scope="module")
def resonant(tmp_path_factory):
    d = tmp_path_factory.mktemp("resonant")
    factors = (_mount(), _resonance())
    return record(d / "calibration.csv", 1, 1.0, factors=factors), record(d / "identified.csv", 2, 0.7, factors=factors)


def _within(params) -> bool:
    truth = {"K": K_TRUE, "zeta": ZETA_TRUE, "wn_rad_s": WN_TRUE}
    return all(abs(params[k] / v - 1) < IDENTIFY_TOL for k, v in truth.items())


def _response(num, den, f):
    return signal.freqs(num, den, 2 * np.pi * f)[1]


def _close(fitted, truth, tol: float) -> None:
    ratio = fitted / truth
    assert np.max(np.abs(np.abs(ratio) - 1)) < tol
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < PHASE_TOL_DEG


def test_the_attached_set_up_is_fitted_not_taken_for_the_board(mounted):
    """The raw acceleration's ratio to the encoder holds the base's motion on its mount. A gain,
    a high-pass and a low-pass alone bend to it (the gain 1.2 % low, the chain 3.8 % off the
    channel's at 100 Hz), and identification, which weights the acceleration's high band, takes
    the rest for the plant: zeta 1.35 % low. The set-up's term takes it: the board alone within
    ATTACHED_RESPONSE_TOL, the term's c within 20 % of m / k (measured 11 % low: the set-up's
    mass ratio and damping are not the calibration's), and K, zeta, wn from either channel
    within IDENTIFY_TOL (measured 0.05 % at worst)."""
    calib, identified = mounted
    without = calibrate_chain(calib, attached=False)
    assert identify(identified, "command_V", "accel_diff_mps2", chain=without).fit.params["zeta"] < 0.99 * ZETA_TRUE
    calibration = calibrate_chain(calib)
    f = np.geomspace(1.0, 100.0, 40)
    for channel, true in (("accel_diff_mps2", _acceleration_chain), ("analog_mm", _analog_chain)):
        fit = calibration["channels"][channel]
        assert fit["attachment_s2"] == pytest.approx(MOUNT["moving_kg"] / MOUNT["stiffness_N_per_m"], rel=0.2)
        assert fit["standard_errors"]["attachment_s2"] > 0
        board = chain_parts({k: fit[k] for k in ("gain", "high_pass_hz", "low_pass_hz")})
        _close(_response(*board, f), _response(*true(), f), ATTACHED_RESPONSE_TOL)
        with_set_up = calibrated_chain(calibration, channel, "m").response(f)
        _close(with_set_up, _response(*_with(true(), _mount()), f), ATTACHED_RESPONSE_TOL)
        assert _within(identify(identified, "command_V", channel, chain=calibration).fit.params), channel


def test_the_resonance_is_fitted_carried_and_sensed(resonant, tmp_path):
    """The accelerometers' 1 kHz resonance, with the attached set-up: tau within TAU_TOL, with
    its standard error, in the chain file; identification through the file within IDENTIFY_TOL
    (measured 0.05 % at worst); the calibrated chain (set-up and resonance) within RESPONSE_TOL
    of the true one (measured 0.24 %), and the controllers' table (board and resonance, no
    set-up) within ATTACHED_RESPONSE_TOL of the board's (measured 0.16 %). Without the
    resonance the analog path's zeta is 1.1 % low."""
    calib, identified = resonant
    calibration = calibrate_chain(calib, resonance=True)
    tau = 2 * RESONANCE_ZETA / (2 * np.pi * RESONANCE_HZ)
    file = tmp_path / "chain.json"
    file.write_text(json.dumps(calibration))
    f = np.geomspace(1.0, 100.0, 40)
    for channel, true in (("accel_diff_mps2", _acceleration_chain), ("analog_mm", _analog_chain)):
        fit = load_calibration(file)["channels"][channel]
        assert fit["resonance_tau_s"] == pytest.approx(tau, rel=TAU_TOL)
        assert fit["resonance_hz"] == pytest.approx(RESONANCE_HZ, rel=TAU_TOL)
        assert 0 < fit["standard_errors"]["resonance_tau_s"] < TAU_TOL * tau
        _close(calibrated_chain(file, channel, "m").response(f), _response(*_with(true(), _mount(), _resonance()), f),
               RESPONSE_TOL)  # fmt: skip
        assert _within(identify(identified, "command_V", channel, chain=str(file)).fit.params), channel
    table = sensing_calibration(file)
    assert table["resonance_tau_s"] == calibration["channels"]["accel_diff_mps2"]["resonance_tau_s"]
    sensed = _response(*chain_parts(table), f)
    _close(sensed, _response(*_with(_acceleration_chain(), _resonance()), f), ATTACHED_RESPONSE_TOL)
    without = calibrate_chain(calib, resonance=False)
    assert identify(identified, "command_V", "analog_mm", chain=without).fit.params["zeta"] < 0.995 * ZETA_TRUE


def test_a_chain_file_without_the_factors_reads_as_none(calibration, tmp_path):
    """A chain file written before the attached set-up's term and the resonance (no such keys)
    is the gain and corners alone; a factor that cannot be one is an error naming it."""
    old = json.loads(json.dumps(calibration))
    for key in ("attached", "resonance"):
        old.pop(key)
    for fit in old["channels"].values():
        for key in ("attachment_s2", "resonance_tau_s"):
            fit.pop(key)
            fit["standard_errors"].pop(key, None)
    file = tmp_path / "old.json"
    file.write_text(json.dumps(old))
    f = np.geomspace(1.0, 100.0, 20)
    fit = old["channels"]["accel_diff_mps2"]
    three = chain_parts({k: fit[k] for k in ("gain", "high_pass_hz", "low_pass_hz")})
    assert np.allclose(calibrated_chain(file, "accel_diff_mps2", "m").response(f), _response(*three, f), rtol=1e-12)
    assert "resonance_tau_s" not in sensing_calibration(file)
    fit["resonance_tau_s"] = -1e-4
    with pytest.raises(ConfigError, match=r"resonance_tau_s must be a finite number >= 0, got -0\.0001"):
        calibrated_chain(old, "accel_diff_mps2")
