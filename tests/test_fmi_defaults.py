"""fmpy's defaults on every FMU: Model Exchange with CVode at the FMU's default tolerance and
explicit Euler at its default step, against the Co-Simulation FMU, on the reference inputs.

The inputs are the reference experiments' (tendonvib/models/reference/<Model>/step.csv and
chirp.csv, their input columns as fmpy's input signal). The two tissue models' experiments are a
step and a 1 -> 100 Hz chirp around the preloaded equilibrium: TissueLoad's cone 0.5 mm into the
skin (the chirp with v_cone its derivative), VibratorOnTissue's command 1 V, the speaker's states
starting at the equilibrium (tendonvib.fmus.reference.CONTACT_REFERENCES: so from rest, as the
other reference experiments).

* CVode: ``simulate_fmu(fmu, fmi_type="ModelExchange")`` with no tolerance, step or output interval
  given (so the FMU's default tolerance, and fmpy's output interval of 1 ms), against the
  Co-Simulation FMU stepped over the same output points. fmpy sets the inputs at its output
  points only, after the integrator has stepped past them; the FMU's fmi2CompletedIntegratorStep
  asks for an event where an input changed, fmpy restarts CVode there, and both interfaces then
  integrate the same held input.
* Euler: ``simulate_fmu(fmu, fmi_type="ModelExchange", solver="Euler", step_size=h,
  output_interval=h)`` with h the default experiment's step size (fmpy's Euler takes one step per
  output interval, so the interval is the step), against the Co-Simulation FMU stepped at h,
  at every step (so that each output's peak is its peak, not that of a coarser sampling).
  fmpy's Python loop costs about 50 us a step, and two models need 500 000 steps an experiment;
  so fmpy runs the first ``FMPY_STEPS`` steps, the same calls replayed through the FMU's C API
  (``euler``: fmpy's ForwardEuler arithmetic, time grid and event handling) must give its outputs
  there to 1e-12 of their peak, and the replay runs the whole experiment.
  Both step loops (the Euler replay and the Co-Simulation's) are ``LOOPS``, compiled here: a
  loop in Python through ctypes costs 15-25 us a step, against below 1 us for the FMU's work.
  The models with the stiff rod joint state instead, in their description and documentation,
  the largest stable Euler step; it is recomputed here from the eigenvalues of the FMU's own
  Jacobian (fmi2GetDirectionalDerivative), and Euler runs at 0.8 and 1.2 times it decay and grow.

The Co-Simulation FMU holds each input over the step and is read with the next input set, as
fmpy's Model Exchange records (an output with feedthrough sees the input of its instant).
Tolerance: 1 % of each output's peak over the experiment (the requirement); the measured errors
are in the models README ("Default experiments").
"""

import ctypes
import html
import re
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave

from tendonvib.fmus import MODELS
from tendonvib.fmus.description import EULER_PRACTICAL_STEP
from tendonvib.fmus.reference import CONTACT_REFERENCES, REFERENCES, read_csv

TOLERANCE = 0.01  # of each output's peak
FMPY_STEPS = 4000  # fmpy's own Euler over these steps pins the replay (about 0.2 s of fmpy)
REPLAY = 1e-12  # of each output's peak: the same floating-point operations, inputs interpolated by np.interp
CASES = [(model, name) for model in MODELS for name in ("step", "chirp")]

LOOPS = r"""
/* The step loops of cosimulation() and euler(): the calls their docstrings list, in that order,
   on the FMU's library (a dlopen handle). Each returns the number of steps done: fewer when a
   call of that step did not return fmi2OK (-1: before the first step). */
#include <dlfcn.h>
#include <stddef.h>
#include "fmi2FunctionTypes.h"

#define F(name) name##TYPE* name = (name##TYPE*)dlsym(lib, #name); if (!name) return -1

long cosimulate(void* lib, fmi2Component c, long n, const double* t, double h, const fmi2ValueReference* vu,
                size_t nu, const double* u, const fmi2ValueReference* vy, size_t ny, double* y) {
    long k;
    F(fmi2SetReal); F(fmi2GetReal); F(fmi2DoStep);
    if (fmi2GetReal(c, vy, ny, y) != fmi2OK) return -1;
    for (k = 0; k < n; k++) {
        if (fmi2SetReal(c, vu, nu, u + k * nu) != fmi2OK || fmi2DoStep(c, t[k], h, fmi2True) != fmi2OK ||
            fmi2SetReal(c, vu, nu, u + (k + 1) * nu) != fmi2OK || fmi2GetReal(c, vy, ny, y + (k + 1) * ny) != fmi2OK)
            return k;
    }
    return n;
}

long euler(void* lib, fmi2Component c, long n, const double* t, size_t nx, double* x, double* dx,
           const fmi2ValueReference* vu, size_t nu, const double* u, const fmi2ValueReference* vy, size_t ny,
           double* y) {
    fmi2Boolean enter = fmi2False, stop = fmi2False;
    fmi2EventInfo info = {0, 0, 0, 0, 0, 0.0};
    double dt;
    long k;
    size_t i;
    F(fmi2GetContinuousStates); F(fmi2GetDerivatives); F(fmi2SetContinuousStates); F(fmi2SetTime);
    F(fmi2SetReal); F(fmi2GetReal); F(fmi2CompletedIntegratorStep); F(fmi2EnterEventMode);
    F(fmi2NewDiscreteStates); F(fmi2EnterContinuousTimeMode);
    if (fmi2GetReal(c, vy, ny, y) != fmi2OK) return -1;
    for (k = 0; k < n; k++) {
        if (fmi2GetContinuousStates(c, x, nx) != fmi2OK || fmi2GetDerivatives(c, dx, nx) != fmi2OK) return k;
        dt = t[k + 1] - t[k];
        for (i = 0; i < nx; i++) x[i] += dt * dx[i]; /* fmpy's x += dt * dx: a product, then a sum */
        if (fmi2SetContinuousStates(c, x, nx) != fmi2OK || fmi2SetTime(c, t[k + 1]) != fmi2OK ||
            fmi2SetReal(c, vu, nu, u + (k + 1) * nu) != fmi2OK ||
            fmi2CompletedIntegratorStep(c, fmi2True, &enter, &stop) != fmi2OK)
            return k;
        if (enter) { /* the event iteration of event() */
            if (fmi2EnterEventMode(c) != fmi2OK) return k;
            do {
                if (fmi2NewDiscreteStates(c, &info) != fmi2OK) return k;
            } while (info.newDiscreteStatesNeeded);
            if (fmi2EnterContinuousTimeMode(c) != fmi2OK) return k;
        }
        if (fmi2GetReal(c, vy, ny, y + (k + 1) * ny) != fmi2OK) return k;
    }
    return n;
}
"""
_P, _N = ctypes.c_void_p, ctypes.c_size_t
_ARGTYPES = {
    "cosimulate": [_P, _P, ctypes.c_long, _P, ctypes.c_double, _P, _N, _P, _P, _N, _P],
    "euler": [_P, _P, ctypes.c_long, _P, _N, _P, _P, _P, _N, _P, _P, _N, _P],
}


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    """``LOOPS`` compiled with warnings as errors and without fused multiply-adds (fmpy's numpy
    has none: the Euler update must round as its product and sum do), loaded by ctypes."""
    folder = tmp_path_factory.mktemp("loops")
    source, library = folder / "loops.c", folder / "loops.so"
    source.write_text(LOOPS)
    headers = Path(fmpy.__file__).resolve().parent / "c-code"  # fmpy's copy of the FMI 2.0 headers
    command = ["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-ffp-contract=off", "-fPIC", "-shared"]
    done = subprocess.run(
        [*command, f"-I{headers}", str(source), "-ldl", "-o", str(library)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    lib = ctypes.CDLL(str(library))
    for name, argtypes in _ARGTYPES.items():
        getattr(lib, name).argtypes, getattr(lib, name).restype = argtypes, ctypes.c_long
    return lib


def _address(a: np.ndarray) -> int:
    assert a.flags.c_contiguous, "the C loops read and write rows in place"
    return a.ctypes.data


def experiment(md, model, name):
    """(fmpy input signal, duration in s, start values) of the ``name`` experiment of ``model``:
    its reference CSV's input columns, and for a model on the tissue contact the state start
    values of its reference (the preloaded equilibrium, from the FMU's parameter values)."""
    ref = REFERENCES.get(model) or CONTACT_REFERENCES[model]
    exp = next(e for e in ref.experiments if e.name == name)
    csv = read_csv(ref.csv_path(exp))
    columns = [csv["time"], *(csv[n] for n in ref.inputs)]
    dtype = [("time", float)] + [(n, float) for n in ref.inputs]
    start = {}
    if model in CONTACT_REFERENCES:
        start = ref.start({v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"})
    return np.array(list(zip(*columns, strict=True)), dtype=dtype), exp.duration_s, start


class Unpacked:
    """An FMU unpacked into a temporary folder, removed when the block ends."""

    def __init__(self, path):
        self.md = read_model_description(str(path))
        self.folder = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="tendonvib-defaults-"))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        shutil.rmtree(self.folder, ignore_errors=True)


def cosimulation(loops, path, signal, duration, h, outputs, start):
    """The Co-Simulation FMU stepped at h, each input held at its value at the step's start, the
    outputs read after each step with the next input set."""
    with Unpacked(path) as fmu_dir:
        md = fmu_dir.md
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmu_dir.folder, modelIdentifier=md.coSimulation.modelIdentifier)
        names = list(signal.dtype.names[1:])
        n = int(round(duration / h))
        t = np.arange(n + 1) * h
        inputs = np.array([np.interp(t, signal["time"], signal[name]) for name in names])
        in_vr, out_vr = [vr[name] for name in names], [vr[name] for name in outputs]
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in start.items():
            fmu.setReal([vr[name]], [value])
        fmu.setReal(in_vr, list(inputs[:, 0]))
        fmu.exitInitializationMode()
        y = steps(loops, fmu, t, h, np.ascontiguousarray(inputs.T), in_vr, out_vr)
        fmu.terminate()
        fmu.freeInstance()
    return t, y


def steps(loops, fmu, t, h, u, in_vr, out_vr):
    """The loop of ``cosimulation`` (inputs u[k] over step k, outputs read with u[k + 1] set):
    fmi2SetReal, fmi2DoStep(t[k], h), fmi2SetReal, fmi2GetReal a step, in ``LOOPS``."""
    vu, vy = (np.array(v, dtype=np.uint32) for v in (in_vr, out_vr))
    y = np.zeros((len(t), len(out_vr)))
    n = len(t) - 1
    args = [fmu.dll._handle, fmu.component, n, _address(t), h, _address(vu), len(vu), _address(u)]
    done = loops.cosimulate(*args, _address(vy), len(vy), _address(y))
    assert done == n, f"the Co-Simulation's step at {t[max(done, 0)]} s failed (a call did not return fmi2OK)"
    return y.T


def relative_errors(result, t_cs, y_cs, outputs):
    """Largest |Model Exchange - Co-Simulation| / peak per output, at the Co-Simulation's times
    (an event gives fmpy's result two rows at one time: the last is taken)."""
    last = np.append(np.diff(result["time"]) > 0, True)
    me = result[last]
    index = np.searchsorted(me["time"], t_cs - 1e-12)
    np.testing.assert_allclose(me["time"][index], t_cs, rtol=0, atol=1e-9)
    return {
        name: float(np.max(np.abs(me[name][index] - y_cs[k])) / max(np.max(np.abs(y_cs[k])), 1e-300))
        for k, name in enumerate(outputs)
    }


@pytest.mark.spread
@pytest.mark.parametrize(("model", "name"), CASES)
def test_cvode_at_the_default_tolerance_matches_cosimulation(fmus, loops, model, name):
    md = read_model_description(str(fmus[model]))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    signal, duration, start = experiment(md, model, name)
    result = simulate_fmu(
        str(fmus[model]), fmi_type="ModelExchange", stop_time=duration, input=signal, output=outputs, start_values=start
    )
    t, y = cosimulation(loops, fmus[model], signal, duration, 1e-3, outputs, start)
    errors = relative_errors(result, t, y, outputs)
    assert max(errors.values()) < TOLERANCE, errors


def stiff(md) -> bool:
    """Whether the model description states that explicit Euler is unstable at any practical step."""
    return "Explicit Euler (fixed-step Model Exchange) is stable only" in md.description


def stated_limit(md) -> float:
    """The largest stable Euler step the model description states, s."""
    return float(re.search(r"stable only for steps below ([0-9.]+) us", md.description).group(1)) * 1e-6


@pytest.mark.slow
@pytest.mark.spread
@pytest.mark.parametrize(("model", "name"), CASES)
def test_euler_at_the_default_step_matches_cosimulation(fmus, loops, model, name):
    md = read_model_description(str(fmus[model]))
    if stiff(md):  # the stated limit instead (test_euler_limit_is_stated checks it): the step is beyond it
        assert float(md.defaultExperiment.stepSize) > stated_limit(md)
        return
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    signal, duration, start = experiment(md, model, name)
    h = float(md.defaultExperiment.stepSize)
    steps = int(round(duration / h))
    fmpy_steps = min(FMPY_STEPS, steps)
    result = simulate_fmu(
        str(fmus[model]),
        fmi_type="ModelExchange",
        solver="Euler",
        step_size=h,
        output_interval=h,
        stop_time=fmpy_steps * h,
        input=signal,
        output=outputs,
        start_values=start,
    )
    y_euler = euler(loops, fmus[model], signal, steps, h, outputs, start)
    replayed = relative_errors(result, np.arange(fmpy_steps + 1) * h, y_euler[:, : fmpy_steps + 1], outputs)
    assert max(replayed.values()) < REPLAY, replayed
    t, y = cosimulation(loops, fmus[model], signal, duration, h, outputs, start)
    errors = {
        name: float(np.max(np.abs(y_euler[k] - y[k])) / max(np.max(np.abs(y[k])), 1e-300))
        for k, name in enumerate(outputs)
    }
    assert max(errors.values()) < TOLERANCE, errors


def euler(loops, path, signal, steps, h, outputs, start):
    """Outputs (one row per output, at t_k = k h, k = 0..steps) of fmpy's explicit Euler replayed
    through the Model Exchange FMU's C API: x += (t_k+1 - t_k) dx, then fmi2SetTime(t_k+1) and the
    inputs at t_k+1 (linear interpolation of the signal), fmi2CompletedIntegratorStep and, when it
    asks, one event iteration, then the outputs read."""
    with Unpacked(path) as fmu_dir:
        md = fmu_dir.md
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Model(guid=md.guid, unzipDirectory=fmu_dir.folder, modelIdentifier=md.modelExchange.modelIdentifier)
        names = list(signal.dtype.names[1:])
        t = np.arange(steps + 1) * h
        inputs = np.ascontiguousarray([np.interp(t, signal["time"], signal[name]) for name in names]).T
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=steps * h)
        fmu.enterInitializationMode()
        for name, value in start.items():
            fmu.setReal([vr[name]], [value])
        fmu.setReal([vr[name] for name in names], list(inputs[0]))
        fmu.exitInitializationMode()
        event(fmu)
        fmu.enterContinuousTimeMode()
        y = replay(loops, fmu, md.numberOfContinuousStates, t, inputs, [vr[n] for n in names], [vr[n] for n in outputs])
        fmu.terminate()
        fmu.freeInstance()
    return y


def event(fmu):
    """The event iteration (fmi2NewDiscreteStates until no new discrete states are needed)."""
    while fmu.newDiscreteStates()[0]:
        pass


def replay(loops, fmu, nx, t, inputs, in_vr, out_vr):
    """The Euler loop of ``euler`` on an FMU in continuous-time mode, in ``LOOPS``."""
    vu, vy = (np.array(v, dtype=np.uint32) for v in (in_vr, out_vr))
    x, dx, u = np.zeros(nx), np.zeros(nx), np.ascontiguousarray(inputs)
    y = np.zeros((len(t), len(out_vr)))
    n = len(t) - 1
    args = [fmu.dll._handle, fmu.component, n, _address(t), nx, _address(x), _address(dx)]
    done = loops.euler(*args, _address(vu), len(vu), _address(u), _address(vy), len(vy), _address(y))
    assert done == n, f"the Euler step to {t[max(done, 0) + 1]} s failed (a call did not return fmi2OK)"
    return y.T


def jacobian(path):
    """d der(x) / dx of an FMU at its start (rest), from fmi2GetDirectionalDerivative."""
    with Unpacked(path) as fmu_dir:
        md = fmu_dir.md
        fmu = FMU2Model(guid=md.guid, unzipDirectory=fmu_dir.folder, modelIdentifier=md.modelExchange.modelIdentifier)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        states = [d.variable.derivative.valueReference for d in md.derivatives]
        derivatives = [d.variable.valueReference for d in md.derivatives]
        A = np.column_stack([fmu.getDirectionalDerivative(derivatives, [x], [1.0]) for x in states])
        fmu.terminate()
        fmu.freeInstance()
    return A


def euler_growth(path, h, steps, start):
    """max |x| / nominal over the states in the last tenth of an explicit Euler run at step h from
    the states ``start``, divided by that in the first tenth (fmpy's Euler, inputs 0)."""
    md = read_model_description(str(path))
    states = [d.variable.derivative for d in md.derivatives]
    result = simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        solver="Euler",
        step_size=h,
        output_interval=h,
        stop_time=steps * h,
        output=[x.name for x in states],
        start_values=start,
    )
    x = np.array([result[s.name] / float(s.nominal) for s in states])
    tenth = max(x.shape[1] // 10, 1)
    return float(np.max(np.abs(x[:, -tenth:])) / np.max(np.abs(x[:, :tenth])))


@pytest.mark.parametrize("model", MODELS)
def test_euler_limit_is_stated(fmus, model):
    """The largest stable Euler step, -2 Re(lambda) / |lambda|^2 minimised over the eigenvalues of
    the FMU's Jacobian at rest, is stated in the description and the documentation of exactly the
    models where it is below 10 us (the rod joint's models), to its three digits; there Euler at
    0.8 times it decays and at 1.2 times it grows, started on the limiting mode (its eigenvector),
    over 30 / (2 zeta)^2 steps: a factor e^-2.4 and e^3.6 on that mode."""
    path = fmus[model]
    md = read_model_description(str(path))
    values, vectors = np.linalg.eig(jacobian(path))
    k = min(
        (i for i in range(len(values)) if values[i].real < 0), key=lambda i: -2 * values[i].real / abs(values[i]) ** 2
    )
    lam, mode = values[k], np.real(vectors[:, k])
    limit = -2 * lam.real / abs(lam) ** 2
    with zipfile.ZipFile(path) as archive:
        doc = html.unescape(archive.read("documentation/index.html").decode())
    assert stiff(md) == (limit < EULER_PRACTICAL_STEP), (model, limit)
    if not stiff(md):
        return
    assert stated_limit(md) == pytest.approx(limit, rel=5e-3)  # the description's 3 digits round by up to 5e-3
    assert md.description.split("Explicit Euler")[1] in doc
    zeta = -lam.real / abs(lam)
    steps = int(30 / (2 * zeta) ** 2)
    nominals = np.array([float(d.variable.derivative.nominal) for d in md.derivatives])
    x0 = 1e-3 * mode / np.max(np.abs(mode) / nominals)  # 1e-3 of the nominals at most
    start = {d.variable.derivative.name: float(v) for d, v in zip(md.derivatives, x0, strict=True)}
    assert euler_growth(path, 0.8 * limit, steps, start) < 1.0
    assert euler_growth(path, 1.2 * limit, steps, start) > 10.0


@pytest.mark.parametrize("model", MODELS)
def test_state_nominals_are_the_scales_of_the_states(fmus, loops, model):
    """Every state declares a nominal, within a factor 10 of its largest magnitude over the step
    and chirp experiments (Co-Simulation, 0.1-ms steps), and fmi2GetNominalsOfContinuousStates
    returns them."""
    path = fmus[model]
    md = read_model_description(str(path))
    states = [d.variable.derivative for d in md.derivatives]
    nominals = np.array([float(x.nominal) for x in states])
    peaks = np.zeros(len(states))
    for name in ("step", "chirp"):
        signal, duration, start = experiment(md, model, name)
        _, x = cosimulation(loops, path, signal, duration, 1e-4, [s.name for s in states], start)
        offsets = np.array([start.get(s.name, 0.0) for s in states])
        peaks = np.maximum(peaks, np.max(np.abs(x - offsets[:, None]), axis=1))
    ratio = nominals / peaks
    assert np.all((ratio >= 0.1) & (ratio <= 10.0)), dict(zip([s.name for s in states], ratio, strict=True))
    with Unpacked(path) as fmu_dir:
        fmu = FMU2Model(guid=md.guid, unzipDirectory=fmu_dir.folder, modelIdentifier=md.modelExchange.modelIdentifier)
        fmu.instantiate()
        returned = (ctypes.c_double * len(states))()
        fmu.fmi2GetNominalsOfContinuousStates(fmu.component, returned, len(states))
        fmu.freeInstance()
    assert list(returned) == list(nominals)
