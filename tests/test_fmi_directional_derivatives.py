"""fmi2GetDirectionalDerivative: exact Jacobians, in Model Exchange and Co-Simulation, through fmpy.

* The directional derivatives match central finite differences of the same FMU (its own
  fmi2GetDerivatives and fmi2GetReal) to 1e-6 relative, along random directions at a random
  operating point; for the slide also with Coulomb friction on, where the model is nonlinear.
* The linearisation built from them (tendonvib.analysis.linearize) matches the analytic
  state-space models of tests/analytic.py, written from the physics.
* The <ModelStructure> dependencies are the true ones: a derivative is nonzero exactly for the
  knowns listed.
"""

import ctypes

import numpy as np
import pytest
from analytic import ANALYTIC_MODELS
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from sine_response import start_values

from tendonvib.analysis.linearize import linearize_fmu
from tendonvib.fmus import MODELS

# Typical magnitude of a variable by its unit, for operating points and perturbation directions.
SCALE = {"m": 1e-3, "m/s": 1e-2, "m/s2": 1.0, "A": 0.1, "V": 1.0, "N": 1.0}

#: Directional derivatives vs central differences. The models are affine in x and u (up to the
#: slide's tanh friction and the skin's smoothed contact), so central differences have no
#: truncation error there and agree to rounding: measured 1.3e-11 of the terms at most, friction
#: on or off (at these points its truncation error, third order in the step 1e-4 of a scale, is
#: below that). The bound is 100 times that; the requirement, 1e-6, is far looser.
RTOL_FD = 2e-9


class MEInstance:
    """An FMU instantiated for Model Exchange in continuous-time mode, with its variables by name."""

    def __init__(self, path, tmp_path, parameters=None, name="dd"):
        self.md = read_model_description(str(path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Model(
            guid=self.md.guid,
            unzipDirectory=extract(str(path), unzipdir=tmp_path / name),
            modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in (parameters or {}).items():
            self.fmu.setReal([self.vars[key].valueReference], [value])
        self.fmu.exitInitializationMode()
        self.fmu.enterContinuousTimeMode()
        self.states = [d.variable.derivative for d in self.md.derivatives]
        self.derivatives = [d.variable for d in self.md.derivatives]
        self.inputs = [v for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.nx = len(self.states)

    def set(self, x, u):
        if self.nx:
            self.fmu.setContinuousStates((ctypes.c_double * self.nx)(*x), self.nx)
        if self.inputs:
            self.fmu.setReal([v.valueReference for v in self.inputs], list(u))

    def evaluate(self, x, u):
        """[der(x); y] at (x, u)."""
        self.set(x, u)
        dx = (ctypes.c_double * max(self.nx, 1))()
        if self.nx:
            self.fmu.getDerivatives(dx, self.nx)
        return np.array(list(dx[: self.nx]) + self.fmu.getReal([v.valueReference for v in self.outputs]))

    def unknowns(self):
        return [v.valueReference for v in self.derivatives + self.outputs]

    def knowns(self):
        return [v.valueReference for v in self.states + self.inputs]

    def scales(self):
        return np.array([SCALE.get(v.unit, 1.0) for v in self.states + self.inputs])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def random_point(inst, rng):
    z = inst.scales() * rng.uniform(-1, 1, inst.nx + len(inst.inputs))
    return z[: inst.nx], z[inst.nx :]


@pytest.mark.parametrize(
    ("model", "parameters"),
    [(m, None) for m in MODELS]
    + [("Vibrator.EncoderSlide", {"f_coulomb": 0.5}), ("Vibrator.VibratorWithEncoder", {"slide.f_coulomb": 0.5})],
)
def test_model_exchange_directional_derivatives_match_central_differences(fmus, tmp_path, model, parameters):
    inst = MEInstance(fmus[model], tmp_path, parameters)
    try:
        rng = np.random.default_rng(1)
        x0, u0 = random_point(inst, rng)
        for _ in range(3):
            v = inst.scales() * rng.uniform(-1, 1, len(inst.scales()))
            inst.set(x0, u0)
            dd = np.array(inst.fmu.getDirectionalDerivative(inst.unknowns(), inst.knowns(), list(v)))
            # the sum of the absolute contributions bounds cancellation: the natural scale of each row
            terms = np.zeros_like(dd)
            for j, vr in enumerate(inst.knowns()):
                inst.set(x0, u0)
                terms += np.abs(np.array(inst.fmu.getDirectionalDerivative(inst.unknowns(), [vr], [v[j]])))
            eps = 1e-4
            fd = (
                inst.evaluate(x0 + eps * v[: inst.nx], u0 + eps * v[inst.nx :])
                - inst.evaluate(x0 - eps * v[: inst.nx], u0 - eps * v[inst.nx :])
            ) / (2 * eps)
            names = [v.name for v in inst.derivatives + inst.outputs]
            for i, name in enumerate(names):
                assert abs(dd[i] - fd[i]) <= RTOL_FD * max(terms[i], 1e-300), (name, dd[i], fd[i])
    finally:
        inst.close()


@pytest.mark.parametrize("model", MODELS)
def test_cosimulation_directional_derivatives_after_steps(fmus, tmp_path, model):
    """In Co-Simulation, after a few steps: d(outputs)/d(inputs, states) at the current point
    equals central differences of fmi2GetReal over fmi2SetReal of the inputs."""
    path = fmus[model]
    md = read_model_description(str(path))
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path), unzipdir=tmp_path / "cs"),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="dd-cs",
    )
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        u_vr = [v.valueReference for v in inputs]
        y_vr = [v.valueReference for v in outputs]
        u0 = np.array([SCALE.get(v.unit, 1.0) for v in inputs])
        h = 5e-5
        for k in range(20):
            fmu.setReal(u_vr, list(u0))
            fmu.doStep(k * h, h)
        for j, vr in enumerate(u_vr):
            dd = np.array(fmu.getDirectionalDerivative(y_vr, [vr], [1.0]))
            eps = 1e-4 * u0[j]
            up, down = u0.copy(), u0.copy()
            up[j] += eps
            down[j] -= eps
            fmu.setReal(u_vr, list(up))
            yp = np.array(fmu.getReal(y_vr))
            fmu.setReal(u_vr, list(down))
            ym = np.array(fmu.getReal(y_vr))
            fmu.setReal(u_vr, list(u0))
            fd = (yp - ym) / (2 * eps)
            # outputs are affine in the inputs: the difference quotient is exact up to the
            # rounding of y, a few ulps of |y| over eps
            rounding = 1e-14 * (np.abs(yp) + np.abs(ym)) / eps
            assert np.all(np.abs(dd - fd) <= RTOL_FD * np.abs(dd) + rounding), (model, inputs[j].name, dd, fd)
        fmu.terminate()
    finally:
        fmu.freeInstance()


#: Linearisation vs the analytic models between 3 Hz and 3 kHz. The FMU's matrices are exact
#: Jacobians, so what remains is rounding: 1e-12 relative (measured 0 for the speaker and the
#: slide, 7e-16 for the integrator; the margin is for a compiler that fuses the FMU's
#: multiply-adds). With the stiff rod the accelerations are small differences of large spring
#: forces: 2e-8 (measured 3.2e-10 at 3 Hz; 1e-8 at 0.3 Hz). The conditioning board's reduced
#: ODE carries 3.8e-8 of rounding from the symbolic solve of its AD620 circuits (1e12-ohm gain
#: resistor of the differential stage): 1e-7 there, the same constant at every frequency.
FREQS_HZ = [3.0, 10.0, 37.0, 100.0, 300.0, 1000.0, 3000.0]
RTOL_ANALYTIC = {"Vibrator.AccelerometerConditioning": 1e-7, "Vibrator.VibratorWithEncoder": 2e-8}


@pytest.mark.parametrize("model", [m for m in MODELS if m in ANALYTIC_MODELS])
def test_linearisation_matches_the_analytic_model(fmus, model):
    analytic = ANALYTIC_MODELS[model](start_values(fmus[model]))
    lin = linearize_fmu(fmus[model], list(analytic.input_labels), list(analytic.output_labels))
    for f in FREQS_HZ:
        expected = np.atleast_2d(analytic(2j * np.pi * f))
        got = np.atleast_2d(lin(2j * np.pi * f))
        np.testing.assert_allclose(got, expected, rtol=RTOL_ANALYTIC.get(model, 1e-12), atol=0, err_msg=f"{f} Hz")


@pytest.mark.parametrize("model", MODELS)
def test_model_structure_lists_the_true_dependencies(fmus, tmp_path, model):
    """At a random point (Coulomb friction on where there is one), each <Outputs> and
    <Derivatives> entry depends on exactly the knowns it lists: every listed derivative is
    nonzero, every other one is zero."""
    friction = {"Vibrator.EncoderSlide": {"f_coulomb": 0.5}, "Vibrator.VibratorWithEncoder": {"slide.f_coulomb": 0.5}}
    inst = MEInstance(fmus[model], tmp_path, friction.get(model))
    try:
        x0, u0 = random_point(inst, np.random.default_rng(2))
        index = {v.name: i + 1 for i, v in enumerate(inst.md.modelVariables)}
        for unknowns in (inst.md.outputs, inst.md.derivatives):
            for unknown in unknowns:
                listed = {index[v.name] for v in unknown.dependencies}
                for known in inst.states + inst.inputs:
                    inst.set(x0, u0)
                    value = inst.fmu.getDirectionalDerivative(
                        [unknown.variable.valueReference], [known.valueReference], [1.0]
                    )[0]
                    assert (value != 0.0) == (index[known.name] in listed), (unknown.variable.name, known.name)
    finally:
        inst.close()
