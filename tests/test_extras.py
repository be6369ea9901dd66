"""The optional extras, as FMPy has them: the core installs and imports alone, ``--help`` answers at
once without the extras, a command whose extra is missing is one line naming it, and the README's
test command is the one ``.ci/run`` runs and installs every extra the tests use.

A missing module is simulated in a subprocess by ``sys.modules[name] = None`` (an import then
raises ``ModuleNotFoundError`` and ``importlib.util.find_spec`` finds nothing), so the test needs
no second environment.
"""

import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXE = Path(sys.executable).with_name("tendonvib")
EXTRA_MODULES = ("dask", "distributed", "xarray", "h5netcdf", "matplotlib", "libcosimpy")
#: ``tendonvib --help``'s wall time, the best of three console-script starts (measured 0.1 s on
#: the README's machine; the best of three because other processes share the machine)
HELP_S = 0.5


def python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -c CODE`` in ``cwd``."""
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_import_and_help_load_no_extra(tmp_path):
    code = (
        "import sys, contextlib, io\n"
        f"extras = set({EXTRA_MODULES!r})\n"
        "import tendonvib\n"
        "imported = sorted({m.split('.')[0] for m in sys.modules} & extras)\n"
        "from tendonvib.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print(imported, sorted({m.split('.')[0] for m in sys.modules} & extras))\n"
    )
    proc = python(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[] []"


def test_help_answers_within_half_a_second(tmp_path):
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        proc = subprocess.run([str(EXE), "--help"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
        walls.append(time.perf_counter() - t0)
        assert proc.returncode == 0 and "sweep" in proc.stdout
    assert min(walls) < HELP_S, walls


def missing(module: str, argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """``tendonvib ARGV`` with ``module`` not importable."""
    code = f"import sys\nsys.modules[{module!r}] = None\nfrom tendonvib.cli import main\nsys.exit(main({argv!r}))\n"
    return python(code, cwd)


@pytest.mark.parametrize(
    "module, argv, extra",
    [
        ("dask", ["sweep", "encoder-mass", "--out", "s"], "sweeps"),
        ("xarray", ["sweep", "encoder-mass", "--out", "s"], "sweeps"),
        ("h5netcdf", ["sweep", "encoder-mass", "--out", "s"], "sweeps"),
        ("matplotlib", ["reproduce", "--out", "r", "--quick"], "plot"),
        ("dask", ["reproduce", "--out", "r", "--quick"], "sweeps"),  # its encoder-mass sweep and drawn rigs
        ("matplotlib", ["identify", "rec.csv", "--input", "u", "--output", "y", "--plot", "bode.png"], "plot"),
        # found by find_spec, missing when imported: the same line, from the import itself
        ("matplotlib.backend_bases", ["identify", "rec.csv", "--input", "u", "--output", "y", "--plot", "b.png"],
         "plot"),
    ],
)  # fmt: skip
def test_a_missing_extra_is_one_line_before_any_work(tmp_path, module, argv, extra):
    proc = missing(module, argv, tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    top = module.split(".")[0]
    assert lines == [
        f"tendonvib: error: {top} is not installed: install tendonvib[{extra}] "
        f"(from a clone: pip install -e '.[{extra}]')"
    ], proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_listing_the_sweeps_needs_no_extra(tmp_path):
    proc = missing("dask", ["sweep", "--list"], tmp_path)
    assert proc.returncode == 0 and "encoder-mass" in proc.stdout, proc.stderr


def test_tendonvib_bench_says_where_the_benchmark_is(tmp_path):
    for argv in (["bench"], ["bench", "--check", "--json", "out.json", "--readme", "README.md"]):
        proc = subprocess.run([str(EXE), *argv], cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2
        (line,) = proc.stderr.strip().splitlines()
        assert line.startswith("tendonvib: error: ") and "python -m benchmarks" in line
    assert list(tmp_path.iterdir()) == []


def requirement_names(requirements: list[str]) -> set[str]:
    """``"dask[distributed]>=2024.1"`` -> {"dask", "distributed"}; ``"tendonvib[a,b]"`` -> {"tendonvib[a]", ...}."""
    names = set()
    for req in requirements:
        name, extras = re.match(r"\s*([A-Za-z0-9_.-]+)\s*(?:\[([^\]]*)\])?", req).groups()
        extras = [e.strip() for e in (extras or "").split(",") if e.strip()]
        names |= {f"tendonvib[{e}]" for e in extras} if name == "tendonvib" else {name.lower(), *extras}
    return names


def test_the_core_needs_no_extra_and_the_test_extra_pulls_every_one():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = requirement_names(project["dependencies"])
    extras = {name: requirement_names(reqs) for name, reqs in project["optional-dependencies"].items()}
    assert not core & set(EXTRA_MODULES), core
    assert {"dask", "distributed", "xarray", "h5netcdf"} <= extras["sweeps"]
    assert "matplotlib" in extras["plot"]
    assert {"libcosimpy", "tendonvib[sweeps]"} <= extras["bench"]
    assert {"tendonvib[sweeps]", "tendonvib[plot]", "tendonvib[bench]"} <= extras["test"]
    from tendonvib.cli import EXTRAS

    for extra, modules in EXTRAS.items():
        assert set(modules) <= extras[extra], extra


def test_the_benchmark_is_not_in_the_package():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert config["include"] == ["tendonvib*"]
    assert not (ROOT / "tendonvib" / "bench").exists() and (ROOT / "benchmarks" / "__main__.py").is_file()
    stepper = (ROOT / "tendonvib" / "cosim" / "core" / "stepper.c").read_text()
    assert re.findall(r"^int (\w+)\(", stepper, flags=re.M) == ["tv_advance_exact", "tv_advance_explicit"]


def test_ci_runs_exactly_the_readme_test_command():
    section = (ROOT / "README.md").read_text().split("## Two commands", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"^```\n(.*?)\n```", section, flags=re.S | re.M)
    assert len(commands) >= 2 and '".[test]"' in commands[1]
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert ci[-1] == commands[1], "the README's test command and .ci/run differ"
