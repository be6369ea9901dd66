"""State events: Modelica ``when`` clauses with ``reinit``, exported as FMI 2.0 event indicators.

pymoca 0.12 parses ``when`` equations, but its CasADi backend translates neither them nor
``pre()``. The exporter therefore takes every ``when`` equation out of the parsed library
(:func:`strip`) before pymoca's CasADi translation, reads the clauses of the flattened model
(:func:`clauses`, with the flattened names) and translates them itself (:func:`translate`) into
CasADi expressions of the same symbols as the rest of the DAE, so that parameter bindings,
aliases and the solved algebraic variables apply to them as to the outputs.

The subset of Modelica accepted (anything else is refused with the model's name and the clause):

- ``when <a> <op> <b> then reinit(x, <e>); ... end when;`` with ``<op>`` one of ``<``, ``<=``,
  ``>``, ``>=``; ``x`` a state; ``<e>`` an expression of states, inputs, parameters, algebraic
  variables and ``time`` (numbers, ``+ - * / ^``, relations, ``and or not``, ``if`` expressions,
  ``abs sqrt exp log sin cos tanh min max sign``);
- no ``elsewhen``, no ``pre()``: inside a ``reinit`` every variable has its value at the event
  before any reinit (the left limit, which is ``pre(x)`` for a continuous state), and the reinits
  of one event are applied together.

Event indicator ``k`` is ``z_k = a - b`` for ``>``/``>=`` and ``b - a`` for ``<``/``<=``; the
condition is ``z_k > 0``. As in Modelica, a clause fires when its condition becomes true (its
value at the last event, or at the end of initialisation, was false): a condition that is true
at the start fires only after it has been false. Between events the FMU keeps each condition's
last value (``pre``); the shim (``shim/events.c``) does the event iteration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from tendonvib.errors import ModelicaExportError

__all__ = ["Event", "WhenClause", "clauses", "strip", "translate"]

RELATIONS = ("<", "<=", ">", ">=")
_FUNCTIONS = {
    "abs": ca.fabs,
    "sqrt": ca.sqrt,
    "exp": ca.exp,
    "log": ca.log,
    "sin": ca.sin,
    "cos": ca.cos,
    "tanh": ca.tanh,
    "sign": ca.sign,
}


@dataclass
class WhenClause:
    """One ``when`` equation of a flattened model: its condition and its ``reinit`` calls, as
    pymoca AST nodes.

    Parameters
    ----------
    condition : pymoca Expression
        The relation ``a <op> b``.
    reinits : list of (str, object)
        (target name, value AST node) of each ``reinit``.
    text : str
        A short Modelica form of the clause, for messages.
    """

    condition: Any  # a pymoca Expression node
    reinits: list[tuple[str, object]]
    text: str


@dataclass
class Event:
    """A translated clause: its event indicator and its reinits.

    Parameters
    ----------
    text : str
        The clause's short Modelica form, for messages.
    indicator : casadi.MX
        The event indicator; the condition is ``indicator > 0``.
    reinits : list of (int, float, casadi.MX)
        (state index, sign, value) of each reinit: the state becomes ``sign * value``.
    """

    text: str
    indicator: ca.MX
    reinits: list[tuple[int, float, ca.MX]]


def _is_when(equation) -> bool:
    return type(equation).__name__ == "WhenEquation"


def strip(library) -> None:
    """Remove every ``when`` equation from the classes of a parsed library (in place), so that
    pymoca's CasADi backend, which cannot translate them, sees the continuous part only.

    Parameters
    ----------
    library : pymoca Tree
        The parsed library (its classes, nested to any depth, are changed in place).
    """
    stack = [library]
    while stack:
        cls = stack.pop()
        cls.equations = [e for e in cls.equations if not _is_when(e)]
        cls.initial_equations = [e for e in cls.initial_equations if not _is_when(e)]
        stack.extend(cls.classes.values())


def _name(node) -> str:
    return str(node) if type(node).__name__ == "ComponentRef" else ""


def _show(node) -> str:
    """A short Modelica-like text of an AST expression, for messages."""
    kind = type(node).__name__
    if kind == "ComponentRef":
        return str(node)
    if kind == "Primary":
        return repr(node.value)
    if kind == "Expression":
        op = node.operator.name if type(node.operator).__name__ == "ComponentRef" else str(node.operator)
        parts = [_show(o) for o in node.operands]
        if op in ("+", "-", "*", "/", "^", *RELATIONS, "and", "or") and len(parts) == 2:
            return f"{parts[0]} {op} {parts[1]}"
        return f"{op}({', '.join(parts)})"
    if kind == "IfExpression":
        return "if ... then ... else ..."
    return kind


def clauses(flat_class, model: str) -> list[WhenClause]:
    """The ``when`` clauses of a flattened pymoca class, checked against the accepted subset.

    Parameters
    ----------
    flat_class : pymoca Class
        The flattened model, with its ``when`` equations still in it.
    model : str
        The model's Modelica name, for messages.

    Returns
    -------
    list of WhenClause
        In the order of the equations.

    Raises
    ------
    ModelicaExportError
        A clause is outside the accepted subset (see the module docstring).
    """
    found = []
    for eq in (*flat_class.equations, *flat_class.initial_equations):
        if not _is_when(eq):
            continue
        if eq in flat_class.initial_equations:
            raise ModelicaExportError(model, "a when equation in an initial equation section is not supported")
        if len(eq.conditions) != 1:
            raise ModelicaExportError(model, "elsewhen is not supported: write one when equation per condition")
        condition, block = eq.conditions[0], eq.blocks[0]
        text = f"when {_show(condition)}"
        if not (type(condition).__name__ == "Expression" and str(condition.operator) in RELATIONS):
            raise ModelicaExportError(model, f"{text}: the condition must be one relation a < b, a <= b, a > b, a >= b")
        reinits = []
        for statement in block:
            if type(statement).__name__ != "Function" or statement.name != "reinit" or len(statement.arguments) != 2:
                raise ModelicaExportError(model, f"{text}: only reinit(state, value) is supported inside when")
            target = _name(statement.arguments[0])
            if not target:
                raise ModelicaExportError(model, f"{text}: reinit's first argument must be a state")
            reinits.append((target, statement.arguments[1]))
        if not reinits:
            raise ModelicaExportError(model, f"{text}: the clause has no reinit")
        found.append(WhenClause(condition, reinits, text))
    return found


class _Translator:
    """AST -> MX over the symbols of a pymoca CasADi model (aliases through its alias relation)."""

    def __init__(self, m, model: str):
        self.model = model
        self.alias = m.alias_relation
        self.symbols = {
            v.symbol.name(): v.symbol for v in [*m.states, *m.alg_states, *m.inputs, *m.parameters, *m.constants]
        }
        self.symbols["time"] = m.time

    def ref(self, name: str, text: str) -> ca.MX:
        if name in self.symbols:
            return self.symbols[name]
        canonical, sign = self.alias.canonical_signed(name)
        if canonical in self.symbols:
            return sign * self.symbols[canonical]
        raise ModelicaExportError(self.model, f"{text}: {name} is no variable of the model")

    def __call__(self, node, text: str) -> ca.MX:
        kind = type(node).__name__
        if kind == "ComponentRef":
            return self.ref(str(node), text)
        if kind == "Primary":
            if isinstance(node.value, bool | int | float):
                return ca.MX(float(node.value))
            raise ModelicaExportError(self.model, f"{text}: the value {node.value!r} is not a number")
        if kind == "IfExpression":
            result = self(node.expressions[-1], text)
            for cond, expr in reversed(list(zip(node.conditions, node.expressions[:-1], strict=False))):
                result = ca.if_else(self(cond, text), self(expr, text), result)
            return result
        if kind == "Expression":
            return self.expression(node, text)
        raise ModelicaExportError(self.model, f"{text}: a {kind} cannot be translated")

    def expression(self, node, text: str) -> ca.MX:
        op = node.operator.name if type(node.operator).__name__ == "ComponentRef" else str(node.operator)
        args = [self(o, text) for o in node.operands]
        binary = {
            "+": lambda a, b: a + b,
            "-": lambda a, b: a - b,
            "*": lambda a, b: a * b,
            "/": lambda a, b: a / b,
            "^": lambda a, b: a**b,
            "<": lambda a, b: a < b,
            "<=": lambda a, b: a <= b,
            ">": lambda a, b: a > b,
            ">=": lambda a, b: a >= b,
            "and": ca.logic_and,
            "or": ca.logic_or,
            "min": ca.fmin,
            "max": ca.fmax,
        }
        if op in ("-", "+") and len(args) == 1:
            return -args[0] if op == "-" else args[0]
        if op == "not" and len(args) == 1:
            return ca.logic_not(args[0])
        if op in binary and len(args) == 2:
            return binary[op](*args)
        if op in _FUNCTIONS and len(args) == 1:
            return _FUNCTIONS[op](args[0])
        raise ModelicaExportError(self.model, f"{text}: the operator or function {op!r} is not supported in when")


def translate(whens: list[WhenClause], m, model: str) -> list[Event]:
    """The clauses as :class:`Event` over the model's symbols; a reinit target must be a state.

    Parameters
    ----------
    whens : list of WhenClause
        The clauses (:func:`clauses`).
    m : pymoca CasadiSysModel
        The model pymoca translated to CasADi (its states, algebraic states, inputs, parameters,
        constants, ``time`` and alias relation).
    model : str
        The model's Modelica name, for messages.

    Returns
    -------
    list of Event
        One per clause, in order.

    Raises
    ------
    ModelicaExportError
        A name is no variable of the model, a reinit target is not a state, or an operator or
        function is not supported.
    """
    translator = _Translator(m, model)
    state_index = {v.symbol.name(): i for i, v in enumerate(m.states)}
    events = []
    for clause in whens:
        a, b = (translator(o, clause.text) for o in clause.condition.operands)
        indicator = a - b if str(clause.condition.operator) in (">", ">=") else b - a
        reinits = []
        for target, value in clause.reinits:
            canonical, sign = (target, 1.0) if target in state_index else translator.alias.canonical_signed(target)
            if canonical not in state_index:
                raise ModelicaExportError(model, f"{clause.text}: reinit({target}, ...): {target} is not a state")
            reinits.append((state_index[canonical], float(sign), translator(value, clause.text)))
        events.append(Event(clause.text, indicator, reinits))
    return events
