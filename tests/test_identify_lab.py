"""`tendonvib identify`, run as a user runs it (its ``main()``, the parser and pipeline of the
console script; two of the recordings through the installed console script, in a subprocess), on
synthetic lab recordings made with scipy (tests/lab_recordings.py): 500 Hz to 20 kHz, 8 to 120 s;
multisines, band-limited noise, linear and log chirps, stepped sines; 10 to 40 dB of white and
1/f noise and offsets; displacements and accelerations in several units; CSV with and without a
header, MAT v5 and v7.3, HDF5; an extra amplifier pole and a delay; and data that cannot
support Eq. (3).

Tolerances are the required accuracy: K 3 %, zeta 5 %, wn 2 % for a displacement,
5 / 8 / 3 % for an acceleration. Where the data cannot support the model, the command must exit
with code 2 and one line ``tendonvib: error: ...`` naming why (a fit that is not credible, or
lines too coarse for the resonance's half-power bandwidth) and write nothing.
"""

import json
import shutil
from concurrent.futures import ThreadPoolExecutor

import pytest
from cli_in_process import run_main
from lab_recordings import CASES, run_cli

pytestmark = pytest.mark.slow(cpu_s=60)  # 26 recordings written and identified

#: The cases identified by the console script (its exit codes and error line), the others by main():
#: a short record fitted, and one refused as too short for its resonance.
CONSOLE = ("ms1k_8s", "noise_1s")


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    """Every case written, then identified: those of CONSOLE by the console script (in a thread,
    meanwhile), the others by ``main()`` in this process."""
    root = tmp_path_factory.mktemp("lab")

    def run(case, runner):
        folder = root / case.name
        folder.mkdir()
        path, options = case.make(folder)
        proc = runner(["identify", path, *options, "--json", folder / "id.json"], folder)
        out = folder / "id.json"
        return case.name, (proc, json.loads(out.read_text()) if out.exists() else None)

    console = [case for case in CASES if case.name in CONSOLE]
    with ThreadPoolExecutor(max_workers=len(console)) as pool:
        started = pool.map(run, console, [run_cli] * len(console))
        results = dict(run(case, run_main) for case in CASES if case.name not in CONSOLE)
        results |= dict(started)
    yield results
    shutil.rmtree(root)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_lab_recording(case, outcomes):
    proc, report = outcomes[case.name]
    if case.error:
        assert proc.returncode == 2, proc.stdout
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("tendonvib: error: ") and case.error in lines[0]
        assert report is None
        return
    assert proc.returncode == 0, proc.stderr
    errors = {name: report[name] / true - 1 for name, true in case.truth.items()}
    for name, error in errors.items():
        assert abs(error) <= case.tolerance[name], f"{case.name}: {name} off by {100 * error:+.2f} %"
    assert report["K_unit"] == case.K_unit
    assert report["residual"] < 0.1


def test_the_sampling_instant_of_an_acceleration_is_found(outcomes):
    """A recording sampled just after each command (scipy's dlsim) is fitted as such, one sampled
    just before (the DAQ's order) as that: the JSON's settings say which."""
    assert outcomes["accel_sampled_after"][1]["settings"]["sampled"] == "after"
    assert outcomes["accel_sampled_after_declared"][1]["settings"]["sampled"] == "after"
    assert outcomes["accel_mps2_unicode"][1]["settings"]["sampled"] == "before"


def test_the_suite_covers_the_conditions():
    """At least 12 recordings, over the stated rates, lengths and layouts."""
    assert len(CASES) >= 12
    text = " ".join(c.what for c in CASES)
    for condition in (
        "500 Hz",
        "20 kHz",
        "8 s",
        "120 s",
        "multisine",
        "noise",
        "linear chirp",
        "log chirp",
        "stepped",
        "10 dB",
        "40 dB",
        "1/f",
        "offset",
        "MAT v5",
        "MAT v7.3",
        "HDF5",
        "without header",
        "amplifier pole",
        "delay",
        " g,",
        "m/s²",
        "mm/s^2",
    ):
        assert condition in text, condition


def test_dac_held_recordings_keep_zoh_by_default(outcomes):
    """Every recording whose command a DAC held is still fitted as held with ``--intersample``
    left at ``auto`` (its first note says why); the band-limited one names ``bl`` itself."""
    for case in CASES:
        proc, report = outcomes[case.name]
        if report is None or case.name == "bl_measured_input":
            continue
        assert report["settings"]["intersample"] == "zoh", case.name
        assert report["notes"][0].startswith("intersample auto: zoh, "), case.name


def test_refusals_of_a_misfit_name_the_option_that_passes(outcomes):
    """A delay left out names --delay; a second mode, a rational model of two modes with the
    delay of the hold (the half sample a continuous model lacks); a resonance not excited is no
    misfit and keeps its own advice."""
    expected = {
        "unmodelled_delay": "With --delay the fit passes",
        "two_modes": "With --order 2 4 --delay the fit passes",
        "resonance_not_excited": "allow it with --wn-range",
    }
    for name, fragment in expected.items():
        assert fragment in outcomes[name][0].stderr, outcomes[name][0].stderr
    assert "the fit passes" not in outcomes["resonance_not_excited"][0].stderr
    assert not any("delay=True" in outcomes[name][0].stderr for name in expected)  # the command names its flags
