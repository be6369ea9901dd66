"""The identification's settings as one typed object: every field of ``IdentifySettings`` has a
flag of ``tendonvib identify`` with help text and the field's default; the defaults are the
paper's (section II-E); a library error names the field as Python spells it and the command's
names the flag; and the object and the keywords give the same fit."""

import dataclasses
import re

import numpy as np
import pytest
from lab_recordings import eq3, held_response, write_csv

from tendonvib.analysis.identify import identify_signals
from tendonvib.analysis.settings import IdentifySettings
from tendonvib.cli import build_parser, flag_message, identify_flags, main
from tendonvib.errors import ConfigError
from tendonvib.reproduction import paper

FS = 2000.0
FIELDS = dataclasses.fields(IdentifySettings)


@pytest.fixture(scope="module")
def signals_():
    u = np.random.default_rng(0).standard_normal(int(20 * FS))
    return u, held_response(*eq3(), u, FS)


def identify_parser():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices["identify"]


def test_every_field_has_a_flag_with_help_and_the_fields_default():
    actions = {a.dest: a for a in identify_parser()._actions}
    for f in FIELDS:
        action = actions[f.name]
        assert f.metadata["flag"] in action.option_strings, f.name
        assert len(f.metadata["help"]) > 20, f.name
        assert action.default == f.default, f.name
    args = build_parser().parse_args(["identify", "rec.csv", "--input", "u", "--output", "y"])
    assert IdentifySettings(**{f.name: getattr(args, f.name) for f in FIELDS}) == IdentifySettings()


def test_flags_give_the_settings():
    args = build_parser().parse_args(
        ["identify", "r.csv", "--input", "u", "--output", "y", "--band", "1", "80", "--order", "0", "3", "--no-delay"]
        + ["--no-variance-weights", "--allow-nonstationary", "--intersample", "bl", "--wn-range", "5", "40"]
    )
    settings = IdentifySettings(**{f.name: getattr(args, f.name) for f in FIELDS})
    assert settings == IdentifySettings(
        band_hz=(1.0, 80.0), model_order=(0, 3), delay=False, variance_weights=False, allow_nonstationary=True,
        intersample="bl", wn_range_hz=(5.0, 40.0),
    )  # fmt: skip


def test_the_defaults_are_the_papers():
    s = IdentifySettings()
    assert (s.band_hz, s.weight_band_hz, s.weight) == (paper.FIT["band_hz"], paper.FIT["weight_band_hz"], 6.0)
    assert (s.overlap, s.window) == (paper.H1["overlap"], paper.H1["window"])
    assert s.resolution_hz == paper.MAX_LOOP_RATE_HZ / paper.H1["nperseg"]


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"band_hz": (1.0, 2.0, 3.0)}, "fit band (band_hz) must be a pair"),
        ({"weight_band_hz": (300.0, 400.0)}, "weighted band (weight_band_hz) 300-400 Hz lies outside"),
        ({"overlap": 1.0}, "overlap (overlap) must be below 1"),
        ({"intersample": "zero"}, "intersample (intersample) must be one of auto, zoh, bl"),
        ({"model_order": (0,)}, "model order (model_order) must be a pair"),
        ({"nperseg": 8}, "segment length (nperseg) must be at least 16"),
        ({"allow_nonstationary": 1}, "allow_nonstationary must be true or false"),
    ],
)
def test_a_bad_field_is_refused_naming_it(changes, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        IdentifySettings(**changes)
    with pytest.raises(ConfigError, match=re.escape(message)):
        IdentifySettings().but(**changes)


def test_the_object_and_the_keywords_give_the_same_fit(signals_):
    u, y = signals_
    by_object = identify_signals(u, y, FS, settings=IdentifySettings(band_hz=(1.0, 80.0), delay=False))
    by_keywords = identify_signals(u, y, FS, band_hz=(1.0, 80.0), delay=False)
    on_top = identify_signals(u, y, FS, settings=IdentifySettings(band_hz=(1.0, 80.0)), delay=False)
    assert by_object.fit.params == by_keywords.fit.params == on_top.fit.params
    assert by_object.settings == by_keywords.settings == on_top.settings
    with pytest.raises(ConfigError, match=r"unknown setting 'bandd_hz' \(did you mean 'band_hz'\?\)"):
        identify_signals(u, y, FS, bandd_hz=(1, 100))


def test_a_library_error_names_the_field_and_the_commands_the_flag(tmp_path, signals_, capsys):
    u, y = signals_
    with pytest.raises(ConfigError, match=r"^fit band \(band_hz\) 1-1500 Hz reaches the data's Nyquist"):
        identify_signals(u, y, FS, band_hz=(1, 1500))
    write_csv(tmp_path / "r.csv", {"t": np.arange(u.size) / FS, "u": u, "y": y}, "time_s,u [V],y [mm]")
    base = ["identify", str(tmp_path / "r.csv"), "--input", "u", "--output", "y"]
    assert main([*base, "--band", "1", "1500"]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("tendonvib: error: fit band (--band) 1-1500 Hz reaches the data's Nyquist"), line
    assert main([*base, "--weight-band", "300", "400", "--band", "1", "100"]) == 2
    line = capsys.readouterr().err.strip()
    assert "weighted band (--weight-band) 300-400 Hz lies outside the fit band (--band)" in line
    assert "band_hz" not in line


def test_flag_message_maps_each_form():
    flags = identify_flags()
    assert set(flags) >= {f.name for f in FIELDS} and flags["band_hz"] == "--band"
    cases = {
        "With delay=True the fit passes; also band_hz=(1, 50), model_order=(0, 3) and delay=True": (
            "With --delay the fit passes; also --band 1 50, --order 0 3 --delay"
        ),
        "input_column and output_column name the same column": "--input and --output name the same column",
        'tried: intersample="bl", delay=False': "tried: --intersample bl, --no-delay",
        "or the band or chain is wrong (band_hz, chain, intersample)": (
            "or the band or chain is wrong (--band, --chain, --intersample)"
        ),
        "a delay of 4 ms; give a smaller nperseg": "a delay of 4 ms; give a smaller --nperseg",
        "column 'band_hz' in /data/band_hz.csv": "column 'band_hz' in /data/band_hz.csv",
        'give time_column to name another (or time_column="none")': "give --time to name another (or --time none)",
    }
    for message, expected in cases.items():
        assert flag_message(message, flags) == expected
