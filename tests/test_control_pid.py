"""The displacement PD/PID block (tendonvib.control.displacement_pid) against an independent
sampled-data loop.

The reference loop is written here from the module's equations, sample by sample: the plant is
the unloaded speaker (Newton's law, analytic.py) with the conditioning circuit (from its R and
C values), discretised exactly for the DAC's zero-order hold (python-control ``c2d``), sampled
before the period's command acts; the sensed displacement is scipy's ``sosfilt`` of the section
II-D cascade; the controller's command for period k uses the errors up to k - 1. With 32-bit
converters the co-simulation (exact coupling for linear FMUs) must give the same cone
trajectory to rounding.
"""

import control
import numpy as np
import pytest
from analytic import conditioning_tf, speaker_ss
from scipy import signal
from sine_response import start_values
from test_amplitude_control import passband

from tendonvib.cosim.blocks import make_block
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.errors import ConfigError
from tendonvib.signals.integration import double_integrator_sos
from tendonvib.signals.second_order import SecondOrder
from tendonvib.signals.sources import FrequencyProfile

FS = 20000.0
UNITY = {"R_g2_f": 10e3}
SENS = 0.02039432  # the block's calibration, V per m/s^2 (20 mV/g times 10, with g = 9.80665 m/s^2)
MODEL = {"K_m_per_V": -8.0e-4, "zeta": 0.25, "wn_rad_s": 220.0}  # deliberately off, so that the feedback works
PROFILE = {"times_s": [0.0, 0.15], "freqs_hz": [30.0, 60.0]}
GAINS = {"kp_V_per_m": -1000.0, "td_s": 2e-3, "ti_s": 4e-3, "derivative_filter": 10.0}
X = 2e-4


def plant(fmus):
    """u -> (x_cone, v_adc) of the unloaded speaker and the conditioning, zero-order-hold discretised."""
    sp = speaker_ss(start_values(fmus["Vibrator.Speaker"]) | {"Ka": -0.13483})
    sp.name = "speaker"
    cond = conditioning_tf(start_values(fmus["Vibrator.AccelerometerConditioning"]) | UNITY)
    parts = []
    for col, name in ((0, "a_cone"), (1, "a_base")):
        c = control.tf2ss(cond[3, col])
        parts.append(control.ss(c.A, c.B, c.C, c.D, inputs=[name], outputs=[f"v_{name}"], name=f"c_{name}"))
    add = control.summing_junction(["v_a_cone", "v_a_base"], "v_adc")
    sys = control.interconnect([sp, *parts, add], inplist=["u"], outlist=["x_cone", "v_adc"], check_unused=False)
    return control.c2d(sys, 1 / FS, "zoh")


def reference_loop(fmus, n, update_periods):
    """The loop of the module's equations, sample by sample; returns the cone position at each instant."""
    d = plant(fmus)
    A, B, C = d.A, d.B, d.C
    sos = double_integrator_sos(FS)
    zi = np.zeros((sos.shape[0], 2))
    prof = FrequencyProfile(**PROFILE)
    t = np.arange(n) / FS
    f, rotation = prof.frequency(t), np.exp(1j * prof.phase(t))
    G0 = SecondOrder(MODEL["K_m_per_V"], MODEL["zeta"], MODEL["wn_rad_s"]).response(f)
    s = 2j * np.pi * f
    w = np.expm1(-s / FS)
    D = np.ones(n, dtype=complex)
    for b0, b1, b2, a0, a1, a2 in sos:
        D *= ((b0 + b1 + b2) + (b1 + 2 * b2) * w + b2 * w**2) / ((a0 + a1 + a2) + (a1 + 2 * a2) * w + a2 * w**2)
    cone = conditioning_tf(start_values(fmus["Vibrator.AccelerometerConditioning"]) | UNITY)[3, 0]
    S = cone(s) / passband(fmus, UNITY) * s**2 * D  # the block's model of its sensing: the board's shape
    u_ff = np.imag(X / G0 * rotation)
    r = np.imag(S * X * rotation)
    kp, td, ti = GAINS["kp_V_per_m"], GAINS["td_s"], GAINS["ti_s"]
    h, tf = update_periods / FS, GAINS["td_s"] / GAINS["derivative_filter"]
    state = np.zeros(A.shape[0])
    last = deriv = integral = v = 0.0
    out = np.empty(n)
    for k in range(n):
        u = u_ff[k] + v  # far from the limit
        x_cone, v_adc = C @ state
        out[k] = x_cone
        y, zi = signal.sosfilt(sos, [v_adc / SENS], zi=zi)
        e = r[k] - y[0]
        if (k + 1) % update_periods == 0:
            deriv = (tf * deriv + kp * td * (e - last)) / (tf + h)
            integral += kp * h / ti * e
            last, v = e, kp * e + deriv + integral
        state = A @ state + B[:, 0] * u
    return out


@pytest.mark.parametrize("update_periods", [1, 10])
def test_loop_equals_the_sampled_data_reference(fmus, update_periods):
    """0.15 s of a 30 -> 60 Hz sweep, +-0.2 mm, with a model off in gain, damping and frequency and
    an integral (Ti = 4 ms, too short to go unstable in 0.15 s): the cone's trajectory matches the
    reference loop within 1e-6 of its peak, updating every period and every 10th (measured 8e-8:
    the coupling is exact for the linear FMUs, and the conditioning FMU and the ideal-op-amp
    formulas differ by a constant 3.8e-8, see test_rig)."""
    n = int(0.15 * FS)
    config = {
        "name": "pid",
        "duration_s": n / FS,
        "connections": [
            "speaker.a_cone -> conditioning.a_cone",
            "speaker.a_base -> conditioning.a_base",
            "conditioning.v_adc -> adc.accel",
            "adc.accel -> control.accel",
            "control.out -> dac.command",
            "dac.command -> speaker.u",
        ],
        "daq": {"adc": {"bits": 32, "range_V": 10.0}, "dac": {"bits": 32, "range_V": 10.0}},
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker", "parameters": {"Ka": -0.13483}},
            "conditioning": {"fmu": "Vibrator.AccelerometerConditioning", "parameters": dict(UNITY)},
            "control": {
                "block": "displacement_pid",
                "options": GAINS
                | {
                    "model": MODEL,
                    "profile": PROFILE,
                    "amplitude_m": X,
                    "update_periods": update_periods,
                    "sensitivity_V_per_mps2": SENS,
                },
            },
        },
        "record": {"x": {"from": "speaker.x_cone"}, "e": {"from": "control.error"}},
    }
    run = simulate(load_system(config))
    expected = reference_loop(fmus, n, update_periods)
    assert np.max(np.abs(run["x"] - expected)) < 1e-6 * np.max(np.abs(expected))
    assert np.max(np.abs(run["e"])) > 1e-2 * X  # the feedback had work to do


def test_command_limit_and_conditional_integration():
    """The total command is clipped at u_max_V, and while it is, the integral takes no step that
    would push it further (conditional integration), but does take steps back."""
    options = {"model": MODEL, "profile": PROFILE, "sensitivity_V_per_mps2": SENS, "u_max_V": 0.5}
    block = make_block("control", "displacement_pid", FS, options | {"ti_s": 1e-3, "update_periods": 1})
    block.pid[3] = 10.0  # a feedback far beyond the limit
    u = block.command(np.arange(50) / FS)["out"]
    assert np.all(u == 0.5) and block.pid[4] == 1.0
    kp = block.kp  # negative: a negative error pushes the command up
    before = block.pid[2]
    block._update(-1e-4)
    assert block.pid[2] == before  # would push further up: held
    block._update(+1e-4)
    assert block.pid[2] == pytest.approx(before + kp * block.h / block.ti * 1e-4)  # back down: taken


def test_bad_options(fmus):
    good = {"model": MODEL, "profile": PROFILE, "sensitivity_V_per_mps2": SENS}
    for change, message in (
        ({"td_s": -1.0}, "td_s"),
        ({"ti_s": -1.0}, "ti_s"),
        ({"derivative_filter": 0.0}, "derivative_filter"),
        ({"update_periods": 0}, "update_periods"),
        ({"kp": 1.0}, "kp"),
        ({"sensitivity_V_per_mps2": None}, "sensitivity_V_per_mps2"),
    ):
        with pytest.raises(ConfigError, match=message):
            make_block("control", "displacement_pid", FS, good | change)
    assert make_block("control", "displacement_pid", FS, good).latency == 10
