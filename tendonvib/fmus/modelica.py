"""Modelica front end: parse ``.mo`` sources with pymoca and flatten one model into a CasADi DAE.

The DAE is ``r(der(x), x, z, u, p, t) = 0`` with states ``x``, algebraic variables ``z``,
inputs ``u`` and parameters ``p`` (pymoca's CasADi backend); ``when`` clauses are taken out
before pymoca's translation and kept as :class:`~tendonvib.fmus.events.WhenClause`. Units and descriptions are
read from pymoca's flattened tree, which the CasADi model does not carry.
"""

from __future__ import annotations

import contextlib
import io
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from tendonvib.checks import class_path
from tendonvib.errors import ModelicaExportError
from tendonvib.fmus import events

__all__ = ["MODELS_DIR", "FlatModel", "Metadata", "flatten", "parse_library", "source_files"]

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

# pymoca 0.12 calls MX.__div__, which casadi 3.8 removed. pyproject pins casadi 3.7.2, where it
# exists; this guard keeps a newer casadi working too (toolchain note, trap 1).
if not hasattr(ca.MX, "__div__"):
    ca.MX.__div__ = ca.MX.__truediv__

_PYMOCA_OPTIONS = {
    "detect_aliases": True,
    "check_balanced": False,
}


@dataclass
class Metadata:
    """Unit, description and declared range of one flattened variable.

    Parameters
    ----------
    unit : str, optional
        The Modelica ``unit`` attribute (``"N.s/m"``), ``""`` where not declared.
    description : str, optional
        The variable's description string.
    min, max : float or None, optional
        The declared range, in ``unit``; None where not declared.
    """

    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None


def _bound(attribute) -> float | None:
    value = getattr(attribute, "value", None)
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


@dataclass
class FlatModel:
    """A flattened Modelica model: pymoca's CasADi DAE plus variable metadata.

    Parameters
    ----------
    name : str
        Fully qualified Modelica class name.
    dae : pymoca CasadiSysModel
        The DAE ``r(der(x), x, z, u, p, t) = 0``.
    metadata : dict, optional
        Flattened variable name -> :class:`Metadata`.
    description : str, optional
        The class's description string.
    whens : list of WhenClause, optional
        Its ``when`` clauses (:func:`tendonvib.fmus.events.clauses`).
    """

    name: str
    dae: Any  # pymoca's CasadiSysModel
    metadata: dict[str, Metadata] = field(default_factory=dict)
    description: str = ""
    whens: list[events.WhenClause] = field(default_factory=list)


def source_files(sources: Path | str | None = None) -> list[Path]:
    """All ``.mo`` files of a model library folder, sorted; the default is tendonvib's own.

    Parameters
    ----------
    sources : Path or str or None, optional
        The folder (searched recursively); None: :data:`MODELS_DIR`.

    Returns
    -------
    list of Path
        The files, sorted.

    Raises
    ------
    ModelicaExportError
        The folder does not exist or holds no ``.mo`` file.
    """
    folder = Path(sources) if sources is not None else MODELS_DIR
    if not folder.is_dir():
        raise ModelicaExportError(str(folder), "the Modelica source folder does not exist")
    files = sorted(folder.rglob("*.mo"))
    if not files:
        raise ModelicaExportError(str(folder), "the folder holds no .mo file")
    return files


def parse_library(files: list[Path]):
    """Parse and merge ``.mo`` files into one pymoca AST; a syntax error names its file.

    Parameters
    ----------
    files : list of Path
        The ``.mo`` files (:func:`source_files`).

    Returns
    -------
    pymoca Tree
        The merged library.

    Raises
    ------
    ModelicaExportError
        A file does not exist or has a syntax error.
    """
    from pymoca import parser

    tree = None
    for path in files:
        if not path.is_file():
            raise ModelicaExportError(str(path), "the Modelica source file does not exist")
        text = path.read_text(encoding="utf-8")
        stderr = io.StringIO()
        try:
            with contextlib.redirect_stderr(stderr):
                parsed = parser.parse(text)
        except Exception as exc:  # pymoca raises bare Exceptions on syntax errors
            raise ModelicaExportError(path.name, f"Modelica syntax error: {exc}") from exc
        if parsed is None or stderr.getvalue().strip():
            message = stderr.getvalue().strip().splitlines()
            raise ModelicaExportError(path.name, "Modelica syntax error: " + (message[0] if message else "unparsable"))
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    return tree


def flatten(model_name: str, sources: Path | str | None = None) -> FlatModel:
    """Flatten ``model_name`` from the library in ``sources`` into a :class:`FlatModel`.

    Parameters
    ----------
    model_name : str
        Fully qualified Modelica class, e.g. ``"Vibrator.Speaker"``.
    sources : Path or str or None, optional
        Folder of ``.mo`` files; default tendonvib's own ``models`` folder.

    Returns
    -------
    FlatModel
        The DAE, its variables' metadata and its ``when`` clauses.

    Raises
    ------
    ConfigError
        If ``model_name`` is not a Modelica class path (:func:`tendonvib.checks.class_path`).
    ModelicaExportError
        On a missing file or folder, a syntax error, an unknown class, or a model pymoca
        cannot translate.
    """
    model_name = class_path("the Modelica model name", model_name)
    from pymoca import ast
    from pymoca import tree as pymoca_tree
    from pymoca.backends.casadi.api import generate_model

    library = parse_library(source_files(sources))
    try:
        flat = pymoca_tree.flatten(library, ast.ComponentRef.from_string(model_name))
    except Exception as exc:
        raise ModelicaExportError(model_name, f"pymoca could not flatten it: {exc}") from exc
    flat_class = next(iter(flat.classes.values()))
    whens = events.clauses(flat_class, model_name)
    events.strip(library)  # pymoca's CasADi backend cannot translate them (tendonvib.fmus.events)
    metadata = {}
    for name, symbol in flat_class.symbols.items():
        unit = getattr(symbol.unit, "value", "") or ""
        metadata[name] = Metadata(
            unit=str(unit), description=str(symbol.comment or ""), min=_bound(symbol.min), max=_bound(symbol.max)
        )
    pymoca_logger = logging.getLogger("pymoca")
    level = pymoca_logger.level
    pymoca_logger.setLevel(logging.ERROR)
    try:
        dae = generate_model(library, model_name, dict(_PYMOCA_OPTIONS))
    except Exception as exc:
        raise ModelicaExportError(model_name, f"pymoca could not translate it: {exc}") from exc
    finally:
        pymoca_logger.setLevel(level)
    return FlatModel(
        name=model_name, dae=dae, metadata=metadata, description=str(flat_class.comment or ""), whens=whens
    )
