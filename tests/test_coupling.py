"""The split co-simulation (speaker FMU + slide FMU through the rod joint) against the
analytic transfer function of the combined linear mechanics."""

import numpy as np
import pytest
from analytic import speaker_tf
from sine_response import start_values
from systems import vibrator

from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import ConfigError, load_system

PERIOD_S = 2**15 / 20000.0
SETTLE_S = 1.2  # slowest mode: zeta wn = 20 1/s, exp(-24)


def test_split_cosimulation_converges_to_the_monolithic_model(fmus):
    """FRF of co-simulated speaker + slide within 1 % and 1 degree of python-control's
    transfer function of the combined mechanics, at every multisine line in 1-100 Hz.

    The command is recorded as the DAC held it over each period, so the reference is the
    analytic G(jw) times the zero-order hold (1 - exp(-jwT)) / (jwT).
    """
    T = 1 / 20000.0
    system = load_system(
        vibrator(
            {"block": "multisine", "options": {"amplitude": 1.0}},
            SETTLE_S + PERIOD_S,
            record={"command_V": {"from": "dac.command"}, "head": {"from": "slide.x_head"}},
        )
    )
    run = simulate(system)
    n = int(round(PERIOD_S / T))
    t, u, y = run["time_s"][-n:], run["command_V"][-n:], run["head"][-n:]
    lines = np.arange(2, 164) / PERIOD_S
    basis = np.exp(-2j * np.pi * lines[:, None] * t[None, :])
    H = (basis @ y) / (basis @ u)
    speaker = start_values(fmus["Vibrator.Speaker"])
    slide = start_values(fmus["Vibrator.EncoderSlide"])
    s = 2j * np.pi * lines
    G = np.squeeze(speaker_tf(speaker, slide)[2](s)) * (1 - np.exp(-s * T)) / (s * T)
    ratio = H / G
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.01
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1.0


def test_physics_step_too_large_for_the_joint_is_refused():
    config = vibrator({"block": "sine"}, 0.1, rate_hz=1000.0)
    config["physics"] = {"step_s": 2e-4}
    with pytest.raises(ConfigError, match=r"too large for the joint .* step_s <= 0.000165 s"):
        simulate(load_system(config))


def test_stiffer_joint_is_refused_at_the_default_step():
    config = vibrator({"block": "sine"}, 0.1)
    config["components"]["slide"]["parameters"] = {"k_joint": 2e6}
    with pytest.raises(ConfigError, match="too large for the joint"):
        simulate(load_system(config))
