"""Shared fixtures: the FMUs are built once per test session (or taken from the cache), and no
test may leave anything in the temp folder.

The session gets a temp folder of its own (``TMPDIR``, inherited by the subprocesses the CLI
tests start), so that what another process on the machine writes to /tmp cannot be mistaken
for a leak; Dask's scratch space goes to pytest's own folder.

Scheduling on several workers (``pytest -n auto --dist loadgroup``): the tests of one file run on
one worker, in order, so that a file's module fixtures are made once; a test marked ``spread``
(independent of its file's module fixtures) is a unit of its own, so that long cases of one file
run side by side. Units that hold a test marked ``slow`` start first, so that no long unit is
left to run alone at the end; among them, those whose ``slow`` mark gives the CPU time of the
unit (``pytest.mark.slow(cpu_s=...)``, measured on 2 CPUs) start longest first, then the others.
"""

import os
import signal
import tempfile
from pathlib import Path

import pytest

from tendonvib.fmus import MODELS, build_fmu

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    # A shell without job control starts a background command with SIGINT ignored (POSIX), and the
    # ignored disposition would pass to every process the tests start: the Ctrl-C tests need it taken.
    signal.signal(signal.SIGINT, signal.default_int_handler)


def _declared_cpu_s(group: list) -> float:
    """The largest CPU time (s) a ``slow(cpu_s=...)`` mark of the group's tests declares, 0 if none."""
    return max((mark.kwargs.get("cpu_s", 0.0) for item in group for mark in item.iter_markers("slow")), default=0.0)


def pytest_collection_modifyitems(items):
    """One xdist group per file (per test for ``spread`` tests), the groups holding a ``slow``
    test first (the longest declared first), each group's tests in their order."""
    groups: dict[str, list] = {}
    for item in items:
        name = item.nodeid if item.get_closest_marker("spread") else item.module.__name__
        if item.config.pluginmanager.hasplugin("xdist") and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(name))
        groups.setdefault(name, []).append(item)
    ordered = sorted(
        groups.values(),
        key=lambda group: (not any(i.get_closest_marker("slow") for i in group), -_declared_cpu_s(group)),
    )
    items[:] = [item for group in ordered for item in group]


@pytest.fixture(scope="session", autouse=True)
def session_tmpdir(tmp_path_factory):
    """A private temp folder for the whole session."""
    folder = tmp_path_factory.mktemp("tmpdir")
    scratch = tmp_path_factory.mktemp("dask-scratch")
    saved = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"] = str(folder)
    os.environ["DASK_TEMPORARY_DIRECTORY"] = str(scratch)
    tempfile.tempdir = str(folder)
    import dask

    with dask.config.set({"temporary-directory": str(scratch)}):
        yield Path(folder)
    if saved[0] is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = saved[0]
    tempfile.tempdir = saved[1]


@pytest.fixture(autouse=True)
def leaves_nothing_in_the_temp_folder(session_tmpdir):
    """Fail a test that leaves files or folders in the temp folder."""
    before = set(os.listdir(session_tmpdir))
    yield
    left = sorted(set(os.listdir(session_tmpdir)) - before)
    if left:
        pytest.fail(f"the test left {', '.join(left)} in the temp folder {session_tmpdir}")


@pytest.fixture(scope="session")
def fmus():
    """Model name -> path of its FMU, built from the Modelica sources."""
    return {name: build_fmu(name) for name in MODELS}
