"""Time-frequency analysis for Fig. 5(b): spectrogram, instantaneous-frequency ridge, envelope."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from tendonvib.errors import TendonvibError

__all__ = ["Spectrogram", "envelope", "spectrogram"]


@dataclass
class Spectrogram:
    """Power spectral density over time: ``power[f, t]`` in unit^2/Hz.

    Parameters
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz, equally spaced.
    t_s : numpy.ndarray
        Times of the segments' centres, s.
    power : numpy.ndarray
        One-sided power spectral density, unit^2/Hz, shape ``(len(f_hz), len(t_s))``.
    """

    f_hz: np.ndarray
    t_s: np.ndarray
    power: np.ndarray

    def ridge(self, f_min_hz: float = 0.0, f_max_hz: float | None = None) -> np.ndarray:
        """Instantaneous frequency: the peak of each column within the band, refined by a
        parabola through the peak and its neighbours (in log power).

        Parameters
        ----------
        f_min_hz, f_max_hz : float
            The band searched, Hz (``f_max_hz`` None: up to the last frequency).

        Returns
        -------
        numpy.ndarray
            The ridge frequency of each time, Hz.

        Raises
        ------
        TendonvibError
            If the band holds fewer than 3 frequency bins.
        """
        f_max_hz = self.f_hz[-1] if f_max_hz is None else f_max_hz
        m = np.flatnonzero((self.f_hz >= f_min_hz) & (self.f_hz <= f_max_hz))
        if m.size < 3:
            raise TendonvibError("ridge: the band holds fewer than 3 frequency bins")
        p = np.log(np.maximum(self.power[m], 1e-300))
        k = np.clip(np.argmax(p, axis=0), 1, m.size - 2)
        cols = np.arange(p.shape[1])
        y0, y1, y2 = p[k - 1, cols], p[k, cols], p[k + 1, cols]
        denom = y0 - 2 * y1 + y2
        shift = np.where(denom != 0, 0.5 * (y0 - y2) / np.where(denom != 0, denom, 1), 0.0)
        df = self.f_hz[1] - self.f_hz[0]
        return self.f_hz[m][k] + np.clip(shift, -0.5, 0.5) * df


def spectrogram(x: np.ndarray, fs_hz: float, window_s: float = 0.25, overlap: float = 0.9) -> Spectrogram:
    """Short-time Fourier transform power (Hann window of ``window_s`` seconds).

    Parameters
    ----------
    x : numpy.ndarray
        The signal, any unit.
    fs_hz : float
        Sampling rate, Hz.
    window_s : float
        Window length, s (at least 8 samples, at most the signal).
    overlap : float
        Overlap of consecutive windows, fraction of a window (0 to 1).

    Returns
    -------
    Spectrogram
        Its power spectral density over time, unit^2/Hz.

    Raises
    ------
    TendonvibError
        If the window is shorter than 8 samples or longer than the signal.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(2000) / 1000.0
    >>> spectrogram(np.sin(2 * np.pi * 40 * t), 1000.0).ridge(10.0, 100.0)[:3]
    array([40., 40., 40.])
    """
    n = int(round(window_s * fs_hz))
    if n < 8 or n > len(x):
        raise TendonvibError(f"spectrogram: a {window_s} s window is {n} samples for a {len(x)}-sample signal")
    f, t, S = signal.spectrogram(
        np.asarray(x, dtype=float),
        fs=fs_hz,
        window="hann",
        nperseg=n,
        noverlap=int(round(overlap * n)),
        scaling="density",
        mode="psd",
    )
    return Spectrogram(f, t, S)


def envelope(x: np.ndarray, fs_hz: float, smooth_s: float = 0.0) -> np.ndarray:
    """Amplitude envelope of a narrow-band vibration: |analytic signal| (Hilbert transform).

    Parameters
    ----------
    x : numpy.ndarray
        The signal, any unit.
    fs_hz : float
        Sampling rate, Hz.
    smooth_s : float
        Length of a moving average smoothing the envelope, s (0: none).

    Returns
    -------
    numpy.ndarray
        The envelope, in the signal's unit.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(2000) / 1000.0
    >>> round(float(np.median(envelope(0.5 * np.sin(2 * np.pi * 40 * t), 1000.0))), 3)
    0.5
    """
    env = np.abs(signal.hilbert(np.asarray(x, dtype=float)))
    n = int(round(smooth_s * fs_hz))
    if n > 1:
        env = np.convolve(env, np.ones(n) / n, mode="same")
    return env
