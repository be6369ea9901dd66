"""Eq. (1) against closed forms."""

import numpy as np
import pytest

from tendonvib.errors import TendonvibError
from tendonvib.signals.integration import integrate_acceleration
from tendonvib.signals.metrics import percent_error


@pytest.mark.parametrize("phi_deg", [1.0, 10.0, 19.0, 45.0, 90.0, 180.0])
def test_pure_phase_shift(phi_deg):
    """A phase shift phi gives 200 sin(phi / 2) percent (whole periods: exact, to 5e-12 for the
    rounding of sums over 20000 samples; measured 6e-14)."""
    t = np.arange(20000) / 20000.0
    phi = np.radians(phi_deg)
    ref = np.sin(2 * np.pi * 10 * t)
    assert percent_error(np.sin(2 * np.pi * 10 * t + phi), ref) == pytest.approx(200 * np.sin(phi / 2), rel=5e-12)


def test_discarding_the_start():
    ref = np.ones(1000)
    est = np.ones(1000)
    est[:300] = 5.0
    assert percent_error(est, ref, fs_hz=100.0, discard_s=3.0) == 0.0
    assert percent_error(est, ref) > 0
    with pytest.raises(TendonvibError, match="sampling rate"):
        percent_error(est, ref, discard_s=3.0)


def test_offline_integration_uses_the_cosim_block():
    from tendonvib.signals.integration import DigitalDoubleIntegrator

    a = np.random.default_rng(0).standard_normal(5000)
    np.testing.assert_array_equal(integrate_acceleration(a, 1000.0), DigitalDoubleIntegrator(1000.0).process(a))
