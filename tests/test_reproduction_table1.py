"""Table I's experiment definitions against closed forms, and the simulated table against the
paper's features that a faithful model of the rig must show."""

import numpy as np
import pytest

from tendonvib.analysis.chain import MeasurementChain
from tendonvib.errors import ConfigError
from tendonvib.reproduction import paper, table1
from tendonvib.reproduction.experiments import eq1, run, sweep_config
from tendonvib.signals.sources import SweptSine


def test_the_66_7_hz_row_is_a_15_ms_loop():
    rates = dict(table1.rates())
    assert 1 / rates[66.7] == pytest.approx(0.015, rel=1e-15)
    assert [label for label, _ in table1.rates()] == [float(k) for k in paper.TABLE1]


def test_swept_cosine_is_a_linear_sweep_to_twice_the_top_less_the_start():
    """cos(2 pi f(t) t) with f(t) = f0 + (f1 - f0) t / T has the phase 2 pi (f0 t + (f1 - f0) t^2 / T),
    that of a linear swept sine from f0 to 2 f1 - f0 over T (to rounding)."""
    f0, f1, T = 1.0, 50.0, 30.0
    config = table1.swept_cosine(sweep_config(T))
    options = config["components"]["source"]["options"]
    assert (options["f0_hz"], options["f1_hz"], options["law"]) == (f0, 2 * f1 - f0, "linear")
    t = np.linspace(0.0, T, 10001)
    np.testing.assert_allclose(SweptSine(**options).phase(t), 2 * np.pi * (f0 + (f1 - f0) * t / T) * t, rtol=1e-13)


def test_corner_variants_move_the_corners_by_ten_percent():
    """fc = 1 / (2 pi R C): the capacitor moves the high-passes, the feedback resistor the
    integrators (their gain 1 / (R_in C_f) above the corner unchanged)."""
    nominal = table1.corners_hz({})
    assert nominal["high_pass"] == pytest.approx(0.5, rel=1e-5)  # 318.31 kOhm, 1 uF
    assert nominal["integrator"] == pytest.approx(1.5, rel=1e-4)  # 742.94 kOhm, 142.81 nF
    for label, parameters in table1.corner_variants():
        step = 0.1 if "+" in label else -0.1
        moved = table1.corners_hz(parameters)
        for key in ("high_pass", "integrator"):
            expected = (1 + step) if (key == "high_pass" and "C_hp" in parameters) or (
                key == "integrator" and "R_f" in parameters) else 1.0  # fmt: skip
            assert moved[key] == pytest.approx(nominal[key] * expected, rel=2e-14), (label, key)  # 1 ulp
        assert "C_f" not in parameters and "R_in" not in parameters


class _FakeRun(dict):
    def __init__(self, t, x, options):
        super().__init__(time_s=t, encoder_mm=x)
        self.config = {"components": {"source": {"options": options}}}


def test_predicted_error_of_a_pure_phase_shift():
    """Eq. (1) of a chain that only shifts the phase by phi is 200 sin(phi / 2) percent, whatever
    the amplitude; one with gain g and no phase shift gives 100 |g - 1| (to 2e-14 relative and
    5e-13 absolute, the rounding of the sums: measured 2e-16 and 4e-15)."""
    options = {"f0_hz": 1.0, "f1_hz": 50.0, "duration_s": 30.0, "amplitude": 1.0, "law": "linear"}
    t = np.arange(0, 30.0, 1e-3)
    x = (1 + 0.5 * np.sin(0.3 * t)) * SweptSine(**options)(t)
    phi = np.radians(20.0)
    shift = MeasurementChain("test", (np.exp(1j * phi),), (1.0,))
    total, phase = table1.predicted_pct(_FakeRun(t, x, options), shift)
    assert total == pytest.approx(200 * np.sin(phi / 2), rel=2e-14)
    assert phase == pytest.approx(200 * np.sin(phi / 2), rel=2e-14)
    gain = MeasurementChain("test", (0.9,), (1.0,))
    assert table1.predicted_pct(_FakeRun(t, x, options), gain) == pytest.approx((10.0, 0.0), abs=5e-13)


def test_decimation_needs_a_whole_factor():
    class Run(dict):
        attrs = {"daq_rate_hz": 20000.0}

    with pytest.raises(ConfigError, match="whole multiple"):
        table1.decimated_pct(Run(), 300.0)


def test_decimation_keeps_a_band_limited_signal():
    """The anti-alias filter passes what lies well below the new Nyquist frequency: a 5-Hz sine
    decimated from 20 kHz to 50 Hz equals the sine sampled at 50 Hz within 1e-3 (the Kaiser
    filter's pass-band ripple), away from the record's ends."""
    t = np.arange(0, 10.0, 1 / 20000.0)
    y = table1.decimate(np.sin(2 * np.pi * 5.0 * t), 400)
    exact = np.sin(2 * np.pi * 5.0 * t[::400])
    assert np.max(np.abs(y - exact)[25:-25]) < 1e-3


@pytest.fixture(scope="module")
def table():
    """The paper's 30-s sweep at four of Table I's rows, drive held at the loop rate."""
    duration = paper.TABLE1_SWEEP["duration_s"]
    out = {}
    for label, rate in table1.rates():
        if label in (20000.0, 500.0, 200.0, 66.7):
            r = run(sweep_config(duration, rate))
            out[label] = {"analog": eq1(r, "analog_mm"), "digital": eq1(r, "digital_mm"), "run": r}
    return out


def test_table1_features_of_the_paper(table):
    """What the paper's Table I shows and the model reproduces, with the report's own criteria
    (5 points for flat, 20 % for a rise): the analog column flat down to 66.7 Hz (paper: within
    0.4 points); the digital column flat down to 500 Hz (paper: 0.3); the digital error at
    66.7 Hz within 20 % of the paper's 75.9 %."""
    base = table[20000.0]
    assert abs(table[66.7]["analog"] - base["analog"]) <= 5.0
    assert abs(table[500.0]["digital"] - base["digital"]) <= 5.0
    assert table[66.7]["digital"] == pytest.approx(paper.TABLE1[66.7][1], rel=0.20)


def test_table1_level_is_the_chains_analytic_response(table):
    """At 20 kHz Eq. (1) is what the chains' closed-form responses predict along the sweep, within
    1 point: the prediction is quasi-static (a sinusoid at f(t) at every instant), which the
    1.6-Hz/s sweep through the 13-Hz resonance (half-power width about 6 Hz) breaks by a fraction
    of a point."""
    predicted = table1.predicted(table[20000.0]["run"])
    for side in ("analog", "digital"):
        assert table[20000.0][side] == pytest.approx(predicted[side]["total_pct"], abs=1.0)
