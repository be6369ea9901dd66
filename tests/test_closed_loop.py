"""A closed-loop example: proportional feedback of the encoder position, against the
analytic sampled-data closed loop.

At DAQ instant k the encoder is read, the block computes u = Kp (r - y_k), and the DAC holds
it from instant k+1: U = z^-1 Kp (R - Y), with the plant P(z) the zero-order-hold
discretisation of the combined mechanics with the rod's joint (python-control ``c2d``), the
encoder and the DAC made fine enough not to quantise. Tolerance 1e-5 of the reference: the
exact coupling is the same ZOH model, and the measured 4.6e-7 is the rounding of the
transfer-function route (``minreal`` and ``c2d`` of a seventh-order model whose modes span
13 Hz to 3 kHz); the band is 20 times that.
"""

import control
import numpy as np
import pytest
from analytic import speaker_tf
from sine_response import start_values
from systems import SPEAKER_SLIDE

from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system

RATE = 2000.0  # Hz: 10 physics steps per DAQ period
KP = -2000.0  # V/m; negative because the plant gain K = -0.68 mm/V is
REF = 2e-4  # m


def test_proportional_feedback_matches_the_analytic_closed_loop(fmus):
    config = {
        "name": "p-control",
        "duration_s": 0.25,
        "connections": [
            *SPEAKER_SLIDE,
            "slide.x_head -> encoder.head",
            "encoder.head -> control.in",
            "control.out -> dac.command",
            "dac.command -> speaker.u",
        ],
        "daq": {"rate_hz": RATE, "encoder_resolution_m": 1e-12, "dac": {"bits": 32, "range_V": 100.0}},
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker"},
            "slide": {"fmu": "Vibrator.EncoderSlide"},
            "control": {"block": "proportional", "options": {"gain_V_per_m": KP, "reference_m": REF}},
        },
        "record": {"y": {"from": "encoder.head"}, "u": {"from": "dac.command"}},
    }
    run = simulate(load_system(config))
    G = speaker_tf(start_values(fmus["Vibrator.Speaker"]), start_values(fmus["Vibrator.EncoderSlide"]))[2]
    P = control.c2d(control.minreal(G, verbose=False), 1 / RATE, "zoh")
    z = control.tf([1, 0], [1], 1 / RATE)
    closed = control.feedback(KP * P / z, 1)
    t = np.arange(len(run["y"])) / RATE
    _, expected = control.forced_response(closed, t, REF * np.ones_like(t))
    assert np.max(np.abs(run["y"] - expected)) < 1e-5 * REF  # measured 3e-7 REF
    dc = control.dcgain(closed)  # Kp K / (1 + Kp K) = 0.576 with K = -0.6789 mm/V
    assert dc == pytest.approx(1.3578 / 2.3578, rel=1e-3)  # against the paper's four digits of K (1.3e-6 off)
    assert abs(run["y"][-1] / REF - dc) < 0.02  # settled within 2 % after 0.25 s
