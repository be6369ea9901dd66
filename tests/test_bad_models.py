"""Bad Modelica input gets one clear error naming the model and the reason, and writes nothing."""

import shutil

import pytest

from tendonvib.errors import ModelicaExportError
from tendonvib.fmus import export_fmu
from tendonvib.fmus.modelica import MODELS_DIR

BAD_MODELS = {
    "Nonlinear": (
        "model Nonlinear\n  Real x(start = 0.1);\n  input Real u;\nequation\n"
        "  der(x) * der(x) + x = u;\nend Nonlinear;\n",
        "nonlinear in the derivatives",
    ),
    "Unbalanced": (
        "model Unbalanced\n  Real x;\n  Real y;\n  input Real u;\nequation\n  der(x) = -x + u;\nend Unbalanced;\n",
        "unbalanced: 1 equations for 2 unknowns",
    ),
    "Syntax": ("model Syntax\n  Real x\nequation\n  der(x) = -x;\nend Syntax;\n", "syntax error"),
    "HigherIndex": (
        "model HigherIndex\n  Real x;\n  Real y;\n  input Real u;\nequation\n"
        "  der(x) = y;\n  x = u;\nend HigherIndex;\n",
        "structurally singular",
    ),
}


@pytest.fixture
def library(tmp_path):
    """A copy of tendonvib's Modelica library, to which a bad model is added."""
    folder = tmp_path / "models"
    shutil.copytree(MODELS_DIR, folder, ignore=shutil.ignore_patterns("*.md"))
    return folder


@pytest.mark.parametrize("name", sorted(BAD_MODELS))
def test_bad_model_is_refused_and_nothing_is_written(library, tmp_path, name):
    source, reason = BAD_MODELS[name]
    (library / f"{name}.mo").write_text(source)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(ModelicaExportError) as info:
        export_fmu(name, out / f"{name}.fmu", sources=library)
    message = str(info.value)
    assert name in message
    assert reason in message
    assert list(out.iterdir()) == []


def test_missing_source_folder(tmp_path):
    with pytest.raises(ModelicaExportError, match="does not exist"):
        export_fmu("Vibrator.Speaker", tmp_path / "x.fmu", sources=tmp_path / "nowhere")
    assert not (tmp_path / "x.fmu").exists()


def test_unknown_model_name(library, tmp_path):
    with pytest.raises(ModelicaExportError, match="Vibrator.NoSuchModel"):
        export_fmu("Vibrator.NoSuchModel", tmp_path / "x.fmu", sources=library)
    assert not (tmp_path / "x.fmu").exists()


def test_self_referencing_modifier_is_refused(library, tmp_path):
    (library / "Selfref.mo").write_text(
        "model Selfref\n  parameter Real m = 1;\n  Translational.Mass mass(m = m);\nend Selfref;\n"
    )
    with pytest.raises(ModelicaExportError) as info:
        export_fmu("Selfref", tmp_path / "x.fmu", sources=library)
    assert "Selfref" in str(info.value)
