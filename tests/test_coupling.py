"""The coupling of the FMUs against the monolithic analytic model, and its stability checks.

The reference is the analytic state space of the speaker and the slide written from Newton's
law (``analytic.vibrator_with_encoder_ss``, not from the Modelica source), discretised exactly
for the DAC's zero-order hold at 20 kHz by python-control's ``c2d``. The co-simulation splits
the same physics over three FMUs (speaker, slide, conditioning) joined by the 3 kHz rod.
"""

import control
import numpy as np
import pytest
from analytic import vibrator_with_encoder_ss
from sine_response import start_values
from systems import SPEAKER_ON_TISSUE, vibrator

from tendonvib.cosim import coupling
from tendonvib.cosim.compiled_engine import CEngine
from tendonvib.cosim.fmpy_engine import Coupled
from tendonvib.cosim.master import simulate
from tendonvib.cosim.plan import plan
from tendonvib.cosim.system import load_system
from tendonvib.errors import ConfigError, SimulationError

T = 1 / 20000.0
PERIOD = 2**15  # samples of the multisine's period
SETTLE_S = 1.2  # slowest mechanical mode: zeta wn = 20 1/s, exp(-24)
OUTPUTS = {"x_head": "slide.x_head", "x_cone": "speaker.x_cone", "a_cone": "speaker.a_cone", "a_base": "speaker.a_base"}
RECORD = {"u": {"from": "dac.command"}} | {name: {"from": src} for name, src in OUTPUTS.items()}


def monolithic_response(fmus, f_hz, slide=None):
    """Exact sampled response of the monolithic model to a zero-order-held command, per output
    (``slide``: slide parameters that differ from the FMU's start values)."""
    p = {f"speaker.{k}": v for k, v in start_values(fmus["Vibrator.Speaker"]).items()}
    p |= {f"slide.{k}": v for k, v in (start_values(fmus["Vibrator.EncoderSlide"]) | (slide or {})).items()}
    discrete = control.c2d(vibrator_with_encoder_ss(p), T, "zoh")
    response = discrete(np.exp(2j * np.pi * np.asarray(f_hz) * T))
    return {name: np.squeeze(response[i, 0]) for i, name in enumerate(OUTPUTS)}


def measured_frf(run, lines_hz):
    """Line-by-line ratio of the DFTs of each output and the command over the last period."""
    t = run["time_s"][-PERIOD:]
    basis = np.exp(-2j * np.pi * lines_hz[:, None] * t[None, :])
    u = basis @ run["u"][-PERIOD:]
    return {name: (basis @ run[name][-PERIOD:]) / u for name in OUTPUTS}


def system_with_conditioning(coupling_name: str, step_s: float, f_max_hz: float = 1000.0):
    config = vibrator(
        {"block": "multisine", "options": {"amplitude": 1.0, "f_max_hz": f_max_hz}},
        SETTLE_S + PERIOD * T,
        record=RECORD,
    )
    config["components"]["conditioning"] = {"fmu": "Vibrator.AccelerometerConditioning"}
    config["connections"] += ["speaker.a_cone -> conditioning.a_cone", "speaker.a_base -> conditioning.a_base"]
    config["physics"] = {"step_s": step_s, "coupling": coupling_name}
    return load_system(config)


def test_exact_coupling_matches_the_monolithic_model_from_1_to_1000_hz(fmus):
    """Split speaker + slide + conditioning: within 2e-6 and 1e-4 degree of the monolithic model
    at every multisine line from 1.2 to 1000 Hz, positions and accelerations alike.

    Measured: 2e-8 and 1e-6 degree (the exponential Euler step is the exact ZOH solution of the
    coupled linear system; what remains is rounding, of the stiff rod's matrix exponentials here
    and in the reference's c2d, relative to the smallest responses). The bound is 100 times that,
    so that any approximation in the coupling shows.
    """
    run = simulate(system_with_conditioning("exact", T))
    lines = np.arange(2, 1639) / (PERIOD * T)  # 1.22 ... 1000.1 Hz
    reference = monolithic_response(fmus, lines)
    for name, H in measured_frf(run, lines).items():
        ratio = H / reference[name]
        assert np.max(np.abs(np.abs(ratio) - 1)) < 2e-6, name
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1e-4, name


def test_a_parameter_changed_during_the_run_keeps_the_coupling_exact(fmus):
    """A [[changes]] entry sets the slide's friction to twice its value at 0.1 s; the coupling is
    linearised again, so the steady state after it matches the monolithic model with the new
    value to 1e-7 and 1e-6 degree (rounding, as above, over 1.2-100 Hz: measured 7e-10 and
    1.1e-8 degree)."""
    system = system_with_conditioning("exact", T, f_max_hz=100.0)
    d_new = 2 * start_values(fmus["Vibrator.EncoderSlide"])["d_slide"]
    changed = load_system(
        system.config
        | {
            "duration_s": 0.1 + SETTLE_S + PERIOD * T,
            "changes": [{"at_s": 0.1, "parameters": {"slide.d_slide": d_new}}],
        }
    )
    run = simulate(changed)
    lines = np.arange(2, 164) / (PERIOD * T)
    reference = monolithic_response(fmus, lines, {"d_slide": d_new})
    for name, H in measured_frf(run, lines).items():
        ratio = H / reference[name]
        assert np.max(np.abs(np.abs(ratio) - 1)) < 1e-7, name
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1e-6, name


def test_start_at_the_static_equilibrium_under_a_preload():
    """physics.start = "equilibrium": the tip pressed on the tissue starts at rest where the
    suspension and the base mount carry the contact force F, x = F (1/k_susp + 1/k_mount), and
    stays there with the DAC at 0 V (to 5e-13 of the deflection: rounding, measured 5e-15); F is
    the preload to 1e-6 (the
    contact law's smoothing shifts it by 1e-7); a start at rest takes a kick instead."""
    from tendonvib.cosim.fmu_component import FMUComponent
    from tendonvib.fmus import build_fmu

    config = {
        "duration_s": 0.05,
        "connections": list(SPEAKER_ON_TISSUE),
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker"},
            "load": {"fmu": "Vibrator.TissueLoad"},
            "source": {"block": "sine", "options": {"amplitude": 0.0}},
        },
        "physics": {"start": "equilibrium"},
        "record": {"x": {"from": "speaker.x_cone"}, "F": {"from": "load.F_tissue"}},
    }
    speaker = FMUComponent("speaker", build_fmu("Vibrator.Speaker")).start_values
    f_pre = FMUComponent("load", build_fmu("Vibrator.TissueLoad")).start_values["F_pre"]
    run = simulate(load_system(config))
    expected = run["F"][0] * (1 / speaker["k_susp"] + 1 / speaker["k_mount"])
    np.testing.assert_allclose(run["x"], expected, rtol=5e-13)
    np.testing.assert_allclose(run["F"], -f_pre, rtol=1e-6)
    kicked = simulate(load_system(config | {"physics": {"start": "rest"}}))
    assert np.ptp(kicked["x"]) > 0.5 * abs(expected)
    with pytest.raises(ConfigError, match="needs physics.coupling"):
        plan(load_system(config | {"physics": {"start": "equilibrium", "coupling": "explicit"}}))


def test_explicit_coupling_at_a_small_step_misses_the_cone_acceleration(fmus):
    """Why the exact scheme: the explicit exchange, stable at a 10 us step, still gets the
    positions right (within 0.3 %, 0.2 degree: it is second order) but the cone acceleration,
    which carries the extrapolated rod force, is off by more than 10 % near 1 kHz."""
    run = simulate(system_with_conditioning("explicit", 1e-5))
    lines = np.arange(2, 1639) / (PERIOD * T)
    reference = monolithic_response(fmus, lines)
    measured = measured_frf(run, lines)
    ratio = measured["x_head"] / reference["x_head"]
    assert np.max(np.abs(np.abs(ratio) - 1)) < 3e-3
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.2
    assert np.max(np.abs(measured["a_cone"] / reference["a_cone"] - 1)) > 0.1


def test_explicit_coupling_refuses_an_unstable_step_and_names_the_largest_stable_one():
    config = vibrator({"block": "sine"}, 0.1)
    config["physics"] = {"step_s": 5e-5, "coupling": "explicit"}
    with pytest.raises(ConfigError, match=r"too large for the explicit coupling .* largest stable step is (\S+) s"):
        plan(load_system(config))


def _joint_growth(config: dict, step_s: float, steps: int = 20000) -> float:
    """Growth of the rod-joint oscillation in an explicit run of a 1 V step, bypassing the check:
    RMS of the step-to-step change of x_head over the last 2000 steps over that of steps 200-2200."""
    p = plan(load_system(config | {"physics": {"step_s": 1e-5, "coupling": "explicit"}}))
    coupled = Coupled(p.fmus, p.coupled.topology, "explicit", step_s)
    with CEngine(coupled) as engine:
        samples = engine.advance(np.ones((steps, 1)), np.ones(steps, dtype=np.int64))
    wiggle = np.diff(samples[:, [ep.port for ep in p.probes].index("x_head")])
    return float(np.std(wiggle[-2000:]) / np.std(wiggle[200:2200]))


def test_the_stated_explicit_limit_is_the_measured_one():
    """The limit computed from the FMUs' linearisations is where a run of the explicit scheme
    turns from decaying to growing: the joint's oscillation decays at 0.95 of it and grows at 1.05."""
    config = vibrator({"block": "sine"}, 0.1, record={"x_head": {"from": "slide.x_head"}})
    config["physics"] = {"step_s": 5e-5, "coupling": "explicit"}
    with pytest.raises(ConfigError) as refused:
        plan(load_system(config))
    limit = float(str(refused.value).split("largest stable step is ")[1].split(" s")[0])
    assert _joint_growth(config, 0.95 * limit) < 1.0
    assert _joint_growth(config, 1.05 * limit) > 10.0


def test_the_rigid_rod_needs_no_small_step_with_the_exact_coupling():
    """The exact scheme has no stability limit from the joint: its stated limit is the DAQ period."""
    config = vibrator({"block": "sine"}, 0.05)
    config["daq"]["rate_hz"] = 1000.0
    config["physics"] = {"step_s": 1e-3, "coupling": "exact"}
    x = simulate(load_system(config | {"record": {"x": {"from": "slide.x_head"}}}))["x"]
    assert np.all(np.isfinite(x)) and np.max(np.abs(x)) < 2e-3


def test_a_parameter_outside_its_declared_range_is_refused_before_it_runs():
    """The Modelica source declares the ranges (a damping is >= 0, a mass > 0); the FMU states
    them in its model description, the plan checks them, and the FMU refuses them too."""
    config = vibrator({"block": "sine"}, 0.1)
    config["components"]["speaker"]["parameters"] = {"d_susp": -100.0}
    with pytest.raises(ConfigError, match=r"components.speaker.parameters.d_susp must be at least 0"):
        plan(load_system(config))


def test_a_growing_linearised_mode_is_refused():
    """For FMUs that declare no ranges: a coupled linearisation with a mode growing at 3 1/s."""
    J = np.array([[0.0, 1.0], [-100.0, 6.0]])
    with pytest.raises(SimulationError, match="unstable: their linearisation has a mode growing at 3 1/s"):
        coupling.check_stable(J, ["a"])


def test_an_algebraic_loop_cannot_be_ordered():
    """Two FMUs whose outputs feed each other's inputs with direct feedthrough both ways."""
    topo = coupling.Topology.build(2, [(0, 10, 1, 1), (1, 11, 0, 1)], [], [], [])
    dependencies = [{10: [1]}, {11: [1]}]
    with pytest.raises(ConfigError, match="algebraic loop"):
        coupling.evaluation_schedule(topo, dependencies, ["a", "b"])


def test_feedthrough_order_of_the_vibrator():
    """The rod force is read after the cone's motion, the cone acceleration after the rod force."""
    p = plan(system_with_conditioning("exact", T))
    topo, order = p.coupled.topology, []
    for stage in p.coupled.stages:
        for q in stage.outputs:
            i = topo.unit_of_output(q)
            order.append(f"{p.fmus[i].name}.{p.coupled.variable_name(i, topo.out_vrs[i][q - topo.out_off[i]])}")
    assert order.index("speaker.x_cone") < order.index("slide.F_joint") < order.index("speaker.a_cone")
