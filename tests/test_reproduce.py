"""`tendonvib reproduce --quick`: every JSON file with finite values, and the shape of Table I."""

import json
import math

import pytest

from tendonvib.cli import main

FILES = [
    "table1.json",
    "filters.json",
    "table2.json",
    "detached.json",
    "feedforward.json",
    "encoder_mass.json",
    "small_displacement.json",
]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(folder)]) == 0
    return folder


def numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from numbers(v)
    elif isinstance(obj, int | float) and not isinstance(obj, bool):
        yield obj


@pytest.mark.parametrize("name", FILES)
def test_every_json_file_with_finite_values(out, name):
    data = json.loads((out / name).read_text())
    values = list(numbers(data))
    assert values and all(math.isfinite(v) for v in values)


def test_report_and_figures(out):
    for name in (
        "report.md",
        "report.html",
        "table1.png",
        "fig2_traces.png",
        "fig3_bode_attached.png",
        "fig4_bode_detached.png",
        "fig5a_feedforward.png",
        "fig5b_spectrogram.png",
        "encoder_mass.png",
    ):
        assert (out / name).stat().st_size > 1000, name
    md = (out / "report.md").read_text()
    assert "| 66.7 |" in md and "Eq. (4)" in md and "paper" in md


def test_table1_shape(out):
    t1 = json.loads((out / "table1.json").read_text())
    rates, digital, analog = t1["rates_hz"], t1["digital_pct"], t1["analog_pct"]
    at = {r: i for i, r in enumerate(rates)}
    assert digital[at[66.7]] > digital[at[1000.0]] and digital[at[50.0]] > digital[at[1000.0]]
    # the analog column changes little down to 66.7 Hz (within 15 %); at 50 Hz the drive held at
    # the loop rate aliases the sweep's top into 0-5 Hz (see the report); with a smooth drive the
    # analog column changes little at every rate (within 5 %)
    base = analog[at[20000.0]]
    assert all(abs(a / base - 1) < 0.15 for r, a in zip(rates, analog, strict=True) if r >= 66.7)
    smooth = t1["variants"]["smooth_drive"]["analog_pct"]
    assert all(abs(a / smooth[0] - 1) < 0.05 for a in smooth)


def test_table2_keys(out):
    t2 = json.loads((out / "table2.json").read_text())
    for name in ("encoder", "analog", "digital"):
        assert {"K_mm_per_V", "zeta", "wn_rad_s"} <= set(t2[name])
    det = json.loads((out / "detached.json").read_text())
    assert {"attached", "detached"} <= set(det["resonance_hz"])
