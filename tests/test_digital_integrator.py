"""The digital double integrator of section II-D against its analytic discrete response."""

import numpy as np
import pytest
from scipy import signal

from tendonvib.errors import TendonvibError
from tendonvib.reproduction.paper import FILTER_CHOICES
from tendonvib.signals.integration import DigitalDoubleIntegrator, double_integrator_sos

FS = 20000.0


def butterworth_highpass_analog(order, wc):
    """H(s) = s^n / prod(s - p_k), p_k = wc exp(j pi (2k + n - 1) / (2n)): the analog prototype."""
    k = np.arange(1, order + 1)
    poles = wc * np.exp(1j * np.pi * (2 * k + order - 1) / (2 * order))
    return lambda s: s**order / np.prod([s - p for p in poles], axis=0)


@pytest.mark.parametrize(("order", "fc_hz"), FILTER_CHOICES)
@pytest.mark.parametrize("fs_hz", [FS, 1000.0, 50.0])
def test_frequency_response_equals_bilinear_butterworth_times_trapezoid(order, fc_hz, fs_hz):
    """Relative difference below 1e-9 from 1 Hz to 0.45 fs (the rounding of the stored coefficients, below).

    Each section ``(b0 + b1 z^-1 + b2 z^-2) / (a0 + a1 z^-1 + a2 z^-2)`` is evaluated expanded
    around z = 1 with ``w = z^-1 - 1 = expm1(-j w T)``: the naive form loses 7 digits to
    cancellation at w T = 1e-5 (as ``sosfreqz`` does). What remains is the rounding of the
    stored coefficients themselves: with fc = 0.25 Hz at 20 kHz a pole sits 8e-5 from z = 1,
    and at 0.05 Hz the double-precision filter differs from the exact one by 6e-9; from 1 Hz
    up, the band of the paper's experiments, it is below 4e-10.
    """
    T = 1 / fs_hz
    f = np.logspace(0.0, np.log10(0.45 * fs_hz), 200)
    zm1 = np.expm1(2j * np.pi * f * T)  # z - 1
    w = np.expm1(-2j * np.pi * f * T)  # 1/z - 1
    s_bilinear = 2 / T * zm1 / (zm1 + 2)
    wc = 2 / T * np.tan(np.pi * fc_hz * T)  # pre-warped so that the corner sits at fc
    expected = butterworth_highpass_analog(order, wc)(s_bilinear) ** 3 / s_bilinear**2  # trapezoid = 1/s_bilinear
    h = np.ones_like(w)
    for b0, b1, b2, a0, a1, a2 in double_integrator_sos(fs_hz, order, fc_hz):
        h *= ((b0 + b1 + b2) + (b1 + 2 * b2) * w + b2 * w**2) / ((a0 + a1 + a2) + (a1 + 2 * a2) * w + a2 * w**2)
    np.testing.assert_allclose(h, expected, rtol=1e-9)


def test_block_invariance():
    """Blocks of any size give the result of the whole signal, to float rounding (1e-12 relative)."""
    rng = np.random.default_rng(1)
    x = rng.standard_normal(20000)
    whole = DigitalDoubleIntegrator(FS).process(x)
    streamed = DigitalDoubleIntegrator(FS)
    sizes = rng.integers(1, 700, 200)
    edges = np.concatenate([[0], np.cumsum(sizes)])
    edges = edges[edges < len(x)]
    parts = [streamed.process(x[a:b]) for a, b in zip(edges, [*edges[1:], len(x)], strict=True)]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-12, atol=1e-12 * np.max(np.abs(whole)))


def test_integrates_a_sine_to_its_displacement():
    """a = -w^2 X sin(wt) at 20 Hz gives X sin(wt) times the filter's response at 20 Hz."""
    f0, X = 20.0, 1e-3
    t = np.arange(int(20 * FS)) / FS
    a = -((2 * np.pi * f0) ** 2) * X * np.sin(2 * np.pi * f0 * t)
    y = DigitalDoubleIntegrator(FS).process(a)
    _, h = signal.sosfreqz(double_integrator_sos(FS), worN=[f0], fs=FS)
    expected = X * np.abs(h[0]) * (2 * np.pi * f0) ** 2 * np.sin(2 * np.pi * f0 * t + np.angle(h[0]) + np.pi)
    tail = t > 15  # the 1 Hz high-passes have settled
    # measured 2.3e-9 X: the rounding a recursive filter with poles near z = 1 accumulates over 15 s
    np.testing.assert_allclose(y[tail], expected[tail], atol=1e-6 * X)


@pytest.mark.parametrize(("order", "fc"), [(0, 1.0), (2, 0.0), (2, 12000.0)])
def test_bad_filter_choices_are_refused(order, fc):
    with pytest.raises(TendonvibError):
        DigitalDoubleIntegrator(FS, order, fc)
