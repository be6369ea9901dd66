"""The lock-in demodulator (tendonvib.signals.demodulation) against analytic signals.

Every reference is a closed form: ``y = a(t) sin(phi(t) + theta)`` with a known amplitude and
phase, plus an offset, harmonics or a drift, which the demodulator must reject. The controller
needs 1 % and 1 degree; the filter is a trapezoidal average over whole cycles of the
reference phase, exact for a trigonometric polynomial in the phase up to rounding (measured
1e-12), so the tolerances below are far tighter and each says why.
"""

import numpy as np
import pytest

from tendonvib.errors import ConfigError
from tendonvib.signals.demodulation import LockIn, PhaseAverage, demodulate
from tendonvib.signals.sources import FrequencyProfile

FS = 20000.0


def check(Y, a, theta, label, mag_tol, phase_tol_deg):
    assert np.all(np.isfinite(Y)), label
    err = np.abs(Y) / a - 1
    dphi = np.degrees(np.angle(Y * np.exp(-1j * theta)))
    assert np.max(np.abs(err)) < mag_tol, f"{label}: amplitude off by {np.max(np.abs(err)):.2e}"
    assert np.max(np.abs(dphi)) < phase_tol_deg, f"{label}: phase off by {np.max(np.abs(dphi)):.2e} deg"


@pytest.mark.parametrize("f_hz", [20.0, 37.3, 61.7, 100.0])
def test_constant_frequency_with_offset_and_harmonics(f_hz):
    """a sin(phi + theta) + an offset + 2nd and 3rd harmonics; 37.3 and 61.7 Hz put the window's
    ends between samples. The stages' zeros at every multiple of f remove the offset and the
    harmonics; tolerance 5e-11 and 5e-9 degree (rounding; measured 3e-13 to 6e-13 and 3e-11 degree)."""
    t = np.arange(int(0.5 * FS)) / FS
    phi = 2 * np.pi * f_hz * t
    a, theta = 1.3e-3, 0.7
    y = a * np.sin(phi + theta) + 4e-3 + 3e-4 * np.sin(2 * phi + 1.0) + 2e-4 * np.cos(3 * phi)
    Y = demodulate(phi, y)
    settled = t >= 2 / f_hz + 2 / FS  # two stages of one cycle (each may start a sample late)
    check(Y[settled], a, theta, f"{f_hz} Hz", 5e-11, 5e-9)
    assert np.all(np.isnan(Y[t < 2 / f_hz - 1.5 / FS]))


def test_fig5_sweep_with_a_drift():
    """Fig. 5's profile (20 Hz, ramp to 100 Hz, 100 Hz) at a constant amplitude, with a linear
    drift as after a high-pass transient (1 mm/s on a 1 mm amplitude). Averaging in the
    reference's phase, not in time, keeps the ripple's integral zero while the frequency sweeps
    (without the drift: measured 4e-8), and two stages remove a drift that is linear in the
    phase; at the profile's corners a drift linear in time is not (measured: 3e-4 and 0.016
    degree at 0.27 s). Tolerance 1e-3 and 0.05 degree."""
    t = np.arange(int(2.0 * FS)) / FS
    profile = FrequencyProfile([0.0, 0.2, 1.8, 2.0], [20.0, 20.0, 100.0, 100.0])
    phi = profile.phase(t)
    a, theta = 1.0e-3, -2.0
    y = a * np.sin(phi + theta) + 1e-3 * t
    Y = demodulate(phi, y)
    check(Y[t >= 0.1], a, theta, "sweep", 1e-3, 0.05)


def test_amplitude_ramp_is_read_at_the_window_centroid():
    """A linearly growing amplitude a(t) = a0 (1 + r t) at 50 Hz: the output is the amplitude one
    reference cycle earlier (``delay_cycles`` = 1 for two one-cycle stages: a triangular window
    centred there), exactly for a linear amplitude. Tolerance 5e-12 relative (the ripple of a
    varying amplitude has double zeros at 2f; measured 3e-14, rounding)."""
    f = 50.0
    t = np.arange(int(0.4 * FS)) / FS
    phi = 2 * np.pi * f * t
    a0, r = 1e-3, 2.0
    lockin = LockIn()
    Y = lockin.process(phi, a0 * (1 + r * t) * np.sin(phi))[0]
    assert lockin.delay_cycles == 1.0 and lockin.settling_cycles == 2
    ok = t >= 2 / f + 2 / FS
    expected = a0 * (1 + r * (t[ok] - lockin.delay_cycles / f))
    np.testing.assert_allclose(np.abs(Y[ok]), expected, rtol=5e-12)


def test_settling_after_an_amplitude_step():
    """The amplitude steps from 1 to 2 at t0 (40 Hz, at a sample): the output keeps the old value
    until t0, then takes exactly ``settling_cycles`` cycles to the new one (an average over
    whole cycles: nothing of the old amplitude remains after). Tolerance 5e-13 of the step
    (rounding: measured 2.2e-15)."""
    f, t0 = 40.0, 0.2
    t = np.arange(int(0.4 * FS)) / FS
    phi = 2 * np.pi * f * t
    y = np.where(t < t0, 1.0, 2.0) * np.sin(phi)
    lockin = LockIn()
    Y = np.abs(lockin.process(phi, y)[0])
    before = (t >= 2 / f + 2 / FS) & (t < t0)
    after = t >= t0 + lockin.settling_cycles / f
    np.testing.assert_allclose(Y[before], 1.0, atol=5e-13)
    np.testing.assert_allclose(Y[after], 2.0, atol=5e-13)
    ramp = (t > t0 + 1 / FS) & (t < t0 + lockin.settling_cycles / f - 1 / FS)
    assert np.all((Y[ramp] > 1.0 + 1e-9) & (Y[ramp] < 2.0 - 1e-9))


def test_against_a_direct_quadrature_sum():
    """With an integer number of samples per cycle (100 Hz at 20 kHz) one stage of one cycle is
    the plain sum 2j/N sum y exp(-j phi) over the last N samples (trapezoid of a periodic
    integrand over a whole period): an independent formula. Tolerance 2e-14 of the largest term
    (measured 1.3e-16: rounding, with a margin for vectorised sin/cos that round a few last bits
    differently on another CPU)."""
    f, n = 100.0, 200
    rng = np.random.default_rng(3)
    t = np.arange(2000) / FS
    phi = 2 * np.pi * f * t
    y = rng.standard_normal(t.size)
    Y = LockIn(periods=1, stages=1).process(phi, y)[0]
    z = 2j * y * np.exp(-1j * phi)
    for k in (n, n + 1, 777, 1999):
        direct = (0.5 * z[k - n] + z[k - n + 1 : k].sum() + 0.5 * z[k]) / n
        assert abs(Y[k] - direct) < 2e-14 * np.abs(z).max()


def test_block_size_invariance():
    """Blocks of random sizes (1 to 700 samples) give the numbers of the whole record: the running
    integral is one sequential sum whatever the blocks (tolerance 1e-12 of the amplitude, for
    vectorised elementary functions that may round a last bit differently by array length)."""
    t = np.arange(int(1.0 * FS)) / FS
    profile = FrequencyProfile([0.0, 0.1, 0.9, 1.0], [20.0, 20.0, 100.0, 100.0])
    phi = profile.phase(t)
    signals = np.column_stack([np.sin(phi + 0.3), 2 * np.cos(phi) + 0.1 * t])
    whole, whole_t = LockIn().process(phi, signals, t)
    lockin, parts, means = LockIn(), [], []
    rng = np.random.default_rng(0)
    i = 0
    while i < t.size:
        n = int(rng.integers(1, 700))
        Y, m = lockin.process(phi[i : i + n], signals[i : i + n], t[i : i + n])
        parts.append(Y)
        means.append(m)
        i += n
    chunked, chunked_t = np.concatenate(parts), np.concatenate(means)
    ok = np.isfinite(whole[:, 0])
    assert np.array_equal(ok, np.isfinite(chunked[:, 0]))
    assert np.max(np.abs(chunked[ok] - whole[ok])) < 1e-12
    assert np.max(np.abs(chunked_t[ok] - whole_t[ok])) < 1e-12


def test_window_mean_is_the_centroid_time():
    """The plain average of t through the window is its centroid, one cycle back at 25 Hz
    (tolerance 1e-12 s: rounding of the running sums, measured 3e-15 s)."""
    f = 25.0
    t = np.arange(int(0.3 * FS)) / FS
    _, mean = LockIn().process(2 * np.pi * f * t, np.sin(2 * np.pi * f * t), t)
    ok = t >= 2 / f + 2 / FS
    np.testing.assert_allclose(mean[ok], t[ok] - 1 / f, atol=1e-12)


def test_state_round_trip():
    """state() / set_state() continue a run exactly (the checkpoint path)."""
    t = np.arange(4000) / FS
    phi = 2 * np.pi * 33.0 * t
    y = np.sin(phi)
    a = LockIn()
    a.process(phi[:1500], y[:1500])
    b = LockIn()
    b.set_state(a.state())
    np.testing.assert_array_equal(a.process(phi[1500:], y[1500:])[0], b.process(phi[1500:], y[1500:])[0])


def test_bad_input():
    with pytest.raises(ConfigError, match="increase"):
        demodulate(np.array([0.0, 0.1, 0.05, 0.2]), np.zeros(4))
    with pytest.raises(ConfigError, match="periods"):
        LockIn(periods=0)
    with pytest.raises(ConfigError, match="stages"):
        LockIn(stages=1.5)
    with pytest.raises(ConfigError, match="periods"):
        PhaseAverage(periods=True)
