"""Steady-state sinusoidal response of each FMU against its analytic transfer function.

Tolerances: 0.5 % in magnitude and 0.5 degree in phase. The measurement itself is
good to about 2e-4 (see sine_response.py) and the FMU's RK4 to better than 1e-6, so the band
is there to catch modelling errors, not numerical noise.
"""

import numpy as np
import pytest
from analytic import ad620_gain, high_pass, inverting_low_pass, s, speaker_tf
from sine_response import sine_response, start_values

FREQUENCIES_HZ = [1.0, 2.0, 5.0, 10.0, 13.0, 20.0, 38.0, 60.0, 100.0]
MAG_TOL = 0.005
PHASE_TOL_DEG = 0.5


def assert_matches(measured, expected, label):
    ratio = measured / expected
    assert abs(abs(ratio) - 1) < MAG_TOL, f"{label}: |H| off by {abs(ratio) - 1:.2e}"
    assert abs(np.degrees(np.angle(ratio))) < PHASE_TOL_DEG, (
        f"{label}: phase off by {np.degrees(np.angle(ratio)):.3f} deg"
    )


def evaluate(tf, f_hz):
    return complex(np.squeeze(tf(2j * np.pi * f_hz)))


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_speaker(fmus, f_hz):
    path = fmus["Vibrator.Speaker"]
    p = start_values(path)
    x_cone, x_base = speaker_tf(p)
    u = 1.0  # V
    y = sine_response(path, {"u": u, "F_ext": 0.0}, ["x_cone", "a_base", "a_cone"], f_hz, settle_s=0.6)
    w = 2j * np.pi * f_hz
    assert_matches(y["x_cone"] / u, evaluate(x_cone, f_hz), "x_cone/u")
    assert_matches(y["a_cone"] / u, w**2 * evaluate(x_cone, f_hz), "a_cone/u")
    if f_hz >= 20.0:
        # Below 20 Hz the base acceleration is under 2e-4 of the cone's (1e-8 m/s^2 per V at
        # 1 Hz), and the staircase ripple of any held input, about 1e-6 m/s^2 per V at 10 us
        # steps, swamps it: the measurement, not the model, fails there.
        assert_matches(y["a_base"] / u, w**2 * evaluate(x_base, f_hz), "a_base/u")


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_encoder_slide(fmus, f_hz):
    """Rod end driven along x = X sin(wt): read head X_h / X = (dj s + kj) / (m s^2 + (dj + ds) s + kj)."""
    path = fmus["Vibrator.EncoderSlide"]
    p = start_values(path)
    kj, dj, ds, m = p["k_joint"], p["d_joint"], p["d_slide"], p["m_slide"]
    head = (dj * s + kj) / (m * s**2 + (dj + ds) * s + kj)
    force = (dj * s + kj) * (head - 1)  # force of the rod on the cone
    X = 1e-3  # m
    w = 2j * np.pi * f_hz
    y = sine_response(path, {"x_cone": X, "v_cone": w * X}, ["x_head", "F_joint"], f_hz, settle_s=0.6)
    assert_matches(y["x_head"] / X, evaluate(head, f_hz), "x_head/x_cone")
    assert_matches(y["F_joint"] / X, evaluate(force, f_hz), "F_joint/x_cone")


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_vibrator_with_encoder(fmus, f_hz):
    path = fmus["Vibrator.VibratorWithEncoder"]
    p = start_values(path)
    speaker = {k.removeprefix("speaker."): v for k, v in p.items() if k.startswith("speaker.")}
    slide = {k.removeprefix("slide."): v for k, v in p.items() if k.startswith("slide.")}
    _, _, x_head = speaker_tf(speaker, slide)
    y = sine_response(path, {"u": 1.0}, ["x_head"], f_hz, settle_s=1.2)
    assert_matches(y["x_head"], evaluate(x_head, f_hz), "x_head/u")


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_accelerometer_conditioning(fmus, f_hz):
    path = fmus["Vibrator.AccelerometerConditioning"]
    p = start_values(path)
    g = 9.80665
    hp = high_pass(p["R_hp"], p["C_hp"])
    cone = p["S_cone"] * ad620_gain(p["RG_cone"]) * ad620_gain(p["RG_diff"]) * hp
    base = -p["S_base"] * ad620_gain(p["RG_base"]) * ad620_gain(p["RG_diff"]) * hp
    adc = inverting_low_pass(p["R_lp_in"], p["R_lp_f"], p["C_lp_f"]) * (-p["R_g2_f"] / p["R_g2_in"])
    a = g  # 1 g on the cone
    y = sine_response(path, {"a_cone": a, "a_base": 0.0}, ["v_diff", "v_adc", "v_cone_amp"], f_hz, settle_s=4.0)
    assert_matches(y["v_cone_amp"] / a, 0.020 / g, "cone channel: 20 mV/g by design")
    assert_matches(y["v_diff"] / a, evaluate(cone, f_hz), "v_diff/a_cone")
    assert_matches(y["v_adc"] / a, evaluate(cone * adc, f_hz), "v_adc/a_cone")
    y = sine_response(path, {"a_cone": 0.0, "a_base": a}, ["v_diff", "v_base_amp"], f_hz, settle_s=4.0)
    assert_matches(y["v_base_amp"] / a, 0.020 / g, "base channel: 20 mV/g by design")
    assert_matches(y["v_diff"] / a, evaluate(base, f_hz), "v_diff/a_base")


@pytest.mark.parametrize("f_hz", FREQUENCIES_HZ)
def test_analog_double_integrator(fmus, f_hz):
    path = fmus["Vibrator.AnalogDoubleIntegrator"]
    p = start_values(path)
    hp = high_pass(p["R_hp"], p["C_hp"])
    integ = inverting_low_pass(p["R_in"], p["R_f"], p["C_f"])
    tf = hp * integ * hp * integ * hp
    y = sine_response(path, {"v_in": 1.0}, ["v_out"], f_hz, settle_s=6.0)
    assert_matches(y["v_out"], evaluate(tf, f_hz), "v_out/v_in")


def test_analog_integrator_scale_is_one_volt_per_mm(fmus):
    """Above the corners, the chain 20 mV/g -> integrator gives 1 V per mm (README), to 1e-3: the
    components' five digits leave 1.8e-5."""
    p = start_values(fmus["Vibrator.AnalogDoubleIntegrator"])
    sensitivity = 0.020 / 9.80665  # V per m/s^2 at the conditioning output
    assert sensitivity / (p["R_in"] * p["C_f"]) ** 2 * 1e-3 == pytest.approx(1.0, rel=1e-3)
