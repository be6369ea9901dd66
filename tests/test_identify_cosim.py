"""Identification on the co-simulation: from a 60-s co-simulated multisine (encoder attached), the
chain-compensated identification from the accelerometers alone recovers Table II's encoder row
(K = -0.6789 mm/V, zeta = 0.2499, wn = 80.09 rad/s) within 2 % from ``digital_mm`` and from
``analog_mm``, through the command on the run file (its configuration supplies the chain):
the ``digital_mm`` row through the installed console script, the other runs through
``main()`` in this process (the same parser, pipeline and error line, without the 2-3 s of CPU
a new interpreter spends importing numpy, scipy, CasADi and tendonvib and building its unit
registry). The 2 % is the required accuracy; the model's own Eq. (3) fit differs from the row
by the mount mode, current loop and rod joint the row does not describe (0.3 % in zeta), and
the relative displacement the accelerometers see differs from the read head's by less than
0.2 %.
"""

import json

import pytest
from cli_in_process import run_main
from lab_recordings import run_cli

from tendonvib.errors import ConfigError

ENCODER_ROW = {"K": -0.6789, "zeta": 0.2499, "wn_rad_s": 80.09}


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import load_system

    path = tmp_path_factory.mktemp("cosim") / "multisine-encoder.h5"
    try:
        system = load_system("multisine-encoder")
        simulate(system, out=path)
    except ConfigError:  # a physics step the coupling refuses: the finer one it accepts
        simulate(load_system("multisine-encoder", ["physics.step_s=1e-5"]), out=path)
    return path


@pytest.mark.slow
@pytest.mark.parametrize(
    ("channel", "chain"), [("digital_mm", "digital"), ("analog_mm", "analog"), ("encoder_mm", "none")]
)
def test_table2_encoder_row_from_the_accelerometers(run_file, channel, chain, tmp_path):
    out = tmp_path / "id.json"
    run = run_cli if channel == "digital_mm" else run_main
    proc = run(
        ["identify", run_file, "--input", "command_V", "--output", channel, "--chain", chain, "--json", out], tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    for name, value in ENCODER_ROW.items():
        assert report[name] == pytest.approx(value, rel=0.02), name
    assert report["K_unit"] == "mm/V"
    if chain != "none":
        assert "run configuration" in report["chain"]["source"]


@pytest.mark.slow
def test_integrated_channels_without_the_chain_are_refused(run_file, tmp_path):
    """The paper's fit of Eq. (3) to an integrated channel does not describe it below 10 Hz: the
    pipeline refuses it and names --chain."""
    proc = run_main(["identify", run_file, "--input", "command_V", "--output", "analog_mm"], tmp_path)
    assert proc.returncode == 2 and "--chain" in proc.stderr


@pytest.mark.slow
def test_the_conditioned_acceleration_is_refused_not_bent_by_a_delay(run_file, tmp_path):
    """The ADC's acceleration channel carries the conditioning board's high-pass and 250 Hz
    low-pass, which Eq. (3) as an acceleration does not model: a delay reduces the misfit (0.20
    to 0.03) but cannot remove it, so no delay is kept and the fit is refused."""
    proc = run_main(["identify", run_file, "--input", "command_V", "--output", "accel_diff_mps2"], tmp_path)
    assert proc.returncode == 2 and "the fit is not credible" in proc.stderr, proc.stderr
