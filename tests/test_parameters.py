"""Changing parameters through FMI start values changes the response as the analytic model predicts."""

import numpy as np
import pytest
from analytic import high_pass, inverting_low_pass, speaker_tf
from sine_response import sine_response, start_values
from test_sinusoidal_response import assert_matches, evaluate


@pytest.mark.parametrize("f_hz", [20.0, 38.0, 60.0])
def test_heavier_cone_lowers_the_resonance(fmus, f_hz):
    path = fmus["Vibrator.Speaker"]
    changes = {"m_cone": 0.030, "k_susp": 1500.0, "Ka": -0.05}
    p = start_values(path) | changes
    x_cone, _ = speaker_tf(p)
    y = sine_response(path, {"u": 1.0, "F_ext": 0.0}, ["x_cone"], f_hz, start_values=changes, settle_s=0.6)
    assert_matches(y["x_cone"], evaluate(x_cone, f_hz), "x_cone/u with changed parameters")
    default = speaker_tf(start_values(path))[0]
    assert abs(evaluate(x_cone, f_hz) / evaluate(default, f_hz) - 1) > 0.05  # the change is visible


@pytest.mark.parametrize("f_hz", [1.0, 5.0])
def test_integrator_corner_frequencies_follow_the_components(fmus, f_hz):
    path = fmus["Vibrator.AnalogDoubleIntegrator"]
    changes = {"R_hp": 159.15e3, "R_f": 371.47e3}  # high-pass 1 Hz, integrator corner 3 Hz
    p = start_values(path) | changes
    hp = high_pass(p["R_hp"], p["C_hp"])
    integ = inverting_low_pass(p["R_in"], p["R_f"], p["C_f"])
    y = sine_response(path, {"v_in": 1.0}, ["v_out"], f_hz, start_values=changes, settle_s=5.0)
    assert_matches(y["v_out"], evaluate(hp * integ * hp * integ * hp, f_hz), "v_out/v_in with changed parts")
    assert np.isfinite(abs(y["v_out"]))
