"""H1 frequency response estimate of Eq. (2), with coherence and random error.

``H1(f) = P_uy(f) / P_uu(f)`` from Welch-averaged cross and auto spectra (scipy.signal.csd,
scipy.signal.welch). Defaults are the paper's: Hann window of 2**15 samples, 75 % overlap
(0.61 Hz resolution at 20 kHz).

Window. The paper's Hann window, applied to a periodic multisine, averages G over
neighbouring lines, H1 ~ (2/3) G_k + (1/6)(G_k-1 + G_k+1): a bias of (1/6) df^2 G'' (1.3 %
at the encoder-attached resonance). A rectangular window of exactly one multisine period
(``window="boxcar"``, ``nperseg`` = the period) has no leakage and no such bias.

Random error (Bendat & Piersol, Random Data, eq. 9.90): the normalised random error of |H1|
and the standard deviation of its phase (rad) are both about
``sqrt((1 - gamma^2) / (2 gamma^2 n_d))``, with ``n_d`` the number of independent averages.
Overlapped segments are not independent; ``n_d`` here is Welch's equivalent number,
``K / (1 + 2 sum_j (1 - j/K) rho_j^2)`` with ``rho_j`` the window's overlap correlation at a
shift of j segments (Welch 1967): 1.92 times fewer than the K = 143 Hann segments of a 60-s
record at 75 % overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy import signal

from tendonvib.errors import TendonvibError


@dataclass
class FRF:
    """An H1 estimate.

    Attributes
    ----------
    f_hz : array
        Frequencies, Hz.
    H : complex array
        H1 = P_uy / P_uu, output unit per input unit.
    coherence : array
        Ordinary coherence gamma^2.
    n_segments : int
        Number of Welch segments.
    n_averages : float
        Equivalent number of independent averages.
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    n_segments: int
    n_averages: float
    Puu: np.ndarray

    @property
    def random_error(self) -> np.ndarray:
        """Normalised random error of |H1|, and standard deviation of its phase in rad."""
        g2 = np.clip(self.coherence, 1e-300, 1.0)
        return np.sqrt((1 - g2) / (2 * g2 * self.n_averages))

    def band(self, f_min_hz: float, f_max_hz: float) -> FRF:
        """The estimate restricted to ``f_min_hz <= f <= f_max_hz``."""
        m = (self.f_hz >= f_min_hz) & (self.f_hz <= f_max_hz)
        return FRF(self.f_hz[m], self.H[m], self.coherence[m], self.n_segments, self.n_averages, self.Puu[m])

    def to_frd(self) -> control.FrequencyResponseData:
        """As a python-control ``FrequencyResponseData`` (frequencies in rad/s)."""
        return control.frd(self.H, 2 * np.pi * self.f_hz)


def equivalent_averages(window: np.ndarray, step: int, n_segments: int) -> float:
    """Welch's equivalent number of independent averages for overlapped segments."""
    w = np.asarray(window, dtype=float)
    energy = np.sum(w**2)
    total = 1.0
    for j in range(1, n_segments):
        shift = j * step
        if shift >= w.size:
            break
        rho = np.sum(w[: w.size - shift] * w[shift:]) / energy
        total += 2 * (1 - j / n_segments) * rho**2
    return n_segments / total


def h1(
    u: np.ndarray, y: np.ndarray, fs_hz: float, nperseg: int = 2**15, overlap: float = 0.75, window: str = "hann"
) -> FRF:
    """H1 estimate of the FRF from input ``u`` to output ``y`` (Eq. 2).

    Parameters
    ----------
    u, y : array
        Input and output, sampled together at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz.
    nperseg : int
        Window length, samples (paper: 2**15).
    overlap : float
        Fraction of overlap between segments, 0 <= overlap < 1 (paper: 0.75).
    window : str
        scipy window name (paper: Hann).
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise TendonvibError(f"h1: input and output must be 1-D and of equal length, got {u.shape} and {y.shape}")
    if not 0 <= overlap < 1:
        raise TendonvibError(f"h1: overlap must be in [0, 1), got {overlap}")
    if u.size < nperseg:
        raise TendonvibError(f"h1: {u.size} samples are fewer than one window of {nperseg}")
    for name, x in (("input", u), ("output", y)):
        if not np.all(np.isfinite(x)):
            raise TendonvibError(f"h1: the {name} has {np.count_nonzero(~np.isfinite(x))} NaN or infinite samples")
    noverlap = int(round(overlap * nperseg))
    kw = dict(fs=fs_hz, window=window, nperseg=nperseg, noverlap=noverlap, detrend="constant")
    f, Puu = signal.welch(u, **kw)
    _, Pyy = signal.welch(y, **kw)
    _, Puy = signal.csd(u, y, **kw)
    if not np.any(Puu > 0):
        raise TendonvibError("h1: the input has no energy")
    with np.errstate(divide="ignore", invalid="ignore"):
        H = Puy / Puu
        coherence = np.abs(Puy) ** 2 / (Puu * Pyy)
    step = nperseg - noverlap
    n_segments = 1 + (u.size - nperseg) // step
    n_avg = equivalent_averages(signal.get_window(window, nperseg), step, n_segments)
    return FRF(f, H, np.nan_to_num(coherence), n_segments, n_avg, Puu)
