"""Units of recorded channels, as labs write them, and the unit the gain K is reported in.

One parser, built on `pint <https://pint.readthedocs.io>`_, reads the units of recording
headers, of the ``--input-unit`` and ``--output-unit`` options and of a system's records. A
unit string is read into a :class:`Unit`: its kind (``time``, ``length``, ``velocity``,
``acceleration``, ``voltage``, ...), its factor to SI and a canonical spelling.

Accepted: SI units with the prefixes p, n, µ (micro sign, Greek mu or ``u``), m, c, d, k, M
and G (``m``, ``mm``, ``µm``, ``s``, ``ms``, ``us``, ``V``, ``mV``, ``N``, ``A``, ``Ohm``,
``Hz``, ``rad``, ``kg``, ...), and ``min``, ``h``, ``g`` (standard gravity, 9.80665 m/s²; also
``mg`` and ``µg``), ``in``, ``mil`` (a thousandth of an inch), ``ft`` and ``deg``; ``1`` is
dimensionless. They combine with ``/`` and ``*``, ``·`` or a space, and powers are written
``s²``, ``s^2``, ``s**2``, ``s2`` or ``s-2`` (Modelica's ``m/s2`` and ``N.s/m`` included), so
``m/s²``, ``m/s^2``, ``m/s2``, ``m/s/s``, ``m s-2`` and ``m·s⁻²`` are one unit. Brackets
around the unit (``[mm]``, ``(V)``) are dropped. Any other unit (``furlong``, ``parsec``,
``x-axis``) is an error naming it; no unit at all is ``kind="unknown"``. Note that ``g`` is
gravity, not the gram (``kg`` is the kilogram).

K's unit (Eq. 3 is a displacement per input): a displacement output in L gives L per input
unit; an acceleration in L/s² gives L (``in/s²``: in), one in g or mg gives m.

pint is imported on the first unit read, not with tendonvib.
"""

from __future__ import annotations

import functools
import re
import sys
from dataclasses import dataclass
from typing import overload

from tendonvib.errors import ConfigError

__all__ = ["Unit", "check_kind", "check_quantity", "parse_unit", "prefixed", "scale_between", "user_unit"]

#: The pint units read, with any of :data:`PREFIXES`; and those read only as they are.
SI_UNITS = frozenset(
    (
        "meter second gram ampere kelvin volt newton ohm farad hertz radian watt joule pascal coulomb "
        "henry siemens tesla weber"
    ).split()
)
PLAIN_UNITS = frozenset(("minute", "hour", "inch", "thou", "foot", "degree"))
PREFIXES = frozenset(("pico", "nano", "micro", "milli", "centi", "deci", "kilo", "mega", "giga"))
KNOWN = (
    "SI units with prefixes (m, mm, µm, s, ms, µs, V, mV, N, ...), g and mg (gravity), min, h, in, mil, ft, deg; "
    "powers as s², s^2, s2, s-2 or /s/s"
)
#: Kinds by dimension (pint's dimensionality as a sorted tuple of (dimension, power)).
_KINDS = {
    (): "dimensionless",
    (("[time]", 1),): "time",
    (("[length]", 1),): "length",
    (("[length]", 1), ("[time]", -1)): "velocity",
    (("[length]", 1), ("[time]", -2)): "acceleration",
    (("[current]", -1), ("[length]", 2), ("[mass]", 1), ("[time]", -3)): "voltage",
    (("[length]", 1), ("[mass]", 1), ("[time]", -2)): "force",
    (("[current]", 1),): "current",
    (("[time]", -1),): "frequency",
}
#: Lab spellings pint reads otherwise: g is gravity (pint's g is the gram), mil a length (pint's is an angle).
_LAB_NAMES = {"g": "g0", "mg": "mg0", "µg": "µg0", "ug": "µg0", "mil": "thou", "mils": "thou", "Ohm": "ohm"}
_SUPERSCRIPTS = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")
_POWERS = "⁰¹²³⁴⁵⁶⁷⁸⁹"


@dataclass(frozen=True)
class Unit:
    """A parsed unit (made by :func:`parse_unit`).

    The parameters are kept as attributes of the same names.

    Parameters
    ----------
    kind : str
        ``"time"``, ``"length"``, ``"velocity"``, ``"acceleration"``, ``"voltage"``, ``"force"``,
        ``"current"``, ``"frequency"``, ``"dimensionless"``, the pint dimension of any other
        (``"[mass] / [time]"``), or ``"unknown"`` when no unit is given.
    to_si : float
        SI value of one unit (s, m, m/s, m/s², V, ...); 1 when no unit is given.
    name : str
        Canonical spelling (``"mm"``, ``"m/s²"``, ``"g"``, ``"in/s²"``, ``"V"``), ``""`` for none.
    length : str, optional
        The length unit of K: for an acceleration or a velocity, that of its numerator (``"m"``
        for g and m/s², ``"mm"`` for mm/s², ``"in"`` for in/s²); for a length, the length itself.
    """

    kind: str
    to_si: float
    name: str
    length: str = ""

    @property
    def known(self) -> bool:
        """Whether a unit was given."""
        return self.kind != "unknown"

    @property
    def acceleration_factor(self) -> float:
        """For an acceleration: the recorded value per (d²/dt² of the displacement in ``length``, per s²).

        g: 1 / 9.80665 (displacement in m); mg: 1000 / 9.80665; m/s², mm/s², in/s²: 1. 1 for any other kind.
        """
        if self.kind != "acceleration":
            return 1.0
        return _parsed(self.length).to_si / self.to_si


@functools.cache
def _registry():
    """pint's registry of units, made on first use. pint imports dask.base when dask is
    installed (the sweeps extra), for dask arrays of quantities, which tendonvib never makes:
    unless dask is loaded already, it is hidden from that import (``sys.modules["dask"] =
    None`` makes ``find_spec`` find nothing), which saves a second and 9 MB."""
    hidden = "dask" not in sys.modules
    if hidden:
        sys.modules["dask"] = None
    try:
        import pint
    finally:
        if hidden:
            del sys.modules["dask"]
    return pint.UnitRegistry()


def _pint_text(text: str) -> str:
    """``text`` in pint's syntax: brackets dropped, powers as ``**``, Modelica's ``.`` as ``*``,
    the lab names of :data:`_LAB_NAMES`."""
    t = text.strip()
    if len(t) >= 2 and t[0] + t[-1] in ("[]", "()", "{}") and not any(c in t[1:-1] for c in t[0] + t[-1]):
        t = t[1:-1].strip()
    t = t.replace("\u03bc", "µ")  # Greek mu -> micro sign
    t = re.sub(r"[⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+", lambda m: "**" + m[0].translate(_SUPERSCRIPTS), t)
    t = re.sub(r"[·⋅×]", "*", t).replace("^", "**")
    t = re.sub(r"(?<!\d)\b([^\W\d_]+)(-?[1-9]\d*)\b", r"\1**\2", t)  # Modelica powers: s2, s-2 (not 1e-3, g0)
    t = re.sub(r"(?<=[\w)])\.(?=[^\W\d_(])", "*", t)  # Modelica products: N.s
    return re.sub(r"\b[^\W\d]+\b", lambda m: _LAB_NAMES.get(m[0], m[0]), t)


def _items(units) -> tuple[tuple[str, int], ...]:
    """The (pint name, power) pairs of a pint unit, in the order written."""
    return tuple(_registry().Quantity(1.0, units).unit_items())


def _split_name(name: str) -> tuple[str, str]:
    """(prefix, unit) of a pint unit name: ``millimeter`` -> (``milli``, ``meter``)."""
    prefix, base, _ = _registry().parse_unit_name(name)[0]
    return prefix, base


def _readable(units) -> bool:
    """Whether every part of a pint unit is in :data:`SI_UNITS` (with a prefix of :data:`PREFIXES`)
    or :data:`PLAIN_UNITS`, gravity with the prefix m or µ if any."""
    for name, _ in _items(units):
        prefix, base = _split_name(name)
        if base == "standard_gravity":
            allowed = prefix in ("", "milli", "micro")
        elif base in PLAIN_UNITS:
            allowed = prefix == ""
        else:
            allowed = base in SI_UNITS and (prefix == "" or prefix in PREFIXES)
        if not allowed:
            return False
    return True


def _symbol(name: str, power: int) -> str:
    """``mm``, ``s²``, ``mg``, ``mil``: the symbol of a pint unit name at ``power``."""
    prefix, base = _split_name(name)
    if base == "standard_gravity":  # pint's symbol is g_0
        symbol = _registry().get_symbol(prefix + "gram")  # written as the gram is: g, mg, µg
    else:
        symbol = "mil" if base == "thou" else _registry().get_symbol(name)
    if abs(power) == 1:
        return symbol
    return symbol + "".join(_POWERS[int(d)] for d in str(abs(power)))


def _name(units) -> str:
    """``m/s²``, ``N·s/m``: the canonical spelling of a pint unit."""
    above = "·".join(_symbol(n, p) for n, p in _items(units) if p > 0)
    below = [_symbol(n, p) for n, p in _items(units) if p < 0]
    if not below:
        return above or "1"
    return f"{above or '1'}/{below[0] if len(below) == 1 else '(' + '·'.join(below) + ')'}"


def _length_of(units) -> str:
    """The length factor's symbol of a length, velocity or acceleration (``m`` for gravity)."""
    for name, power in _items(units):
        if _split_name(name)[1] == "standard_gravity":
            return "m"
        if power == 1 and _registry().parse_units(name).dimensionality == {"[length]": 1}:
            return _symbol(name, 1)
    return ""


@functools.lru_cache(maxsize=256)
def _parsed(text: str) -> Unit:
    ureg = _registry()
    try:
        units = ureg.parse_units(_pint_text(text))
    except Exception:  # pint raises many kinds (UndefinedUnitError, TokenError, AssertionError, ...)
        units = None
    if units is None or not _readable(units):
        raise ConfigError(f"unknown unit {text!r} (known: {KNOWN})")
    dimension = tuple(sorted(dict(units.dimensionality).items()))
    kind = _KINDS.get(dimension, str(units.dimensionality))
    to_si = float(ureg.Quantity(1.0, units).to_base_units().magnitude)
    length = _length_of(units) if kind in ("length", "velocity", "acceleration") else ""
    return Unit(kind, to_si, _name(units), length)


def parse_unit(text: str | None) -> Unit:
    """Read a unit string (see the module docstring).

    Parameters
    ----------
    text : str or None
        The unit as written (``"mm/s²"``, ``"m/s2"``, ``"[V]"``); None or blank for no unit.

    Returns
    -------
    Unit
        ``kind="unknown"`` for an empty or missing unit.

    Raises
    ------
    ConfigError
        For a unit that is not one of those read, naming it.

    Examples
    --------
    >>> parse_unit("mm/s^2")
    Unit(kind='acceleration', to_si=0.001, name='mm/s²', length='mm')
    >>> parse_unit("g").to_si
    9.80665
    """
    if not text or not str(text).strip():
        return Unit("unknown", 1.0, "")
    return _parsed(str(text).strip())


def check_kind(option: str, unit: Unit, allowed: tuple[str, ...]) -> None:
    """Refuse a unit of the wrong kind for ``option`` (no unit passes).

    Parameters
    ----------
    option : str
        The option or setting the unit was given by, for the message.
    unit : Unit
        The unit.
    allowed : tuple of str
        The kinds allowed (``"length"``, ``"acceleration"``, ...).

    Raises
    ------
    ConfigError
        The unit is known and of another kind.
    """
    if unit.known and unit.kind not in allowed:
        raise ConfigError(f"{option} {unit.name!r} is a unit of {unit.kind}; expected a {' or '.join(allowed)} unit")


@overload
def user_unit(option: str, text: str) -> Unit: ...
@overload
def user_unit(option: str, text: None) -> None: ...
@overload
def user_unit(option: str, text: str | None) -> Unit | None: ...


def user_unit(option: str, text: str | None) -> Unit | None:
    """A unit given as an option: it must be one of those read.

    Parameters
    ----------
    option : str
        The option's name (``"--input-unit"``), for the message.
    text : str or None
        The unit given; None when the option was not given.

    Returns
    -------
    Unit or None
        The unit, or None when ``text`` is None.

    Raises
    ------
    ConfigError
        The unit is not one of those read; the message starts with ``option``.
    """
    if text is None:
        return None
    try:
        return parse_unit(text)
    except ConfigError as exc:
        raise ConfigError(f"{option}: {exc}") from None


def _quantity(text: str, where: str):
    """A pint quantity from ``"1 V/mm"`` (a number and a unit of those read), or a ConfigError naming ``where``."""
    ureg = _registry()
    try:
        quantity = ureg.Quantity(_pint_text(text))
    except Exception:
        raise ConfigError(f'{where} = {text!r} is not a number and a unit, e.g. "1 V/mm"') from None
    if not _readable(quantity.units):
        raise ConfigError(f"{where} = {text!r}: unknown unit (known: {KNOWN})")
    if not (quantity.magnitude > 0 and quantity.magnitude < float("inf")):
        raise ConfigError(f"{where} = {text!r} must be positive and finite")
    return quantity


def check_quantity(where: str, text: str) -> str:
    """``text`` if it is a positive quantity in a unit of those read (``"1 V/mm"``), else a
    ConfigError naming ``where``.

    Parameters
    ----------
    where : str
        The setting's name, for the message.
    text : str
        A number and a unit.

    Returns
    -------
    str
        ``text``.

    Raises
    ------
    ConfigError
        ``text`` is not a number and a unit, the unit is not one of those read, or the number
        is not positive and finite.
    """
    _quantity(text, where)
    return text


def scale_between(source: str, target: str, sensitivity: str | None = None) -> float | None:
    """The factor that turns a value in ``source`` units into ``target`` units, or None if no
    factor does (their dimensions differ).

    Parameters
    ----------
    source : str
        The unit of the values.
    target : str
        The unit wanted.
    sensitivity : str or None, optional
        A quantity (``"1 V/mm"``: source units per unit of the quantity measured) that relates
        a source of another kind, such as a transducer's volts, to the quantity in ``target``.

    Returns
    -------
    float or None
        Target units per source unit, or None.

    Raises
    ------
    ConfigError
        ``sensitivity`` is not a positive quantity in a unit of those read.

    Examples
    --------
    >>> scale_between("mm", "m")
    0.001
    >>> scale_between("V", "mm", "2 V/mm")
    0.5
    >>> scale_between("V", "m") is None
    True
    """
    ureg = _registry()
    quantity = ureg.Quantity(1.0, _registry().parse_units(_pint_text(source)))
    if sensitivity is not None:
        quantity = quantity / _quantity(sensitivity, "sensitivity")
    target_units = ureg.parse_units(_pint_text(target))
    if quantity.dimensionality != target_units.dimensionality:
        return None
    return float(quantity.to(target_units).magnitude)


def prefixed(unit: str, factor: float) -> str | None:
    """The unit whose values are ``factor`` times those in ``unit`` when ``unit`` is one unit of
    :data:`SI_UNITS` without a prefix (``m`` and 1000: ``mm``; ``V`` and 1e-3: ``kV``), else None.

    Parameters
    ----------
    unit : str
        The unit.
    factor : float
        The ratio of the new values to those in ``unit``.

    Returns
    -------
    str or None
        The prefixed unit's symbol, or None (``unit`` is prefixed, not one SI unit, or no
        prefix of :data:`PREFIXES` gives ``factor``).

    Examples
    --------
    >>> prefixed("m", 1000), prefixed("V", 1e-3), prefixed("mm", 1000)
    ('mm', 'kV', None)
    """
    parsed = parse_unit(unit)
    items = _items(_registry().parse_units(_pint_text(unit)))
    if len(items) != 1 or items[0][1] != 1:
        return None
    prefix, base = _split_name(items[0][0])
    if prefix or base not in SI_UNITS:
        return None
    for candidate in sorted(PREFIXES):
        name = _symbol(candidate + base, 1)
        if abs(parsed.to_si / factor / parse_unit(name).to_si - 1) < 1e-9:
            return name
    return None
