"""Vibrator.TissueLoad and Vibrator.VibratorOnTissue against closed forms and Newton's law.

The references are written from the load's physics and its parameters (models/README.md,
section "Tissue load"), not from the Modelica source:

* contact: F = k_skin r(delta) (1 + c_skin d(delta)/dt), r(delta) = (delta + sqrt(delta^2 + w^2)) / 2,
  w = delta_smooth; at the static preload F_pre it is a spring k_skin r'(delta_pre) and a damper
  c_skin F_pre, with r(delta_pre) = F_pre / k_skin;
* tissue mass m_tissue on the tendon spring-damper (k_tendon, d_tendon) to the fixed bone;
* static equilibrium: the tissue, the suspension and the base mount all carry F_pre.

FMUs are driven with fmpy's public API, unpacked under pytest's tmp_path.
"""

import itertools
import tomllib
from pathlib import Path

import control
import numpy as np
import pytest
from analytic import mechanical_ss, s
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import tendonvib
from tendonvib.analysis.linearize import linearize_fmu
from tendonvib.fmus import build_fmu

LOADS_FILE = Path(tendonvib.__file__).resolve().parent / "models" / "tissue_loads.toml"
NAMED = tomllib.loads(LOADS_FILE.read_text())
LOADS = NAMED["loads"]
LOAD_NAMES = ["soft", "nominal", "stiff"]
_UNPACKED = itertools.count()


@pytest.fixture(scope="module")
def load_fmu():
    return build_fmu("Vibrator.TissueLoad")


@pytest.fixture(scope="module")
def plant_fmu():
    return build_fmu("Vibrator.VibratorOnTissue")


class Instance:
    """One Co-Simulation instance of an FMU, unpacked into a pytest temporary folder."""

    def __init__(self, path, tmp_path, parameters=None, states=None):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.variables = {v.name: v for v in self.md.modelVariables}
        # a fresh folder per instance: never overwrite a shared library that is still loaded
        unzipped = extract(str(path), unzipdir=str(tmp_path / f"{Path(path).stem}-{next(_UNPACKED)}"))
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipped,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="test",
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(parameters or {})
        self.set(states or {})  # start values of states: only before initialization ends
        self.fmu.exitInitializationMode()
        self.state_names = [d.variable.derivative.name for d in self.md.derivatives]

    def set(self, values):
        for name, value in values.items():
            self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def derivatives(self):
        return self.fmu.getReal([d.variable.valueReference for d in self.md.derivatives])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def equilibrium(p):
    """Closed-form static equilibrium of the load under its preload (parameters ``p``)."""
    w = p["delta_smooth"]
    y0 = p["F_pre"] / p["k_skin"]  # r(delta_pre)
    delta_pre = y0 - w**2 / (4 * y0)  # inverse of r
    x_eq = -p["F_pre"] / p["k_vibrator"]
    return {
        "delta_pre": delta_pre,
        "x_eq": x_eq,
        "x_skin_eq": x_eq - delta_pre,
        "x_skin_free": x_eq - delta_pre - p["F_pre"] / p["k_tendon"],
        "k_contact": p["k_skin"] * (1 + delta_pre / np.sqrt(delta_pre**2 + w**2)) / 2,
        "d_contact": p["c_skin"] * p["F_pre"],
    }


def speaker_parameters(fmu):
    md = read_model_description(str(fmu))
    return {
        v.name.removeprefix("speaker."): float(v.start)
        for v in md.modelVariables
        if v.causality == "parameter" and v.name.startswith("speaker.")
    }


def load_parameters(name, speaker=None):
    """A named load, with k_vibrator the static stiffness of the speaker (suspension + mount) if given."""
    p = dict(LOADS[name])
    p["k_vibrator"] = 992.445
    if speaker is not None:
        p["k_vibrator"] = speaker["k_susp"] * speaker["k_mount"] / (speaker["k_susp"] + speaker["k_mount"])
    return p


def tissue_dynamic_stiffness(p):
    """-F_tissue / x_cone of the preloaded load: contact K_c in series with the tissue mass on the tendon."""
    eq = equilibrium(p)
    kc = eq["k_contact"] + eq["d_contact"] * s
    kt = p["k_tendon"] + p["d_tendon"] * s
    return kc * (p["m_tissue"] * s**2 + kt) / (p["m_tissue"] * s**2 + kc + kt)


def loaded_plant_tf(sp, p):
    """Command voltage -> cone displacement of the speaker on the preloaded load (Newton's law, 3 masses)."""
    eq = equilibrium(p)
    kc, dc = eq["k_contact"], eq["d_contact"]
    ks, ds, km, dm = sp["k_susp"], sp["d_susp"], sp["k_mount"], sp["d_mount"]
    kt, dt = p["k_tendon"], p["d_tendon"]
    M = np.diag([sp["m_cone"], sp["m_base"], p["m_tissue"]])  # cone, base, tissue
    K = [[ks + kc, -ks, -kc], [-ks, ks + km, 0], [-kc, 0, kc + kt]]
    D = [[ds + dc, -ds, -dc], [-ds, ds + dm, 0], [-dc, 0, dc + dt]]
    B = [[sp["Bl"]], [-sp["Bl"]], [0]]
    wb = 2 * np.pi * sp["f_bw"]
    return control.ss2tf(mechanical_ss(M, D, K, B)[0, 0]) * sp["Ka"] * wb / (s + wb)


def plant_equilibrium_states(sp, p):
    """States of VibratorOnTissue at the static equilibrium (every velocity and the current zero)."""
    x_base = -p["F_pre"] / sp["k_mount"]
    return {"speaker.base.s": x_base, "speaker.cone.s": x_base - p["F_pre"] / sp["k_susp"]}


def assert_close_response(measured, expected, freqs_hz, mag_tol, phase_tol_deg, label):
    for f in freqs_hz:
        ratio = complex(np.squeeze(measured(2j * np.pi * f))) / complex(np.squeeze(expected(2j * np.pi * f)))
        assert abs(abs(ratio) - 1) < mag_tol, f"{label} at {f} Hz: |H| off by {abs(ratio) - 1:.2e}"
        assert abs(np.degrees(np.angle(ratio))) < phase_tol_deg, (
            f"{label} at {f} Hz: phase off by {np.degrees(np.angle(ratio)):.2e} deg"
        )


def test_named_loads_match_the_model(load_fmu):
    """The TOML names exactly the load's tunable parameters, with units, and 'nominal' is the Modelica default."""
    md = read_model_description(str(load_fmu))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert set(NAMED["descriptions"]) >= set(LOAD_NAMES)
    for name in LOAD_NAMES:
        assert set(LOADS[name]) == set(NAMED["units"]), name
        for key in LOADS[name]:
            assert key in params, f"{name}.{key} is no parameter of Vibrator.TissueLoad"
            assert params[key].unit == NAMED["units"][key], key
    for key, value in LOADS["nominal"].items():
        assert float(params[key].start) == value, key


@pytest.mark.parametrize("name", LOAD_NAMES)
def test_load_rests_at_its_equilibrium(load_fmu, tmp_path, name):
    """Tip held at x_eq from the start: the load stays at rest, the force is -F_pre and the skin at x_eq - delta_pre.

    Starting exactly at the equilibrium, nothing should move: tolerances are rounding, 100 times
    what is measured (1e-16 m and 5e-14 N; measured 1e-19 m and 4e-16 N, 1 ulp of the force).
    """
    p = load_parameters(name)
    eq = equilibrium(p)
    inst = Instance(load_fmu, tmp_path, parameters={k: v for k, v in p.items()})
    try:
        inst.set({"x_cone": eq["x_eq"], "v_cone": 0.0})
        inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.2)
        F, Fc, delta, x_skin, x_cone_eq = inst.get(["F_tissue", "F_contact", "delta", "x_skin", "x_cone_eq"])
    finally:
        inst.close()
    assert abs(F + p["F_pre"]) < 5e-14 and abs(Fc - p["F_pre"]) < 5e-14
    assert abs(delta - eq["delta_pre"]) < 1e-16
    assert abs(x_skin - eq["x_skin_eq"]) < 1e-16
    assert abs(x_cone_eq - eq["x_eq"]) < 1e-16


@pytest.mark.parametrize("name", LOAD_NAMES)
def test_vibrator_settles_to_the_preloaded_equilibrium(plant_fmu, tmp_path, name):
    """From the unloaded rest (cone at 0) the vibrator settles where suspension, mount and tissue carry F_pre.

    x_base = -F_pre / k_mount, x_cone = x_base - F_pre / k_susp. The start transient (a kick of
    F_pre (1 + k_skin / k_vibrator)) decays with the loaded mode, e^(-zeta w t) < 1e-10 after 0.4 s
    (an upper bound: measured 6e-15 of the displacements, 2e-15 of the force, what rounding leaves);
    tolerances 1e-12 of the displacements and 5e-13 of F_pre. Started at that equilibrium instead,
    nothing moves (1e-16 m: measured 4e-19 m).
    """
    sp = speaker_parameters(plant_fmu)
    p = load_parameters(name, sp)
    eq = equilibrium(p)
    rest = plant_equilibrium_states(sp, p)
    params = {f"load.{k}": v for k, v in LOADS[name].items()}
    for states, label in (({}, "from cone at 0"), (rest, "from equilibrium")):
        inst = Instance(plant_fmu, tmp_path, parameters=params, states=states)
        try:
            inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.4)
            x_cone, F, x_skin = inst.get(["x_cone", "F_tissue", "x_skin"])
            x_base = inst.get(["speaker.base.s"])[0]
        finally:
            inst.close()
        tol = 1e-12 * abs(rest["speaker.cone.s"]) if not states else 1e-16
        assert abs(x_cone - rest["speaker.cone.s"]) < tol, label
        base_tol = 1e-12 * abs(rest["speaker.base.s"]) if not states else 1e-16  # measured 5e-21 m
        assert abs(x_base - rest["speaker.base.s"]) < base_tol, label
        assert abs(x_skin - eq["x_skin_eq"]) < tol, label
        assert abs(F + p["F_pre"]) < 5e-13 * p["F_pre"], label


@pytest.mark.parametrize("name", LOAD_NAMES)
def test_contact_lost_when_the_tip_is_pulled_away(load_fmu, tmp_path, name):
    """Tip held 1 mm behind the free skin surface: the skin returns to x_skin_free and the force is ~0.

    Closed form of the smoothed law at the gap g = x_skin - x_cone: F = k_skin (sqrt(g^2 + w^2) - g) / 2
    (about k_skin w^2 / (4 g), under 1 mN), which also shifts the skin by F / k_tendon. After 0.2 s the
    overdamped tissue mode (slowest pole about k_tendon / d_tendon = 190 1/s) has settled to 1e-16.
    Tolerances: 1e-10 relative on that residual force (measured 7e-16: the FMU rounds as numpy does,
    but sqrt(g^2 + w^2) - g cancels 4 g^2 / w^2 = 1e4 times, so a compiler that fuses multiply-adds
    may move it by 2e-12), 2e-15 m on the skin position (measured 2e-17 m).
    """
    p = load_parameters(name)
    eq = equilibrium(p)
    x_cone = eq["x_skin_free"] - 1e-3
    # skin position: fixed point of x_skin = x_skin_free + F(gap) / k_tendon (converges at once: F' / k_t ~ 1e-4)
    x_skin = eq["x_skin_free"]
    for _ in range(5):
        gap = x_skin - x_cone
        force = p["k_skin"] * (np.sqrt(gap**2 + p["delta_smooth"] ** 2) - gap) / 2
        x_skin = eq["x_skin_free"] + force / p["k_tendon"]
    inst = Instance(load_fmu, tmp_path, parameters=p)
    try:
        inst.set({"x_cone": x_cone, "v_cone": 0.0})
        inst.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.2)
        F, Fc, delta, x_skin_fmu = inst.get(["F_tissue", "F_contact", "delta", "x_skin"])
    finally:
        inst.close()
    assert force < 1e-3 * p["F_pre"]
    assert delta < -0.99e-3  # separated by about the 1 mm gap
    assert abs(Fc / force - 1) < 1e-10 and abs(F + Fc) < 1e-15
    assert abs(x_skin_fmu - x_skin) < 2e-15


def run_load(inst, x_of_t, v_of_t, h, t_end):
    """Drive the load's tip along x(t), v(t), each input held over a step at its midpoint value; sample at steps."""
    n = int(round(t_end / h))
    out = np.empty((n, 3))
    t = 0.0
    for k in range(n):
        inst.set({"x_cone": x_of_t(t + h / 2), "v_cone": v_of_t(t + h / 2)})
        inst.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        inst.set({"x_cone": x_of_t(t), "v_cone": v_of_t(t)})
        out[k] = inst.get(["F_contact", "delta", "x_skin"])
    return out


def test_tip_separates_and_never_pulls(load_fmu, tmp_path):
    """Nominal load, tip swung +-4 mm at 20 Hz about x_eq (beyond the 2.7 mm press depth): contact is lost every cycle.

    The contact force never turns into a pull (F_contact >= 0: the Hunt-Crossley factor 1 + c_skin
    d(delta)/dt stays positive since |d(delta)/dt| stays near 1 m/s, well under 1/c_skin = 5 m/s).
    Wherever the tip is more than 0.5 mm off the skin the force is below 1e-3 F_pre, and below the
    smoothed law k_skin r(delta) times 1.5 (a bound on the damping factor 1 + c_skin |d(delta)/dt|).
    With 50 us steps (the DAQ period; one RK4 step each, inputs held) the contact force matches 5 us
    steps to 1e-3 F_pre through every loss and re-contact (measured: 1e-4 F_pre): the contact is resolved.
    """
    p = load_parameters("nominal")
    eq = equilibrium(p)
    amp, w = 4e-3, 2 * np.pi * 20.0

    def x(t):
        return eq["x_eq"] + amp * np.sin(w * t)

    def v(t):
        return amp * w * np.cos(w * t)

    runs = {}
    for h in (5e-5, 5e-6):
        inst = Instance(load_fmu, tmp_path, parameters={**p, "solver.maxStep": h})
        try:
            runs[h] = run_load(inst, x, v, h, 0.1)
        finally:
            inst.close()
    coarse, fine = runs[5e-5], runs[5e-6][9::10]
    Fc, delta = coarse[:, 0], coarse[:, 1]
    assert np.all(Fc >= 0.0)
    assert np.min(delta) < -0.5e-3 and np.max(delta) > eq["delta_pre"]
    apart = delta < -0.5e-3
    r = (delta + np.sqrt(delta**2 + p["delta_smooth"] ** 2)) / 2
    assert np.any(apart) and np.all(Fc[apart] < 1e-3 * p["F_pre"])
    assert np.all(Fc[apart] < 1.5 * p["k_skin"] * r[apart])
    assert np.max(np.abs(coarse[:, 0] - fine[:, 0])) < 1e-3 * p["F_pre"]


@pytest.mark.parametrize("name", LOAD_NAMES)
def test_load_dynamic_stiffness_around_the_preload(load_fmu, tmp_path, name):
    """Linearised at the preloaded equilibrium, x_cone -> -F_tissue is K_c (m s^2 + K_t) / (m s^2 + K_c + K_t).

    The FMU is linearised by its exact directional derivatives (tendonvib.analysis.linearize);
    tolerance 5e-12 in magnitude and 1e-10 degree, 1-1000 Hz, 100 times what rounding leaves
    (measured 2.6e-14 and 9e-13 degree, through ss2tf's LAPACK). Leaving out the skin's damping or
    the smoothing's 2e-4 softening of k_skin would exceed it.
    """
    p = load_parameters(name)
    eq = equilibrium(p)
    lin = linearize_fmu(load_fmu, ["x_cone", "v_cone"], ["F_tissue"], p, {"x_cone": eq["x_eq"]})
    # v_cone = s x_cone
    H = control.ss2tf(lin[0, 0]) + control.ss2tf(lin[0, 1]) * s
    assert_close_response(-H, tissue_dynamic_stiffness(p), [1, 5, 20, 38, 50, 100, 200, 1000], 5e-12, 1e-10, name)


@pytest.mark.parametrize("name", LOAD_NAMES)
def test_loaded_plant_transfer_function(plant_fmu, tmp_path, name):
    """VibratorOnTissue linearised at the preloaded equilibrium: u -> x_cone against Newton's law (cone, base, tissue).

    Exact directional derivatives, as above; tolerance 5e-9 in magnitude and 1e-6 degree, 1-1000 Hz
    (measured 3.7e-11 and 6e-9 degree: the rounding of the 7-state ss2tf, largest at 1 kHz).
    """
    sp = speaker_parameters(plant_fmu)
    p = load_parameters(name, sp)
    params = {f"load.{k}": v for k, v in LOADS[name].items()}
    lin = linearize_fmu(plant_fmu, ["u"], ["x_cone"], params, plant_equilibrium_states(sp, p))
    assert_close_response(lin, loaded_plant_tf(sp, p), [1, 5, 20, 38, 50, 60, 100, 300, 1000], 5e-9, 1e-6, name)


@pytest.mark.parametrize("name", LOAD_NAMES)
@pytest.mark.parametrize("f_hz", [20.0, 100.0])
def test_loaded_plant_sine_response(plant_fmu, tmp_path, name, f_hz):
    """Steady-state sine response of VibratorOnTissue (co-simulation, from its equilibrium, u = 0.02 V) vs Newton's law.

    At 0.02 V the indentation swings by under 2 % of delta_pre, so the contact's nonlinearity moves the
    fundamental by ~(2 %)^2 (measured: under 1e-6). The input is held over 20 us steps at its midpoint
    value, which scales the response by 1 - (w h)^2 / 24 (7e-6 at 100 Hz); the transient from the
    equilibrium start has decayed below 1e-9 after 0.25 s. Tolerance 1e-4 in magnitude (the hold's
    7e-6, measured 6.6e-6) and 1e-5 degree (the midpoint hold shifts no phase: measured 5e-8 degree).
    """
    sp = speaker_parameters(plant_fmu)
    p = load_parameters(name, sp)
    params = {f"load.{k}": v for k, v in LOADS[name].items()}
    inst = Instance(plant_fmu, tmp_path, parameters=params, states=plant_equilibrium_states(sp, p))
    U, w, h = 0.02, 2 * np.pi * f_hz, 2e-5
    x0 = plant_equilibrium_states(sp, p)["speaker.cone.s"]
    n_period = int(round(1 / (f_hz * h)))
    n_settle = int(np.ceil(0.25 / (n_period * h))) * n_period
    acc, t = 0j, 0.0
    try:
        for k in range(n_settle + n_period):
            inst.set({"u": U * np.sin(w * (t + h / 2))})
            inst.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t = (k + 1) * h
            if k >= n_settle:
                acc += (inst.get(["x_cone"])[0] - x0) * np.exp(-1j * w * t)
    finally:
        inst.close()
    measured = 2 * acc / n_period / (-1j * U)  # u = U sin(wt) = Re(-j U e^{jwt})
    expected = complex(np.squeeze(loaded_plant_tf(sp, p)(1j * w)))
    ratio = measured / expected
    assert abs(abs(ratio) - 1) < 1e-4, f"|H| off by {abs(ratio) - 1:.2e}"
    assert abs(np.degrees(np.angle(ratio))) < 1e-5, f"phase off by {np.degrees(np.angle(ratio)):.2e} deg"


@pytest.mark.parametrize("model", ["Vibrator.TissueLoad", "Vibrator.VibratorOnTissue"])
def test_fmus_validate_and_agree_as_model_exchange_and_cosimulation(model, tmp_path):
    """fmpy validates the FMU, every interface variable has a unit and a description, and CVode (ME,
    rtol 1e-8) and the FMU's own RK4 (CS) agree over 0.3 s within 5e-6 of each output's peak
    (measured 5e-8 at most), and 1e-4 for the base's acceleration, which carries CVode's
    step-to-step noise (measured 1.1e-6). The contact law is nonlinear, so
    there is no transfer function to pin these to; the closed forms above are the reference, and
    this checks that the two interfaces of one binary integrate the same equations.

    TissueLoad: the tip steps 0.5 mm into the skin from its equilibrium. VibratorOnTissue: 1 V step
    from the cone at rest at 0, so the start transient (a kick of about 9 N) is in the comparison.
    """
    path = build_fmu(model)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    for v in md.modelVariables:
        if v.causality in ("input", "output", "parameter"):
            assert v.description and v.unit, v.name
    unzipped = extract(str(path), unzipdir=str(tmp_path / "unzipped"))
    if model == "Vibrator.TissueLoad":
        x_eq = equilibrium(load_parameters("nominal"))["x_eq"]
        names, values = ["x_cone", "v_cone"], [x_eq + 0.5e-3, 0.0]
    else:
        names, values = ["u"], [1.0]
    signal = np.array([(t, *values) for t in (0.0, 0.3)], dtype=[("time", float)] + [(n, float) for n in names])
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    common = {"stop_time": 0.3, "input": signal, "output": outputs, "output_interval": 1e-3}
    me = simulate_fmu(unzipped, fmi_type="ModelExchange", relative_tolerance=1e-8, **common)
    cs = simulate_fmu(unzipped, fmi_type="CoSimulation", **common)
    for name in outputs:
        scale = max(np.max(np.abs(me[name])), 1e-300)
        assert np.all(np.isfinite(cs[name])), name
        tol = 1e-4 if name == "a_base" else 5e-6
        np.testing.assert_allclose(cs[name], me[name], rtol=0, atol=tol * scale, err_msg=name)
