"""Checks of user-given settings, shared by system files, sweep files, block options and the CLI.

Every check raises :class:`~tendonvib.errors.ConfigError` naming the setting, the value and
the rule. Booleans are not numbers; NaN and inf are refused unless allowed; an unknown key is
refused with the nearest valid name.

Names that reach the file system (cache entries, result files, HDF5 groups) follow one
grammar, checked before any file is touched:

- an identifier is a letter or ``_`` followed by letters, digits and ``_``, at most
  :data:`MAX_NAME_LENGTH` characters (Modelica's ``IDENT`` without quoted identifiers): a
  record (channel) name, a component name (:func:`identifier`);
- a Modelica class path is identifiers joined by ``.`` (``Vibrator.Speaker``): a model name
  (:func:`class_path`);
- a system name is words of letters, digits and ``_`` joined by single ``-`` or ``.``
  (``multisine-encoder``), at most :data:`MAX_NAME_LENGTH` characters (:func:`system_name`).

None of them can hold ``/``, white space, or a ``.`` or ``..`` part, so none can name a path.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable

from tendonvib.errors import ConfigError

__all__ = [
    "MAX_NAME_LENGTH",
    "all_finite",
    "boolean",
    "class_path",
    "identifier",
    "integer",
    "pair",
    "real",
    "reject_unknown",
    "suggestion",
    "system_name",
    "text",
]


def suggestion(name: str, known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``known``, or ``""``.

    Parameters
    ----------
    name : str
        The name given.
    known : iterable of str
        The valid names.

    Returns
    -------
    str
        The text to append to an error message.

    Examples
    --------
    >>> suggestion("gian", ["gain", "phase"])
    " (did you mean 'gain'?)"
    >>> suggestion("xyz", ["gain"])
    ''
    """
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def reject_unknown(where: str, keys: Iterable[str], known: Iterable[str]) -> None:
    """Refuse keys that are not in ``known``, suggesting the nearest valid one.

    Parameters
    ----------
    where : str
        What the keys belong to, the start of the message (e.g. ``"components.source"``).
    keys : iterable of str
        The keys given.
    known : iterable of str
        The valid keys.

    Raises
    ------
    ConfigError
        A key is not one of ``known``.
    """
    known = list(known)
    for key in keys:
        if key not in known:
            raise ConfigError(
                f"{where}: unknown setting {key!r}{suggestion(key, known)}; known: {', '.join(sorted(known)) or 'none'}"
            )


def real(
    name: str,
    value,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    finite: bool = True,
    unit: str = "",
) -> float:
    """``value`` as a float, or a :class:`ConfigError` naming ``name``.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given: an int or float (not a bool, not a string).
    positive : bool, optional
        Require > 0.
    nonnegative : bool, optional
        Require >= 0.
    minimum, maximum : float or None, optional
        Inclusive bounds, in ``unit``.
    finite : bool, optional
        Refuse inf too (NaN is always refused).
    unit : str, optional
        The unit of the value, shown in the message.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ConfigError
        The value is not a number or breaks one of the rules.

    Examples
    --------
    >>> real("fs_hz", 1000, positive=True, unit="Hz")
    1000.0
    >>> real("fs_hz", -1, positive=True, unit="Hz")
    Traceback (most recent call last):
    ...
    tendonvib.errors.ConfigError: fs_hz must be positive, got -1 Hz
    """
    unit_text = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            if isinstance(value, bool | str | bytes):  # a number written as text is a mistake too
                raise TypeError
            number = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be a number{unit_text and ' in' + unit_text}, got {value!r}") from None
    else:
        number = float(value)
    if math.isnan(number) or (finite and math.isinf(number)):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    if positive and not number > 0:
        raise ConfigError(f"{name} must be positive, got {number:g}{unit_text}")
    if nonnegative and number < 0:
        raise ConfigError(f"{name} must not be negative, got {number:g}{unit_text}")
    if minimum is not None and number < minimum:
        raise ConfigError(f"{name} must be at least {minimum:g}{unit_text}, got {number:g}{unit_text}")
    if maximum is not None and number > maximum:
        raise ConfigError(f"{name} must be at most {maximum:g}{unit_text}, got {number:g}{unit_text}")
    return number


def integer(name: str, value, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int (a float with an integral value is accepted), or a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given (not a bool, not a string).
    minimum, maximum : int or None, optional
        Inclusive bounds.

    Returns
    -------
    int
        The value.

    Raises
    ------
    ConfigError
        The value is not an integer or is out of bounds.

    Examples
    --------
    >>> integer("averages", 8.0, minimum=1)
    8
    """
    if isinstance(value, bool | str | bytes):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, int):
        result = value  # exact, however large (a float would round it beyond 2**53)
    else:
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{name} must be an integer, got {value!r}") from None
        if not math.isfinite(number) or number != int(number):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        result = int(number)
    if minimum is not None and result < minimum:
        raise ConfigError(f"{name} must be at least {minimum}, got {result}")
    if maximum is not None and result > maximum:
        raise ConfigError(f"{name} must be at most {maximum}, got {result}")
    return result


def pair(name: str, value, check=None) -> tuple:
    """``value`` as a pair ``(a, b)``, each item checked, or a :class:`ConfigError` naming ``name``.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given: a sequence of two items (not a string or a table).
    check : callable or None, optional
        ``check(name, item)`` checks and returns each item (e.g. :func:`real`); None: no check.

    Returns
    -------
    tuple
        The two items.

    Raises
    ------
    ConfigError
        The value is not a pair, or ``check`` refuses an item.

    Examples
    --------
    >>> pair("band_hz", [10, 200], real)
    (10.0, 200.0)
    """
    if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__") or len(value) != 2:
        raise ConfigError(f"{name} must be a pair of values, got {value!r}")
    return tuple(value) if check is None else tuple(check(f"{name}, item {i + 1}", v) for i, v in enumerate(value))


def boolean(name: str, value) -> bool:
    """``value`` if it is a bool (TOML ``true``/``false``), else a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given.

    Returns
    -------
    bool
        The value.

    Raises
    ------
    ConfigError
        The value is not a bool.
    """
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}")
    return value


def text(name: str, value, choices: Iterable[str] | None = None) -> str:
    """``value`` if it is a string (and one of ``choices``), else a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given.
    choices : iterable of str or None, optional
        The allowed values; None: any string.

    Returns
    -------
    str
        The value.

    Raises
    ------
    ConfigError
        The value is not a string, or not one of ``choices`` (the nearest is suggested).

    Examples
    --------
    >>> text("window", "hann", ["hann", "boxcar"])
    'hann'
    """
    if not isinstance(value, str):
        raise ConfigError(f"{name} must be a string, got {value!r}")
    if choices is not None:
        choices = list(choices)
        if value not in choices:
            raise ConfigError(f"{name} must be one of {', '.join(choices)}, got {value!r}{suggestion(value, choices)}")
    return value


def all_finite(name: str, value) -> None:
    """Refuse NaN or inf anywhere in a nested structure of numbers, lists and tables.

    Parameters
    ----------
    name : str
        The structure's name; the message names the item by its path from it
        (``name.key[i]``).
    value : object
        A number, or a dict, list or tuple of them, nested to any depth.

    Raises
    ------
    ConfigError
        A float in it is NaN or infinite.
    """
    if isinstance(value, dict):
        for key, item in value.items():
            all_finite(f"{name}.{key}", item)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            all_finite(f"{name}[{i}]", item)
    elif isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


#: Longest identifier, and longest system name (a file name made of it stays far below the
#: file system's 255 bytes, with the prefixes and suffixes of temporary and lock files).
MAX_NAME_LENGTH = 100
IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_]*"
CLASS_PATH = rf"{IDENTIFIER}(?:\.{IDENTIFIER})*"
SYSTEM_NAME = r"[A-Za-z0-9_]+(?:[.-][A-Za-z0-9_]+)*"


def _name(name: str, value, pattern: str, what: str, example: str) -> str:
    """``value`` if it is a string matching ``pattern`` whose parts are at most
    :data:`MAX_NAME_LENGTH` long, else a :class:`ConfigError` saying what it must be."""
    if not isinstance(value, str):
        raise ConfigError(f"{name} must be a string, {what}, e.g. {example!r}; got {value!r}")
    shown = repr(value) if len(value) <= 2 * MAX_NAME_LENGTH else repr(value[:MAX_NAME_LENGTH]) + "..."
    if re.fullmatch(pattern, value) is None:
        raise ConfigError(f"{name} must be {what}, e.g. {example!r}; got {shown}")
    parts = value.split(".") if pattern == CLASS_PATH else [value]
    longest = max(len(part) for part in parts)
    if longest > MAX_NAME_LENGTH:
        each = " in each part" if len(parts) > 1 else ""
        raise ConfigError(f"{name} must have at most {MAX_NAME_LENGTH} characters{each}, got {longest}: {shown}")
    return value


def identifier(name: str, value) -> str:
    """``value`` if it is an identifier (a record or component name), else a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given.

    Returns
    -------
    str
        The value.

    Raises
    ------
    ConfigError
        The value is not an identifier, or is longer than :data:`MAX_NAME_LENGTH`.

    Examples
    --------
    >>> identifier("record name", "cone_mm")
    'cone_mm'
    """
    return _name(name, value, IDENTIFIER, "an identifier (a letter or _, then letters, digits and _)", "cone_mm")


def class_path(name: str, value) -> str:
    """``value`` if it is a Modelica class path (a model name), else a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given.

    Returns
    -------
    str
        The value.

    Raises
    ------
    ConfigError
        The value is not identifiers joined by ``.``, or a part is longer than
        :data:`MAX_NAME_LENGTH`.

    Examples
    --------
    >>> class_path("fmu", "Vibrator.Speaker")
    'Vibrator.Speaker'
    """
    what = "a Modelica class name (identifiers of letters, digits and _ joined by dots)"
    return _name(name, value, CLASS_PATH, what, "Vibrator.Speaker")


def system_name(name: str, value) -> str:
    """``value`` if it is a system name, else a :class:`ConfigError`.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        The value given.

    Returns
    -------
    str
        The value.

    Raises
    ------
    ConfigError
        The value is not words joined by single ``-`` or ``.``, or is longer than
        :data:`MAX_NAME_LENGTH`.

    Examples
    --------
    >>> system_name("name", "multisine-encoder")
    'multisine-encoder'
    """
    what = "a system name (words of letters, digits and _ joined by - or .)"
    return _name(name, value, SYSTEM_NAME, what, "multisine-encoder")
