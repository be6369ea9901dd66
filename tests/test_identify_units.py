"""identify on recordings whose headers give units, made with numpy and scipy only: a second-order
plant (K, zeta, wn known) simulated as scipy.signal.lsim simulates it (the input interpolated
linearly between samples) on a grid eight times finer than the recording's, its command a
multisine evaluated in continuous time (so ``--intersample bl`` is exact). K comes out in the
unit the header implies; an unknown unit, values near the floating-point limits and an
incomplete run file are refused (exit 2, one line), the last one accepted with
``--allow-incomplete`` and a note. The refusals run through ``main()`` in-process, one of them
and a fit through the installed console script as well.
"""

import json

import h5py
import numpy as np
import pytest
from cli_in_process import run_main
from lab_recordings import run_cli
from scipy import linalg, signal

from tendonvib.analysis.identify import identify
from tendonvib.analysis.recordings import MAGNITUDE_RANGE, check_magnitude
from tendonvib.errors import RecordingError

K_M, ZETA, WN = -0.68e-3, 0.25, 80.0  # m/V, -, rad/s
FS, SECONDS, FINE = 2000.0, 20.0, 8
G_N, INCH = 9.80665, 0.0254


def plant_recording():
    """(t s, u V, x m, a m/s²) at FS: the plant's displacement and acceleration for a multisine of
    1 V peak, lines every 0.5 Hz from 0.5 to 50 Hz with random phases."""
    n = int(FS * SECONDS)
    t = np.arange(n * FINE) / (FS * FINE)
    lines = np.arange(1, 101) * 0.5
    phases = np.random.default_rng(7).uniform(0, 2 * np.pi, lines.size)
    u = np.zeros_like(t)
    for f, p in zip(lines, phases, strict=True):  # summed line by line, in place: no 100-row array
        u += np.sin(2 * np.pi * f * t + p)
    u /= np.max(np.abs(u))
    den = [1.0, 2 * ZETA * WN, WN**2]
    x = lsim_linear(([K_M * WN**2], den), u, t[1] - t[0])
    a = lsim_linear(([K_M * WN**2, 0.0, 0.0], den), u, t[1] - t[0])
    return t[::FINE], u[::FINE], x[::FINE], a[::FINE]


def lsim_linear(system, u: np.ndarray, dt: float) -> np.ndarray:
    """What ``scipy.signal.lsim(system, u, t)`` returns as its output (zero initial state, the
    input interpolated linearly between samples ``dt`` s apart), to rounding (1e-11 of the
    peak), without lsim's Python loop over the samples.

    lsim's recursion ``x_i = x_(i-1) Ad + u_(i-1) Bd0 + u_i Bd1`` (Ad, Bd0, Bd1 from the
    exponential of its augmented matrix), ``y_i = x_i C^T + D u_i``, run by ``scipy.signal.lfilter``
    once per state, its forcing as the input.
    """
    A, B, C, D = signal.tf2ss(*system)
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n], M[n, n + 1] = A * dt, B[:, 0] * dt, 1.0
    E = linalg.expm(M)  # lsim's, not transposed: x is a column here
    Ad, Bd1 = E[:n, :n], E[:n, n + 1]
    Bd0 = E[:n, n] - Bd1
    forcing = np.outer(np.concatenate([[0.0], u[:-1]]), Bd0) + np.outer(u, Bd1)
    forcing[0] = 0.0  # x_0 = 0
    y = D[0, 0] * u
    for j in range(n):  # C (zI - Ad)^-1 e_j delays by one sample: filter one more and drop the first
        b, a = signal.ss2tf(Ad, np.eye(n)[:, [j]], C, np.zeros((1, 1)))
        y = y + signal.lfilter(np.ravel(b), a, np.append(forcing[:, j], 0.0))[1:]
    return y


@pytest.fixture(scope="module")
def plant():
    return plant_recording()


def write(path, header: str, columns) -> None:
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="", encoding="utf-8")


#: header of the output column -> (the output from x and a, K in that unit, K's unit)
OUTPUTS = {
    "x [µm]": (lambda x, a: x * 1e6, K_M * 1e6, "µm/V"),
    "x [in]": (lambda x, a: x / INCH, K_M / INCH, "in/V"),
    "x [mil]": (lambda x, a: x / (1e-3 * INCH), K_M / (1e-3 * INCH), "mil/V"),
    "acc [g]": (lambda x, a: a / G_N, K_M, "m/V"),
    "acc [mg]": (lambda x, a: a / (1e-3 * G_N), K_M, "m/V"),
    "acc [cm/s2]": (lambda x, a: a / 1e-2, K_M / 1e-2, "cm/V"),
    "acc [in/s^2]": (lambda x, a: a / INCH, K_M / INCH, "in/V"),
    "acc [ft/s/s]": (lambda x, a: a / (12 * INCH), K_M / (12 * INCH), "ft/V"),
    "acc [mm s-2]": (lambda x, a: a / 1e-3, K_M / 1e-3, "mm/V"),
}


@pytest.mark.parametrize("output", sorted(OUTPUTS))
def test_k_in_the_unit_of_the_header(tmp_path, plant, output):
    t, u, x, a = plant
    make, k, k_unit = OUTPUTS[output]
    write(tmp_path / "rec.csv", f"time_s,command [V],{output}", [t, u, make(x, a)])
    result = identify(tmp_path / "rec.csv", "command", output.split()[0], intersample="bl")
    expected_kind = "acceleration" if output.startswith("acc") else "displacement"
    assert (result.units, result.output_kind) == (k_unit, expected_kind)
    p = result.fit.params
    assert p["K"] == pytest.approx(k, rel=1e-3)
    assert (p["zeta"], p["wn_rad_s"]) == (pytest.approx(ZETA, rel=1e-3), pytest.approx(WN, rel=1e-3))


@pytest.mark.parametrize("time_unit, per_s", [("ms", 1e3), ("min", 1 / 60), ("h", 1 / 3600), ("us", 1e6)])
def test_the_time_column_unit_is_applied(tmp_path, plant, time_unit, per_s):
    t, u, x, _ = plant
    write(tmp_path / "rec.csv", f"t [{time_unit}],command [mV],x [mm]", [t * per_s, 1e3 * u, 1e3 * x])
    result = identify(tmp_path / "rec.csv", "command", "x", intersample="bl")
    assert result.fs_hz == pytest.approx(FS, rel=1e-6)
    assert result.units == "mm/mV" and result.fit.params["K"] == pytest.approx(K_M, rel=1e-3)  # 1e3 mm/1e3 mV
    assert result.fit.params["wn_rad_s"] == pytest.approx(WN, rel=1e-3)


def test_the_example_header_through_the_console_script(tmp_path, plant):
    """``time [ms],command [V],acc [mg]``: an acceleration in mg at 2 kHz, K in m/V."""
    t, u, _, a = plant
    write(tmp_path / "lab.csv", "time [ms],command [V],acc [mg]", [1e3 * t, u, a / (1e-3 * G_N)])
    proc = run_cli(["identify", "lab.csv", "--input", "command", "--output", "acc", "--intersample", "bl",
                    "--json", "id.json"], tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "id.json").read_text())
    assert (report["K_unit"], report["output_kind"], report["fs_hz"]) == ("m/V", "acceleration", pytest.approx(FS))
    assert report["K"] == pytest.approx(K_M, rel=1e-3)


def one_error_line(proc) -> str:
    """The single ``tendonvib: error:`` line of a refused command (exit 2)."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, (proc.returncode, proc.stderr)
    assert lines[0].startswith("tendonvib: error: ")
    return lines[0]


@pytest.mark.parametrize(
    "header, column, unit",
    [
        ("time_s,command [V],x [furlong]", "'x'", "'furlong'"),
        ("time [furlong],command [V],x [mm]", "'time'", "'furlong'"),
        ("time_s,command [V],x (x-axis)", "'x'", "'x-axis'"),
        ("time_s,command [parsec],x [mm]", "'command'", "'parsec'"),
    ],
)
def test_an_unknown_unit_is_refused_naming_it_and_the_column(tmp_path, plant, header, column, unit):
    t, u, x, _ = plant
    write(tmp_path / "rec.csv", header, [t, u, 1e3 * x])
    line = one_error_line(run_main(["identify", "rec.csv", "--input", "command", "--output", "x"], tmp_path))
    assert f"column {column}: unknown unit {unit}" in line


def test_a_time_column_not_in_time_is_refused(tmp_path, plant):
    t, u, x, _ = plant
    write(tmp_path / "rec.csv", "time [mm],command [V],x [mm]", [t, u, 1e3 * x])
    line = one_error_line(run_main(["identify", "rec.csv", "--input", "command", "--output", "x"], tmp_path))
    assert "the time column 'time' is in mm, a unit of length, not of time" in line


def test_a_declared_unit_replaces_the_header_one(tmp_path, plant):
    t, u, x, _ = plant
    write(tmp_path / "rec.csv", "time_s,command [V],x (x-axis)", [t, u, 1e3 * x])
    result = identify(tmp_path / "rec.csv", "command", "x", output_unit="mm", intersample="bl")
    assert result.units == "mm/V" and result.fit.params["K"] == pytest.approx(1e3 * K_M, rel=1e-3)


@pytest.mark.parametrize("column, scale", [("x", 1e150), ("command", 1e-150)])
def test_values_near_the_floating_point_limits_are_refused_with_the_scale_found(tmp_path, plant, column, scale):
    """Nothing is estimated: one line, no overflow warning, the column and its largest magnitude."""
    t, u, x, _ = plant
    u, x = (u * scale, 1e3 * x) if column == "command" else (u, 1e3 * x * scale)
    write(tmp_path / "rec.csv", "time_s,command [V],x [mm]", [t, u, x])
    line = one_error_line(run_main(["identify", "rec.csv", "--input", "command", "--output", "x"], tmp_path))
    peak = np.max(np.abs(u if column == "command" else x))
    assert f"column {column!r} reaches {peak:.3g} at most in magnitude" in line
    assert ("above 1e+10" if scale > 1 else "below 1e-15") in line


@pytest.mark.parametrize("scale", [MAGNITUDE_RANGE[1] / 10, 10 * MAGNITUDE_RANGE[0]])
def test_values_within_the_bounds_are_fitted(tmp_path, plant, scale):
    """Just inside the bounds (an output of about 1e9, an input of about 1e-14) the fit is exact."""
    t, u, x, _ = plant
    peak_u, peak_x = np.max(np.abs(u)), np.max(np.abs(x))
    uu, xx = (u, x * scale / peak_x) if scale > 1 else (u * scale / peak_u, x)
    write(tmp_path / "rec.csv", "time_s,command [V],x [m]", [t, uu, xx])
    result = identify(tmp_path / "rec.csv", "command", "x", intersample="bl")
    expected = K_M * (scale / peak_x if scale > 1 else peak_u / scale)
    assert result.fit.params["K"] == pytest.approx(expected, rel=1e-3)


def test_check_magnitude_on_arrays():
    """The check identify's file path makes, on arrays: the bounds themselves pass, so does a zero signal."""
    low, high = MAGNITUDE_RANGE
    for passing in (np.array([high, -1.0]), np.array([-low, 0.0]), np.zeros(8)):
        check_magnitude("y", passing)
    with pytest.raises(RecordingError, match=r"^column 'y' reaches 2e\+10 at most in magnitude, above 1e\+10"):
        check_magnitude("y", np.array([1.0, -2 * high]))
    with pytest.raises(RecordingError, match=r"^rec.csv: column 'u' reaches 5e-16 at most in magnitude, below 1e-15"):
        check_magnitude("u", np.array([low / 2, 0.0]), "rec.csv")


def run_file(path, t, u, x, complete: bool) -> None:
    """A tendonvib run file's layout (README, "Result files"), written with h5py: 20 s of a run
    configured for 60 s at 2 kHz."""
    with h5py.File(path, "w") as f:
        group = f.create_group("channels", track_order=True)
        for name, values, unit in (("time_s", t, "s"), ("command_V", u, "V"), ("encoder_mm", 1e3 * x, "mm")):
            group.create_dataset(name, data=values).attrs["unit"] = unit
        f.attrs["config"] = json.dumps({"name": "lab", "duration_s": 60.0, "daq": {"rate_hz": FS}})
        f.attrs["daq_rate_hz"] = FS
        f.attrs["complete"] = complete


NOTE = "an incomplete run: the file holds 40,000 of the 120,000 samples configured (20 of 60 s, 33.3 %)"


def test_an_incomplete_run_file_is_refused_unless_allowed(tmp_path, plant):
    """The refusal through the console script (exit 2, its one line on stderr), the run allowed
    with ``--allow-incomplete`` through ``main()`` (its note on stdout)."""
    t, u, x, _ = plant
    run_file(tmp_path / "RUN.h5.partial", t, u, x, complete=False)
    args = ["identify", "RUN.h5.partial", "--input", "command_V", "--output", "encoder_mm", "--intersample", "bl"]
    line = one_error_line(run_cli(args, tmp_path))
    assert "RUN.h5.partial is an incomplete run" in line and "--allow-incomplete" in line
    assert "40,000 of the 120,000 samples configured" in line
    proc = run_main([*args, "--allow-incomplete"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"note: {NOTE}" in proc.stdout


def test_an_incomplete_run_in_python(tmp_path, plant):
    t, u, x, _ = plant
    run_file(tmp_path / "run.h5", t, u, x, complete=False)
    with pytest.raises(RecordingError, match=r"allow_incomplete=True"):
        identify(tmp_path / "run.h5", "command_V", "encoder_mm", intersample="bl")
    result = identify(tmp_path / "run.h5", "command_V", "encoder_mm", intersample="bl", allow_incomplete=True)
    assert result.notes[0] == NOTE and result.fit.params["K"] == pytest.approx(1e3 * K_M, rel=1e-3)
    run_file(tmp_path / "done.h5", t, u, x, complete=True)
    assert not any("incomplete" in n for n in identify(tmp_path / "done.h5", "command_V", "encoder_mm",
                                                        intersample="bl").notes)  # fmt: skip
