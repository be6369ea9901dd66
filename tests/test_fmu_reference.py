"""Reference results: every exported model has a readme and step and chirp CSVs that match its
analytic model, and its FMU reproduces them in fmpy (Co-Simulation and Model Exchange) and in
libcosim.

The CSVs (tendonvib/models/reference/<Model>/) are computed by tendonvib.fmus.reference from
the analytic models of tendonvib.fmus.analytic. Here they are checked against tests/analytic.py
(the mechanics written there independently from Newton's law; the circuits tendonvib's one copy,
whose independent check is the FMUs' linearisation in tests/test_rig.py), with the parameter
start values of the current FMU, by an independent simulation. A stale CSV (after a change of
the Modelica sources) fails; ``python -m tendonvib.fmus.reference`` regenerates them.

Tolerances, relative to the peak of each output over the experiment:

* CSV vs analytic model: 5e-10, and 1e-8 for the stiff rod's cone acceleration, a small
  difference of large spring forces. Both responses are exact up to rounding (the inputs'
  cubic Hermite interpolants on 10-us steps are within 4e-12 of the chirp); the CSV keeps 12
  digits: measured 5e-12 at most, and 9e-11 for that acceleration.
* Co-Simulation (fmpy's simulate_fmu, and libcosim): steps of h = 100 us, each input held at
  its value at the step's midpoint. First, the FMU must give the analytic model's exact
  response to that held input (zero-order-hold discretisation; the outputs' feedthrough
  at the input set when they are read): 1e-9 for the linear FMUs (they step by the same
  exact discretisation: rounding, measured 1e-11 for the speaker) and 2e-11 for the analog
  integrator (measured 1.7e-13), 1e-7 for the conditioning board (its reduced ODE carries 4e-8 from
  the symbolic solve of its 1e12-ohm AD620 stage), 2e-3 for the RK4 models (|lambda| h <= 0.2
  per substep on the 1 kHz slide mode, 3e-6 per substep over its 300-substep decay, measured
  4e-4). Then the FMU's distance to the CSV may exceed that only by the hold's own effect on
  the analytic model, computed here (zero for the step; up to 2x the peak for the joint force,
  whose feedthrough sees the held cone position).
* Model Exchange, step: simulate_fmu with CVode at rtol 1e-10: 1e-4. CVode's absolute
  tolerance is rtol times the states' nominals (the states' scales, declared by the models):
  the bound is that of the earlier unit nominals, 1e-10 m being 3e-4 of the base's 0.35-um
  displacement, so it holds the more (measured 1.5e-7 at most, the slide's velocity).
* Model Exchange, chirp: fmpy's FMU2Model integrated by scipy's LSODA (rtol 1e-8, Jacobian
  from fmi2GetDirectionalDerivative), the inputs set at every evaluation: 1e-5 (measured
  5e-7), and 1e-3 for the stiff rod's force and the cone acceleration it drives (the state
  error times k_joint / m: measured 3e-6 and 4e-5; the base's acceleration, 4e-7, needs no
  such allowance). simulate_fmu
  is not used for the chirp: it sets the inputs only at its output points, while CVode has
  already integrated past them, so a varying input is not integrated consistently (measured:
  errors of 1e-2 at rtol 1e-7, and CVode failing at rtol <= 1e-8).
"""

import ctypes
import tempfile

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from analytic import ANALYTIC_MODELS
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model
from sine_response import start_values

from tendonvib.fmus import MODELS
from tendonvib.fmus.description import model_identifier
from tendonvib.fmus.reference import CONTACT_REFERENCES, EXCLUDED, REFERENCES, read_csv

REGENERATE = "stale reference CSV: regenerate with `python -m tendonvib.fmus.reference`"
RK4 = {"Vibrator.EncoderSlide", "Vibrator.VibratorWithEncoder"}
CASES = [(m, e.name) for m in MODELS if m in REFERENCES for e in REFERENCES[m].experiments]


def test_every_model_has_a_reference_or_a_stated_reason():
    for model in MODELS:
        if model in EXCLUDED:
            assert EXCLUDED[model].strip(), model
            continue
        assert model in REFERENCES or model in CONTACT_REFERENCES, (
            f"{model}: add it to tendonvib.fmus.reference.REFERENCES, CONTACT_REFERENCES or EXCLUDED"
        )
        reference = REFERENCES.get(model) or CONTACT_REFERENCES[model]
        for name in ("readme.md", *(f"{e.name}.csv" for e in reference.experiments)):
            folder = reference.folder
            assert (folder / name).is_file(), f"{folder / name} is missing: {REGENERATE}"


def experiment(model, name):
    return next(e for e in REFERENCES[model].experiments if e.name == name)


def hermite_response(sys, t_rows, dt, u, du):
    """Outputs of a continuous state space at ``t_rows``, from rest, for inputs ``u(t)`` with
    derivatives ``du(t)`` (arrays (n_inputs, len(t))), interpolated by cubic Hermite polynomials
    on a grid of ``dt``: the polynomial input is part of an augmented linear system whose exact
    transition over one step is a matrix exponential (Van Loan). The steps of each row
    interval are summed with powers of the transition matrix instead of a Python loop."""
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
    n, nu = A.shape[0], B.shape[1]
    rows = len(t_rows)
    m = int(round((t_rows[1] - t_rows[0]) / dt))
    t = np.arange((rows - 1) * m + 1) * dt
    U, dU = u(t), du(t)
    y = D @ U[:, ::m]
    if n == 0:
        return y
    # augmented state [x; c0; c1; c2; c3]: u(t_k + s dt) = c0 + c1 s + c2 s^2 + c3 s^3 on each step
    M = np.zeros((n + 4 * nu, n + 4 * nu))
    M[:n, :n], M[:n, n : n + nu] = A * dt, B * dt
    for p in range(1, 4):  # d/ds (s^p) = p s^(p-1): c_(p-1) receives p c_p
        M[n + (p - 1) * nu : n + p * nu, n + p * nu : n + (p + 1) * nu] = p * np.eye(nu)
    E = scipy.linalg.expm(M)
    Ad, Wc = E[:n, :n], [E[:n, n + p * nu : n + (p + 1) * nu] for p in range(4)]
    u0, u1, d0, d1 = U[:, :-1], U[:, 1:], dU[:, :-1] * dt, dU[:, 1:] * dt
    coefficients = [u0, d0, 3 * (u1 - u0) - 2 * d0 - d1, 2 * (u0 - u1) + d0 + d1]  # Hermite basis in s
    g = sum(w @ c for w, c in zip(Wc, coefficients, strict=True)).T.reshape(rows - 1, m, n)
    powers = np.empty((m, n, n))
    powers[0] = np.eye(n)
    for i in range(1, m):
        powers[i] = Ad @ powers[i - 1]
    Am = Ad @ powers[-1]
    forced = np.einsum("ikl,jil->jk", powers[::-1], g)  # each row interval: sum of Ad^(m-1-i) g_i
    x = np.zeros((rows, n))
    for j in range(rows - 1):
        x[j + 1] = Am @ x[j] + forced[j]
    return y + C @ x.T


def analytic_response(model, csv_times, parameters, name):
    """The experiment's outputs from tests/analytic.py (per channel for a matrix of transfer functions)."""
    ref, exp_ = REFERENCES[model], experiment(model, name)
    sys = ANALYTIC_MODELS[model](parameters)
    dt = 1e-5
    if isinstance(sys, control.StateSpace):
        y = hermite_response(
            sys,
            csv_times,
            dt,
            lambda t: np.vstack(list(exp_.inputs(t, ref.inputs).values())),
            lambda t: np.vstack(list(exp_.rates(t, ref.inputs).values())),
        )
        return dict(zip(ref.outputs, y, strict=True))
    out = {}
    for i, output in enumerate(ref.outputs):
        total = np.zeros(len(csv_times))
        for j, inp in enumerate(ref.inputs):
            if not np.any(exp_.inputs(csv_times, [inp])[inp]):
                continue
            total += hermite_response(
                control.ss(sys[i, j]),
                csv_times,
                dt,
                lambda t, inp=inp: exp_.inputs(t, [inp])[inp][None, :],
                lambda t, inp=inp: exp_.rates(t, [inp])[inp][None, :],
            )[0]
        out[output] = total
    return out


def peak(x):
    return max(float(np.max(np.abs(x))), 1e-300)


#: |CSV - analytic model| / peak (see the module docstring)
CSV_TOL = 5e-10
CSV_TOL_STIFF = {("Vibrator.VibratorWithEncoder", "a_cone"): 1e-8}


@pytest.mark.parametrize(("model", "name"), CASES)
def test_reference_csv_matches_the_analytic_model(fmus, model, name):
    ref, exp_ = REFERENCES[model], experiment(model, name)
    csv = read_csv(ref.csv_path(exp_))
    assert list(csv) == ["time", *ref.inputs, *ref.outputs], REGENERATE
    t = exp_.times()
    np.testing.assert_allclose(csv["time"], t, rtol=0, atol=1e-12, err_msg=REGENERATE)
    for inp, values in exp_.inputs(t, ref.inputs).items():
        np.testing.assert_allclose(csv[inp], values, rtol=1e-11, atol=1e-11 * peak(values), err_msg=REGENERATE)
    expected = analytic_response(model, t, start_values(fmus[model]), name)
    for output in ref.outputs:
        tol = CSV_TOL_STIFF.get((model, output), CSV_TOL)
        np.testing.assert_allclose(
            csv[output], expected[output], rtol=0, atol=tol * peak(expected[output]), err_msg=f"{output}: {REGENERATE}"
        )


# ------------------------------------------------------------------------------------------
# The FMUs in the importers
# ------------------------------------------------------------------------------------------
def held_response(model, parameters, h, n_steps, held, read):
    """Outputs of the analytic model at t_k = k h (k = 0..n_steps) for inputs held at ``held[:, k]``
    over [t_k, t_k + h] (the exact zero-order-hold discretisation), with the outputs' direct
    feedthrough evaluated at the input the importer holds when it reads them, ``read[:, k]``."""
    ref = REFERENCES[model]
    sys = ANALYTIC_MODELS[model](parameters)
    if isinstance(sys, control.StateSpace):
        parts = [(slice(None), slice(None), sys)]
    else:
        parts = [(i, j, control.ss(sys[i, j])) for i in range(len(ref.outputs)) for j in range(len(ref.inputs))]
    y = np.zeros((len(ref.outputs), n_steps + 1))
    for i, j, part in parts:
        A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (part.A, part.B, part.C, part.D))
        V, R = np.atleast_2d(held[j]), np.atleast_2d(read[j])
        n, nu = A.shape[0], B.shape[1]
        x = np.zeros((n, n_steps + 1))
        if n:
            E = scipy.linalg.expm(np.block([[A, B], [np.zeros((nu, n + nu))]]) * h)
            Ad, Bd = E[:n, :n], E[:n, n:]
            forcing = Bd @ V[:, :n_steps]
            for k in range(n_steps):
                x[:, k + 1] = Ad @ x[:, k] + forcing[:, k]
        y[i] += np.squeeze(C @ x + D @ R)
    return dict(zip(ref.outputs, y, strict=True))


def signal_of(exp_, names, t, shift=0.0):
    """fmpy's input array: the inputs at ``t + shift``, given at the times ``t``."""
    values = exp_.inputs(t + shift, names)
    return np.array(
        list(zip(t, *(values[name] for name in names), strict=True)),
        dtype=[("time", float)] + [(name, float) for name in names],
    )


def run_fmpy_cs(path, model, exp_, h):
    """simulate_fmu in Co-Simulation, the inputs given at its communication points (fmpy holds
    each over the following step): their values at the step's midpoint."""
    ref = REFERENCES[model]
    n = int(round(exp_.duration_s / h))
    t = np.arange(n + 1) * h
    signal = signal_of(exp_, ref.inputs, t, h / 2)
    result = simulate_fmu(
        str(path),
        fmi_type="CoSimulation",
        stop_time=exp_.duration_s,
        input=signal,
        output=ref.outputs,
        output_interval=h,
    )
    assert len(result) == n + 1
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-9)
    V = np.vstack([signal[name] for name in ref.inputs])
    R = np.hstack([V[:, :1], V[:, :-1]])  # outputs are read after a step, its input still set
    return {name: result[name] for name in ref.outputs}, V, R


def run_libcosim(path, model, exp_, h):
    """libcosim's fixed-step master, the inputs set by an override manipulator before each step."""
    from libcosimpy.CosimEnums import CosimErrorCode
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ref = REFERENCES[model]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = int(round(exp_.duration_s / h))
    t = np.arange(n + 1) * h
    held = exp_.inputs(t + h / 2, ref.inputs)
    V = np.vstack([held[name] for name in ref.inputs])
    execution = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=model_identifier(model)))
    override = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(override)
    execution.add_observer(observer)
    in_vr, out_vr = [vr[name] for name in ref.inputs], [vr[name] for name in ref.outputs]
    y = np.full((len(ref.outputs), n + 1), np.nan)
    for k in range(n):
        override.slave_real_values(slave, in_vr, list(V[:, k]))
        assert execution.step(1)
        y[:, k + 1] = observer.last_real_values(slave, out_vr)
    status = execution.status()
    assert CosimErrorCode(status.error_code) == CosimErrorCode.SUCCESS
    assert status.current_time == n * int(round(h * 1e9))
    R = np.hstack([V[:, :1], V[:, :-1]])
    return dict(zip(ref.outputs, y, strict=True)), V, R


def run_model_exchange(path, model, exp_, rtol):
    """fmpy's FMU2Model integrated by scipy's LSODA through fmi2SetTime, fmi2SetContinuousStates,
    fmi2SetReal and fmi2GetDerivatives, with the exact Jacobian from
    fmi2GetDirectionalDerivative, the inputs set to their exact value at every evaluation."""
    ref = REFERENCES[model]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    x_vr = [d.variable.derivative.valueReference for d in md.derivatives]
    dx_vr = [d.variable.valueReference for d in md.derivatives]
    u_vr, y_vr = [vr[n] for n in ref.inputs], [vr[n] for n in ref.outputs]
    nx = len(x_vr)
    with tempfile.TemporaryDirectory(prefix="tendonvib-test-") as tmp:
        fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=extract(str(path), unzipdir=tmp),
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="lsoda",
        )
        fmu.instantiate()
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.enterContinuousTimeMode()
            comp = fmu.component
            x_buf, dx_buf = (ctypes.c_double * nx)(), (ctypes.c_double * nx)()
            u_ref, u_buf = (ctypes.c_uint * len(u_vr))(*u_vr), (ctypes.c_double * len(u_vr))()

            def put(t, x):  # the raw fmi2 calls (fmpy's wrappers raise on an error status)
                fmu.fmi2SetTime(comp, t)
                x_buf[:] = x.tolist()
                fmu.fmi2SetContinuousStates(comp, x_buf, nx)
                u_buf[:] = [float(v) for v in exp_.inputs(t, ref.inputs).values()]
                fmu.fmi2SetReal(comp, u_ref, len(u_vr), u_buf)

            def rhs(t, x):
                put(t, x)
                fmu.fmi2GetDerivatives(comp, dx_buf, nx)
                return np.frombuffer(dx_buf, dtype=float).copy()

            def jacobian(t, x):
                put(t, x)
                return np.column_stack([fmu.getDirectionalDerivative(dx_vr, [v], [1.0]) for v in x_vr])

            times = exp_.times()
            sol = scipy.integrate.solve_ivp(
                rhs,
                (0.0, exp_.duration_s),
                np.zeros(nx),
                method="LSODA",
                jac=jacobian,
                rtol=rtol,
                atol=rtol * 1e-6,
                t_eval=times,
            )
            assert sol.success, sol.message
            y = []
            for k, t in enumerate(sol.t):
                put(t, sol.y[:, k])
                y.append(fmu.getReal(y_vr))
            fmu.terminate()
        finally:
            fmu.freeInstance()
    return dict(zip(ref.outputs, np.array(y).T, strict=True))


H_CS = 1e-4  # communication step of the Co-Simulation runs
ME_RTOL = 1e-10  # CVode, for the step
LSODA_RTOL = 1e-8
#: |FMU - analytic response to the input it was given| / peak (see the module docstring)
TOL = {"linear": 1e-9, "rk4": 2e-3}
TOL_MODEL = {"Vibrator.AccelerometerConditioning": 1e-7, "Vibrator.AnalogDoubleIntegrator": 2e-11}
TOL_ME = {"fmpy-me-cvode": 1e-4, "fmpy-me-lsoda": 1e-5}
#: small differences of large spring forces (the state error times k_joint / m)
TOL_ME_STIFF = {
    ("Vibrator.EncoderSlide", "F_joint"): 1e-3,
    ("Vibrator.VibratorWithEncoder", "a_cone"): 1e-3,
}
IMPORTERS = [(m, n, i) for m, n in CASES for i in ("fmpy-cs", "libcosim")] + [
    (m, n, "fmpy-me-cvode" if n == "step" else "fmpy-me-lsoda") for m, n in CASES
]


@pytest.mark.parametrize(("model", "name", "importer"), IMPORTERS)
def test_fmu_reproduces_its_reference_in_importers(fmus, model, name, importer):
    ref, exp_ = REFERENCES[model], experiment(model, name)
    path = fmus[model]
    csv = read_csv(ref.csv_path(exp_))
    if importer in ("fmpy-me-lsoda", "fmpy-me-cvode"):
        if importer == "fmpy-me-lsoda":
            y = run_model_exchange(path, model, exp_, LSODA_RTOL)
        else:  # simulate_fmu: constant inputs only, see the module docstring
            result = simulate_fmu(
                str(path),
                fmi_type="ModelExchange",
                stop_time=exp_.duration_s,
                output=ref.outputs,
                input=signal_of(exp_, ref.inputs, np.array([0.0, exp_.duration_s])),
                output_interval=exp_.interval_s,
                relative_tolerance=ME_RTOL,
            )
            np.testing.assert_allclose(result["time"], csv["time"], rtol=0, atol=1e-9)
            y = {name: result[name] for name in ref.outputs}
        for output in ref.outputs:
            tol = TOL_ME_STIFF.get((model, output), TOL_ME[importer])
            np.testing.assert_allclose(
                y[output], csv[output], rtol=0, atol=tol * peak(csv[output]), err_msg=f"{output} vs reference"
            )
        return
    if importer == "libcosim":
        y, V, R = run_libcosim(path, model, exp_, H_CS)
    else:
        y, V, R = run_fmpy_cs(path, model, exp_, H_CS)
    rows = np.rint(csv["time"] / H_CS).astype(int)
    keep = rows > 0 if importer == "libcosim" else np.ones(len(rows), bool)  # libcosim does not report t = 0
    rows = rows[keep]
    analytic = held_response(model, start_values(path), H_CS, len(V[0]) - 1, V, R)
    tol = TOL_MODEL.get(model, TOL["rk4" if model in RK4 else "linear"])
    for output in ref.outputs:
        scale = peak(csv[output])
        got, held_exact, reference = y[output][rows], analytic[output][rows], csv[output][keep]
        # the FMU computes the analytic model's response to the input it was given ...
        np.testing.assert_allclose(got, held_exact, rtol=0, atol=tol * scale, err_msg=f"{output} vs analytic")
        # ... which differs from the reference by the importer's input hold only
        hold = np.max(np.abs(held_exact - reference))
        assert np.max(np.abs(got - reference)) <= hold + tol * scale, (output, hold / scale)


# ------------------------------------------------------------------------------------------
# The tissue contact: its own equations, integrated here by another method
# ------------------------------------------------------------------------------------------
CONTACT_CASES = [(m, e.name) for m in MODELS if m in CONTACT_REFERENCES for e in CONTACT_REFERENCES[m].experiments]
#: Of each output's peak. The CSV (DOP853 at rtol 1e-12) and this test's LSODA at rtol 1e-10
#: (atol 1e-15) are each within about 1e-9 of the exact solution; the CSV keeps 12 digits.
#: Measured: 3.3e-9 at most (VibratorOnTissue's chirp, a_base).
CONTACT_TOLERANCE = 1e-7


def _tissue_force(q, s, v, x_cone, v_cone):
    """Newton's law on the tissue mass under the tip (Vibrator.mo's TissueLoad, written from its
    components: SkinContact, the tendon's spring-damper, the preload): ``(acceleration, contact force,
    indentation)``; ``s``, ``v`` the tissue's deviation from its preloaded equilibrium."""
    x_eq = -q["F_pre"] / q["k_vibrator"]
    w = q["delta_smooth"]
    touch = q["F_pre"] / q["k_skin"] - w * w * q["k_skin"] / (4.0 * q["F_pre"])  # the preload's indentation
    delta = touch - s + (x_cone - x_eq)
    contact = q["k_skin"] * 0.5 * (delta + np.sqrt(delta**2 + w**2)) * (1.0 - q["c_skin"] * (v - v_cone))
    return (contact - q["k_tendon"] * s - q["d_tendon"] * v - q["F_pre"]) / q["m_tissue"], contact, delta


def _contact_inputs(exp_, t):
    """The experiment's signals at ``t`` (s): the step's amplitude, or the chirp and its derivative."""
    amplitude = next(iter(exp_.amplitudes.values()))
    if exp_.chirp is None:
        return amplitude + 0.0 * t, 0.0 * t
    phase = 2 * np.pi * (t + 99.0 * t**2 / 2.0)  # 1 -> 100 Hz over 1 s
    return amplitude * np.sin(phase), amplitude * 2 * np.pi * (1.0 + 99.0 * t) * np.cos(phase)


def _solve(rhs, y0, t):
    done = scipy.integrate.solve_ivp(rhs, (0.0, t[-1]), y0, method="LSODA", t_eval=t, rtol=1e-10, atol=1e-15,
                                     max_step=1e-3)  # fmt: skip
    assert done.success, done.message
    return done.y


def _tissue_load_here(p, exp_, t):
    x_eq = -p["F_pre"] / p["k_vibrator"]

    def rhs(time, y):
        x, v = _contact_inputs(exp_, time)
        return [y[1], _tissue_force(p, y[0], y[1], x_eq + x, v)[0]]

    y = _solve(rhs, [0.0, 0.0], t)
    x, v = _contact_inputs(exp_, t)
    _, contact, delta = _tissue_force(p, y[0], y[1], x_eq + x, v)
    touch = p["F_pre"] / p["k_skin"] - p["delta_smooth"] ** 2 * p["k_skin"] / (4.0 * p["F_pre"])
    return {"F_tissue": -contact, "F_contact": contact, "delta": delta, "x_skin": x_eq - touch + y[0]}


def _vibrator_on_tissue_here(p, exp_, t):
    sp = ANALYTIC_MODELS["Vibrator.Speaker"]({k[8:]: v for k, v in p.items() if k.startswith("speaker.")})
    A, B, C, D = (np.asarray(m) for m in (sp.A, sp.B, sp.C, sp.D))  # states i, x_c, x_b, v_c, v_b
    q = {k[5:]: v for k, v in p.items() if k.startswith("load.")}
    ks, km = p["speaker.k_susp"], p["speaker.k_mount"]
    q["k_vibrator"] = 1.0 / (1.0 / ks + 1.0 / km)

    def rhs(time, y):
        accel, contact, _ = _tissue_force(q, y[5], y[6], y[1], y[3])
        return [*(A @ y[:5] + B @ [_contact_inputs(exp_, time)[0], -contact]), y[6], accel]

    force = q["F_pre"]
    y = _solve(rhs, [0.0, -force / ks - force / km, -force / km, 0.0, 0.0, 0.0, 0.0], t)
    u = _contact_inputs(exp_, t)[0]
    _, contact, delta = _tissue_force(q, y[5], y[6], y[1], y[3])
    out = C @ y[:5] + D @ np.vstack([u, -contact])
    touch = force / q["k_skin"] - q["delta_smooth"] ** 2 * q["k_skin"] / (4.0 * force)
    x_skin = -force / q["k_vibrator"] - touch + y[5]
    outputs = {"x_cone": out[0], "a_cone": out[2], "a_base": out[3]}
    return outputs | {"F_tissue": -contact, "x_skin": x_skin, "delta": delta}


@pytest.mark.parametrize(("model", "name"), CONTACT_CASES)
def test_contact_reference_csv_matches_its_equations(fmus, model, name):
    """The tissue models' CSVs against the contact's equations written here from the model's
    components and integrated by scipy's LSODA (the CSVs: DOP853), with the parameter start
    values of the current FMU; the FMU archive carries the same CSV (documentation/)."""
    ref = CONTACT_REFERENCES[model]
    exp_ = next(e for e in ref.experiments if e.name == name)
    md = read_model_description(str(fmus[model]))
    p = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    csv = read_csv(ref.csv_path(exp_))
    t = csv["time"]
    np.testing.assert_allclose(t, exp_.times(), rtol=0, atol=1e-12)
    here = (_tissue_load_here if model == "Vibrator.TissueLoad" else _vibrator_on_tissue_here)(p, exp_, t)
    for output, values in here.items():
        error = np.max(np.abs(csv[output] - values)) / peak(values)
        assert error < CONTACT_TOLERANCE, (output, error, REGENERATE)
    import zipfile

    with zipfile.ZipFile(fmus[model]) as archive:
        assert archive.read(f"documentation/{name}.csv") == ref.csv_path(exp_).read_bytes()
