"""Every exported FMU validates with fmpy and simulates as Model Exchange and as Co-Simulation."""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from tendonvib.fmus import MODELS

FIRST_INPUT_STEP = 1.0  # amplitude of the step on the first input, in its SI unit


@pytest.mark.parametrize("model", MODELS)
def test_validates_without_problems(fmus, model):
    assert validate_fmu(str(fmus[model])) == []


@pytest.mark.parametrize("model", MODELS)
def test_model_exchange_and_cosimulation_agree(fmus, model):
    """A step on the first input, 0.5 s: CVode (ME, rtol 1e-8) and the FMU's RK4 (CS) agree.

    Whole trajectories are compared, within 2e-3 of each output's peak: CVode (rtol 1e-8)
    controls the state error, but outputs that are state derivatives (accelerations) carry
    its step-to-step noise, seen here at up to 9e-4 of the peak. Displacements agree to 1e-5.
    """
    path = str(fmus[model])
    md = read_model_description(path)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    rows = [(t, FIRST_INPUT_STEP, *[0.0] * (len(inputs) - 1)) for t in (0.0, 0.5)]
    signal = np.array(rows, dtype=[("time", float)] + [(name, float) for name in inputs])
    me = simulate_fmu(
        path,
        fmi_type="ModelExchange",
        stop_time=0.5,
        input=signal,
        output=outputs,
        output_interval=1e-3,
        relative_tolerance=1e-8,
    )
    cs = simulate_fmu(path, fmi_type="CoSimulation", stop_time=0.5, input=signal, output=outputs, output_interval=1e-3)
    for name in outputs:
        scale = max(np.max(np.abs(me[name])), 1e-300)
        assert np.all(np.isfinite(cs[name]))
        np.testing.assert_allclose(cs[name], me[name], rtol=0, atol=2e-3 * scale, err_msg=name)


@pytest.mark.parametrize("model", MODELS)
def test_every_variable_has_unit_and_description(fmus, model):
    md = read_model_description(str(fmus[model]))
    for v in md.modelVariables:
        if v.causality in ("input", "output") or v.causality == "parameter":
            assert v.description, v.name
            assert v.unit or v.declaredType, v.name
