"""The compiled block-stepping path and the per-step fmpy path give the same results, bit for
bit: both call the same FMU functions with the same floating-point operations in the same order
(the C core is built with -ffp-contract=off), for both couplings."""

import ctypes

import numpy as np
import pytest
from systems import SPEAKER_ON_TISSUE, SPEAKER_SLIDE

from tendonvib.cosim import compiled_engine
from tendonvib.cosim.compiled_engine import CEngine
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system
from tendonvib.errors import FMUError, SimulationError


def assert_same(a, b):
    assert set(a) == set(b)
    for name in a:
        np.testing.assert_array_equal(b[name], a[name], err_msg=name)


@pytest.mark.parametrize("coupling", ["exact", "explicit"])
@pytest.mark.parametrize(("name", "rate"), [("multisine-encoder", "20000"), ("sweep-encoder", "66.7")])
def test_open_loop_with_noise(name, rate, coupling):
    # the explicit scheme is stable with the stiff rod only below 44 us; its per-step Python path is slow.
    # Exact: 1.1 s, two of the master's 1-s chunks (the engines' state carried from one advance to
    # the next is compared), at 66.7 Hz 73 DAQ instants, each 299 or 300 steps apart, a pattern
    # that repeats every 20 instants; the fmpy reference costs its steps (0.2 ms of CPU each).
    step, duration = (5e-5, 1.1) if coupling == "exact" else (1e-5, 0.3)
    system = load_system(
        name,
        [
            f"daq.rate_hz={rate}",
            'noise."conditioning.a_cone"=1e-3',
            "daq.adc_noise_V=1e-3",
            f'physics.coupling="{coupling}"',
            f"physics.step_s={step}",
        ],
        duration_s=duration,
    )
    assert_same(simulate(system, engine="fmpy"), simulate(system, engine="compiled"))


def test_closed_loop():
    config = {
        "duration_s": 0.1,
        "connections": [
            *SPEAKER_SLIDE,
            "slide.x_head -> encoder.head",
            "encoder.head -> control.in",
            "control.out -> dac.command",
            "dac.command -> speaker.u",
        ],
        "daq": {"rate_hz": 5000.0},
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker"},
            "slide": {"fmu": "Vibrator.EncoderSlide"},
            "control": {"block": "proportional", "options": {"gain_V_per_m": -2000.0, "reference_m": 2e-4}},
        },
        "record": {"y": {"from": "encoder.head"}, "u": {"from": "dac.command"}, "x": {"from": "speaker.x_cone"}},
    }
    system = load_system(config)
    assert_same(simulate(system, engine="fmpy"), simulate(system, engine="compiled"))


def test_parameter_changes_and_a_preloaded_start():
    """A tunable parameter changed during the run (the exact scheme re-linearises) and a start
    at the static equilibrium of a preloaded tissue load, stepped by both engines."""
    config = {
        "duration_s": 0.3,
        "connections": list(SPEAKER_ON_TISSUE),
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker"},
            "load": {"fmu": "Vibrator.TissueLoad"},
            "source": {"block": "sine", "options": {"f_hz": 40.0, "amplitude": 2.0}},
        },
        "physics": {"start": "equilibrium"},
        "changes": [{"at_s": 0.1, "parameters": {"load.k_skin": 7500.0, "load.k_tendon": 1875.0}}],
        "record": {"x": {"from": "speaker.x_cone"}, "a": {"from": "speaker.a_cone"}, "F": {"from": "load.F_tissue"}},
    }
    system = load_system(config)
    assert_same(simulate(system, engine="fmpy"), simulate(system, engine="compiled"))


#: The fmi2 function types the core calls (``core/stepper.c``), for stand-ins of an FMU's own.
GET_REAL = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)
)
SET_TIME = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double)
DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


@GET_REAL
def _nan_outputs(comp, vr, n, values):
    for k in range(n):
        values[k] = float("nan")
    return 0  # fmi2OK, with NaN


@SET_TIME
def _set_time_fails(comp, t):
    return 3  # fmi2Error


@DO_STEP
def _do_step_fails(comp, t, h, no_prior):
    return 4  # fmi2Fatal


def _speaker_with(monkeypatch, field: str, function) -> None:
    """Every compiled engine started from now on calls ``function`` as the speaker's ``field``."""
    start = CEngine.start

    def patched(self):
        start(self)
        setattr(self._units[0], field, ctypes.cast(function, ctypes.c_void_p).value)

    monkeypatch.setattr(CEngine, "start", patched)


SPEAKER_ALONE = {
    "duration_s": 0.01,
    "connections": ["source.out -> dac.command", "dac.command -> speaker.u"],
    "components": {"speaker": {"fmu": "Vibrator.Speaker"}, "source": {"block": "sine"}},
    "record": {"x": {"from": "speaker.x_cone"}},
}


@pytest.mark.parametrize(
    ("coupling", "field", "function", "error", "match"),
    [
        ("exact", "get_real", _nan_outputs, SimulationError, r"^FMU 'speaker' output \w+ is nan at t = 0 s$"),
        ("exact", "set_time", _set_time_fails, FMUError, r"^FMU 'speaker': setTime failed at t = 0 s \(status 3\)"),
        ("explicit", "do_step", _do_step_fails, FMUError, r"^FMU 'speaker': doStep failed at t = 0 s \(status 4\)"),
        ("explicit", "get_real", _nan_outputs, SimulationError, r"^FMU 'speaker' output \w+ is nan at t = 0 s$"),
    ],
)
def test_the_core_s_status_codes_become_errors_naming_the_fmu(monkeypatch, coupling, field, function, error, match):
    """A failed fmi2 call (TV_FMI_FAILED) is an FMUError naming the FMU, the function, the time
    and the fmi2 status; a NaN output (TV_NOT_FINITE) a SimulationError naming the variable."""
    _speaker_with(monkeypatch, field, function)
    system = load_system(SPEAKER_ALONE, [f'physics.coupling="{coupling}"'])
    with pytest.raises(error, match=match):
        simulate(system)


def test_a_context_missing_a_field_is_refused_by_name():
    """The core checks its context before stepping: no sources is TV_BAD_CONTEXT naming the field,
    and the engine says so as a SimulationError (a fault of the engine, not of an FMU)."""
    ctx = compiled_engine._Context(h=5e-5)
    for advance in (compiled_engine._lib().tv_advance_exact, compiled_engine._lib().tv_advance_explicit):
        assert advance(ctypes.byref(ctx)) == compiled_engine.Status.BAD_CONTEXT
        assert ctx.error.field == b"sources"
    engine = CEngine.__new__(CEngine)
    engine.step_index, engine.h = 20, 5e-5
    with pytest.raises(SimulationError, match=r"refused its context at t = 0\.001 s: sources is missing"):
        engine._raise(compiled_engine.Status.BAD_CONTEXT, ctx.error)
    with pytest.raises(SimulationError, match="unknown status 9"):
        engine._raise(9, ctx.error)
