"""`tendonvib identify` on CSV, MAT and HDF5 recordings made here (no cosim), and bad input."""

import json

import h5py
import numpy as np
import pytest
import scipy.io
from signals import FS, K_TRUE, PERIOD, WN_TRUE, ZETA_TRUE, respond, schroeder

from tendonvib.cli import main

N = 8 * PERIOD  # 13 s


@pytest.fixture(scope="module")
def signals_():
    u = schroeder(N + PERIOD)
    y = respond(u)
    return np.arange(N) / FS, u[PERIOD:], y[PERIOD:]


def write_csv(path, t, u, y, header=True):
    data = np.column_stack([t, u, y])
    np.savetxt(path, data, delimiter=",", header="time_s,command [V],disp [mm]" if header else "", comments="")


def identify_ok(recording, out, *options):
    """Run ``tendonvib identify RECORDING OPTIONS --json OUT``; it must succeed. Returns the report."""
    assert main(["identify", str(recording), *options, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def check_report(path):
    report = json.loads(path.read_text())
    # Hann default: the paper's estimator; its smoothing bias limits the fit to about 1 %
    assert report["K"] == pytest.approx(K_TRUE, rel=0.01)
    assert report["zeta"] == pytest.approx(ZETA_TRUE, rel=0.02)
    assert report["wn_rad_s"] == pytest.approx(WN_TRUE, rel=0.01)
    assert set(report["stderr"]) == {"K", "zeta", "wn_rad_s"}
    return report


def test_csv_with_header_and_plot(tmp_path, signals_, capsys):
    t, u, y = signals_
    write_csv(tmp_path / "rec.csv", t, u, y)
    out, png = tmp_path / "id.json", tmp_path / "bode.png"
    identify_ok(tmp_path / "rec.csv", out, "--input", "command", "--output", "disp", "--plot", str(png))
    report = check_report(out)
    assert report["K_unit"] == "mm/V"
    assert png.stat().st_size > 10_000
    assert "zeta" in capsys.readouterr().out


def test_csv_without_header_by_index_and_fs(tmp_path, signals_):
    t, u, y = signals_
    np.savetxt(tmp_path / "rec.csv", np.column_stack([u, y]), delimiter=",")
    out = tmp_path / "id.json"
    identify_ok(tmp_path / "rec.csv", out, "--input", "0", "--output", "1", "--fs", str(FS))
    check_report(out)


def test_mat_file_as_simulink_saves_it(tmp_path, signals_):
    t, u, y = signals_
    scipy.io.savemat(tmp_path / "rec.mat", {"time": t, "u": u, "x_enc": y})
    out = tmp_path / "id.json"
    identify_ok(tmp_path / "rec.mat", out, "--input", "u", "--output", "x_enc")
    check_report(out)


def test_hdf5_and_acceleration_output(tmp_path, signals_):
    t, u, y = signals_
    a = np.gradient(np.gradient(y, 1 / FS), 1 / FS)  # mm/s^2
    with h5py.File(tmp_path / "rec.h5", "w") as f:
        f["time_s"] = t
        f["u"] = u
        f["acc"] = a
    out = tmp_path / "id.json"
    report = identify_ok(tmp_path / "rec.h5", out, "--input", "u", "--output", "acc", "--output-kind", "acceleration")
    # the 1 Hz Butterworth high-passes (n = 2) bias the fit, as in the paper's Table II
    assert report["K"] == pytest.approx(K_TRUE, rel=0.25)
    assert report["wn_rad_s"] == pytest.approx(WN_TRUE, rel=0.1)


def refused(tmp_path, capsys, args, match):
    out = tmp_path / "id.json"
    assert main(["identify", *args, "--json", str(out), "--plot", str(tmp_path / "x.png")]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "x.png").exists()


def test_missing_column(tmp_path, signals_, capsys):
    t, u, y = signals_
    write_csv(tmp_path / "rec.csv", t, u, y)
    refused(tmp_path, capsys, [str(tmp_path / "rec.csv"), "--input", "command", "--output", "nope"], "no column 'nope'")


def test_nan_samples(tmp_path, signals_, capsys):
    t, u, y = signals_
    y = y.copy()
    y[100] = np.nan
    write_csv(tmp_path / "rec.csv", t, u, y)
    refused(tmp_path, capsys, [str(tmp_path / "rec.csv"), "--input", "command", "--output", "disp"], "NaN")


def test_non_uniform_time_stamps_and_resample(tmp_path, signals_, capsys):
    t, u, y = signals_
    jitter = t + np.random.default_rng(0).uniform(-0.3, 0.3, t.size) / FS
    write_csv(tmp_path / "rec.csv", jitter, u, y)
    refused(tmp_path, capsys, [str(tmp_path / "rec.csv"), "--input", "command", "--output", "disp"], "not uniform")
    out = tmp_path / "ok.json"
    report = identify_ok(tmp_path / "rec.csv", out, "--input", "command", "--output", "disp", "--resample")
    assert report["wn_rad_s"] == pytest.approx(WN_TRUE, rel=0.02)


def test_fewer_samples_than_a_window(tmp_path, signals_, capsys):
    t, u, y = signals_
    write_csv(tmp_path / "rec.csv", t[:1000], u[:1000], y[:1000])
    refused(
        tmp_path, capsys, [str(tmp_path / "rec.csv"), "--input", "command", "--output", "disp"], "fewer than one window"
    )


def test_input_without_energy_in_the_band(tmp_path, signals_, capsys):
    t, _, _ = signals_
    u = np.sin(2 * np.pi * 500 * t)
    write_csv(tmp_path / "rec.csv", t, u, 0.01 * u)
    refused(
        tmp_path, capsys, [str(tmp_path / "rec.csv"), "--input", "command", "--output", "disp"], "no energy in the band"
    )


def test_missing_file(tmp_path, capsys):
    refused(tmp_path, capsys, [str(tmp_path / "none.csv"), "--input", "a", "--output", "b"], "does not exist")
