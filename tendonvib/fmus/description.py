"""Write the FMI 2.0 ``modelDescription.xml`` and ``documentation/index.html`` of an
:class:`~tendonvib.fmus.ode.ExplicitODE`.

The value-reference layout matches ``shim/shim.h``: parameters, ``solver.maxStep``, inputs,
outputs, states, state derivatives (value reference = ScalarVariable index - 1). Every
parameter is ``tunable`` (the FMU takes a new value before continuous-time mode, in event mode
and between steps); an output that depends on the parameters only is ``discrete`` (it changes
only where a parameter is set); the states carry their ``nominal``. ``<UnitDefinitions>`` gives
each unit's SI base units and the display units people read (:data:`DISPLAY_UNITS`), and
``<DefaultExperiment>`` the model's step size and tolerance (:data:`DEFAULT_EXPERIMENTS`). A
model whose fastest mode makes explicit Euler unstable at any practical step says so in its
``description`` (:func:`euler_statement`).

``numberOfEventIndicators`` is the number of the model's ``when`` clauses
(:mod:`tendonvib.fmus.events`), 0 for a model without events.

``<ModelStructure>`` lists the true dependencies, the sparsity of CasADi's exact Jacobians:
``<Outputs>`` and ``<Derivatives>`` on states and inputs, with ``dependenciesKind``
(``constant``, ``tunable`` for a factor of parameters only, ``dependent``);
``<InitialUnknowns>`` (the same variables) also on the parameters.

The documentation (:func:`documentation`) is generated from the same sources as the models
README: the Modelica classes (their text, descriptions, units and ranges), the README itself
(its sections on the model, the source of every parameter and the reason of every range) and
the model's reference results.
"""

from __future__ import annotations

import datetime as _dt
import html
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from tendonvib.errors import ModelicaExportError
from tendonvib.fmus import modelica
from tendonvib.fmus.ode import ExplicitODE, Variable, format_unit, unit_factors

__all__ = [
    "EULER_PRACTICAL_STEP",
    "MAX_STEP_RANGE",
    "documentation",
    "documentation_sources",
    "model_description",
    "model_identifier",
]

#: Range of solver.maxStep, s: beyond 1e-9 a step of the DAQ's 50 us needs more than 5e4 substeps.
MAX_STEP_RANGE = (1e-9, 1.0)

SOURCE_FILES = ("fmi2_api.c", "fmu_state.c", "logging.c", "numerics.c", "events.c", "model_functions.c")

#: SI base-unit exponents of the unit symbols the models use.
BASE_UNITS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "A": {"A": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "F": {"kg": -1, "m": -2, "s": 4, "A": 2},
    "Hz": {"s": -1},
    "K": {"K": 1},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "Wb": {"kg": 1, "m": 2, "s": -2, "A": -1},
}

#: The unit people read instead of the SI one, and its factor (display value = factor x value):
#: positions in mm, masses in g and accelerometer sensitivities in mV/g (g = 9.80665 m/s2), as the
#: models README and the paper give them.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "m": ("mm", 1e3),
    "kg": ("g", 1e3),
    "V.s2/m": ("mV/g", 1e3 * 9.80665),
}


@dataclass(frozen=True)
class Experiment:
    """A model's ``<DefaultExperiment>``: ``step_size`` (s) and ``tolerance`` (relative)."""

    step_size: float
    tolerance: float
    stop_time: float = 1.0


#: The exported models' default experiments, so that fmpy's Model Exchange defaults (CVode at the
#: default tolerance, explicit Euler at the default step) stay within 1 % of the Co-Simulation
#: FMU on the reference inputs (the models README gives the measured errors; tests/test_fmi_defaults.py
#: checks them). The two models with the rod joint are stable under Euler only below 6 us
#: (:func:`euler_statement`): their step is the DAQ's 50 us, a Co-Simulation step.
DEFAULT_EXPERIMENTS: dict[str, Experiment] = {
    "Vibrator.Speaker": Experiment(2e-6, 1e-6),
    "Vibrator.EncoderSlide": Experiment(5e-5, 1e-6),
    "Vibrator.AccelerometerConditioning": Experiment(1e-5, 1e-6),
    "Vibrator.AnalogDoubleIntegrator": Experiment(1e-4, 1e-6),
    "Vibrator.VibratorWithEncoder": Experiment(5e-5, 1e-8),
    "Vibrator.TissueLoad": Experiment(2e-5, 1e-6),
    "Vibrator.VibratorOnTissue": Experiment(2e-6, 1e-6),
}
#: The default experiment of any other model.
OTHER_EXPERIMENT = Experiment(5e-5, 1e-6)

#: Explicit Euler needs steps below this one (s; 10^5 steps per simulated second) on a model
#: that is "unstable at any practical step".
EULER_PRACTICAL_STEP = 1e-5


def model_identifier(model_name: str) -> str:
    """C identifier of a model: the last part of its Modelica name (``Vibrator.Speaker`` -> ``Speaker``).

    Parameters
    ----------
    model_name : str
        Fully qualified Modelica class name.

    Returns
    -------
    str
        The FMU's ``modelIdentifier`` (its binary's and cache file's name).

    Examples
    --------
    >>> model_identifier("Vibrator.Speaker")
    'Speaker'
    """
    return model_name.split(".")[-1]


def default_experiment(model_name: str) -> Experiment:
    """The ``<DefaultExperiment>`` of a model (:data:`DEFAULT_EXPERIMENTS`)."""
    return DEFAULT_EXPERIMENTS.get(model_name, OTHER_EXPERIMENT)


# ------------------------------------------------------------------------------------------
# Explicit Euler's limit
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EulerLimit:
    """The largest stable step of explicit Euler on a model's linearisation, and the mode that
    sets it: Euler's step factor ``1 + h lambda`` stays inside the unit circle for
    ``h < -2 Re(lambda) / |lambda|^2`` = 2 zeta / omega_n."""

    step: float
    frequency_hz: float
    damping_ratio: float


def euler_limit(ode: ExplicitODE) -> EulerLimit | None:
    """Explicit Euler's stability limit on ``ode`` linearised at rest (None: no mode limits it)."""
    if not ode.states:
        return None
    eigenvalues = [lam for lam in np.linalg.eigvals(ode.linearize()[0]) if lam.real < 0]
    if not eigenvalues:
        return None
    lam = min(eigenvalues, key=lambda v: -2 * v.real / abs(v) ** 2)
    wn = abs(lam)
    return EulerLimit(float(-2 * lam.real / wn**2), float(wn / (2 * np.pi)), float(-lam.real / wn))


def euler_statement(ode: ExplicitODE) -> str:
    """The sentence on explicit Euler for a model it cannot run at a practical step, else ``""``."""
    limit = euler_limit(ode)
    if limit is None or limit.step >= EULER_PRACTICAL_STEP:
        return ""
    return (
        f"Explicit Euler (fixed-step Model Exchange) is stable only for steps below {limit.step * 1e6:.3g} us: "
        f"the fastest mode, {limit.frequency_hz:.4g} Hz with damping ratio {limit.damping_ratio:.3g}, needs "
        "h < 2 zeta / omega_n. Use a variable-step solver (CVode at the default tolerance) or Co-Simulation."
    )


# ------------------------------------------------------------------------------------------
# Units
# ------------------------------------------------------------------------------------------
def base_units(unit: str) -> dict[str, int]:
    """SI base-unit exponents of a unit (:data:`BASE_UNITS`); ValueError for an unknown symbol."""
    total: dict[str, int] = {}
    for symbol, exponent in unit_factors(unit).items():
        if symbol not in BASE_UNITS:
            raise ValueError(f"unit {unit!r}: {symbol!r} has no SI definition here (known: {', '.join(BASE_UNITS)})")
        for base, e in BASE_UNITS[symbol].items():
            total[base] = total.get(base, 0) + e * exponent
    return {base: e for base, e in total.items() if e}


def _unit_definitions(ode: ExplicitODE, variables: list[Variable]) -> str:
    """The <UnitDefinitions> of the units the variables use (each in its one spelling)."""
    lines = []
    for unit in sorted({v.unit for v in variables if v.unit} | {"s"}):
        try:
            canonical, base = format_unit(unit_factors(unit)), base_units(unit)
        except ValueError as exc:
            raise ModelicaExportError(ode.name, str(exc)) from None
        if canonical != unit:
            raise ModelicaExportError(ode.name, f"unit {unit!r} is spelled {canonical!r} elsewhere: use one spelling")
        attrs = "".join(f' {k}="{e}"' for k, e in base.items())
        display = DISPLAY_UNITS.get(unit)
        inner = f"\n      <BaseUnit{attrs}/>"
        if display:
            inner += f'\n      <DisplayUnit name={quoteattr(display[0])} factor="{display[1]!r}"/>'
        lines.append(f"    <Unit name={quoteattr(unit)}>{inner}\n    </Unit>")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------
# Variables
# ------------------------------------------------------------------------------------------
def _real(
    var: Variable,
    vr: int,
    causality: str,
    variability: str,
    start: float | None = None,
    initial: str | None = None,
    derivative: int | None = None,
) -> str:
    attrs = f' name={quoteattr(var.name)} valueReference="{vr}" causality="{causality}" variability="{variability}"'
    if initial:
        attrs += f' initial="{initial}"'
    if var.description:
        attrs += f" description={quoteattr(var.description)}"
    real = ""
    if var.unit:
        real += f" unit={quoteattr(var.unit)}"
        if var.unit in DISPLAY_UNITS:
            real += f" displayUnit={quoteattr(DISPLAY_UNITS[var.unit][0])}"
    if start is not None:
        real += f' start="{start!r}"'
    if var.min is not None:
        real += f' min="{var.min!r}"'
    if var.max is not None:
        real += f' max="{var.max!r}"'
    if var.nominal is not None:
        real += f' nominal="{var.nominal!r}"'
    if derivative is not None:
        real += f' derivative="{derivative}"'
    return f"    <ScalarVariable{attrs}>\n      <Real{real}/>\n    </ScalarVariable>"


@dataclass(frozen=True)
class _Layout:
    """1-based ScalarVariable index of the first input, output, state and state derivative
    (value reference = index - 1), in the order of ``shim/shim.h``."""

    first_input: int
    first_output: int
    first_state: int
    first_derivative: int

    @classmethod
    def of(cls, ode: ExplicitODE) -> _Layout:
        first_input = len(ode.parameters) + 2  # after the parameters and solver.maxStep
        first_output = first_input + len(ode.inputs)
        first_state = first_output + len(ode.outputs)
        return cls(first_input, first_output, first_state, first_state + len(ode.states))

    def index_of(self, kind: str, k: int) -> int:
        """Index of state or input ``k``."""
        return (self.first_state if kind == "state" else self.first_input) + k


def solver_max_step() -> Variable:
    """The ``solver.maxStep`` parameter every FMU has (after the model's parameters)."""
    return Variable(
        "solver.maxStep", "s", "Largest internal RK4 step of fmi2DoStep", min=MAX_STEP_RANGE[0], max=MAX_STEP_RANGE[1]
    )


def _scalar_variables(ode: ExplicitODE, max_step: float, layout: _Layout) -> list[str]:
    """The <ScalarVariable> elements in value-reference order: parameters, solver.maxStep, inputs,
    outputs, states, state derivatives."""
    parameter_outputs = ode.structure().parameter_outputs
    entries: list[tuple[Any, str, str, dict[str, Any]]]
    entries = [(p, "parameter", "tunable", {"start": p.start}) for p in ode.parameters]
    entries.append((solver_max_step(), "parameter", "tunable", {"start": max_step}))
    entries += [(u, "input", "continuous", {"start": 0.0}) for u in ode.inputs]
    entries += [
        (y, "output", "discrete" if fixed else "continuous", {})
        for y, fixed in zip(ode.outputs, parameter_outputs, strict=True)
    ]
    entries += [(x, "local", "continuous", {"start": x.start, "initial": "exact"}) for x in ode.states]
    entries += [
        (dx, "local", "continuous", {"derivative": layout.first_state + k}) for k, dx in enumerate(ode.derivatives)
    ]
    return [
        _real(var, vr, causality, variability, **attrs)
        for vr, (var, causality, variability, attrs) in enumerate(entries)
    ]


def _unknowns(layout: _Layout, first: int, dependencies: list, parameters: list | None = None) -> str:
    """<Unknown> elements with their true dependencies (and, without parameters, their kinds)."""
    lines = []
    for k, deps in enumerate(dependencies):
        deps = sorted(deps, key=lambda d: layout.index_of(d[0], d[1]))
        indices = [layout.index_of(kind, j) for kind, j, _ in deps]
        attrs = f' dependencies="{" ".join(map(str, indices))}"'
        if parameters is None:
            attrs += f' dependenciesKind="{" ".join(d[2] for d in deps)}"'
        else:  # initial unknowns: also the parameters (1-based index = value reference + 1)
            indices = sorted(indices + [j + 1 for j in parameters[k]])
            attrs = f' dependencies="{" ".join(map(str, indices))}"'
        lines.append(f'\n      <Unknown index="{first + k}"{attrs}/>')
    return "".join(lines)


def model_description(ode: ExplicitODE, guid: str, generation_tool: str, max_step: float) -> str:
    """The XML text of the model description.

    Parameters
    ----------
    ode : ExplicitODE
        The model.
    guid : str
        The FMU's GUID (the shim's header carries the same).
    generation_tool : str
        The ``generationTool`` attribute (``"tendonvib 0.1"``).
    max_step : float
        Start value of ``solver.maxStep``, s.

    Returns
    -------
    str
        The ``modelDescription.xml`` text.
    """
    ident = model_identifier(ode.name)
    layout = _Layout.of(ode)
    rows = _scalar_variables(ode, max_step, layout)
    assert len(rows) == layout.first_derivative + len(ode.derivatives) - 1
    structure = ode.structure()
    outputs_xml = _unknowns(layout, layout.first_output, structure.outputs)
    derivatives_xml = _unknowns(layout, layout.first_derivative, structure.derivatives)
    initial_xml = _unknowns(layout, layout.first_output, structure.outputs, structure.output_parameters) + _unknowns(
        layout, layout.first_derivative, structure.derivatives, structure.derivative_parameters
    )
    variables = [*ode.parameters, solver_max_step(), *ode.inputs, *ode.outputs, *ode.states, *ode.derivatives]
    sources = "".join(f'\n      <File name="{f}"/>' for f in SOURCE_FILES)
    common = (
        f'modelIdentifier="{ident}" canGetAndSetFMUstate="true" canSerializeFMUstate="true" '
        'canNotUseMemoryManagementFunctions="true" providesDirectionalDerivative="true"'
    )
    experiment = default_experiment(ode.name)
    text = " ".join(part for part in (ode.description, euler_statement(ode)) if part)
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(ode.name)} guid="{guid}"
  description={quoteattr(text)} generationTool={quoteattr(generation_tool)}
  generationDateAndTime="{now}" variableNamingConvention="structured" numberOfEventIndicators="{ode.nz}">
  <ModelExchange {common} completedIntegratorStepNotNeeded="false">
    <SourceFiles>{sources}
    </SourceFiles>
  </ModelExchange>
  <CoSimulation {common} canHandleVariableCommunicationStepSize="true">
    <SourceFiles>{sources}
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
{_unit_definitions(ode, variables)}
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Mode changes: initialisation, termination, reset, FMU state restored"/>
    <Category name="logStatusWarning" description="Warnings: settings the FMU ignores"/>
    <Category name="logStatusError"
      description="Errors: illegal call sequence, NULL argument, unknown value reference, non-finite value,
        refused step or FMU state (on by default)"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="{experiment.stop_time!r}" tolerance="{experiment.tolerance!r}"
    stepSize="{experiment.step_size!r}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>{outputs_xml}
    </Outputs>
    <Derivatives>{derivatives_xml}
    </Derivatives>
    <InitialUnknowns>{initial_xml}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


# ------------------------------------------------------------------------------------------
# Documentation
# ------------------------------------------------------------------------------------------
def _models_folder(sources) -> Path:
    """The folder of the Modelica sources (tendonvib's own ``models`` folder by default)."""
    return Path(sources) if sources is not None else modelica.MODELS_DIR


def documentation_sources(model_name: str, sources: Path | str | None = None) -> list[Path]:
    """The files a model's documentation is made from besides the Modelica sources: the models
    README and the model's reference results (readme and CSVs), those that exist.

    Parameters
    ----------
    model_name : str
        Fully qualified Modelica class name.
    sources : Path or str or None, optional
        Folder of ``.mo`` files; default tendonvib's own ``models`` folder.

    Returns
    -------
    list of Path
        The files, the README first.
    """
    folder = _models_folder(sources)
    reference = folder / "reference" / model_identifier(model_name)
    files = [folder / "README.md"] if (folder / "README.md").is_file() else []
    return files + (sorted(p for p in reference.iterdir() if p.is_file()) if reference.is_dir() else [])


def _inline(text: str) -> str:
    """Markdown inline markup as HTML: `code`, **bold**, *emphasis*, [links](url)."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for part in parts:
        if part.startswith("`") and part.endswith("`") and len(part) > 1:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
            continue
        part = html.escape(part, quote=False)
        part = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", part)
        part = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", part)
        part = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', part)
        out.append(part)
    return "".join(out)


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row."""
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def _table_html(lines: list[str]) -> str:
    """A Markdown table (header, rule, rows) as HTML."""
    header, rows = _cells(lines[0]), [_cells(line) for line in lines[2:]]
    head = "".join(f"<th>{_inline(c)}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>\n" for row in rows)
    return f"<table>\n<tr>{head}</tr>\n{body}</table>"


def _blocks(lines: list[str]):
    """Markdown block elements as (kind, lines): heading, code, indented, table, list, paragraph."""
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif line.startswith("```"):
            end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("```")), len(lines))
            yield "code", lines[i + 1 : end]
            i = end + 1
        else:
            kind = (
                "heading"
                if line.startswith("#")
                else "indented"
                if line.startswith("    ")
                else "table"
                if line.startswith("|")
                else "list"
                if re.match(r"(- |\d+\. )", line)
                else "paragraph"
            )
            j = i + 1
            while kind != "heading" and j < len(lines) and lines[j].strip() and not lines[j].startswith("```"):
                if kind in ("table", "indented") and not lines[j].startswith("|" if kind == "table" else "    "):
                    break
                if kind == "paragraph" and (lines[j].startswith(("#", "|")) or re.match(r"(- |\d+\. )", lines[j])):
                    break
                j += 1
            yield kind, lines[i:j]
            i = j


def markdown_html(text: str, skip_parameter_tables: bool = False) -> str:
    """A Markdown text (the subset the models README and the reference readmes use) as HTML."""
    out = []
    for kind, lines in _blocks(text.splitlines()):
        if kind == "heading":
            level = min(len(lines[0]) - len(lines[0].lstrip("#")) + 1, 6)
            out.append(f"<h{level}>{_inline(lines[0].lstrip('#').strip())}</h{level}>")
        elif kind in ("code", "indented"):
            code = "\n".join(line[4:] if kind == "indented" else line for line in lines)
            out.append(f"<pre>{html.escape(code)}</pre>")
        elif kind == "table":
            if not (skip_parameter_tables and _cells(lines[0])[0].lower() == "parameter"):
                out.append(_table_html(lines))
        elif kind == "list":
            items: list[str] = []
            current: list[str] = []
            for line in lines:
                if re.match(r"(- |\d+\. )", line) and current:
                    items.append(" ".join(current))
                    current = []
                current.append(re.sub(r"^(- |\d+\. )", "", line).strip())
            items.append(" ".join(current))
            tag = "ol" if re.match(r"\d+\. ", lines[0]) else "ul"
            out.append(f"<{tag}>" + "".join(f"<li>{_inline(item)}</li>" for item in items) + f"</{tag}>")
        else:
            out.append(f"<p>{_inline(' '.join(line.strip() for line in lines))}</p>")
    return "\n".join(out)


@dataclass(frozen=True)
class _Readme:
    """The models README: its sections (heading level, heading, text) and what its tables say
    of each parameter: its source (by the class whose section lists it) and its range's reason."""

    sections: list[tuple[int, str, str]]
    sources: dict[str, dict[str, str]]
    ranges: dict[str, tuple[float | None, float | None, str]]

    @classmethod
    def read(cls, path: Path) -> _Readme:
        if not path.is_file():
            return cls([], {}, {})
        sections: list[tuple[int, str, list[str]]] = [(0, "", [])]
        for line in path.read_text(encoding="utf-8").splitlines():
            match = re.match(r"(#+) (.*)", line)
            if match:
                sections.append((len(match.group(1)), match.group(2), []))
            else:
                sections[-1][2].append(line)
        texts = [(level, heading, "\n".join(body)) for level, heading, body in sections]
        sources: dict[str, dict[str, str]] = {}
        ranges: dict[str, tuple[float | None, float | None, str]] = {}
        for _, heading, body in texts:
            for header, rows in _tables(body):
                names = [c.lower() for c in header]
                for row in rows:
                    params = re.findall(r"`([^`]+)`", row[0])
                    if names[:1] == ["parameter"] and "source" in names:
                        for owner in re.findall(r"`(Vibrator\.\w+)`", heading) or [""]:
                            sources.setdefault(owner, {}).update(dict.fromkeys(params, row[names.index("source")]))
                    if names[:3] == ["parameters", "min", "max"]:
                        bounds = (_number(row[1]), _number(row[2]), row[-1])
                        ranges.update(dict.fromkeys(params, bounds))
        return cls(texts, sources, ranges)

    def about(self, classes: list[str]) -> str:
        """The Markdown of every section whose heading names one of ``classes``, with its subsections."""
        out, level = [], 0
        for depth, heading, body in self.sections:
            if level and depth > level:
                out.append(f"{'#' * depth} {heading}\n{body}")
                continue
            level = 0
            if any(f"`{c}`" in heading for c in classes):
                level = depth
                out.append(f"{'#' * depth} {heading}\n{body}")
        return "\n".join(out)


def _tables(text: str):
    """The tables of a Markdown text, as (header cells, rows of cells)."""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("|") and i + 1 < len(lines) and re.match(r"\|[-| :]+\|$", lines[i + 1].strip()):
            j = i + 2
            while j < len(lines) and lines[j].startswith("|"):
                j += 1
            yield _cells(lines[i]), [_cells(line) for line in lines[i + 2 : j]]
            i = j
        else:
            i += 1


def _number(cell: str) -> float | None:
    """A number of a ranges table (``—`` for none; a Unicode minus allowed)."""
    text = cell.replace("−", "-").strip()
    return None if text in ("", "—", "-") else float(text)


def _package_and_class(library, model_name: str):
    """The pymoca node of the model's package (the library for a top-level class) and its class."""
    package, _, name = model_name.rpartition(".")
    node = library
    for part in package.split(".") if package else ():
        node = node.classes[part]
    return package, node, node.classes[name]


def _component_classes(model_name: str, sources) -> dict[str, str]:
    """Component name -> class name, for the model's components that are classes of its own package."""
    package, node, cls = _package_and_class(modelica.parse_library(modelica.source_files(sources)), model_name)
    prefix = f"{package}." if package else ""
    return {name: prefix + s.type.name for name, s in cls.symbols.items() if s.type.name in node.classes}


def _class_text(class_name: str, sources) -> str:
    """The Modelica text of a class, from its declaration to its ``end``."""
    name = re.escape(class_name.rpartition(".")[2])
    pattern = re.compile(
        rf"^[ \t]*(?:partial\s+)?(?:model|block|class)\s+{name}\b.*?^[ \t]*end\s+{name}\s*;", re.S | re.M
    )
    for path in modelica.source_files(sources):
        match = pattern.search(path.read_text(encoding="utf-8"))
        if match:
            lines = match.group(0).splitlines()
            indent = len(lines[0]) - len(lines[0].lstrip())
            return "\n".join(line[indent:] for line in lines)
    return ""


def _owned(name: str, components: dict[str, str], model_name: str) -> tuple[str, str]:
    """(class, parameter name in that class) of a parameter: a component's for ``component.x``."""
    head, _, rest = name.partition(".")
    return (components[head], rest) if rest and head in components else (model_name, name)


def _row(cells) -> str:
    """An HTML table row of already formatted cells."""
    return "<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def _table(header: list[str], rows: list[str]) -> str:
    """An HTML table of a header and rows made by :func:`_row`."""
    return "<table>\n<tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr>\n" + "\n".join(rows) + "\n</table>"


def _value(value: float | None, unit: str, display: bool = True) -> str:
    """A value with its unit, and (``display``) in the display unit if the unit has one."""
    if value is None:
        return "—"
    text = f"{value:.6g} {html.escape(unit)}".strip()
    if display and unit in DISPLAY_UNITS and value != 0:
        name, factor = DISPLAY_UNITS[unit]
        text += f" ({value * factor:.6g} {html.escape(name)})"
    return text


def _usage_html(ode: ExplicitODE, max_step: float) -> str:
    """How to run the FMU: its default experiment, its Co-Simulation numerics, Model Exchange's
    nominals and events, and what explicit Euler does on it."""
    experiment = default_experiment(ode.name)
    statement = euler_statement(ode)
    measured = ode.name in DEFAULT_EXPERIMENTS
    euler = statement or (
        f"Explicit Euler at the default step (an output interval of {experiment.step_size:g} s: fmpy's Euler "
        "takes one step per output interval) stays within 1 % of Co-Simulation on the reference inputs."
        if measured
        else "The default step was not measured against Co-Simulation for this model."
    )
    numerics = (
        "a linear model: <code>fmi2DoStep</code> is its exact zero-order-hold discretisation, at any step"
        if ode.is_linear
        else f"<code>fmi2DoStep</code> integrates with RK4 in substeps of at most <code>solver.maxStep</code> "
        f"(default {max_step:.3g} s)"
    )
    items = [
        f"Default experiment: stop time {experiment.stop_time:g} s, step {experiment.step_size:g} s, "
        f"relative tolerance {experiment.tolerance:g}.",
        f"Co-Simulation: {numerics}; the inputs are held over each step. A step that would end past a stop time "
        "given to <code>fmi2SetupExperiment</code> is refused.",
        "Model Exchange: the states declare their nominal values, so CVode's absolute tolerance (the relative "
        "tolerance times the nominals) fits each state's scale. <code>fmi2CompletedIntegratorStep</code> asks for "
        "an event when an input changed after the last evaluation of the derivatives, so that an integrator that "
        "sets the inputs only at its output points restarts there.",
        html.escape(euler),
    ]
    return "<h2>Using the FMU</h2>\n<ul>" + "".join(f"<li>{item}</li>" for item in items) + "</ul>"


def _interface_html(ode: ExplicitODE) -> str:
    """The inputs and outputs, and the states with their start and nominal values."""
    fixed = ode.structure().parameter_outputs
    ports = [(u, "input", "continuous") for u in ode.inputs] + [
        (y, "output", "discrete (parameters only)" if f else "continuous")
        for y, f in zip(ode.outputs, fixed, strict=True)
    ]
    rows = [
        _row([f"<code>{html.escape(v.name)}</code>", kind, var, html.escape(v.unit), html.escape(v.description)])
        for v, kind, var in ports
    ]
    states = [
        _row(
            [
                f"<code>{html.escape(x.name)}</code>",
                html.escape(x.unit),
                _value(x.start, x.unit),
                _value(x.nominal if x.nominal is not None else 1.0, x.unit),
                html.escape(x.description),
            ]
        )
        for x in ode.states
    ]
    return (
        "<h2>Interface</h2>\n"
        + _table(["variable", "causality", "variability", "unit", "description"], rows)
        + "\n<h2>States</h2>\n"
        + _table(["state", "unit", "start", "nominal", "description"], states)
    )


def _parameters_html(ode: ExplicitODE, max_step: float, readme: _Readme, components: dict[str, str]) -> str:
    """Every parameter with its start value, declared range and its reason, and its source."""
    rows = []
    for p in [*ode.parameters, solver_max_step()]:
        owner, local = _owned(p.name, components, ode.name)
        source = readme.sources.get(owner, {}).get(local)
        reason = readme.ranges.get(local, (None, None, ""))[2]
        if p.name == "solver.maxStep":
            source = "the exporter: min(50 µs, 0.2 / ρ(A)), so that |λ| h ≤ 0.2 on the fastest mode"
            reason = "beyond 1e-9 s a 50-µs step needs more than 5·10⁴ substeps"
        start = max_step if p.name == "solver.maxStep" else p.start
        bounds = f"[{_value(p.min, p.unit, False)}, {_value(p.max, p.unit, False)}]"
        rows.append(
            _row(
                [
                    f"<code>{html.escape(p.name)}</code>",
                    _value(start, p.unit),
                    bounds,
                    _inline(reason),
                    html.escape(p.description),
                    _inline(source) if source else "—",
                ]
            )
        )
    header = ["parameter", "start value", "declared range", "why this range", "description", "source"]
    return "<h2>Parameters</h2>\n<p>Every parameter is tunable.</p>\n" + _table(header, rows)


def _equations_html(ode: ExplicitODE, sources, components: dict[str, str], reference: Path) -> str:
    """The Modelica text of the model and of its components of the same package, and the
    transfer functions of its reference results."""
    out = ["<h2>Equations</h2>"]
    for name in dict.fromkeys([ode.name, *components.values()]):
        out.append(
            f"<h3>Modelica: <code>{html.escape(name)}</code></h3>\n<pre>{html.escape(_class_text(name, sources))}</pre>"
        )
    readme = reference / "readme.md"
    if readme.is_file():
        out.append(markdown_html(_section(readme.read_text(encoding="utf-8"), "Transfer functions")))
    return "\n".join(out)


def _section(text: str, heading: str) -> str:
    """The ``## heading`` section of a Markdown text, heading included ("" if there is none)."""
    match = re.search(rf"^## {re.escape(heading)}\n.*?(?=^## |\Z)", text, re.S | re.M)
    return match.group(0) if match else ""


def _reference_html(ode: ExplicitODE, reference: Path) -> str:
    """The reference experiments, a link to each CSV and its outputs' peaks, or that there are none."""
    readme = reference / "readme.md"
    if not readme.is_file():
        return (
            "<h2>Reference results</h2>\n<p>This model has no reference results in "
            f"<code>reference/{html.escape(model_identifier(ode.name))}/</code>: its response is not that of a "
            "transfer function.</p>"
        )
    rows = []
    outputs = [y.name for y in ode.outputs]
    for csv in sorted(reference.glob("*.csv")):
        data = np.genfromtxt(csv, delimiter=",", names=True)
        assert data.dtype.names is not None  # names=True: the header's
        peaks = ", ".join(
            f"{html.escape(n)} {float(np.max(np.abs(data[n]))):.4g}" for n in outputs if n in data.dtype.names
        )
        rows.append(_row([f'<a href="{html.escape(csv.name)}">{html.escape(csv.name)}</a>', str(len(data)), peaks]))
    table = _table(["file", "rows", "peak |output| (SI units)"], rows)
    return (
        "<h2>Reference results</h2>\n"
        + markdown_html(_section(readme.read_text(encoding="utf-8"), "Experiments"))
        + "\n"
        + table
    )


_STYLE = (
    "body{font-family:sans-serif;max-width:72em;margin:2em auto;line-height:1.4}"
    "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:0.2em 0.5em;text-align:left;"
    "vertical-align:top}pre{background:#f4f4f4;padding:0.5em;overflow-x:auto}"
)


def documentation(ode: ExplicitODE, max_step: float, sources: Path | str | None = None) -> dict[str, str]:
    """The files of the FMU's ``documentation/`` folder: ``index.html`` (the model, its use, its
    interface and states, its parameters with their sources and ranges, its equations, its
    reference results and the models README's sections on it) and the reference CSVs it links.

    Parameters
    ----------
    ode : ExplicitODE
        The model.
    max_step : float
        Default of ``solver.maxStep``, s.
    sources : Path or str or None, optional
        Folder of ``.mo`` files; default tendonvib's own ``models`` folder.

    Returns
    -------
    dict
        File name -> text.
    """
    folder = _models_folder(sources)
    readme = _Readme.read(folder / "README.md")
    components = _component_classes(ode.name, sources)
    reference = folder / "reference" / model_identifier(ode.name)
    about = readme.about([ode.name, *components.values()])
    parts = [
        f"<h1>{html.escape(ode.name)}</h1>",
        f"<p>{html.escape(ode.description)}</p>",
        _usage_html(ode, max_step),
        _interface_html(ode),
        _parameters_html(ode, max_step, readme, components),
        _equations_html(ode, sources, components, reference),
        _reference_html(ode, reference),
        "<h2>From the models README</h2>\n" + markdown_html(about, skip_parameter_tables=True) if about else "",
    ]
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(ode.name)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        + "\n".join(p for p in parts if p)
        + "\n</body>\n</html>\n"
    )
    csvs = sorted(reference.glob("*.csv")) if reference.is_dir() else []
    return {"index.html": page, **{p.name: p.read_text(encoding="utf-8") for p in csvs}}
