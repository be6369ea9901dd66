"""Spectrogram ridge and envelope against closed forms."""

import numpy as np
import pytest

from tendonvib.analysis.timefreq import envelope, spectrogram

FS = 2000.0


def test_ridge_follows_a_linear_chirp():
    """f(t) = 20 + 8 t Hz: the ridge is within 0.5 Hz of f at each window centre (the chirp
    moves 2 Hz within one 0.25-s window, and the ridge is the peak of that smeared line,
    interpolated between 4-Hz bins; a quarter of the smear is the band)."""
    t = np.arange(int(10 * FS)) / FS
    x = np.sin(2 * np.pi * (20 * t + 4 * t**2))
    spec = spectrogram(x, FS, window_s=0.25)
    ridge = spec.ridge(10, 150)
    inner = (spec.t_s > 0.5) & (spec.t_s < 9.5)
    np.testing.assert_allclose(ridge[inner], 20 + 8 * spec.t_s[inner], atol=0.5)


def test_envelope_of_an_amplitude_modulated_sine():
    """The Hilbert envelope of a 60-Hz sine modulated by 30 % at 0.5 Hz, within 5e-11 of the
    modulation away from the record's ends (whole cycles of both: the FFT's analytic signal is
    exact up to rounding, measured 2.6e-13; the ends' ringing decays within the 0.5 s left out)."""
    t = np.arange(int(4 * FS)) / FS
    a = 1 + 0.3 * np.sin(2 * np.pi * 0.5 * t)
    env = envelope(a * np.sin(2 * np.pi * 60 * t), FS)
    inner = (t > 0.5) & (t < 3.5)
    np.testing.assert_allclose(env[inner], a[inner], rtol=0, atol=5e-11)


def test_too_long_window_is_refused():
    with pytest.raises(Exception, match="window"):
        spectrogram(np.zeros(100), FS, window_s=1.0)
