"""identify on measured recordings: what its defaults assume is decided from the data, and a
record one model cannot describe is refused or reported, never fitted with confidence.

Every recording is made with numpy and scipy only (tests/lab_recordings.py), never with
tendonvib's own simulation:

- a continuous band-limited input sampled by an ADC behind a 4th-order Butterworth anti-alias
  filter (the same on both channels), 50 dB of noise and 16-bit quantization, at 500 Hz to
  20 kHz: the exact steady state, line by line (``adc_pair``);
- DAC-held multisines, exact (``scipy.signal.cont2discrete``), and a DAC updated at 1 kHz
  recorded at 10 kHz (a staircase);
- a Duffing oscillator (a hardening spring) driven at three rising levels, integrated by
  Runge-Kutta in numpy (``duffing_response``);
- Eq. (3) whose wn rises 5 % half-way, the state carried across (``held_switching``).
"""

import json
import re

import numpy as np
import pytest
from lab_recordings import (
    K_TRUE,
    WN_TRUE,
    ZETA_TRUE,
    adc_pair,
    add_noise,
    duffing_response,
    eq3,
    held_response,
    held_switching,
    run_cli,
    schroeder,
    write_csv,
)

from tendonvib.analysis import intersample
from tendonvib.analysis.identify import identify, identify_signals
from tendonvib.errors import ConfigError, IdentificationError

TRUE = {"K": K_TRUE, "zeta": ZETA_TRUE, "wn_rad_s": WN_TRUE}
#: The accuracy required of a band-limited ADC recording fitted by default (relative). Measured:
#: K within 0.05 %, zeta 0.55 % (Welch's smoothing of the peak at 0.5-0.6 Hz lines, about
#: (df / B)^2 / 2, see the README), wn 0.05 %.
TOL_ADC = {"K": 0.01, "zeta": 0.02, "wn_rad_s": 0.005}


def errors(params: dict, truth: dict = TRUE) -> dict:
    return {name: params[name] / value - 1 for name, value in truth.items()}


@pytest.mark.parametrize("fs", [500.0, 1000.0, 2000.0, 5000.0, 20000.0])
def test_a_band_limited_adc_recording_is_fitted_as_one_by_default(fs):
    """The continuous model is chosen from the data, with a note giving the statistic and its
    threshold, and the plant comes out within TOL_ADC; the hold equivalent, the old default, is
    off in zeta by 1.2 % at 20 kHz to 15 % at 1 kHz, and refused at 500 Hz."""
    u, y = adc_pair(fs, 30.0, np.random.default_rng(1), *eq3())
    result = identify_signals(u, y, fs, input_unit="V", output_unit="mm")
    assert result.settings["intersample"] == "bl" and result.settings["intersample_given"] == "auto"
    note = result.notes[0]
    assert note.startswith("intersample auto: bl, the input is band-limited")
    assert f"> {intersample.SEPARATION:g}" in note  # the statistic and its threshold
    for name, error in errors(result.fit.params).items():
        assert abs(error) <= TOL_ADC[name], f"{name} off by {100 * error:+.3f} % at {fs:g} Hz"


@pytest.mark.parametrize("fs", [500.0, 20000.0])
def test_a_dac_held_recording_is_still_fitted_as_held(fs):
    """Exact responses to a DAC-held multisine: zoh chosen, and the plant to 1e-10 (as before the
    choice was automatic; measured 3e-13, the rounding of the data and at IPOPT's stop)."""
    u = schroeder(fs, 2.0, int(10 * fs))
    y = held_response(*eq3(), u, fs)
    result = identify_signals(u[int(2 * fs) :], y[int(2 * fs) :], fs, input_unit="V", output_unit="mm")
    assert result.settings["intersample"] == "zoh"
    assert result.notes[0].startswith("intersample auto: zoh, the input is held between samples")
    for name, error in errors(result.fit.params).items():
        assert abs(error) < 1e-10, name


def test_a_staircase_is_seen_as_held():
    """A DAC updated at 1 kHz and recorded at 10 kHz repeats 9 samples in 10: zoh, from the
    repeated-sample statistic; the plant to 1e-10 (exact data: measured 6e-13)."""
    fs = 10000.0
    u = np.repeat(schroeder(1000.0, 2.0, 8000), 10)
    y = held_response(*eq3(), u, fs)
    result = identify_signals(u[20000:], y[20000:], fs, input_unit="V", output_unit="mm")
    assert result.notes[0].startswith("intersample auto: zoh, the input is a staircase (90 %")
    for name, error in errors(result.fit.params).items():
        assert abs(error) < 1e-10, name


def test_the_statistics():
    assert intersample.repeated_fraction(np.array([1.0, 1.0, 2.0, 2.0, 2.0])) == 0.75
    assert intersample.separation(0.1, 0.01, 100) > 0 > intersample.separation(0.01, 0.1, 100)
    assert intersample.separation(0.01, 0.01, 100) == 0


def duffing_levels():
    """1 kHz, 24 s: a DAC-held multisine (2 s period) at 0.5, 1.5 and 3 V peak for 8 s each,
    through a Duffing spring (beta = 0.03 / mm^2: wn about 7 % higher at the top level), 50 dB
    of white noise."""
    fs = 1000.0
    level = np.repeat([0.5, 1.5, 3.0], 8000)
    u = schroeder(fs, 2.0, level.size) * level
    y = add_noise(duffing_response(u, fs, 0.03), 50, np.random.default_rng(3))
    return u, y, fs


def test_a_level_dependent_frf_is_reported_with_the_spread():
    u, y, fs = duffing_levels()
    result = identify_signals(u, y, fs, input_unit="V", output_unit="mm")
    note = next(n for n in result.notes if "depends on the excitation level" in n)
    parts = result.settings["parts"]
    assert parts["mode"] == "levels" and parts["checked"] and len(parts["parts"]) == 3
    wn = [part["wn_rad_s"] for part in parts["parts"]]
    assert wn[0] < wn[1] < wn[2] and wn[2] / wn[0] > 1.05  # a hardening spring
    for part in parts["parts"]:
        assert f"input RMS {part['input_rms']:.3g}: K {part['K']:.5g}" in note
        for name in ("K", "zeta", "wn_rad_s"):  # the uncertainty covers every level's value
            assert abs(part[name] - result.fit.params[name]) <= result.fit.stderr[name], name
            assert result.fit.stderr[name] > parts["stderr_fit"][name]
    # the lowest level is nearly linear: Eq. (3)'s values within 1 % (beta x^2 is at most 0.8 % there)
    low = parts["parts"][0]
    assert all(abs(e) < 0.01 for e in errors(low).values()), errors(low)


def changing_plant():
    """2 kHz, 40 s, a DAC-held multisine (2 s period), wn 5 % higher from 20 s on, 40 dB."""
    fs = 2000.0
    u = schroeder(fs, 2.0, int(40 * fs))
    y = held_switching(u, fs, (K_TRUE, ZETA_TRUE, WN_TRUE), (K_TRUE, ZETA_TRUE, 1.05 * WN_TRUE), int(20 * fs))
    return u, add_noise(y, 40, np.random.default_rng(5)), fs


def test_a_plant_that_changes_is_refused_then_reported_with_the_option():
    u, y, fs = changing_plant()
    with pytest.raises(IdentificationError) as caught:
        identify_signals(u, y, fs, input_unit="V", output_unit="mm")
    message = str(caught.value)
    assert message.startswith("the plant changes over the record: 0-20 s: ")
    assert "Give allow_nonstationary=True to fit it anyway" in message
    assert re.search(r"\(wn by 4\.\d+ %, [0-9.e+]+ standard errors\)", message)  # 5 % of wn, relative to the whole's
    result = identify_signals(u, y, fs, input_unit="V", output_unit="mm", allow_nonstationary=True)
    assert any(n.startswith("the plant changes over the record (--allow-nonstationary)") for n in result.notes)
    halves = result.settings["parts"]["parts"]
    # each half is its own plant: wn to 0.3 % (the first period after the switch is a transient)
    assert halves[0]["wn_rad_s"] == pytest.approx(WN_TRUE, rel=3e-3)
    assert halves[1]["wn_rad_s"] == pytest.approx(1.05 * WN_TRUE, rel=3e-3)
    wn, se = result.fit.params["wn_rad_s"], result.fit.stderr["wn_rad_s"]
    assert wn - se <= halves[0]["wn_rad_s"] and halves[1]["wn_rad_s"] <= wn + se  # the spread is its uncertainty


def test_a_stationary_record_says_its_halves_agree():
    u, y = adc_pair(2000.0, 30.0, np.random.default_rng(2), *eq3())
    result = identify_signals(u, y, 2000.0, input_unit="V", output_unit="mm")
    assert any(n.startswith("the two halves of the record agree") for n in result.notes)
    assert result.settings["parts"]["checked"]


#: The option that passes, as the library names it (a keyword) and as the command does (a flag).
PASSES = re.compile(r"With (\w+=\S+?) the fit passes: normalised residual ([0-9.e-]+),")
PASSES_CLI = re.compile(r"With (--[a-z-]+(?: [^\s-]\S*)*) the fit passes: normalised residual ([0-9.e-]+),")


def test_a_refused_fit_names_the_option_that_passes():
    """A band-limited 500 Hz recording forced to zoh is refused (residual 0.12); the message
    names intersample="bl" with its residual, and that option passes with that residual."""
    u, y = adc_pair(500.0, 30.0, np.random.default_rng(1), *eq3())
    with pytest.raises(IdentificationError) as caught:
        identify_signals(u, y, 500.0, input_unit="V", output_unit="mm", intersample="zoh")
    keyword, residual = PASSES.search(str(caught.value)).groups()
    assert keyword == 'intersample="bl"'
    result = identify_signals(u, y, 500.0, input_unit="V", output_unit="mm", intersample="bl")
    assert f"{result.fit.residual:.3g}" == residual


def test_through_the_console_script(tmp_path):
    """A 4 ms delay with --no-delay is refused (exit 2, one line) naming --delay; given, it
    passes with the residual named, K, zeta, wn within 1 % (30 dB of noise)."""
    fs = 2000.0
    u = schroeder(fs, 2.0, int(30 * fs))
    y = add_noise(held_response(*eq3(), u, fs, delay_samples=8), 30, np.random.default_rng(15))
    write_csv(tmp_path / "rec.csv", {"t": np.arange(u.size) / fs, "u": u, "y": y}, "time_s,u [V],x [mm]")
    base = ["identify", "rec.csv", "--input", "u", "--output", "x"]
    refused = run_cli([*base, "--no-delay"], tmp_path)
    lines = refused.stderr.strip().splitlines()
    assert refused.returncode == 2 and len(lines) == 1 and lines[0].startswith("tendonvib: error: the fit is not")
    flag, residual = PASSES_CLI.search(lines[0]).groups()
    assert flag == "--delay"
    passed = run_cli([*base, *flag.split(), "--json", "id.json"], tmp_path)
    assert passed.returncode == 0, passed.stderr
    report = json.loads((tmp_path / "id.json").read_text())
    assert f"{report['residual']:.3g}" == residual
    assert all(abs(e) < 0.01 for e in errors(report).values())


@pytest.mark.parametrize("unit", ["m/s", "mm/s", "in/s"])
def test_a_velocity_is_refused_saying_what_is_accepted(tmp_path, unit):
    u = schroeder(2000.0, 2.0, 8000)
    with pytest.raises(ConfigError, match="is a unit of velocity .*identify accepts a displacement"):
        identify_signals(u, u, 2000.0, output_unit=unit)
    write_csv(tmp_path / "v.csv", {"t": np.arange(u.size) / 2000.0, "u": u, "v": u}, f"time_s,u [V],v [{unit}]")
    with pytest.raises(ConfigError, match="integrate the velocity"):
        identify(tmp_path / "v.csv", "u", "v")


def test_the_help_lists_the_output_units_accepted(tmp_path):
    proc = run_cli(["identify", "--help"], tmp_path)
    text = " ".join(proc.stdout.split())
    for fragment in ("accepted: a displacement (m, mm, µm, in, mil", "an acceleration (g, mg, m/s²", "velocity"):
        assert fragment in text
    assert "--allow-nonstationary" in text and "auto (default)" in text
