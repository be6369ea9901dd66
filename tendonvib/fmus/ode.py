"""Reduce a flattened DAE to an explicit ODE ``xdot = f(x, u, p, t)``, ``y = g(x, u, p, t)``.

The DAEs of lumped circuits and mechanics are affine in the unknowns ``w = [der(x); z]``
(``r(w) = J w + r0``), up to explicit nonlinear chains such as smoothed friction. The reduction
checks that ``J`` is structurally regular (``casadi.sprank``: a structurally singular Jacobian means a
higher-index or ill-posed model), then solves ``J w = -r0`` symbolically block by block in the
block-triangular (Dulmage-Mendelsohn) order of ``J``, so that the many trivial connection
equations cost one division each instead of a dense symbolic factorisation. The ``when``
clauses' indicators and reinit values (:mod:`tendonvib.fmus.events`) are carried through the
same substitutions as extra outputs and become ``tv_z`` and ``tv_reset``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from tendonvib.errors import ModelicaExportError
from tendonvib.fmus import events as events_module
from tendonvib.fmus.modelica import FlatModel, Metadata

__all__ = ["ExplicitODE", "Structure", "Variable", "format_unit", "reduce_to_ode", "unit_factors"]


@dataclass
class Variable:
    """One interface variable of an explicit ODE model.

    Parameters
    ----------
    name : str
        Flattened Modelica name (``speaker.x_cone``).
    unit : str, optional
        Modelica unit string (``"m/s2"``).
    description : str, optional
        The variable's description string.
    start : float, optional
        Start value, in ``unit`` (a parameter's value).
    min, max : float or None, optional
        The declared range, in ``unit``; None where not declared.
    nominal : float or None, optional
        A state's scale, in ``unit``, or None.
    """

    name: str
    unit: str = ""
    description: str = ""
    start: float = 0.0
    min: float | None = None
    max: float | None = None
    nominal: float | None = None


@dataclass
class Structure:
    """Which states and inputs each derivative and output depends on (structurally).

    Parameters
    ----------
    derivatives, outputs : list of list of (str, int, str)
        ``derivatives[k]`` and ``outputs[k]`` list ``(kind, index, dependency_kind)`` with kind
        ``"state"`` or ``"input"`` and dependency_kind as FMI 2.0's ``dependenciesKind``:
        ``"constant"`` (a numeric factor), ``"tunable"`` (a factor that depends on parameters
        only) or ``"dependent"`` (nonlinear).
    derivative_parameters, output_parameters : list of list of int
        ``*_parameters[k]`` lists the parameter indices.
    jxu_depends_on_xut : bool
        Whether ``d[f; g]/d[x; u]`` depends on the states, inputs or time.
    jp_depends_on_xut : bool
        Whether ``d[f; g]/dp`` depends on the states, inputs or time.
    depends_on_time : bool
        Whether ``[f; g]`` depends on time.
    parameter_outputs : list of bool
        ``parameter_outputs[k]`` is True for an output that depends on the parameters only (no
        state, input or time): its value changes only where a parameter is set.
    """

    derivatives: list[list[tuple[str, int, str]]]
    outputs: list[list[tuple[str, int, str]]]
    derivative_parameters: list[list[int]]
    output_parameters: list[list[int]]
    jxu_depends_on_xut: bool
    jp_depends_on_xut: bool
    depends_on_time: bool
    parameter_outputs: list[bool]


@dataclass
class ExplicitODE:
    """An explicit ODE model, ready for code generation.

    ``f(x, u, p, t)`` returns ``der(x)``; ``g(x, u, p, t)`` returns the outputs ``y``. A model
    with ``when`` clauses (:mod:`tendonvib.fmus.events`) has ``z(x, u, p, t)``, its event
    indicators (condition k is ``z_k > 0``), and ``reset(x, u, p, t, fired)``, the states after
    the reinits of the clauses with ``fired_k = 1``; ``events`` holds their Modelica text.

    Parameters
    ----------
    name : str
        Fully qualified Modelica class name.
    states, inputs, outputs, parameters : list of Variable
        The interface, in the order of ``x``, ``u``, ``y`` and ``p``.
    f, g : casadi.Function
        ``f(x, u, p, t)`` -> ``der(x)``; ``g(x, u, p, t)`` -> ``y``.
    description : str, optional
        The class's description string.
    derivatives : list of Variable, optional
        ``der(x)`` of each state, with its unit per second.
    abc : casadi.Function or None, optional
        ``tv_abc(p) = (A, B, c)`` with ``xdot = A(p) x + B(p) u + c(p)`` for a linear model
        without events, else None.
    events : list of str, optional
        The ``when`` clauses' Modelica text.
    z, reset : casadi.Function or None, optional
        ``tv_z`` and ``tv_reset`` as above; None without events.
    """

    name: str
    states: list[Variable]
    inputs: list[Variable]
    outputs: list[Variable]
    parameters: list[Variable]
    f: ca.Function
    g: ca.Function
    description: str = ""
    derivatives: list[Variable] = field(default_factory=list)
    abc: ca.Function | None = None
    events: list[str] = field(default_factory=list)
    z: ca.Function | None = None
    reset: ca.Function | None = None

    @property
    def nz(self) -> int:
        """Number of event indicators (one per ``when`` clause)."""
        return len(self.events)

    @property
    def is_linear(self) -> bool:
        """True for ``xdot = A(p) x + B(p) u + c(p)`` without events: the FMU then steps by exact ZOH
        discretisation (a model with events steps by RK4, which locates them)."""
        return self.abc is not None

    def linearize(self, parameters: dict[str, float] | None = None):
        """State-space matrices ``(A, B, C, D)`` at x = 0, u = 0 (exact for a linear model).

        Parameters
        ----------
        parameters : dict or None, optional
            Parameter name -> value, in the parameter's unit, in place of its start value.

        Returns
        -------
        tuple of numpy.ndarray
            ``(A, B, C, D)``, in the units of the states, inputs and outputs (per second for
            ``A`` and ``B``).

        Raises
        ------
        KeyError
            A name of ``parameters`` is no parameter of the model.
        """
        p = self.parameter_vector(parameters)
        x = ca.SX.sym("x", len(self.states))
        u = ca.SX.sym("u", len(self.inputs))
        t = ca.SX.sym("t")
        fx = self.f(x, u, p, t)
        gx = self.g(x, u, p, t)
        jac = ca.Function(
            "linearization", [x, u, t], [ca.jacobian(fx, x), ca.jacobian(fx, u), ca.jacobian(gx, x), ca.jacobian(gx, u)]
        )
        zeros = (np.zeros(len(self.states)), np.zeros(len(self.inputs)), 0.0)
        return tuple(np.array(m, dtype=float) for m in jac(*zeros))

    def _symbols(self):
        x = ca.SX.sym("x", len(self.states))
        u = ca.SX.sym("u", len(self.inputs))
        p = ca.SX.sym("p", len(self.parameters))
        t = ca.SX.sym("t")
        fg = ca.vertcat(self.f(x, u, p, t), self.g(x, u, p, t))
        return x, u, p, t, fg

    def jacobians(self) -> tuple[ca.Function, ca.Function]:
        """Exact Jacobians of ``[f; g]`` for code generation, both dense and column-major.

        ``tv_jxu(x, u, p, t)`` is ``d[f; g]/d[x; u]``, (nx + ny) x (nx + nu); ``tv_jp(x, u, p, t)``
        is ``d[f; g]/dp``, (nx + ny) x np. The FMU's ``fmi2GetDirectionalDerivative`` multiplies
        columns of them with the seed.
        """
        x, u, p, t, fg = self._symbols()
        jxu = ca.densify(ca.jacobian(fg, ca.vertcat(x, u)))
        jp = ca.densify(ca.jacobian(fg, p))
        return (
            ca.Function("tv_jxu", [x, u, p, t], [jxu], ["x", "u", "p", "t"], ["jxu"]),
            ca.Function("tv_jp", [x, u, p, t], [jp], ["x", "u", "p", "t"], ["jp"]),
        )

    def structure(self) -> Structure:
        """Structural dependencies of the derivatives and outputs (CasADi's Jacobian sparsity)."""
        x, u, p, t, fg = self._symbols()
        nx = len(self.states)
        xut = ca.vertcat(x, u, t)
        jxu = ca.jacobian(fg, ca.vertcat(x, u))
        jp = ca.jacobian(fg, p)
        rows: list[list[tuple[str, int, str]]] = [[] for _ in range(fg.shape[0])]
        for row, col in zip(*jxu.sparsity().get_triplet(), strict=True):
            entry = jxu[row, col]
            if entry.is_constant():
                kind = "constant"
            elif not ca.depends_on(entry, xut):
                kind = "tunable"  # a function of the (tunable) parameters only
            else:
                kind = "dependent"
            known = ("state", col) if col < nx else ("input", col - nx)
            rows[row].append((*known, kind))
        param_rows: list[list[int]] = [[] for _ in range(fg.shape[0])]
        for row, col in zip(*jp.sparsity().get_triplet(), strict=True):
            param_rows[row].append(col)
        return Structure(
            derivatives=rows[:nx],
            outputs=rows[nx:],
            derivative_parameters=param_rows[:nx],
            output_parameters=param_rows[nx:],
            jxu_depends_on_xut=bool(ca.depends_on(jxu, xut)),
            jp_depends_on_xut=bool(ca.depends_on(jp, xut)),
            depends_on_time=bool(ca.depends_on(fg, t)),
            parameter_outputs=[not rows[nx + k] and not ca.depends_on(fg[nx + k], t) for k in range(len(self.outputs))],
        )

    def parameter_vector(self, parameters: dict[str, float] | None = None) -> np.ndarray:
        """Start values of the parameters with ``parameters`` applied.

        Parameters
        ----------
        parameters : dict or None, optional
            Parameter name -> value, in the parameter's unit.

        Returns
        -------
        numpy.ndarray
            ``p``, in the order of :attr:`parameters`.

        Raises
        ------
        KeyError
            A name of ``parameters`` is no parameter of the model.
        """
        values = {v.name: v.start for v in self.parameters}
        for name, value in (parameters or {}).items():
            if name not in values:
                raise KeyError(f"model {self.name} has no parameter {name!r}")
            values[name] = float(value)
        return np.array([values[v.name] for v in self.parameters], dtype=float)


def _numeric(value) -> float | None:
    if isinstance(value, (ca.MX, ca.SX)):
        if value.is_constant():
            return float(ca.DM(ca.evalf(value)))
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number


def _variable(name: str, metadata: dict[str, Metadata], start: float = 0.0) -> Variable:
    info = metadata.get(name, Metadata())
    return Variable(name=name, unit=info.unit, description=info.description, start=start, min=info.min, max=info.max)


def _short(expr, limit: int = 120) -> str:
    text = str(expr)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def reduce_to_ode(flat: FlatModel) -> ExplicitODE:
    """Turn a :class:`FlatModel` into an :class:`ExplicitODE`.

    Parameters
    ----------
    flat : FlatModel
        The flattened model (:func:`tendonvib.fmus.modelica.flatten`).

    Returns
    -------
    ExplicitODE
        The model, checked finite at its start values.

    Raises
    ------
    ModelicaExportError
        If the model is unbalanced, not affine in its derivatives and algebraic variables,
        structurally singular, has a parameter without a value or a self-referencing modifier.
    """
    m, name = flat.dae, flat.name
    _check_balanced(m, name)
    free, dependent = _split_parameters(m, name)
    residual = ca.vertcat(*m.equations)
    output_names, y_expr = _outputs(m, name)
    events = events_module.translate(flat.whens, m, name)
    event_rows = [e.indicator for e in events] + [value for e in events for _, _, value in e.reinits]
    y_expr = ca.vertcat(y_expr, *event_rows)
    residual, y_expr = _bind_parameters(residual, y_expr, dependent, m.constants, name)
    sx_fun = _expanded(m, residual, y_expr, _sym([q for q, _ in free]), name)
    unknown_names = [v.symbol.name() for v in m.der_states] + [v.symbol.name() for v in m.alg_states]
    f, g, abc, event_fun = _explicit_functions(sx_fun, unknown_names, m.equations, name, len(output_names))
    z, reset = _event_functions(events, event_fun, len(m.states))
    md = flat.metadata
    states = [_variable(v.symbol.name(), md, _numeric(v.start) or 0.0) for v in m.states]
    for state, v in zip(states, m.states, strict=True):
        state.nominal = _nominal(v, name)
    ode = ExplicitODE(
        name=name,
        states=states,
        derivatives=[_derivative_of(s) for s in states],
        inputs=[_variable(v.symbol.name(), md) for v in m.inputs],
        outputs=[_variable(o, md) for o in output_names],
        parameters=[_variable(q.symbol.name(), md, value) for q, value in free],
        f=f,
        g=g,
        description=flat.description,
        abc=abc if not events else None,
        events=[e.text for e in events],
        z=z,
        reset=reset,
    )
    _check_finite_at_start(ode)
    return ode


def _sym(variables):
    return ca.vertcat(*[v.symbol for v in variables]) if variables else ca.MX(0, 1)


def _check_balanced(m, name: str) -> None:
    """As many equations as derivatives and algebraic unknowns, and no delay()."""
    n_eq = len(m.equations)
    n_unknown = len(m.der_states) + len(m.alg_states)
    if n_eq != n_unknown:
        raise ModelicaExportError(name, f"the model is unbalanced: {n_eq} equations for {n_unknown} unknowns")
    if m.delay_states:
        raise ModelicaExportError(name, "delay() is not supported")


def _split_parameters(m, name: str) -> tuple[list, list]:
    """The parameters with a numeric binding, tunable, as ``(parameter, value)``; and the others,
    bound to expressions of them."""
    free, dependent = [], []
    for p in m.parameters:
        number = _numeric(p.value)
        if number is None and isinstance(p.value, ca.MX):
            if ca.depends_on(p.value, p.symbol):
                raise ModelicaExportError(
                    name, f"parameter {p.symbol.name()} is bound to itself (a modifier refers to its own name)"
                )
            dependent.append(p)
        elif number is None or np.isnan(number):
            raise ModelicaExportError(name, f"parameter {p.symbol.name()} has no value")
        else:
            free.append((p, number))
    return free, dependent


def _outputs(m, name: str) -> tuple[list[str], ca.MX]:
    """The outputs' names and their expression: each a state, derivative, algebraic variable or
    input, or (with its sign) an alias of one."""
    pick = {v.symbol.name(): v.symbol for v in [*m.states, *m.der_states, *m.alg_states, *m.inputs]}
    output_names = [o if isinstance(o, str) else o.symbol.name() for o in m.outputs]
    outputs_expr = []
    for out_name in output_names:
        canonical, sign = m.alias_relation.canonical_signed(out_name)
        if out_name in pick:
            outputs_expr.append(pick[out_name])
        elif canonical in pick:
            outputs_expr.append(sign * pick[canonical])
        else:
            raise ModelicaExportError(name, f"output {out_name} is not determined by any equation")
    return output_names, ca.vertcat(*outputs_expr) if outputs_expr else ca.MX(0, 1)


def _bind_parameters(residual: ca.MX, y_expr: ca.MX, dependent: list, constants: list, name: str):
    """The residual and the outputs with the dependent parameters and the constants replaced by
    their bindings, again until none is left (a binding may use another)."""
    known_vals = [ca.MX(_numeric(c.value)) if _numeric(c.value) is not None else c.value for c in constants]
    dep_syms = [p.symbol for p in dependent] + [c.symbol for c in constants]
    dep_vals = [p.value for p in dependent] + known_vals
    for _ in range(len(dep_syms) + 1):
        if not dep_syms or not ca.depends_on(ca.vertcat(residual, y_expr), ca.vertcat(*dep_syms)):
            return residual, y_expr
        residual, y_expr = ca.substitute([residual, y_expr], dep_syms, dep_vals)
    raise ModelicaExportError(name, "the parameter bindings form a cycle")


def _expanded(m, residual: ca.MX, y_expr: ca.MX, p: ca.MX, name: str) -> ca.Function:
    """``r(der(x), z, x, u, p, t)`` and ``y(...)`` as one SX function (every operation expanded)."""
    xd, z, x, u = _sym(m.der_states), _sym(m.alg_states), _sym(m.states), _sym(m.inputs)
    mx_fun = ca.Function("r", [xd, z, x, u, p, m.time], [residual, y_expr])
    try:
        return mx_fun.expand()
    except RuntimeError as exc:
        raise ModelicaExportError(name, f"an equation uses an operation that cannot be expanded: {exc}") from exc


def _explicit_functions(sx_fun: ca.Function, unknown_names: list[str], equations: list, name: str, ny: int):
    """``tv_f(x, u, p, t)`` (der(x)) and ``tv_g(x, u, p, t)`` (y: the first ``ny`` rows of the
    second output of ``sx_fun``), with der(x) and z solved from ``r = 0``; ``tv_abc`` of a linear
    model (None otherwise); and the rows after ``ny`` (the events' expressions) as a function of
    ``(x, u, p, t)``."""
    nx, nz, nu, npar = (sx_fun.size1_in(k) for k in (2, 1, 3, 4))  # x, z, u, p
    W = ca.SX.sym("w", nx + nz)
    X, U, P, T = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", npar), ca.SX.sym("t")
    r_sx, y_sx = sx_fun(W[:nx], W[nx:], X, U, P, T)
    solution = _solve_unknowns(r_sx, W, unknown_names, equations, name)
    xdot = solution[:nx]
    y_all = ca.substitute(y_sx, W, solution)
    y = y_all[:ny]
    f = ca.Function("tv_f", [X, U, P, T], [xdot], ["x", "u", "p", "t"], ["xdot"])
    g = ca.Function("tv_g", [X, U, P, T], [y], ["x", "u", "p", "t"], ["y"])
    rows = ca.Function("tv_event_rows", [X, U, P, T], [y_all[ny:]])
    return f, g, _linear_form(xdot, X, U, P, T), rows


def _event_functions(events: list, rows: ca.Function, nx: int):
    """``tv_z(x, u, p, t)``, the event indicators, and ``tv_reset(x, u, p, t, fired)``, the states
    after the reinits of every clause k with ``fired_k > 0.5`` (all computed from the states
    before the event); (None, None) without events."""
    if not events:
        return None, None
    nz = len(events)
    X, U, P, T = (ca.SX.sym(n, rows.size1_in(i)) for i, n in enumerate("xupt"))
    fired = ca.SX.sym("fired", nz)
    values = rows(X, U, P, T)
    x_new = [X[i] for i in range(nx)]
    row = nz
    for k, event in enumerate(events):
        for index, sign, _ in event.reinits:
            x_new[index] = ca.if_else(fired[k] > 0.5, sign * values[row], x_new[index])
            row += 1
    z = ca.Function("tv_z", [X, U, P, T], [values[:nz]], ["x", "u", "p", "t"], ["z"])
    reset = ca.Function("tv_reset", [X, U, P, T, fired], [ca.vertcat(*x_new)], ["x", "u", "p", "t", "fired"], ["x1"])
    return z, reset


def _solve_unknowns(r_sx: ca.SX, W: ca.SX, unknown_names: list[str], equations: list, name: str) -> ca.SX:
    """The unknowns ``W = [der(x); z]`` that solve ``r_sx = 0``; refused if its Jacobian is
    structurally singular or a block is nonlinear in the unknowns it determines."""
    jac = ca.jacobian(r_sx, W)
    n = W.shape[0]
    rank = ca.sprank(jac)
    if rank < n:
        unused = [unknown_names[j] for j in range(n) if jac[:, j].nnz() == 0]
        detail = f"; variables in no equation: {', '.join(unused[:5])}" if unused else ""
        raise ModelicaExportError(
            name,
            f"the system is structurally singular (structural rank {rank} of {n}; "
            f"higher index or an under-determined subsystem){detail}",
        )
    try:
        return _solve_blockwise(r_sx, jac, W)
    except _NonlinearBlock as exc:
        shown = "; ".join(_short(equations[i]) for i in exc.rows[:3])
        unknowns = ", ".join(unknown_names[j] for j in exc.cols[:5])
        raise ModelicaExportError(
            name,
            f"equations are nonlinear in the derivatives or algebraic variables they determine ({unknowns}): {shown}",
        ) from None


def _linear_form(xdot: ca.SX, X: ca.SX, U: ca.SX, P: ca.SX, T: ca.SX) -> ca.Function | None:
    """``tv_abc(p) = (A, B, c)`` with ``xdot = A(p) x + B(p) u + c(p)``, when der(x) is affine in x
    and u and does not depend on time; else None."""
    nx = X.shape[0]
    xu = ca.vertcat(X, U)
    jac_xu = ca.jacobian(xdot, xu)
    if not (nx > 0 and not ca.depends_on(jac_xu, ca.vertcat(xu, T)) and not ca.depends_on(xdot, T)):
        return None
    c = ca.substitute(xdot, xu, ca.DM.zeros(xu.shape))
    return ca.Function(
        "tv_abc",
        [P],
        [ca.densify(jac_xu[:, :nx]), ca.densify(jac_xu[:, nx:]), ca.densify(c)],
        ["p"],
        ["A", "B", "c"],
    )


def _nominal(state, name: str) -> float | None:
    """A state's declared ``nominal`` (pymoca gives 0 where none is declared), None if none."""
    value = _numeric(state.nominal)
    if value is None or value == 0.0:
        return None
    if not (np.isfinite(value) and value > 0.0):
        raise ModelicaExportError(name, f"state {state.symbol.name()} has nominal = {value!r}: it must be positive")
    return value


_UNIT_FACTOR = re.compile(r"([A-Za-z]+)(-?[0-9]+)?")


def unit_factors(unit: str) -> dict[str, int]:
    """The factors of a Modelica unit string and their exponents, in order: ``"V.s2/m"`` gives
    ``{"V": 1, "s": 2, "m": -1}``; ``""`` and ``"1"`` give ``{}``.

    Parameters
    ----------
    unit : str
        A Modelica unit string.

    Returns
    -------
    dict
        Unit symbol -> exponent (no zero exponents).

    Raises
    ------
    ValueError
        If ``unit`` is not a product of factors over at most one denominator.

    Examples
    --------
    >>> unit_factors("V.s2/m")
    {'V': 1, 's': 2, 'm': -1}
    >>> unit_factors("N.s/(m.s)")
    {'N': 1, 'm': -1}
    """
    if unit.count("/") > 1:
        raise ValueError(f"unit {unit!r} has more than one '/'")
    numerator, _, denominator = unit.partition("/")
    factors: dict[str, int] = {}
    for sign, part in ((1, numerator.strip()), (-1, denominator.strip())):
        if part.startswith("(") and part.endswith(")"):
            part = part[1:-1]
        for factor in part.split(".") if part not in ("", "1") else ():
            match = _UNIT_FACTOR.fullmatch(factor)
            if not match:
                raise ValueError(f"unit {unit!r}: {factor!r} is not a unit factor such as m, s2 or Ohm")
            symbol = match.group(1)
            factors[symbol] = factors.get(symbol, 0) + sign * int(match.group(2) or 1)
    return {symbol: e for symbol, e in factors.items() if e != 0}


def format_unit(factors: dict[str, int]) -> str:
    """The Modelica spelling of ``factors`` (see :func:`unit_factors`): positive exponents joined
    by ``.``, then ``/`` and the negative ones (in parentheses if more than one); an exponent 1
    is not written. ``{"m": 1, "s": -2}`` gives ``"m/s2"``.

    Parameters
    ----------
    factors : dict
        Unit symbol -> exponent.

    Returns
    -------
    str
        The unit string; ``"1"`` for no factors.

    Examples
    --------
    >>> format_unit({"m": 1, "s": -2}), format_unit({"V": 1, "m": -1, "s": -1}), format_unit({})
    ('m/s2', 'V/(m.s)', '1')
    """

    def power(symbol: str, exponent: int) -> str:
        return symbol if exponent == 1 else f"{symbol}{exponent}"

    top = ".".join(power(s, e) for s, e in factors.items() if e > 0) or "1"
    bottom = [power(s, -e) for s, e in factors.items() if e < 0]
    if not bottom:
        return top
    return f"{top}/{bottom[0]}" if len(bottom) == 1 else f"{top}/({'.'.join(bottom)})"


def per_second(unit: str) -> str:
    """The unit of the time derivative of a quantity in ``unit``: ``"m/s"`` gives ``"m/s2"``."""
    factors = unit_factors(unit)
    factors["s"] = factors.get("s", 0) - 1
    return format_unit({symbol: e for symbol, e in factors.items() if e != 0})


def _derivative_of(state: Variable) -> Variable:
    return Variable(
        name=f"der({state.name})", unit=per_second(state.unit), description=f"Time derivative of {state.name}"
    )


def _check_finite_at_start(ode: ExplicitODE) -> None:
    """Refuse a model whose derivatives are not finite at x = 0, u = 0 and the parameters' start values."""
    f = ode.f
    probe = f(np.zeros(f.size1_in(0)), np.zeros(f.size1_in(1)), ode.parameter_vector(), 0.0)
    if not np.all(np.isfinite(np.array(probe, dtype=float))):
        raise ModelicaExportError(ode.name, "the equations are singular at the parameters' start values")


class _NonlinearBlock(Exception):
    def __init__(self, rows, cols):
        super().__init__("nonlinear block")
        self.rows, self.cols = list(rows), list(cols)


def _solve_blockwise(residual: ca.SX, jac: ca.SX, w: ca.SX) -> ca.SX:
    """Solve ``residual(w) = 0`` block by block in block-triangular order.

    Each block must be affine in its own unknowns; it may depend nonlinearly on unknowns of
    blocks solved before it (an explicit chain such as a friction force ``f_c tanh(v / v_s)``).
    """
    n = w.shape[0]
    _, rowperm, colperm, rowblock, colblock, _, _ = jac.sparsity().btf()
    blocks = [
        (rowperm[rowblock[b] : rowblock[b + 1]], colperm[colblock[b] : colblock[b + 1]])
        for b in range(len(rowblock) - 1)
    ]
    solved = [None] * n
    remaining = list(blocks)
    known_idx: list[int] = []
    known_val: list = []  # CasADi expressions
    while remaining:
        progress = False
        for block in list(remaining):
            rows, cols = block
            depends = {j for i in rows for j in range(n) if jac.sparsity().has_nz(i, j)} - set(cols)
            if any(solved[j] is None for j in depends):
                continue
            r_b = residual[rows]
            if known_idx:
                r_b = ca.substitute(r_b, ca.vertcat(*[w[j] for j in known_idx]), ca.vertcat(*known_val))
            w_b = ca.vertcat(*[w[j] for j in cols])
            j_bb = ca.jacobian(r_b, w_b)
            if ca.depends_on(j_bb, w_b):
                raise _NonlinearBlock(rows, cols)
            r0 = ca.substitute(r_b, w_b, ca.DM.zeros(len(cols)))
            sol = -r0 / j_bb if len(cols) == 1 else ca.solve(j_bb, -r0)
            for k, j in enumerate(cols):
                solved[j] = sol[k]
                known_idx.append(j)
                known_val.append(sol[k])
            remaining.remove(block)
            progress = True
        if not progress:  # cannot happen for a block-triangular permutation
            raise RuntimeError("block-triangular elimination made no progress")
    return ca.vertcat(*solved)
