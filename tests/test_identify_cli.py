"""`tendonvib identify` through the installed console script (subprocess, as FMPy's
test_command_line.py runs its command) and through ``main()``: the main uses, what is written
and refused, and every bad input ending in one line ``tendonvib: error: ...`` with exit code 2,
writing and changing nothing. The console script runs the main use, its refusal, and a few bad
inputs and unwritable outputs of each kind (exit codes, the error line on stderr, nothing on
stdout); the other variants run through ``main()`` in-process, the same parser and pipeline
without a new interpreter's imports.

Data: exact responses of Eq. (3) to DAC-held multisines (scipy's ZOH discretisation,
tests/lab_recordings.py), so a periodic fit recovers the plant to rounding: where the tests
assert 1e-6 that is the accuracy of the data, not a tolerance of the method.
"""

import json
import os
from concurrent.futures import ThreadPoolExecutor

import h5py
import numpy as np
import pytest
import scipy.io
from cli_in_process import run_main
from lab_recordings import G_N, K_TRUE, WN_TRUE, ZETA_TRUE, eq3, held_response, run_cli, schroeder, write_csv

from tendonvib.cli import main

FS = 2000.0
N = 24_000  # 12 s: 6 periods of 2 s


@pytest.fixture(scope="module")
def signals_():
    u = schroeder(FS, 2.0, N + 4000)
    y = held_response(*eq3(), u, FS)
    return np.arange(N) / FS, u[4000:], y[4000:]


def csv_file(path, t, u, y, header="time_s,command [V],disp [mm]"):
    write_csv(path, {"t": t, "u": u, "y": y}, header)
    return path


def check_exact(report, K=K_TRUE):
    assert report["K"] == pytest.approx(K, rel=1e-6)
    assert report["zeta"] == pytest.approx(ZETA_TRUE, rel=1e-6)
    assert report["wn_rad_s"] == pytest.approx(WN_TRUE, rel=1e-6)
    assert set(report["stderr"]) == {"K", "zeta", "wn_rad_s"}


@pytest.mark.slow  # three runs with a figure, two of them of the console script: about 6 s
def test_csv_with_plot_then_refused_then_forced(tmp_path, signals_):
    """The main use, through the console script: JSON and a Bode figure written; a second run
    refuses to replace them (exit 2, both files unchanged); with --force (through ``main()``)
    they are replaced."""
    rec = csv_file(tmp_path / "rec.csv", *signals_)
    out, png = tmp_path / "id.json", tmp_path / "bode.png"
    args = ["identify", rec, "--input", "command", "--output", "disp", "--json", out, "--plot", png]
    proc = run_cli(args, tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    check_exact(report)
    assert report["K_unit"] == "mm/V" and report["estimator"]["method"] == "periodic"
    assert report["settings"]["intersample"] == "zoh"
    assert png.stat().st_size > 10_000 and "zeta" in proc.stdout
    before = (out.read_bytes(), png.read_bytes())
    again = run_cli(args, tmp_path)
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "--force" in again.stderr
    assert (out.read_bytes(), png.read_bytes()) == before
    png.write_bytes(b"old")
    forced = run_main([*args, "--force"], tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert png.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bode.png", "id.json", "rec.csv"]  # no temporaries


def test_mat_hdf5_and_acceleration(tmp_path, signals_):
    """MAT v5 without units (declared on the command line), and an HDF5 acceleration in g fitted
    as s^2 G (K in m/V), through ``main()``."""
    t, u, y = signals_
    scipy.io.savemat(tmp_path / "rec.mat", {"time": t, "u": u, "x_enc": y})
    out = tmp_path / "mat.json"
    proc = run_main(
        [
            "identify",
            tmp_path / "rec.mat",
            "--input",
            "u",
            "--output",
            "x_enc",
            "--output-unit",
            "mm",
            "--input-unit",
            "V",
            "--json",
            out,
        ],
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    check_exact(json.loads(out.read_text()))
    num, den = eq3(K_TRUE * 1e-3)
    uu = schroeder(FS, 2.0, N + 4000)
    a = held_response(np.polymul(num, [1.0, 0, 0]), den, uu, FS)[4000:] / G_N
    with h5py.File(tmp_path / "rec.h5", "w") as f:
        f["time_s"] = t
        f["u"] = u
        f["u"].attrs["unit"] = "V"
        f["acc"] = a
        f["acc"].attrs["unit"] = "g"
    out = tmp_path / "acc.json"
    proc = run_main(["identify", tmp_path / "rec.h5", "--input", "u", "--output", "acc", "--json", out], tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    check_exact(report, K_TRUE * 1e-3)
    assert report["K_unit"] == "m/V" and report["output_kind"] == "acceleration"


def test_time_column_options(tmp_path, signals_):
    """A headerless CSV with time first needs no --fs; --time names a time column; --time none
    with --fs ignores one. In-process (main()), the same parser."""
    t, u, y = signals_
    np.savetxt(tmp_path / "rec.csv", np.column_stack([t, u, y]), delimiter=",")
    out = tmp_path / "a.json"
    assert main(["identify", str(tmp_path / "rec.csv"), "--input", "1", "--output", "2", "--json", str(out)]) == 0
    check_exact(json.loads(out.read_text()))
    write_csv(tmp_path / "named.csv", {"y": y, "u": u, "clock": t}, "x [mm],command [V],clock [s]")
    out = tmp_path / "b.json"
    assert (
        main(
            [
                "identify",
                str(tmp_path / "named.csv"),
                "--input",
                "command",
                "--output",
                "x",
                "--time",
                "clock",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    check_exact(json.loads(out.read_text()))
    out = tmp_path / "c.json"
    assert (
        main(
            [
                "identify",
                str(tmp_path / "rec.csv"),
                "--input",
                "1",
                "--output",
                "2",
                "--time",
                "none",
                "--fs",
                str(FS),
                "--json",
                str(out),
            ]
        )
        == 0
    )
    assert json.loads(out.read_text())["fs_hz"] == FS


def test_options_reach_the_pipeline(tmp_path, signals_, capsys):
    """--periodic no with --window boxcar and --nperseg (one period: leakage-free Welch), --order,
    --delay, --intersample bl: each is honoured and recorded in the report."""
    rec = csv_file(tmp_path / "rec.csv", *signals_)
    base = ["identify", str(rec), "--input", "command", "--output", "disp"]
    out = tmp_path / "w.json"
    assert main([*base, "--periodic", "no", "--window", "boxcar", "--nperseg", "4000", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["estimator"] == {**report["estimator"], "method": "welch", "window": "boxcar", "nperseg": 4000}
    check_exact(report)
    out = tmp_path / "d.json"
    assert main([*base, "--delay", "--json", str(out)]) == 0
    assert abs(json.loads(out.read_text())["delay_s"]) < 1e-7  # of a 500 us sample: none
    out = tmp_path / "r.json"
    assert main([*base, "--order", "0", "2", "--intersample", "bl", "--json", str(out)]) == 0
    assert set(json.loads(out.read_text())) >= {"b0", "a0", "a1"}
    assert "continuous" not in capsys.readouterr().out  # bl was asked for: no note about the hold


# -- bad input: each one line, exit code 2, nothing written --


def _bad_files(folder, t, u, y):
    files = {"ok": csv_file(folder / "ok.csv", t, u, y)}
    files["binary"] = folder / "bin.csv"
    files["binary"].write_bytes(bytes(range(256)) * 64)
    files["latin1"] = folder / "latin.csv"
    write_csv(files["latin1"], {"t": t, "u": u, "y": 1000 * y}, "Zeit [s];Spannung [V];Weg [µm]", ";", "latin-1")
    files["zero"] = csv_file(folder / "zero.csv", t, u, 0 * y)
    yn = y.copy()
    yn[100] = np.nan
    files["nan"] = csv_file(folder / "nan.csv", t, u, yn)
    jitter = t + np.random.default_rng(0).uniform(-0.3, 0.3, t.size) / FS
    files["jitter"] = csv_file(folder / "jitter.csv", jitter, u, y)
    files["short"] = csv_file(folder / "short.csv", t[:40], u[:40], y[:40])
    files["no_energy"] = csv_file(folder / "hf.csv", t, np.sin(2 * np.pi * 500 * t), 0.01 * np.sin(2 * np.pi * 500 * t))
    files["no_time"] = folder / "no_time.csv"
    np.savetxt(files["no_time"], np.column_stack([u, y]), delimiter=",")
    files["missing"] = folder / "none.csv"
    lines = files["ok"].read_text().splitlines()
    for key, line, row in (("bad_cell", 999, "0.5,1,zz"), ("short_row", 1001, "0.5,1"), ("second_row", 2, "0.5,x,1")):
        files[key] = folder / f"{key}.csv"
        files[key].write_text("\n".join([*lines[: line - 1], row, *lines[line:]]) + "\n")
    return files


BAD = [
    ("binary", "binary", ["--input", "0", "--output", "1"], "not a text file"),
    ("latin1", "latin1", ["--input", "Spannung", "--output", "Weg"], "--encoding latin-1"),
    ("nperseg_0", "ok", ["--input", "command", "--output", "disp", "--nperseg", "0"], "--nperseg"),
    (
        "weight_negative",
        "ok",
        ["--input", "command", "--output", "disp", "--weight", "-1"],
        "weight (--weight) must be positive",
    ),
    ("fs_inf", "ok", ["--input", "command", "--output", "disp", "--fs", "inf"], "(--fs) must be a finite number"),
    ("zero_output", "zero", ["--input", "command", "--output", "disp"], "is constant"),
    ("missing_column", "ok", ["--input", "command", "--output", "nope"], "no column 'nope'"),
    ("nan_samples", "nan", ["--input", "command", "--output", "disp"], "NaN"),
    ("non_uniform", "jitter", ["--input", "command", "--output", "disp"], "--resample"),
    ("too_short", "short", ["--input", "command", "--output", "disp"], "at least 64"),
    ("long_segment", "ok", ["--input", "command", "--output", "disp", "--nperseg", "100000"], "--nperseg"),
    ("no_energy_in_band", "no_energy", ["--input", "command", "--output", "disp"], "no energy in the band"),
    ("band_beyond_nyquist", "ok", ["--input", "command", "--output", "disp", "--band", "1", "1500"], "--band"),
    ("no_time_no_fs", "no_time", ["--input", "0", "--output", "1"], "--fs"),
    ("unknown_unit", "ok", ["--input", "command", "--output", "disp", "--output-unit", "furlong"], "--output-unit"),
    (
        "kind_contradicts_unit",
        "ok",
        ["--input", "command", "--output", "disp", "--output-kind", "acceleration"],
        "not an acceleration",
    ),
    ("missing_file", "missing", ["--input", "a", "--output", "b"], "does not exist"),
    ("weight_huge", "ok", ["--input", "command", "--output", "disp", "--weight", "1e300"], "must be at most 1e+06"),
    ("wn_range_huge", "ok", ["--input", "command", "--output", "disp", "--wn-range", "1", "1e300"], "10 times"),
    (
        "weight_band_outside",
        "ok",
        ["--input", "command", "--output", "disp", "--weight-band", "200", "300"],
        "lies outside the fit band",
    ),
    (
        "periodic_with_nperseg",
        "ok",
        ["--input", "command", "--output", "disp", "--periodic", "yes", "--nperseg", "1024"],
        "cannot be combined with --periodic yes",
    ),
    ("bad_cell", "bad_cell", ["--input", "command", "--output", "disp"], "line 999, column 3: 'zz' is not a number"),
    ("short_row", "short_row", ["--input", "command", "--output", "disp"], "line 1001: 2 values, where the rows"),
    ("bad_second_row", "second_row", ["--input", "command", "--output", "disp"], "line 2: '0.5,x,1' is neither"),
]


#: The bad cases also run through the console script: one refused while reading the file, one
#: on an option's value, one by the fit's band (the others through ``main()``).
BAD_CONSOLE = ("binary", "fs_inf", "no_energy_in_band")


@pytest.fixture(scope="module")
def bad_outcomes(tmp_path_factory, signals_):
    """Every bad case, those of BAD_CONSOLE through the console script (in a thread, meanwhile)
    and the others through ``main()``; also a Latin-1 file read with --encoding."""
    folder = tmp_path_factory.mktemp("bad")
    files = _bad_files(folder, *signals_)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}

    def run(case, runner):
        name, file_key, options, _ = case
        work = folder / name
        work.mkdir()
        proc = runner(
            ["identify", files[file_key], *options, "--json", work / "id.json", "--plot", work / "b.png"], work
        )
        return name, (proc, sorted(p.name for p in work.iterdir()))

    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        console = pool.map(run, [c for c in BAD if c[0] in BAD_CONSOLE], [run_cli] * len(BAD_CONSOLE))
        outcomes = dict(run(case, run_main) for case in BAD if case[0] not in BAD_CONSOLE)
        outcomes |= dict(console)
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    latin = run_main(
        [
            "identify",
            files["latin1"],
            "--input",
            "Spannung",
            "--output",
            "Weg",
            "--encoding",
            "latin-1",
            "--json",
            folder / "latin.json",
        ],
        folder,
    )
    return outcomes, before == after, latin, folder


@pytest.mark.slow  # the fixture runs the console script 3 times and main() 22 times: about 8 s
@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_input_is_one_line_and_writes_nothing(case, bad_outcomes):
    outcomes, unchanged, _, _ = bad_outcomes
    proc, written = outcomes[case[0]]
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tendonvib: error: "), proc.stderr
    assert case[3] in lines[0]
    assert proc.stdout == ""  # the error on stderr only
    assert written == []
    assert unchanged  # no input file was touched


@pytest.mark.slow
def test_latin1_is_read_with_encoding(bad_outcomes):
    _, _, latin, folder = bad_outcomes
    assert latin.returncode == 0, latin.stderr
    report = json.loads((folder / "latin.json").read_text())
    assert report["K_unit"] == "µm/V"
    assert report["K"] == pytest.approx(1000 * K_TRUE, rel=1e-6)


def test_debug_shows_the_traceback(tmp_path):
    """--debug: the error propagates (here in-process: main raises)."""
    from tendonvib.errors import RecordingError

    with pytest.raises(RecordingError):
        main(["identify", "--debug", str(tmp_path / "none.csv"), "--input", "a", "--output", "b"])


OUTPUT_MISTAKES = [
    (["--json", "rec.csv", "--force"], "--json", "is the recording being identified"),
    (["--plot", "rec.csv", "--force"], "--plot", "is the recording being identified"),
    (["--plot", "bode.xyz"], "matplotlib cannot write 'xyz' figures"),
    (["--plot", "same.png", "--json", "same.png"], "--json and --plot name the same file"),
    (["--json", "afile/id.json"], "afile is a file, not a folder"),
    (["--plot", "afile/bode.png"], "afile is a file, not a folder"),
]


@pytest.mark.parametrize("options", OUTPUT_MISTAKES, ids=[" ".join(c[0]) for c in OUTPUT_MISTAKES])
def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path, signals_, options):
    """An output that is the recording itself, that both options name, in a format matplotlib does
    not write, or below a file: one line, exit 2, before the fit (nothing printed), the folder as
    it was (the recording byte for byte). The first through the console script, the others
    through ``main()``."""
    args, *fragments = options
    rec = csv_file(tmp_path / "rec.csv", *signals_)
    (tmp_path / "afile").write_text("not a folder")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    runner = run_cli if options is OUTPUT_MISTAKES[0] else run_main
    proc = runner(["identify", rec, "--input", "command", "--output", "disp", *args], tmp_path)
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and all(f in lines[0] for f in fragments), proc.stderr
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


@pytest.mark.parametrize("delimiter", [",", "\t", ";"], ids=["comma", "tab", "semicolon"])
def test_rows_ending_with_a_delimiter_are_read(tmp_path, signals_, delimiter):
    """A spreadsheet's or LabVIEW's export ends every row with the delimiter: the empty field is
    not a column, the header keeps its names and units, and the fit is exact (1e-6, as for the
    plain file)."""
    t, u, y = signals_
    rows = [delimiter.join(["time_s", "command [V]", "disp [mm]", ""])]
    rows += [delimiter.join([f"{a:.9g}", f"{b:.9g}", f"{c:.9g}", ""]) for a, b, c in zip(t, u, y, strict=True)]
    path = tmp_path / "trailing.csv"
    path.write_text("\r\n".join(rows) + "\r\n")
    out = tmp_path / "id.json"
    proc = run_main(["identify", path, "--input", "command", "--output", "disp", "--json", out], tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    check_exact(report)
    assert report["K_unit"] == "mm/V"
