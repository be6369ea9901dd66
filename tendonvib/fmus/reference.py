"""Reference results of the exported models, computed from their analytic models.

As Reference-FMUs does for its models, every exported model has a folder
``tendonvib/models/reference/<Model>/`` with

* ``readme.md``: the model's transfer functions, its parameter values and the experiments;
* ``step.csv`` and ``chirp.csv``: ``time``, then the inputs, then the outputs (SI units), of the
  experiments of :mod:`tendonvib.fmus.experiments`, computed from the analytic model of
  :mod:`tendonvib.fmus.analytic` (the physics of the circuit or the mechanics), not from the FMU.

The parameter values are the start values in the model's FMU (its ``modelDescription.xml``),
so after a change of the Modelica sources one command regenerates everything::

    python -m tendonvib.fmus.reference            # all models
    python -m tendonvib.fmus.reference Vibrator.Speaker

The tests compare these files with the analytic models by an independent simulation (so stale
files fail), the analytic circuits with the FMUs' linearisation (tests/test_rig.py), and the
FMUs in fmpy (Model Exchange and Co-Simulation) and libcosim with the files.

The two models on the tissue's unilateral contact (``Vibrator.TissueLoad``,
``Vibrator.VibratorOnTissue``) are nonlinear: their references, :data:`CONTACT_REFERENCES`,
are the model's equations (Newton's law and the smoothed Hunt-Crossley contact, written out in
:func:`tissue_motion`) integrated by scipy's DOP853 at a relative tolerance of 1e-12, about
the preloaded static equilibrium (the tests integrate their own copy of the equations with
another method). A model whose response neither describes must be listed in :data:`EXCLUDED`
with the reason; a model of :data:`tendonvib.fmus.MODELS` in none of them fails the tests.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tendonvib.errors import ModelicaExportError
from tendonvib.files import write_text
from tendonvib.fmus import analytic
from tendonvib.fmus.experiments import SIM_DT_S, Chirp, Experiment, simulate

__all__ = [
    "CONTACT_REFERENCES",
    "EXCLUDED",
    "REFERENCES",
    "ContactReference",
    "Reference",
    "as_state_space",
    "contact_response",
    "generate",
    "main",
    "read_csv",
    "response",
]

REFERENCE_DIR = Path(__file__).resolve().parent.parent / "models" / "reference"

#: Models without reference results, and why.
EXCLUDED: dict[str, str] = {}


class _Files:
    """Where a model's reference results are: its folder and one CSV per experiment."""

    model: str

    @property
    def folder(self) -> Path:
        return REFERENCE_DIR / self.model.split(".")[-1]

    def csv_path(self, experiment: Experiment) -> Path:
        return self.folder / f"{experiment.name}.csv"


@dataclass(frozen=True)
class Reference(_Files):
    """The analytic model and experiments of one exported model.

    Parameters
    ----------
    model : str
        Fully qualified Modelica class name.
    inputs, outputs : list of str
        The model's inputs and the outputs of its reference CSVs.
    analytic : callable
        Parameters (FMU name -> value, SI units) -> a
        :class:`~tendonvib.fmus.analytic.StateSpace`, or transfer functions by output and input.
    experiments : list of Experiment
        The experiments, one CSV each.
    transfer_functions : str
        The model's transfer functions, Markdown, for its readme.
    requires : dict, optional
        Parameter values the analytic model assumes (e.g. no Coulomb friction).
    """

    model: str
    inputs: list[str]
    outputs: list[str]
    #: parameters -> a :class:`~tendonvib.fmus.analytic.StateSpace`, or transfer functions by output and input
    analytic: Callable[[dict], object]
    experiments: list[Experiment]
    transfer_functions: str
    #: parameter values the analytic model assumes (e.g. no Coulomb friction)
    requires: dict[str, float] = field(default_factory=dict)


def _experiments(step: dict, chirp: dict, derivative_of: dict | None = None) -> list[Experiment]:
    return [
        Experiment("step", 0.5, step),
        Experiment("chirp", 1.0, chirp, Chirp(1.0, 100.0, 1.0), derivative_of or {}),
    ]


REFERENCES: dict[str, Reference] = {
    r.model: r
    for r in [
        Reference(
            "Vibrator.Speaker",
            ["u", "F_ext"],
            ["x_cone", "v_cone", "a_cone", "a_base", "x_base", "i_coil", "v_coil"],
            analytic.speaker,
            _experiments({"u": 1.0, "F_ext": 0.05}, {"u": 1.0}),
            """The coil current follows the command through the current loop,
`I(s) = Ka ωb / (s + ωb) U(s)` with `ωb = 2π f_bw`. The coil pushes the cone with `Bl i` and
the magnet (base) with `−Bl i`; the suspension (`k_susp`, `d_susp`) joins cone and base, the
mount (`k_mount`, `d_mount`) joins the base to the ground, and `F_ext` acts on the cone:

```
m_cone s² X_c = Bl I + F_ext − (k_susp + d_susp s)(X_c − X_b)
m_base s² X_b = −Bl I + (k_susp + d_susp s)(X_c − X_b) − (k_mount + d_mount s) X_b
```

so, with `Z_s = k_susp + d_susp s`, `Z_m = k_mount + d_mount s`, `P_c = m_cone s² + Z_s`,
`P_b = m_base s² + Z_s + Z_m` and `Δ = P_c P_b − Z_s²`:

```
X_c = [(P_b − Z_s) Bl I + P_b F_ext] / Δ        X_b = [(Z_s − P_c) Bl I + Z_s F_ext] / Δ
V_c = s X_c,  A_c = s² X_c,  A_b = s² X_b,  i_coil = I,
V_coil = Re I + Bl s (X_c − X_b)
```""",
            requires={"ground.s0": 0.0},
        ),
        Reference(
            "Vibrator.EncoderSlide",
            ["x_cone", "v_cone"],
            ["F_joint", "x_head", "v_head"],
            analytic.slide,
            _experiments({"x_cone": 1e-3}, {"x_cone": 1e-3}, {"v_cone": "x_cone"}),
            """The carriage (`m_slide`) hangs on the rod joint (`k_joint`, `d_joint`) driven at the
cone's motion and is braked by the slide's viscous friction `d_slide` (the Coulomb friction
is off, `f_coulomb = 0`):

```
X_h = (k_joint X_c + d_joint V_c) / (m_slide s² + (d_joint + d_slide) s + k_joint)
V_h = s X_h
F_joint = k_joint (X_h − X_c) + d_joint (V_h − V_c)      (force of the rod on the cone, outward)
```

`x_cone` and `v_cone` are separate inputs; the chirp feeds a consistent pair (`v_cone` is the
derivative of `x_cone`), the step does not (`v_cone` = 0).""",
            requires={"f_coulomb": 0.0, "rail.s0": 0.0},
        ),
        Reference(
            "Vibrator.AccelerometerConditioning",
            ["a_cone", "a_base"],
            ["v_cone_amp", "v_base_amp", "v_diff", "v_adc"],
            analytic.conditioning,
            _experiments({"a_cone": 9.80665}, {"a_cone": 9.80665, "a_base": 4.903325}),
            """Ideal op-amps. Accelerometers `S a`; AD620 stages `G = 1 + 2 R_stage1 / RG`; the
unity-gain differential AD620, the buffered high-pass `H_hp = s τ / (1 + s τ)`, `τ = R_hp C_hp`,
the inverting anti-alias low-pass `H_lp = −(R_lp_f / R_lp_in) / (1 + s R_lp_f C_lp_f)` and the
gain stage `−R_g2_f / R_g2_in`:

```
v_cone_amp = G_cone S_cone a_cone          v_base_amp = G_base S_base a_base
v_diff     = G_diff H_hp (v_cone_amp − v_base_amp)
v_adc      = −(R_g2_f / R_g2_in) H_lp v_diff
```""",
        ),
        Reference(
            "Vibrator.AnalogDoubleIntegrator",
            ["v_in"],
            ["v_out"],
            lambda p: {"v_out": {"v_in": analytic.analog_integrator(p)}},
            _experiments({"v_in": 0.1}, {"v_in": 0.1}),
            """Ideal op-amps: three buffered high-passes `H_hp = s τ / (1 + s τ)`, `τ = R_hp C_hp`,
around two inverting lossy integrators `H_int = −(R_f / R_in) / (1 + s R_f C_f)`:

```
v_out = H_hp H_int H_hp H_int H_hp v_in
```""",
        ),
        Reference(
            "Vibrator.VibratorWithEncoder",
            ["u"],
            ["x_head", "x_cone", "a_cone", "a_base"],
            analytic.vibrator,
            _experiments({"u": 1.0}, {"u": 1.0}),
            """The speaker (see `../Speaker/readme.md`) with the encoder slide (see
`../EncoderSlide/readme.md`) on its cone: the speaker's `F_ext` is the slide's `F_joint`, the
slide is driven by the cone's `x_cone` and `v_cone`. Three degrees of freedom (cone, base,
carriage) and the current loop; no Coulomb friction:

```
m_cone s² X_c = Bl I − Z_s (X_c − X_b) + Z_j (X_h − X_c)
m_base s² X_b = −Bl I + Z_s (X_c − X_b) − Z_m X_b
m_slide s² X_h = −Z_j (X_h − X_c) − d_slide s X_h
```

with `Z_s = k_susp + d_susp s`, `Z_m = k_mount + d_mount s`, `Z_j = k_joint + d_joint s` and
`I = Ka ωb / (s + ωb) U`; `a_cone = s² X_c`, `a_base = s² X_b`.""",
            requires={"slide.f_coulomb": 0.0, "speaker.ground.s0": 0.0, "slide.rail.s0": 0.0},
        ),
    ]
}


# ------------------------------------------------------------------------------------------
# The tissue contact (nonlinear)
# ------------------------------------------------------------------------------------------
#: Relative tolerance of the contact models' integration (DOP853), and the absolute one per
#: unit of each state's scale (m, m/s, A).
CONTACT_RTOL, CONTACT_ATOL = 1e-12, 1e-16


@dataclass(frozen=True)
class ContactReference(_Files):
    """A model on the tissue contact, its equations integrated from the preloaded equilibrium.

    ``offsets`` gives each input's value at the equilibrium (added to the experiment's
    signals, m); ``start`` the FMU's state start values that put it there (``experiment()`` of
    tests/test_fmi_defaults.py sets them), both from the parameters.

    Parameters
    ----------
    model : str
        Fully qualified Modelica class name.
    inputs, outputs : list of str
        The model's inputs and the outputs of its reference CSVs.
    experiments : list of Experiment
        The experiments, one CSV each.
    equations : str
        The model's equations, Markdown, for its readme.
    offsets : callable
        Parameters -> input name -> value at the equilibrium, m.
    start : callable
        Parameters -> FMU state name -> start value at the equilibrium, m.
    requires : dict, optional
        Parameter values the equations assume.
    """

    model: str
    inputs: list[str]
    outputs: list[str]
    experiments: list[Experiment]
    equations: str
    offsets: Callable[[dict], dict[str, float]]
    start: Callable[[dict], dict[str, float]]
    requires: dict[str, float] = field(default_factory=dict)


def _equilibrium(p: dict) -> dict[str, float]:
    """``Vibrator.TissueLoad``'s derived parameters: x_eq (m), delta_pre (m), x_skin_eq (m)."""
    x_eq = -p["F_pre"] / p["k_vibrator"]
    delta_pre = p["F_pre"] / p["k_skin"] - p["delta_smooth"] ** 2 * p["k_skin"] / (4.0 * p["F_pre"])
    return {"x_eq": x_eq, "delta_pre": delta_pre, "x_skin_eq": x_eq - delta_pre}


def tissue_motion(
    p: dict, s: float | np.ndarray, v: float | np.ndarray, x_cone: float | np.ndarray, v_cone: float | np.ndarray
) -> tuple[Any, Any, Any]:  # floats, or arrays of the inputs' shape
    """``Vibrator.TissueLoad`` (Vibrator.mo): the tissue mass's acceleration (m/s^2), the contact
    force (N) and the indentation (m) at the tissue's deviation ``s`` (m) and velocity ``v``
    (m/s) from its equilibrium and the cone's position and velocity (m, m/s).

    SkinContact: ``delta = delta_pre - (s - (x_cone - x_eq))``, ``r = (delta + sqrt(delta^2 +
    w^2)) / 2``, ``F_contact = k_skin r (1 - c_skin (v - v_cone))``; the mass:
    ``m_tissue a = F_contact - k_tendon s - d_tendon v - F_pre``.
    """
    eq = _equilibrium(p)
    delta = eq["delta_pre"] - (s - (x_cone - eq["x_eq"]))
    r = 0.5 * (delta + np.sqrt(delta * delta + p["delta_smooth"] ** 2))
    contact = p["k_skin"] * r * (1.0 - p["c_skin"] * (v - v_cone))
    return (contact - p["k_tendon"] * s - p["d_tendon"] * v - p["F_pre"]) / p["m_tissue"], contact, delta


def _integrate(rhs, y0, experiment: Experiment, scales) -> np.ndarray:
    """States at the experiment's row times (states x rows): DOP853 at :data:`CONTACT_RTOL`."""
    from scipy.integrate import solve_ivp

    t = experiment.times()
    done = solve_ivp(
        rhs, (0.0, t[-1]), y0, method="DOP853", t_eval=t, rtol=CONTACT_RTOL,
        atol=CONTACT_ATOL * np.asarray(scales), max_step=experiment.interval_s,
    )  # fmt: skip
    if not done.success:
        raise ModelicaExportError("reference", f"the contact model's integration failed: {done.message}")
    return done.y


def _tissue_load(p: dict, experiment: Experiment) -> dict[str, np.ndarray]:
    """``Vibrator.TissueLoad`` driven by the experiment's cone motion about x_eq, from rest."""
    x_eq = _equilibrium(p)["x_eq"]

    def drive(t):
        u = experiment.inputs(np.atleast_1d(t), ["x_cone", "v_cone"])
        return x_eq + u["x_cone"], u["v_cone"]

    def rhs(t, y):
        x, v = drive(t)
        return [y[1], tissue_motion(p, y[0], y[1], float(x[0]), float(v[0]))[0]]

    y = _integrate(rhs, [0.0, 0.0], experiment, [1e-3, 0.1])
    x, v = drive(experiment.times())
    _, contact, delta = tissue_motion(p, y[0], y[1], x, v)
    eq = _equilibrium(p)
    outputs = {"F_tissue": -contact, "F_contact": contact, "delta": delta, "x_skin": eq["x_skin_eq"] + y[0]}
    return {"x_cone": x, "v_cone": v} | outputs | {"x_cone_eq": np.full(x.shape, x_eq)}


def _load_parameters(p: dict) -> dict:
    """``VibratorOnTissue``'s load parameters, with its k_vibrator (the suspension in series with the mount)."""
    q = {k[len("load.") :]: v for k, v in p.items() if k.startswith("load.")}
    return q | {"k_vibrator": p["speaker.k_susp"] * p["speaker.k_mount"] / (p["speaker.k_susp"] + p["speaker.k_mount"])}


def _speaker_at_rest(p: dict) -> np.ndarray:
    """The speaker's states (analytic.speaker's order: i, x_c, v_c, x_b, v_b) at rest under the preload."""
    force = p["load.F_pre"]
    x_b = -force / p["speaker.k_mount"]
    return np.array([0.0, x_b - force / p["speaker.k_susp"], 0.0, x_b, 0.0])


def _vibrator_on_tissue(p: dict, experiment: Experiment) -> dict[str, np.ndarray]:
    """``Vibrator.VibratorOnTissue``: the speaker's state space (analytic.speaker) with F_ext the
    tissue's force on the cone, from the preloaded equilibrium."""
    A, B, C, D = analytic.speaker(p, "speaker.")
    q = _load_parameters(p)

    def command(t):
        return experiment.inputs(np.atleast_1d(t), ["u"])["u"]

    def rhs(t, y):
        accel, contact, _ = tissue_motion(q, y[5], y[6], y[1], y[2])
        return [*(A @ y[:5] + B @ np.array([command(t)[0], -contact])), y[6], accel]

    y = _integrate(rhs, [*_speaker_at_rest(p), 0.0, 0.0], experiment, [1.0, 1e-3, 0.1, 1e-6, 1e-3, 1e-3, 0.1])
    u = command(experiment.times())
    _, contact, delta = tissue_motion(q, y[5], y[6], y[1], y[2])
    speaker = C @ y[:5] + D @ np.vstack([u, -contact])
    x_skin = _equilibrium(q)["x_skin_eq"] + y[5]
    return {"u": u, "x_cone": speaker[0], "a_cone": speaker[2], "a_base": speaker[3]} | {
        "F_tissue": -contact, "x_skin": x_skin, "delta": delta,
    }  # fmt: skip


CONTACT_REFERENCES: dict[str, ContactReference] = {
    "Vibrator.TissueLoad": ContactReference(
        "Vibrator.TissueLoad",
        ["x_cone", "v_cone"],
        ["F_tissue", "F_contact", "delta", "x_skin", "x_cone_eq"],
        _experiments({"x_cone": 0.5e-3}, {"x_cone": 0.5e-3}, {"v_cone": "x_cone"}),
        """The tip follows the cone (`x_cone`, `v_cone`); the skin contact is a smoothed unilateral
Hunt-Crossley spring-damper on the tissue mass, which the tendon holds to the bone and the
preload `F_pre` compresses. With `s`, `v` the tissue's deviation from its equilibrium:

```
x_eq = −F_pre / k_vibrator,   δ_pre = F_pre / k_skin − δ_smooth² k_skin / (4 F_pre)
δ = δ_pre − (s − (x_cone − x_eq)),   r = (δ + √(δ² + δ_smooth²)) / 2
F_contact = k_skin r (1 − c_skin (v − v_cone))
m_tissue s'' = F_contact − k_tendon s − d_tendon v − F_pre
F_tissue = −F_contact,   x_skin = x_eq − δ_pre + s,   x_cone_eq = x_eq
```

At the equilibrium (`x_cone = x_eq`, `s = v = 0`) `r = F_pre / k_skin` and `F_contact = F_pre`.
The experiments move the cone about `x_eq`: `x_cone` is `x_eq` plus the signal below (0.5 mm
into the skin), `v_cone` the chirp's derivative (0 for the step).""",
        lambda p: {"x_cone": _equilibrium(p)["x_eq"]},
        lambda p: {},
        requires={"bone.s0": 0.0},
    ),
    "Vibrator.VibratorOnTissue": ContactReference(
        "Vibrator.VibratorOnTissue",
        ["u"],
        ["x_cone", "a_cone", "a_base", "F_tissue", "x_skin", "delta"],
        _experiments({"u": 1.0}, {"u": 1.0}),
        """The speaker (see `../Speaker/readme.md`, its state space) on the tissue load (see
`../TissueLoad/readme.md`): the speaker's `F_ext` is the load's `F_tissue`, the load is driven by
the cone's `x_cone` and `v_cone`, and `k_vibrator = k_susp k_mount / (k_susp + k_mount)`. The
states start at the preloaded equilibrium, at rest: the coil current and the velocities 0,
`speaker.base.s = −F_pre / k_mount`, `speaker.cone.s = −F_pre (1 / k_susp + 1 / k_mount)`
(= `x_eq`), the tissue at its equilibrium.""",
        lambda p: {},
        lambda p: {"speaker.cone.s": float(_speaker_at_rest(p)[1]), "speaker.base.s": float(_speaker_at_rest(p)[3])},
        requires={"speaker.ground.s0": 0.0, "load.bone.s0": 0.0},
    ),
}


def contact_response(reference: ContactReference, parameters: dict, experiment: Experiment) -> dict[str, np.ndarray]:
    """Columns of a contact model's reference CSV: time, inputs and outputs at the row times.

    Parameters
    ----------
    reference : ContactReference
        The model.
    parameters : dict
        Parameter values by FMU name, SI units (the FMU's start values).
    experiment : Experiment
        The input signals.

    Returns
    -------
    dict
        ``"time"`` (s), then each input and output -> values, SI units.

    Raises
    ------
    ModelicaExportError
        The integration failed.
    """
    simulate_model = _tissue_load if reference.model == "Vibrator.TissueLoad" else _vibrator_on_tissue
    columns = simulate_model(parameters, experiment)
    return {"time": experiment.times()} | {n: columns[n] for n in (*reference.inputs, *reference.outputs)}


# ------------------------------------------------------------------------------------------
# Responses
# ------------------------------------------------------------------------------------------
def as_state_space(model, inputs: list[str], outputs: list[str]):
    """A python-control state space of an analytic model: its matrices, or the SISO realisations
    of its transfer functions (output -> input -> (num, den)) side by side (not minimal, but
    exact; python-control needs Slycot to convert a MIMO transfer function).

    Parameters
    ----------
    model : StateSpace or dict
        An :class:`~tendonvib.fmus.analytic.StateSpace`, or output -> input -> ``(num, den)``
        in s (rad/s).
    inputs, outputs : list of str
        The names of the inputs and outputs, in order.

    Returns
    -------
    control.StateSpace
        The system, with named inputs and outputs.
    """
    import control

    if isinstance(model, analytic.StateSpace):
        return control.ss(*model, inputs=inputs, outputs=outputs)
    blocks = []
    D = np.zeros((len(outputs), len(inputs)))
    for i, output in enumerate(outputs):
        for j, name in enumerate(inputs):
            siso = control.ss(control.tf(*model[output][name]))
            D[i, j] = float(np.squeeze(siso.D))
            if siso.nstates:
                blocks.append((i, j, np.asarray(siso.A), np.asarray(siso.B), np.asarray(siso.C)))
    n = sum(b[2].shape[0] for b in blocks)
    A, B, C = np.zeros((n, n)), np.zeros((n, len(inputs))), np.zeros((len(outputs), n))
    k = 0
    for i, j, a, b, c in blocks:
        m = a.shape[0]
        A[k : k + m, k : k + m], B[k : k + m, j], C[i, k : k + m] = a, b[:, 0], c[0]
        k += m
    return control.ss(A, B, C, D, inputs=inputs, outputs=outputs)


def response(reference: Reference, parameters: dict, experiment: Experiment) -> dict[str, np.ndarray]:
    """Columns of the reference CSV: time, inputs and outputs at the experiment's row times.

    Parameters
    ----------
    reference : Reference
        The model.
    parameters : dict
        Parameter values by FMU name, SI units (the FMU's start values).
    experiment : Experiment
        The input signals.

    Returns
    -------
    dict
        ``"time"`` (s), then each input and output -> values, SI units.
    """
    system = as_state_space(reference.analytic(parameters), reference.inputs, reference.outputs)
    u, y = simulate(system, experiment, reference.inputs)
    return {"time": experiment.times()} | u | {name: y[i] for i, name in enumerate(reference.outputs)}


def _check_requires(reference: Reference | ContactReference, parameters: dict) -> None:
    for name, value in reference.requires.items():
        if parameters.get(name) != value:
            raise ModelicaExportError(
                reference.model,
                f"the reference's analytic model assumes {name} = {value:g}, the model has "
                f"{parameters.get(name)!r}: update tendonvib/fmus/reference.py or list the model in EXCLUDED",
            )


# ------------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------------
def _csv_text(columns: dict[str, np.ndarray]) -> str:
    """``columns`` as CSV text, 12 significant digits."""
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    return "".join([",".join(names) + "\n", *(",".join(f"{v:.12g}" for v in row) + "\n" for row in rows)])


def read_csv(path: Path | str) -> dict[str, np.ndarray]:
    """A reference CSV as name -> column.

    Parameters
    ----------
    path : Path or str
        The CSV (a header row of names, then numbers).

    Returns
    -------
    dict
        Column name -> values (SI units; ``time`` in s).
    """
    data = np.genfromtxt(path, delimiter=",", names=True)
    assert data.dtype.names is not None  # names=True: the header's
    return {name: np.asarray(data[name], dtype=float) for name in data.dtype.names}


def _readme(reference: Reference, parameters: dict, units: dict[str, str], descriptions: dict[str, str]) -> str:
    ident = reference.model.split(".")[-1]
    rows = "\n".join(
        f"| `{n}` | {v:.12g} | {units.get(n, '')} | {descriptions.get(n, '')} |" for n, v in parameters.items()
    )
    ports = "\n".join(
        f"| `{n}` | {kind} | {units.get(n, '')} | {descriptions.get(n, '')} |"
        for kind, names in (("input", reference.inputs), ("output", reference.outputs))
        for n in names
    )
    experiments = "\n".join(f"- `{e.name}.csv`: {e.describe(reference.inputs, units)}" for e in reference.experiments)
    assumes = (
        "\nThe transfer functions assume " + ", ".join(f"`{k}` = {v:g}" for k, v in reference.requires.items()) + ".\n"
        if reference.requires
        else ""
    )
    return f"""# {reference.model}: reference results

Generated by `python -m tendonvib.fmus.reference {reference.model}` from the parameter start
values of `{ident}.fmu`; do not edit by hand.

| variable | causality | unit | description |
|---|---|---|---|
{ports}

## Transfer functions

{reference.transfer_functions}
{assumes}
## Experiments

From rest (all states 0) at t = 0. Columns: `time` (s), the inputs, the outputs (SI units).

{experiments}

The outputs are the response of the analytic model above (exact discretisation in steps of
{SIM_DT_S * 1e6:g} µs of the inputs' cubic Hermite interpolants, error below 1e-11), not of the FMU.
The tests check them against an independent simulation of the analytic model, the analytic model
against the FMU's linearisation, and the FMU run in fmpy (Co-Simulation; Model Exchange with CVode
for the step and with LSODA for the chirp) and in libcosim against them (tests/test_fmu_reference.py
gives the tolerances).

## Parameter values

| parameter | value | unit | description |
|---|---|---|---|
{rows}
"""


def _contact_readme(reference: ContactReference, parameters: dict, units: dict, descriptions: dict) -> str:
    """A contact model's readme: the linear models' layout, with its equations and integration."""
    text = _readme(
        Reference(reference.model, reference.inputs, reference.outputs, dict, reference.experiments,
                  reference.equations, reference.requires),
        parameters, units, descriptions,
    )  # fmt: skip
    start = ", ".join(f"`{k}` = {v:.12g} m" for k, v in reference.start(parameters).items())
    offsets = ", ".join(f"`{k}` = {v:.12g} m" for k, v in reference.offsets(parameters).items())
    text = text.replace("## Transfer functions", "## Equations")
    text = text.replace("The transfer functions assume", "The equations assume")
    text = text.replace(
        "From rest (all states 0) at t = 0.",
        "From rest at the preloaded static equilibrium at t = 0"
        + (f" (FMU start values {start})" if start else "")
        + (f"; the inputs about their equilibrium values ({offsets})" if offsets else "")
        + ".",
    )
    first = text.index("The outputs are the response of the analytic model above")
    linear = text[first : text.index("## Parameter values")]
    return text.replace(
        linear,
        "The outputs are the equations above integrated by scipy's DOP853 (relative tolerance "
        f"{CONTACT_RTOL:g}, steps of at most a row interval), not the FMU. tests/test_fmu_reference.py "
        "checks them against its own copy of the equations integrated by another method.\n\n",
    )


def generate(model: str, fmu_path: Path | str | None = None) -> list[Path]:
    """Write the readme and CSVs of one model (replacing them); returns the paths written.

    Parameters
    ----------
    model : str
        Fully qualified Modelica class name, one of :data:`REFERENCES` or
        :data:`CONTACT_REFERENCES`.
    fmu_path : Path or str or None, optional
        The FMU whose parameter start values are used; None: built (or fetched from the cache)
        by :func:`~tendonvib.fmus.build.build_fmu`.

    Returns
    -------
    list of Path
        The CSVs, then the readme.

    Raises
    ------
    ModelicaExportError
        The model is in :data:`EXCLUDED` or has no reference, its parameters break the
        analytic model's assumptions, or the integration failed.
    """
    from fmpy import read_model_description

    from tendonvib.fmus.build import build_fmu

    if model in EXCLUDED:
        raise ModelicaExportError(model, f"has no reference results: {EXCLUDED[model]}")
    if model not in REFERENCES and model not in CONTACT_REFERENCES:
        raise ModelicaExportError(
            model, "has no entry in tendonvib.fmus.reference.REFERENCES or CONTACT_REFERENCES (nor in EXCLUDED)"
        )
    reference = REFERENCES.get(model) or CONTACT_REFERENCES[model]
    path = Path(fmu_path) if fmu_path is not None else build_fmu(model)
    md = read_model_description(str(path))
    parameters = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    parameters.pop("solver.maxStep", None)
    _check_requires(reference, parameters)
    units = {v.name: v.unit or "" for v in md.modelVariables}
    descriptions = {v.name: v.description or "" for v in md.modelVariables}
    reference.folder.mkdir(parents=True, exist_ok=True)
    if isinstance(reference, ContactReference):
        columns = [contact_response(reference, parameters, e) for e in reference.experiments]
        readme = _contact_readme(reference, parameters, units, descriptions)
    else:
        columns = [response(reference, parameters, e) for e in reference.experiments]
        readme = _readme(reference, parameters, units, descriptions)
    written = [
        write_text(_csv_text(c), reference.csv_path(e), force=True)
        for c, e in zip(columns, reference.experiments, strict=True)
    ]
    return [*written, write_text(readme, reference.folder / "readme.md", force=True)]


def main(argv: list[str] | None = None) -> int:
    """``python -m tendonvib.fmus.reference [MODEL ...]``: regenerate the reference results (all models
    that have them by default); prints each file written.

    Parameters
    ----------
    argv : list of str or None, optional
        Modelica model names; None: ``sys.argv[1:]``; none given: every model of
        :data:`~tendonvib.fmus.build.MODELS` not in :data:`EXCLUDED`.

    Returns
    -------
    int
        The exit code, 0.
    """
    from tendonvib.fmus.build import MODELS

    models = list(argv if argv is not None else sys.argv[1:]) or [m for m in MODELS if m not in EXCLUDED]
    for model in models:
        for path in generate(model):
            print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
