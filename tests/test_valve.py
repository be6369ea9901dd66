"""The valve actuator: its Modelica parameters against the controllers' model, the magnet's force
map, the decoupling controller's flux plan, the controller blocks' options, the shipped ready
systems, the impact velocities (exact from the state events and fitted from the position) and a
short run of each controller."""

import numpy as np
import pytest
from fmpy import read_model_description

from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.errors import ConfigError, RecordingError
from tendonvib.fmus import build_fmu
from tendonvib.valve import cycles
from tendonvib.valve.controllers import DecouplingController, OpenLoopSequence, Schedule
from tendonvib.valve.impacts import FIT_SAMPLES, fit_error_bound, fitted_velocities, landings, statistics
from tendonvib.valve.model import ActuatorModel
from tendonvib.valve.trajectory import DT, end_flux, nominal_transition

RATE, LSB = 20000.0, 20.0 / 2**14 * 1e-3  # the ready systems' DAQ rate; the ADC's step in m (1 V/mm)


@pytest.fixture(scope="module")
def actuator():
    return str(build_fmu("Valve.Actuator"))


def test_the_controllers_model_is_the_modelica_model(actuator):
    """Every parameter of ActuatorModel is the FMU's start value of the same name (the magnet's
    through the closing magnet's, which the opening one shares)."""
    start = {
        v.name: float(v.start) for v in read_model_description(actuator).modelVariables if v.causality == "parameter"
    }
    for name, value in vars(ActuatorModel()).items():
        key = name if name in start else f"closing.{name}"
        if key in start:
            assert value == start[key], name
        else:
            assert name in ("T_coil", "V_supply", "G_i") or key in start, name
    assert ActuatorModel().T_coil == start["T_coil"] and ActuatorModel().V_supply == start["V_supply"]


def test_the_force_map_and_its_inverse():
    """Unsaturated the force is i^2 K_L / (2 (g + g_0)^2) (to 1e-5 relative at u = L i / lambda_s
    = 1.3e-3, where the series' next term is -u^2 / 2 = -9e-7 of it: measured so); deep saturation
    tends to lambda_s^2 log 2 / K_L (to 5e-11 at u = 4.5e3: measured 4e-13, the rounding of two terms
    u times the result that cancel); current_for inverts F(i, g) to 20 A / 2^40."""
    md = ActuatorModel()
    g, i = 5e-3, 0.05
    np.testing.assert_allclose(md.magnet_force(i, g), i**2 * md.K_L / (2 * (g + md.g_0) ** 2), rtol=1e-5)
    assert md.magnet_force(1e4, md.g_res) == pytest.approx(md.max_force(), rel=5e-11)
    forces = np.array([5.0, 50.0, 300.0])
    currents = md.current_for(forces, 1e-3, 20.0)
    np.testing.assert_allclose(md.magnet_force(currents, 1e-3), forces, rtol=1e-9)


@pytest.mark.parametrize("side", [1, -1])
def test_the_flux_plan_lands_within_the_supply(side):
    """The decoupling controller's plan on the nominal model (the ready system's, mean gas force
    5 N): it reaches the stop, its flux passes the end flux (which holds the springs and the gas
    force with the 10-N margin, within the magnet's saturated force) by at most two planner steps
    at the planned voltage (the step that crosses it, and as much again for the Euler drift of the
    held flux), and its flux rises no
    faster than the planned 0.9 of the 42 V less the coil's R i (1e-3 relative: the planner's
    Euler steps). The touch speed is at least the aim (the bisection keeps the last landing
    start) and below 0.3 m/s: the plan's own landing, before any feedback."""
    md = ActuatorModel(F_gas0=5.0)
    plan = nominal_transition(md, side, 0.02, 10.0, 20.0, 4.0, 0.9)
    assert plan.distance_m[-1] <= 0.0 and 0.02 <= plan.speed_mps[-1] < 0.3
    lam_end = end_flux(md, side, 10.0, 20.0)
    assert np.all(plan.flux_Wb <= lam_end + 2 * 0.9 * md.V_supply * DT)
    rate = np.diff(plan.flux_Wb) / np.diff(plan.t_s)
    assert np.max(rate) <= 0.9 * md.V_supply * (1 + 1e-3)
    assert 0.0 < plan.t_on_s < 4e-3
    with pytest.raises(ConfigError, match="exceeds the magnet's saturated"):
        end_flux(md, side, 200.0, 20.0)


def test_fitted_velocity_of_a_parabola_is_the_window_mean():
    """On x = v0 t + a t^2 / 2 sampled at 20 kHz the fit's slope is the velocity at the window's
    mean time (to rounding, 2e-11 m/s: measured 1.4e-13), within fit_error_bound of the impact
    velocity."""
    t = np.arange(400) / RATE
    v0, a = 0.5, -800.0
    x = v0 * t + 0.5 * a * t**2
    for offset in (0.01, 0.3, 0.99):  # the impact between the last sample before it and the next
        impact = t[200] + offset / RATE
        fitted = fitted_velocities(t, x, [impact])[0]
        assert fitted == pytest.approx(v0 + a * (t[200] - (FIT_SAMPLES - 1) / 2 / RATE), abs=2e-11)
        assert abs(fitted - (v0 + a * impact)) <= fit_error_bound(a, RATE, 0.0)


def test_statistics_of_impact_velocities():
    s = statistics([0.05, 0.3, 0.5, 0.9, -0.08])
    assert (s.n, s.fraction_in_band, s.fraction_below_soft, s.max_mps) == (5, 0.4, 0.4, 0.9)
    assert s.mean_mps == pytest.approx(0.366)
    with pytest.raises(RecordingError, match="no impact velocities"):
        statistics([])


def test_block_options_are_checked():
    with pytest.raises(ConfigError, match="open_s"):
        Schedule(period_s=0.01, open_s=0.02)
    with pytest.raises(ConfigError, match="delay_s, catch_A"):
        OpenLoopSequence(20000.0, opening=1.0, closing={})
    with pytest.raises(ConfigError, match="unknown parameter 'mass'"):
        DecouplingController(20000.0, model={"mass": 1.0})


def test_the_open_loop_sequence_follows_the_schedule():
    block = OpenLoopSequence(20000.0, **cycles.OPEN_LOOP)
    s, o = cycles.SCHEDULE, cycles.OPEN_LOOP["opening"]
    t = np.array([0.0, s.first_release_s + 1e-4, s.first_release_s + o["delay_s"] + 1e-4, s.first_release_s + 8.5e-3])
    closing, opening = block.currents(t)
    np.testing.assert_array_equal(closing, [cycles.OPEN_LOOP["closing"]["hold_A"], 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(opening, [0.0, 0.0, o["catch_A"], o["hold_A"]])


@pytest.mark.parametrize("controller", ["open-loop", "decoupling"])
def test_the_shipped_ready_systems_are_the_generated_ones(controller):
    path = cycles.configs_dir() / f"emva-{controller}.toml"
    assert path.read_text(encoding="utf-8") == cycles.toml_text(cycles.system(controller))
    assert len(cycles.system(controller)["changes"]) == cycles.CYCLES >= 100  # at least 200 valve events


@pytest.mark.parametrize("controller", ["open-loop", "decoupling"])
def test_short_runs_land_and_the_fit_agrees_with_the_events(controller):
    """Three cycles of each ready system: landings on alternating stops (the open loop misses some
    catches on the varied plant: at least four of the six), every one seen by the DAQ; the fitted
    velocity within fit_error_bound of the exact one, for the largest acceleration of the lift
    over each fit window (second differences of the FMU's exact lift). The decoupling lands every
    transition softly (see the bound's comment)."""
    run = simulate(load_system(f"emva-{controller}", duration_s=cycles.SCHEDULE.first_release_s + 3 * 0.02))
    assert {"x_mm", "lift_mm", "land_count", "land_time_s", "land_v_mps", "land_side"} <= set(run)
    assert run.units["x_mm"] == "mm" and run.units["land_v_mps"] == "m/s" and run.units["land_time_s"] == "s"
    found = landings(run)
    assert len(found["exact_mps"]) >= 4 and np.all(found["side"][1:] == -found["side"][:-1])
    assert np.all(run.attrs["events"]["land"]["missed"] == 0)
    if controller == "decoupling":  # measured on these cycles: 0.05-0.24 m/s; 0.35 is half the open loop's largest
        assert np.all(found["exact_mps"] < 0.35), found["exact_mps"]
    t, lift = run["time_s"], run["lift_mm"] * 1e-3
    for ti, exact, fitted in zip(found["time_s"], found["exact_mps"], found["fitted_mps"], strict=True):
        end = int(np.searchsorted(t, ti))
        accel = np.max(np.abs(np.diff(lift[end - FIT_SAMPLES - 1 : end], 2))) * RATE**2
        assert abs(fitted - exact) <= fit_error_bound(accel, RATE, LSB), (ti, exact, fitted, accel)


def test_the_tuning_keeps_the_lowest_mean_of_the_trials_that_landed():
    from tendonvib.valve.tuning import choose

    def trial(v_open, landed_open, v_close, landed_close):
        return {
            "opening": {"v_mps": v_open, "all_landed": landed_open},
            "closing": {"v_mps": v_close, "all_landed": landed_close},
        }

    trials = {
        (0.0, 6.0): trial([0.1, 0.1], False, [0.2], True),
        (1e-3, 7.0): trial([0.4, 0.6], True, [0.9], True),
        (2e-3, 8.0): trial([0.3, 0.5], True, [0.3], True),
    }
    chosen = choose(trials)
    assert (chosen["opening"]["delay_s"], chosen["opening"]["catch_A"]) == (2e-3, 8.0)
    assert (chosen["closing"]["delay_s"], chosen["closing"]["catch_A"]) == (0.0, 6.0)
    with pytest.raises(ConfigError, match="no trial of the grid landed every opening"):
        choose({(0.0, 6.0): trial([0.1], False, [0.2], True)})
