"""`reproduce --quick` end to end: every output written (a previous one replaced only with
force), strict JSON with finite values, and a report that is a function of the results, whose
conclusions change when the results do; Ctrl-C, wherever it lands (CasADi's optimiser too),
is one line and exit 130, and leaves nothing."""

import copy
import json
import math
import signal
import threading
import time

import pytest
from test_cli import _start
from test_report_claims import check_folder

from tendonvib.cli import main
from tendonvib.errors import OutputError
from tendonvib.reproduction import control as study
from tendonvib.reproduction import reproduce
from tendonvib.reproduction import run as reproduction_run
from tendonvib.reproduction.run import JSON_FILES, build_report, outputs


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """A quick reproduction into a folder that holds a previous report and figure (force)."""
    folder = tmp_path_factory.mktemp("reproduce")
    (folder / "report.md").write_text("old report")
    (folder / "table1.png").write_bytes(b"old figure")
    lines = []
    results = reproduce(folder, quick=True, force=True, progress=lines.append)
    return folder, results, lines


def numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from numbers(v)
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        yield obj


def refuse_constant(name):
    raise ValueError(f"{name} is not JSON")


@pytest.mark.slow(cpu_s=200)  # the quick reproduction of the module fixture, the Ctrl-C run
@pytest.mark.parametrize("name", JSON_FILES.values())
def test_every_json_file_is_strict_with_finite_values(reproduced, name):
    folder, _, _ = reproduced
    data = json.loads((folder / name).read_text(), parse_constant=refuse_constant)
    values = list(numbers(data))
    assert values and all(math.isfinite(v) for v in values)


@pytest.mark.slow
def test_every_output_is_written_and_the_old_ones_replaced(reproduced):
    folder, _, lines = reproduced
    for name in outputs():
        content = (folder / name).read_bytes()
        if name.endswith(".png"):
            assert content[:8] == b"\x89PNG\r\n\x1a\n" and len(content) > 10_000, name  # a drawn figure
        else:
            assert len(content) > 100, name
    assert not [p.name for p in folder.iterdir() if p.name.endswith(".partial")]
    assert lines[-1].startswith("done in")


@pytest.mark.slow
def test_the_report_is_made_from_the_results(reproduced):
    """report.md is what build_report makes of the results, and conclusions.json what it compared."""
    folder, results, _ = reproduced
    report, found = build_report(results)
    assert report.markdown() == (folder / "report.md").read_text()
    assert json.loads((folder / "conclusions.json").read_text()) == json.loads(json.dumps(found))
    md = report.markdown()
    assert "| 66.7 |" in md and "Eq. (4)" in md and "Amplitude control on a tendon load" in md


@pytest.mark.slow
def test_altered_results_change_the_conclusions(reproduced):
    """The same run's results with one Table I and one Table II number moved to either side of a
    verdict's threshold: the conclusions and the sentences follow."""
    _, results, _ = reproduced

    def report_of(analog_50hz_change, k_scale):
        r = copy.deepcopy(results)
        held = r["table1"]["held"]["analog_pct"]
        held[:] = [held[0]] * (len(held) - 1) + [held[0] + analog_50hz_change]
        r["table2"]["paper_method"]["10-100 Hz"]["analog"]["K_mm_per_V"] = (
            r["table2"]["paper"]["analog"]["K_mm_per_V"] * k_scale
        )
        report, found = build_report(r)
        return report.markdown(), found

    flat_md, flat = report_of(1.0, 1.02)
    rise_md, rise = report_of(20.0, 0.80)
    assert flat["table1"]["flat"]["held"]["analog"]["down_to"] == 50.0
    assert rise["table1"]["flat"]["held"]["analog"]["down_to"] == 66.7
    assert "the analog column is flat within 5 points down to 50 Hz;" in flat_md
    assert "then +20.0 points at 50 Hz" in rise_md
    assert flat["claims"]["table2.10-100 Hz.analog.K_mm_per_V"]["holds"] is True
    assert rise["claims"]["table2.10-100 Hz.analog.K_mm_per_V"]["holds"] is False
    words = "-20.0 % from the paper's -0.582: outside the 5 % tolerance"
    assert words in rise_md and words not in flat_md


@pytest.mark.slow
def test_every_claim_of_the_quick_reproduction_against_its_numbers(reproduced):
    """The checks of test_report_claims.py on the fresh quick reproduction's folder."""
    check_folder(reproduced[0])


def test_refuses_a_folder_with_a_previous_output_before_running(tmp_path, capsys):
    """A figure alone is enough: nothing is replaced without --force, and nothing runs."""
    (tmp_path / "table1.png").write_bytes(b"a figure of another run")
    with pytest.raises(OutputError, match=r"table1\.png.*--force"):
        reproduce(tmp_path, quick=True, progress=lambda line: pytest.fail(f"it ran: {line}"))
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    assert "table1.png" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table1.png"]
    assert (tmp_path / "table1.png").read_bytes() == b"a figure of another run"


@pytest.mark.slow
def test_amplitude_control_criteria(reproduced):
    """The study's criteria, on the quick study's 5-s profile with the reproduction's identified
    model: the closed loop within +-5 % of 1 mm on every load and through the step after 0.5 s
    of settling, every command within +-10 V, the step recovered within 0.5 s, and the
    feedforward more than 10 % off on the stiff load; the claims of conclusions.json say so."""
    loads = reproduced[1]["control"]
    claims = reproduced[1]["conclusions"]["claims"]
    for load in study.LOADS:
        closed = loads[load]["amplitude"]
        assert closed["max_dev_pct"] <= 5.0, load
        assert closed["settling_s"] is not None and closed["settling_s"] <= 0.5, load
        for controller in study.CONTROLLERS:
            assert loads[load][controller]["max_command_V"] <= 10.0
    assert loads["stiff"]["feedforward"]["max_dev_pct"] > 10.0
    assert all(claims[f"control.{load}.amplitude"]["holds"] for load in study.LOADS)
    assert all(claims[f"control.command.{c}"]["holds"] for c in study.CONTROLLERS)
    assert claims["control.step"]["holds"] and not claims["control.stiff.feedforward"]["holds"]
    # the accelerometers see the amplitude to within the base's motion (0.1 point: the chain's
    # rounding and the Hilbert envelope's edge error are far below it)
    for load in study.LOADS:
        closed = loads[load]["amplitude"]
        assert closed["sensed_vs_true_pct"] < 1.0
        assert abs(closed["sensed_vs_true_pct"] - closed["base_motion_pct"]) < 0.1
        if load != "unloaded":
            assert closed["min_contact_N"] > 0.0  # the tip stays on the skin


@pytest.mark.slow
def test_control_json_figures_and_report_section(reproduced):
    """control.json is the study's loads: every load and controller with the five figures and the
    others (finite; settling_s may be null), the settings being in setup.json; one drawn figure per
    load, and the report section carries the table and figures."""
    folder, results, _ = reproduced
    content = json.loads((folder / "control.json").read_text(), parse_constant=refuse_constant)
    assert content == json.loads(json.dumps(results["control"]))
    keys = {"max_dev_pct", "rms_dev_pct", "max_command_V", "settling_s", "sensed_vs_true_pct", "base_motion_pct"}
    assert list(content) == list(study.LOADS) and results["setup"]["control"]["band_pct"] == study.BAND_PCT
    for load in study.LOADS:
        assert list(content[load]) == list(study.CONTROLLERS)
        for controller, figures in content[load].items():
            assert keys <= set(figures)
            for key, value in figures.items():
                assert (value is None and key == "settling_s") or math.isfinite(value), (load, controller, key)
    text = (folder / "report.md").read_text()
    assert "## Amplitude control on a tendon load" in text
    for load in study.LOADS:
        assert (folder / study.figure_name(load)).stat().st_size > 10_000
        assert f"({study.figure_name(load)})" in text
    stiff = results["control"]["stiff"]
    assert f"{stiff['feedforward']['max_dev_pct']:.4g}" in text and f"{stiff['amplitude']['max_dev_pct']:.4g}" in text
    assert "within the study's +-5 % band" in text and "within the DAC's 10 V range" in text


def test_an_interrupted_or_failed_reproduction_leaves_nothing(tmp_path, monkeypatch):
    """Outputs are staged beside --out: Ctrl-C or an error after some are written leaves no
    folder (not even the parents it created), and an earlier reproduction's files as they were."""

    def partial_run(stop):
        def run(out, quick, progress):
            (out / "table1.png").write_bytes(b"new figure")
            (out / "sweep-encoder-mass").mkdir()
            raise stop

        return run

    monkeypatch.setattr(reproduction_run, "_run", partial_run(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt, match="nothing was written to"):
        reproduce(tmp_path / "new" / "out", quick=True)
    monkeypatch.setattr(reproduction_run, "_run", partial_run(OutputError("disk full")))
    with pytest.raises(OutputError, match="disk full"):
        reproduce(tmp_path / "new" / "out", quick=True)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "table1.png").write_bytes(b"old figure")
    monkeypatch.setattr(reproduction_run, "_run", partial_run(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path / "old", quick=True, force=True)
    assert [p.name for p in tmp_path.iterdir()] == ["old"]
    assert [p.name for p in (tmp_path / "old").iterdir()] == ["table1.png"]
    assert (tmp_path / "old" / "table1.png").read_bytes() == b"old figure"


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(), reason="signals need the main thread")
def test_a_ctrl_c_that_a_library_swallows_stops_the_reproduction(tmp_path, monkeypatch):
    """A KeyboardInterrupt lost on the way (as in an io finalizer) is raised again at the next
    stage, and nothing is written."""
    lines = []

    def swallowing_run(out, quick, progress):
        (out / "table1.png").write_bytes(b"new figure")
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass  # lost
        progress("[2/7] the next stage")
        lines.append("it went on")

    monkeypatch.setattr(reproduction_run, "_run", swallowing_run)
    with pytest.raises(KeyboardInterrupt, match="nothing was written"):
        reproduce(tmp_path / "out", quick=True, progress=lines.append)
    assert lines == [] and list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_is_one_line_exit_130_and_leaves_nothing(tmp_path):
    """`tendonvib reproduce --quick` interrupted once it has started writing (a file in the
    folder staged beside --out): exit 130, one line, no traceback, and nothing left, not even
    the parent folder it created."""
    proc = _start(["reproduce", "--quick", "--out", "new/X"], tmp_path)
    deadline = time.monotonic() + 240
    while not list(tmp_path.glob("new/.X.*.partial/*")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "nothing was written in the staging folder"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = err.strip().splitlines()
    assert proc.returncode == 130, err
    assert len(lines) == 1 and lines[0].startswith("tendonvib: interrupted; nothing was written"), err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
