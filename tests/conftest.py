"""Shared fixtures: the FMUs are built once per test session (or taken from the cache)."""

import pytest

from tendonvib.fmus import MODELS, build_fmu


@pytest.fixture(scope="session")
def fmus():
    """Model name -> path of its FMU, built from the Modelica sources."""
    return {name: build_fmu(name) for name in MODELS}
