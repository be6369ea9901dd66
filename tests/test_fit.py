"""CasADi fits against known models (noise-free: the true parameters to 1e-6 relative)."""

import numpy as np
import pytest
from signals import FS, K_TRUE, PERIOD, WN_TRUE, ZETA_TRUE, respond, schroeder

from tendonvib.analysis.fit import fit_rational, fit_second_order
from tendonvib.analysis.frf import h1

F = np.arange(2, 164) * FS / 2**15  # the multisine lines, 1.2-99.5 Hz


def second_order(f, K, z, wn):
    s = 2j * np.pi * f
    return K * wn**2 / (s**2 + 2 * z * wn * s + wn**2)


@pytest.mark.parametrize(
    ("K", "zeta", "wn"), [(K_TRUE, ZETA_TRUE, WN_TRUE), (-0.0633, 0.177, 237.2), (2.0, 0.05, 300.0)]
)
def test_second_order_recovers_exact_parameters(K, zeta, wn):
    fit = fit_second_order((F, second_order(F, K, zeta, wn)))
    assert fit.params["K"] == pytest.approx(K, rel=1e-6)
    assert fit.params["zeta"] == pytest.approx(zeta, rel=1e-6)
    assert fit.params["wn_rad_s"] == pytest.approx(wn, rel=1e-6)
    assert fit.residual < 1e-8


def test_delay_is_recovered():
    H = second_order(F, K_TRUE, ZETA_TRUE, WN_TRUE) * np.exp(-2j * np.pi * F * 4e-4)
    fit = fit_second_order((F, H), delay=True)
    assert fit.delay_s == pytest.approx(4e-4, rel=1e-6)
    assert fit.params["wn_rad_s"] == pytest.approx(WN_TRUE, rel=1e-6)


def test_rational_model_is_recovered():
    s = 2j * np.pi * F
    H = (5 * s + 300) / (s**3 + 20 * s**2 + 4000 * s + 1e4)
    fit = fit_rational((F, H), 1, 3)
    expected = {"b0": 300, "b1": 5, "a0": 1e4, "a1": 4000, "a2": 20}
    for name, value in expected.items():
        assert fit.params[name] == pytest.approx(value, rel=1e-6), name


def test_weights_change_the_compromise():
    """A model that cannot fit everywhere leans towards the weighted band."""
    H = second_order(F, K_TRUE, ZETA_TRUE, WN_TRUE) * np.exp(-2j * np.pi * F * 2e-3)  # unmodelled delay
    err = {}
    for weight in (1.0, 6.0, 50.0):
        fit = fit_second_order((F, H), weight=weight)
        band = (F >= 10) & (F <= 100)
        err[weight] = np.mean(np.abs(fit.response(F[band]) - H[band]))
    assert err[50.0] < err[6.0] < err[1.0]


def test_fit_on_a_noisy_estimate_has_honest_standard_errors():
    """On an unbiased H1 estimate (matching window, start transient dropped) with output
    noise, the truth lies within 4 standard errors."""
    u = schroeder(int(30 * FS) + PERIOD)
    y = respond(u)[PERIOD:] + 0.05 * np.random.default_rng(2).standard_normal(u.size - PERIOD)
    fit = fit_second_order(h1(u[PERIOD:], y, FS, window="boxcar"))
    for name, true in (("K", K_TRUE), ("zeta", ZETA_TRUE), ("wn_rad_s", WN_TRUE)):
        assert abs(fit.params[name] - true) < 4 * fit.stderr[name], name
        assert fit.stderr[name] > 0
