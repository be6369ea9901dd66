"""The lock-in amplitude controller (tendonvib.control.lockin_amplitude) against closed forms.

* Its sensing model S(f) against the conditioning circuit written from its R and C values
  (tests/analytic.py), over its pass-band sensitivity, times the bilinear Butterworth x
  trapezoid cascade (test_digital_integrator).
* Its steady state on a linear load against the analytic sampled-data prediction. The law's fixed
  point is "the sensed displacement, corrected by the controller's model S_model of the sensing
  chain, has the amplitude X and the reference's phase", so the cone's sampled phasor is

      X_cone = X S_model(f) / S(f),   S = P_y(z) / P_x(z),  z = exp(j 2 pi f / fs),

  with P_x and P_y the zero-order-hold discretisations (python-control ``c2d``) of the plant from
  the DAC to the cone position and to the sensed displacement (the conditioning's v_adc, divided
  by the sensitivity the controller integrates with, the board's declared one, through the
  digital cascade D(z)), and S_model = C(j w) / C_pb (j w)^2 D the controller's model. The
  plant is the speaker (Newton's law, analytic.py) on the tissue load with an elastic contact
  (c_skin = 0: a spring k_skin r'(delta_pre) in series with the tissue mass on the tendon,
  test_tissue_load.py), which is linear to 1e-4 at 0.1 mm.
  The prediction does not depend on the feedforward's model G0; a deliberately wrong S_model
  (the anti-alias capacitor doubled) moves it by up to 16 %, and the simulation must follow.
* No windup at the DAC limit, chunking that does not change the numbers, checkpoints.
"""

import control
import numpy as np
import pytest
from analytic import ad620_gain, conditioning_tf, speaker_ss
from sine_response import start_values
from test_digital_integrator import butterworth_highpass_analog
from test_tissue_load import load_parameters, tissue_dynamic_stiffness

from tendonvib.control.lockin_amplitude import LockInAmplitudeBlock
from tendonvib.control.sensing import DigitalSensing, adc_sensitivity
from tendonvib.cosim.blocks import Controller, block_types, make_block
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.errors import ConfigError
from tendonvib.signals.integration import double_integrator_sos

FS = 20000.0
UNITY = {"R_g2_f": 10e3}  # the conditioning's gain stage at 1, as in the ready systems
FROM_BOARD = {"from": "conditioning.adc_sensitivity"}  # the sensitivity the board declares
MODEL = {"K_m_per_V": -6.789e-4, "zeta": 0.17707, "wn_rad_s": 237.16}
KA = -0.13483  # Table II amplifier setting


def cascade(f):
    """The section II-D cascade at 20 kHz from its analytic prototype (bilinear, pre-warped)."""
    T = 1 / FS
    zm1 = np.expm1(2j * np.pi * np.asarray(f) * T)
    s_bilinear = 2 / T * zm1 / (zm1 + 2)
    wc = 2 / T * np.tan(np.pi * 1.0 * T)
    return butterworth_highpass_analog(2, wc)(s_bilinear) ** 3 / s_bilinear**2


def cone_channel(fmus, overrides):
    """Conditioning, cone acceleration -> v_adc, from the circuit's values (analytic.py)."""
    return conditioning_tf(start_values(fmus["Vibrator.AccelerometerConditioning"]) | overrides)[3, 0]


def passband(fmus, overrides):
    """The conditioning's pass-band gain to the ADC, V per m/s^2: accelerometer, AD620s, 10 and the gain stage."""
    p = start_values(fmus["Vibrator.AccelerometerConditioning"]) | overrides
    ad620 = ad620_gain(p["RG_cone"], p["ampCone.R_stage1"]) * ad620_gain(p["RG_diff"], p["ampDiff.R_stage1"])
    return p["S_cone"] * ad620 * p["R_lp_f"] / p["R_lp_in"] * p["R_g2_f"] / p["R_g2_in"]


def test_sensing_response_against_the_circuit_and_the_cascade(fmus):
    """S(f) = C(j w) / C_pb (j w)^2 D(z), 10-200 Hz, with the gain stage at 1 and with a changed
    anti-alias capacitor; the board's declared sensitivity is the pass-band gain (1e-12).
    Tolerance 1e-10 (measured 1.2e-12): the rounding of the cascade's stored coefficients, which
    match their prototype to 4e-10 from 1 Hz up at the lowest corners (test_digital_integrator)
    and far closer at 1 Hz from 10 Hz up; the circuit's formulas are those of analytic.py."""
    f = np.linspace(10.0, 200.0, 40)
    s = 2j * np.pi * f
    for overrides in (UNITY, UNITY | {"C_lp_f": 2 * 6.3662e-9}):
        sensing = DigitalSensing(FS, 0.02, conditioning=overrides)
        expected = cone_channel(fmus, overrides)(s) / passband(fmus, overrides) * s**2 * cascade(f)
        np.testing.assert_allclose(sensing.response(f), expected, rtol=1e-10)
        assert adc_sensitivity(overrides) == pytest.approx(passband(fmus, overrides), rel=1e-12)
    # the anti-alias low-pass matters: 7 % and 19 degrees at 100 Hz for the whole chain
    S100 = DigitalSensing(FS, 0.02, conditioning=UNITY).response([100.0])[0]
    assert 0.92 < abs(S100) < 0.94 and -20 < np.degrees(np.angle(S100)) < -18


def linear_load_plant(fmus):
    """u -> (x_cone, v_adc) of the speaker on the elastic-contact nominal load, continuous."""
    sp = start_values(fmus["Vibrator.Speaker"]) | {"Ka": KA}
    p = load_parameters("nominal", sp) | {"c_skin": 0.0}
    speaker = speaker_ss(sp)
    speaker.name = "speaker"
    ld = control.tf2ss(-tissue_dynamic_stiffness(p))
    load = control.ss(ld.A, ld.B, ld.C, ld.D, inputs=["x_cone"], outputs=["F_ext"], name="load")
    cond = conditioning_tf(start_values(fmus["Vibrator.AccelerometerConditioning"]) | UNITY)
    parts = []
    for col, name in ((0, "a_cone"), (1, "a_base")):
        c = control.tf2ss(cond[3, col])
        parts.append(control.ss(c.A, c.B, c.C, c.D, inputs=[name], outputs=[f"v_{name}"], name=f"c_{name}"))
    add = control.summing_junction(["v_a_cone", "v_a_base"], "v_adc")
    return control.interconnect(
        [speaker, load, *parts, add], inplist=["u"], outlist=["x_cone", "v_adc"], check_unused=False
    )


def predicted_cone_phasor(fmus, f, model_conditioning, X):
    P = control.c2d(linear_load_plant(fmus), 1 / FS, "zoh")(np.exp(2j * np.pi * f / FS))
    D = cascade(f)
    S_true = P[1, 0] / passband(fmus, UNITY) * D / P[0, 0]
    s = 2j * np.pi * f
    S_model = cone_channel(fmus, model_conditioning)(s) / passband(fmus, model_conditioning) * s**2 * D
    return X * S_model / S_true


def loop_system(controller_options, duration_s, *, load=True, profile=None, record=None, bits=32):
    components = {
        "speaker": {"fmu": "Vibrator.Speaker", "parameters": {"Ka": KA}},
        "conditioning": {"fmu": "Vibrator.AccelerometerConditioning", "parameters": dict(UNITY)},
        "control": {
            "block": "lockin_amplitude",
            "options": {
                "model": MODEL,
                "profile": profile,
                "sensitivity_V_per_mps2": FROM_BOARD,
            }
            | controller_options,
        },
    }
    connections = [
        "speaker.a_cone -> conditioning.a_cone",
        "speaker.a_base -> conditioning.a_base",
        "conditioning.v_adc -> adc.accel",
        "adc.accel -> control.accel",
        "control.out -> dac.command",
        "dac.command -> speaker.u",
    ]
    if load:
        components["load"] = {"fmu": "Vibrator.TissueLoad", "parameters": {"c_skin": 0.0}}
        connections += [
            "speaker.x_cone -> load.x_cone",
            "speaker.v_cone -> load.v_cone",
            "load.F_tissue -> speaker.F_ext",
        ]
    daq = {"adc": {"bits": bits, "range_V": 10.0}, "dac": {"bits": bits, "range_V": 10.0}}
    return {
        "name": "loop",
        "duration_s": duration_s,
        "connections": connections,
        "physics": {"start": "equilibrium"},
        "daq": daq,
        "components": components,
        "record": record or {"x": {"from": "speaker.x_cone"}, "u": {"from": "dac.command"}},
    }


def phasor(t, x, f, periods):
    n = int(round(FS / f)) * periods
    return 2j * np.mean(x[-n:] * np.exp(-2j * np.pi * f * t[-n:]))


@pytest.mark.parametrize("f_hz", [25.0, 100.0])
@pytest.mark.parametrize("wrong_sensing", [False, True])
def test_steady_state_on_a_linear_load_is_the_sampled_data_fixed_point(fmus, f_hz, wrong_sensing):
    """Constant frequency, X = 0.1 mm, 32-bit converters, from the preloaded equilibrium. After
    1.5 s (the law's memory is 0.06 s; the lock-in settles in two cycles) the cone's phasor over
    the last 0.1 s equals the closed form above. With the controller's own sensing model the
    prediction is 1 up to the base's motion (2e-4 at 25 Hz, +0.4 % at 100 Hz); with the wrong one
    it is 0.985 / -5.6 degrees at 25 Hz and 0.844 / -16.9 degrees at 100 Hz. Tolerance 1e-5 and
    1e-3 degree: the coupling is exact for the linear parts and the residual nonlinearity of the
    smoothed contact is below 1e-4 of the swing's effect (measured agreement: 6e-8, 2.3e-6 degree).
    """
    X = 1e-4
    model_conditioning = UNITY | ({"C_lp_f": 2 * 6.3662e-9} if wrong_sensing else {})
    options = {"amplitude_m": X, "sensing": {"conditioning": model_conditioning}}
    profile = {"times_s": [0.0, 1.0], "freqs_hz": [f_hz, f_hz]}
    run = simulate(load_system(loop_system(options, 1.5, profile=profile)))
    measured = phasor(run["time_s"], run["x"], f_hz, int(0.1 * f_hz))
    expected = predicted_cone_phasor(fmus, f_hz, model_conditioning, X)
    if wrong_sensing:
        assert abs(abs(expected) / X - 1) > 0.01  # the prediction is not X: the test can tell
    ratio = measured / expected
    assert abs(abs(ratio) - 1) < 1e-5, f"amplitude off the prediction by {abs(ratio) - 1:.2e}"
    assert abs(np.degrees(np.angle(ratio))) < 1e-3, f"phase off by {np.degrees(np.angle(ratio)):.2e} deg"


def test_fixed_point_does_not_depend_on_the_model(fmus):
    """A model with 1.5x the gain, 1.7x the damping and a 26 % higher natural frequency reaches the
    same steady state (tolerance 1e-5, the fixed point's, see above; measured 1.3e-8): the model
    sets the start and the path, the sensing sets the end point."""
    X, f = 1e-4, 60.0
    profile = {"times_s": [0.0, 1.0], "freqs_hz": [f, f]}
    wrong = {"K_m_per_V": -1.0e-3, "zeta": 0.3, "wn_rad_s": 300.0}
    runs = [
        simulate(load_system(loop_system({"amplitude_m": X, "model": m}, 1.5, profile=profile))) for m in (MODEL, wrong)
    ]
    a, b = (phasor(r["time_s"], r["x"], f, 6) for r in runs)
    assert abs(a / b - 1) < 1e-5
    assert abs(abs(a) / X - 1) < 5e-3  # and it is X within the base motion's effect


def test_saturation_without_windup(fmus):
    """Unloaded vibrator, a model with 0.7x the gain (the feedforward asks 1.4x the voltage),
    100 Hz for 0.3 s, then down to 50 Hz over 2 s: at 100 Hz the +-1 mm needs 9 V, beyond a 5 V
    limit. With the limit the command never exceeds 5 V (plus one 12-bit DAC step), the amplitude
    held at 100 Hz is 5 V times the plant's sampled-data gain (tolerance 0.5 %: the DAC's 12 bits
    and the law's small corrections at the limit), and once the demand fits under the limit again
    (about 74 Hz) the run is the same as one limited at 9.9 V, which only saturates at the start:
    within 1 um from 0.1 s after that, and within 1 % of 1 mm until the end of the ramp. The law
    estimates the plant from the command actually sent, so nothing winds up in the 0.8 s at the
    limit; an integrator of the amplitude error would come out of it far above its target."""
    from tendonvib.reproduction.control import reference_amplitude
    from tendonvib.signals.sources import FrequencyProfile

    profile = {"times_s": [0.0, 0.3, 2.3, 2.6], "freqs_hz": [100.0, 100.0, 50.0, 50.0]}
    model = MODEL | {"K_m_per_V": 0.7 * MODEL["K_m_per_V"]}
    record = {"x": {"from": "speaker.x_cone"}, "u": {"from": "dac.command"}}
    amp, runs = {}, {}
    for limit in (5.0, 9.9):
        config = loop_system(
            {"u_max_V": limit, "model": model}, 2.6, load=False, profile=profile, record=record, bits=12
        )
        run = runs[limit] = simulate(load_system(config))
        amp[limit] = np.abs(reference_amplitude(run["x"], FrequencyProfile(**profile).phase(run["time_s"])))
        assert np.max(np.abs(run["u"])) <= limit + 20.0 / 2**12
    t = runs[5.0]["time_s"]
    G = speaker_ss(start_values(fmus["Vibrator.Speaker"]) | {"Ka": KA})[0, 0]
    gain_100 = abs(complex(np.squeeze(control.c2d(G, 1 / FS, "zoh")(np.exp(2j * np.pi * 100 / FS)))))
    held = (t > 0.15) & (t < 0.28)
    np.testing.assert_allclose(amp[5.0][held], 5.0 * gain_100, rtol=5e-3)
    needed = 1e-3 / np.abs(np.squeeze(G(2j * np.pi * FrequencyProfile(**profile).frequency(t))))
    fits = t[np.flatnonzero((needed < 5.0) & (t > 0.3))[0]]
    after = (t > fits + 0.1) & np.isfinite(amp[5.0]) & np.isfinite(amp[9.9])
    assert 0.9 < fits < 1.3
    assert np.max(np.abs(amp[5.0][after] - amp[9.9][after])) < 1e-6
    ramp = after & (t < 2.3)
    assert np.max(np.abs(amp[5.0][ramp] / 1e-3 - 1)) < 0.01


class _Probe(Controller):
    """A controller that only watches (no DAC output), to make the master run smaller chunks."""

    inputs = {"in": "V"}
    outputs = {}

    def __init__(self, fs_hz, *, latency=1):
        self.latency = latency

    def command(self, t):
        return {}

    def process(self, t, inputs):
        return {}


@pytest.mark.parametrize("latency", [1, 20])
def test_chunking_does_not_change_the_numbers(monkeypatch, latency):
    """Run with another controller of latency 1 or 20 in the loop, the master advances 1 or 20
    periods per call instead of 100; the law still updates every 100th sample and the run is the
    same: tolerance 1e-12 of each channel's peak (vectorised elementary functions may round a last
    bit differently by array length)."""
    monkeypatch.setitem(block_types(), "probe", _Probe)
    profile = {"times_s": [0.0, 0.3], "freqs_hz": [50.0, 80.0]}
    base = loop_system({}, 0.12, profile=profile, bits=14)
    probed = loop_system({}, 0.12, profile=profile, bits=14)
    probed["components"]["probe"] = {"block": "probe", "options": {"latency": latency}}
    probed["connections"].append("adc.accel -> probe.in")
    a, b = simulate(load_system(base)), simulate(load_system(probed))
    for name in ("x", "u"):
        assert np.max(np.abs(a[name] - b[name])) <= 1e-12 * np.max(np.abs(a[name])), name
    assert np.max(np.abs(a["u"])) > 0.1  # the loop did run


def test_state_round_trip(fmus):
    """state() / set_state() continue the law, the integrator and the lock-in exactly."""
    options = {
        "model": MODEL,
        "profile": {"times_s": [0.0, 1.0], "freqs_hz": [40.0, 60.0]},
        "sensitivity_V_per_mps2": 0.0204,
        "update_periods": 50,
    }
    a = make_block("control", "lockin_amplitude", FS, options)
    rng = np.random.default_rng(5)
    accel = np.sin(2 * np.pi * 40 * np.arange(20000) / FS) * 0.3 + 1e-3 * rng.standard_normal(20000)

    def step(block, k):
        t = np.arange(k, k + 50) / FS
        u = block.command(t)["out"]
        return u, block.process(t, {"accel": accel[k : k + 50] + 0.01 * u})

    for k in range(0, 6000, 50):
        step(a, k)
    b = make_block("control", "lockin_amplitude", FS, options)
    b.set_state(a.state())
    for k in range(6000, 9000, 50):
        (ua, oa), (ub, ob) = step(a, k), step(b, k)
        np.testing.assert_array_equal(ua, ub)
        for key in oa:
            np.testing.assert_array_equal(oa[key], ob[key])
    assert a.law[6] != 1.0  # the law moved


def test_bad_options(fmus):
    good = {
        "model": MODEL,
        "profile": {"times_s": [0.0, 1.0], "freqs_hz": [20.0, 100.0]},
        "sensitivity_V_per_mps2": 0.0204,
    }
    for change, message in (
        ({"sensitivity_V_per_mps2": None}, "sensitivity_V_per_mps2"),
        ({"sensitivity_V_per_mps2": -1.0}, "sensitivity_V_per_mps2"),
        ({"sensing": [1]}, "sensing"),
        ({"sensing": {"conditioning": {"R_nope": 1.0}}}, "R_nope"),
        ({"sensing": {"fc": 1.0}}, "fc_hz"),
        ({"model": None}, "model"),
        ({"profile": None}, "profile"),
        ({"update_periods": 0}, "update_periods"),
        ({"time_constant_s": -1.0}, "time_constant_s"),
        ({"u_max_V": 0.0}, "u_max_V"),
        ({"gain": 1.0}, "gain"),
    ):
        options = {k: v for k, v in (good | change).items() if v is not None}
        with pytest.raises(ConfigError, match=message):
            make_block("control", "lockin_amplitude", FS, options)
    block = make_block("control", "lockin_amplitude", FS, good)
    assert isinstance(block, LockInAmplitudeBlock) and block.latency == 100
    assert np.allclose(block.sensing.integrator.sos, double_integrator_sos(FS, 2, 1.0))
