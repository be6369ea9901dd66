"""Frequency response estimates of Eq. (2) that use the whole record, with coherence and variance.

Two estimators:

``h1`` (Welch averaging)
    ``H1(f) = P_uy(f) / P_uu(f)`` from averaged cross and auto spectra of windowed,
    mean-removed segments. The paper's choice is the default: Hann window of 2**15 samples,
    75 % overlap (0.61 Hz resolution at 20 kHz). The segments tile the record to its last
    sample: their starts are spread evenly over the record, so the overlap is the requested
    one or slightly more and no sample is left out (scipy.signal.welch drops up to one step at
    the end). ``nperseg=None`` derives the length from the record (:func:`default_nperseg`).

``periodic_frf`` (period-synchronous averaging; Pintelon & Schoukens, *System
Identification: A Frequency Domain Approach*, 2nd ed., sections 2.4 and 7.2)
    For an input made of a whole number of periods (a multisine), the spectra of the M
    periods are averaged, ``H = mean(Y) / mean(U)``, and the noise (co)variances of U and Y
    are estimated from period to period; the variance of H follows from them. A rectangular
    window of one period has no leakage, so the estimate is exact on noise-free data. The
    periods are aligned to the end of the record, and the first one is dropped when there
    are three or more (the start transient). :func:`detect_period` finds the period.

Variance. Every estimate carries ``variance``, an estimate of E|H - G|^2 per bin: from the
periods for ``periodic_frf``; for Welch averaging ``(1 - gamma^2) P_yy / (n_d P_uu)``
(Bendat & Piersol, Random Data, eq. 9.90 for the magnitude and phase, summed), with n_d
Welch's equivalent number of independent averages of overlapped segments (Welch 1967): for
Hann at 75 % overlap, 1.92 times fewer than the number of segments. This assumes a random
input; for a periodic input the noise of overlapping segments adds up with the overlap
correlation itself rather than its square, and the variance is about 1.4 times larger
(Hann, 75 %) - which is one more reason periodic inputs are averaged period by period.

Window bias. The paper's Hann window, applied to a periodic multisine, averages G over
neighbouring lines, H1 ~ (2/3) G_k + (1/6)(G_k-1 + G_k+1): a bias of (1/6) df^2 G'' (1.3 %
at the encoder-attached resonance). Period-synchronous averaging (or ``window="boxcar"``
with ``nperseg`` = the period) has no such bias.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy import fft as sfft

from tendonvib.analysis.settings import H1, PAPER_RESOLUTION_HZ, WINDOWS
from tendonvib.checks import integer, real, text
from tendonvib.errors import ConfigError, IdentificationError, RecordingError

if TYPE_CHECKING:  # python-control is imported when used (it imports matplotlib)
    import control

__all__ = [
    "FRF",
    "MIN_AVERAGES",
    "averages_of",
    "default_nperseg",
    "detect_period",
    "equivalent_averages",
    "estimate_frf",
    "h1",
    "periodic_frf",
    "record_averages",
    "segment_starts",
]

#: Equivalent independent averages that a derived segment length must give: where
#: gamma^2 >= 0.9 the random error of |H1| is then at most 8.3 % (Bendat & Piersol eq. 9.90).
MIN_AVERAGES = 8.0
#: Shortest period periodic averaging considers, samples (a shorter one cannot hold a multisine).
MIN_PERIOD = 16
#: Shortest segment a derived length may have, samples.
MIN_NPERSEG = 64


@dataclass
class FRF:
    """A frequency response estimate.

    Parameters
    ----------
    f_hz : array
        Frequencies, Hz.
    H : complex array
        Estimate of G, output unit per input unit.
    coherence : array
        Ordinary coherence gamma^2.
    n_segments : int
        Number of Welch segments, or of periods averaged.
    n_averages : float
        Equivalent number of independent averages.
    Puu : array
        Input auto-spectral density (one-sided, unit^2/Hz).
    variance : array or None
        Estimated E|H - G|^2 per bin (None: unknown).
    fs_hz : float or None
        Sampling rate of the data.
    method : str
        ``"welch"`` or ``"periodic"``.
    window : str
        Window of the segments (``"boxcar"`` for periodic averaging).
    nperseg : int
        Segment length, or the period, samples.
    """

    f_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    n_segments: int
    n_averages: float
    Puu: np.ndarray
    variance: np.ndarray | None = None
    fs_hz: float | None = None
    method: str = "welch"
    window: str = "hann"
    nperseg: int = 0

    @property
    def random_error(self) -> np.ndarray:
        """Normalised random error of |H|, and standard deviation of its phase in rad."""
        if self.method == "periodic" and self.variance is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.sqrt(self.variance / 2) / np.abs(self.H)
        g2 = np.clip(self.coherence, 1e-300, 1.0)
        return np.sqrt((1 - g2) / (2 * g2 * self.n_averages))

    @property
    def resolution_hz(self) -> float:
        """Line spacing, Hz (NaN with fewer than two bins)."""
        return float(self.f_hz[1] - self.f_hz[0]) if self.f_hz.size > 1 else float("nan")

    def band(self, f_min_hz: float, f_max_hz: float) -> FRF:
        """The estimate restricted to ``f_min_hz <= f <= f_max_hz``.

        Parameters
        ----------
        f_min_hz, f_max_hz : float
            The band, Hz (inclusive).

        Returns
        -------
        FRF
            The estimate at those bins.
        """
        return self.select((self.f_hz >= f_min_hz) & (self.f_hz <= f_max_hz))

    def select(self, mask: np.ndarray) -> FRF:
        """The estimate at the bins where ``mask`` is true.

        Parameters
        ----------
        mask : numpy.ndarray
            Boolean, one per bin.

        Returns
        -------
        FRF
            The estimate at those bins.
        """
        var = None if self.variance is None else self.variance[mask]
        return replace(
            self, f_hz=self.f_hz[mask], H=self.H[mask], coherence=self.coherence[mask], Puu=self.Puu[mask], variance=var
        )

    def to_frd(self) -> control.FrequencyResponseData:
        """As a python-control ``FrequencyResponseData`` (frequencies in rad/s)."""
        import control

        return control.frd(self.H, 2 * np.pi * self.f_hz)


def get_window(name: str, length: int) -> np.ndarray:
    """The periodic (DFT-even) window of ``length`` samples, as scipy.signal.get_window gives it."""
    if name == "boxcar":
        return np.ones(length)
    if name == "hann":
        return 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(length) / length)
    raise ConfigError(f"window (window) must be one of {', '.join(WINDOWS)}, got {name!r}")


def _check_signals(u, y) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise RecordingError(f"input and output must be 1-D and of equal length, got {u.shape} and {y.shape}")
    for name, x in (("input", u), ("output", y)):
        bad = np.count_nonzero(~np.isfinite(x))
        if bad:
            raise RecordingError(f"the {name} has {bad} NaN or infinite samples")
    return u, y


def segment_starts(n: int, nperseg: int, overlap: float) -> np.ndarray:
    """Starts of segments of ``nperseg`` samples that tile ``n`` samples to the last one.

    The number of segments is the smallest that keeps the step at most ``(1 - overlap)
    nperseg``; their starts are spread evenly (rounded) from 0 to ``n - nperseg``.

    Parameters
    ----------
    n : int
        Record length, samples.
    nperseg : int
        Segment length, samples.
    overlap : float
        Least fraction of overlap between segments, 0 <= overlap < 1.

    Returns
    -------
    numpy.ndarray
        The starts, samples, int64.

    Raises
    ------
    ConfigError
        If a segment is longer than the record.

    Examples
    --------
    >>> segment_starts(10, 4, 0.5)
    array([0, 2, 4, 6])
    """
    if nperseg > n:
        raise ConfigError(f"a segment of {nperseg} samples is longer than the record ({n} samples)")
    step = max(1, int(round((1 - overlap) * nperseg)))
    count = int(np.ceil((n - nperseg) / step)) + 1
    if count == 1:
        return np.zeros(1, dtype=np.int64)
    return np.rint(np.linspace(0, n - nperseg, count)).astype(np.int64)


def _window_acf(window: np.ndarray) -> np.ndarray:
    """rho(shift) = sum w[n] w[n + shift] / sum w^2 for shifts 0 .. L-1 (by FFT)."""
    w = np.asarray(window, dtype=float)
    nfft = sfft.next_fast_len(2 * w.size)
    W = sfft.rfft(w, nfft)
    acf = sfft.irfft(np.abs(W) ** 2, nfft)[: w.size]
    return acf / acf[0]


def averages_of(window: np.ndarray, starts: np.ndarray) -> float:
    """Equivalent number of independent averages of segments at ``starts`` (any spacing).

    ``K^2 / sum_ij rho(|s_i - s_j|)^2``, with ``rho`` the window's normalised autocorrelation
    (Welch 1967).

    Parameters
    ----------
    window : numpy.ndarray
        The segments' window, one value per sample.
    starts : numpy.ndarray
        The segments' starts, samples, increasing.

    Returns
    -------
    float
        The equivalent number of averages (``K`` for segments that do not overlap).

    Examples
    --------
    >>> import numpy as np
    >>> averages_of(np.ones(4), np.array([0, 4, 8]))
    3.0
    """
    starts = np.asarray(starts, dtype=np.int64)
    k = starts.size
    length = len(window)
    acf2 = _window_acf(window) ** 2
    total = float(k)
    for lag in range(1, k):
        shifts = starts[lag:] - starts[:-lag]
        inside = shifts < length
        if not np.any(inside):
            break
        total += 2 * float(np.sum(acf2[shifts[inside]]))
    return k * k / total


def equivalent_averages(window: np.ndarray, step: int, n_segments: int) -> float:
    """Welch's equivalent number of independent averages for segments ``step`` samples apart.

    Parameters
    ----------
    window : numpy.ndarray
        The segments' window, one value per sample.
    step : int
        Distance of consecutive segments, samples.
    n_segments : int
        Number of segments.

    Returns
    -------
    float
        The equivalent number of averages (:func:`averages_of`).
    """
    return averages_of(window, np.arange(n_segments, dtype=np.int64) * int(step))


def record_averages(n: int, nperseg: int, overlap: float = 0.75, window: str = "hann") -> float:
    """Equivalent independent averages a record gives with Welch segments tiling it.

    Parameters
    ----------
    n : int
        Record length, samples.
    nperseg : int
        Segment length, samples (the segments: :func:`segment_starts`).
    overlap : float
        Least fraction of overlap between segments, 0 <= overlap < 1.
    window : str
        ``"hann"`` or ``"boxcar"``.

    Returns
    -------
    float
        The equivalent number of averages (:func:`averages_of`).

    Raises
    ------
    ConfigError
        If the window is unknown or a segment is longer than the record.
    """
    return averages_of(get_window(window, nperseg), segment_starts(n, nperseg, overlap))


def default_nperseg(
    n: int,
    fs_hz: float,
    resolution_hz: float = PAPER_RESOLUTION_HZ,
    min_averages: float = MIN_AVERAGES,
    overlap: float = 0.75,
    window: str = "hann",
) -> int:
    """Segment length derived from the record.

    The power of two nearest to ``fs_hz / resolution_hz`` (2**15 at 20 kHz for the paper's
    0.61 Hz), halved until the record gives at least ``min_averages`` equivalent independent
    averages (:data:`MIN_AVERAGES`), and never longer than the record; at least
    :data:`MIN_NPERSEG` samples.

    Parameters
    ----------
    n : int
        Record length, samples.
    fs_hz : float
        Sampling rate, Hz.
    resolution_hz : float
        Line spacing aimed at, Hz (default: the paper's 20 kHz / 2**15).
    min_averages : float
        Fewest equivalent independent averages the record must give.
    overlap : float
        Least fraction of overlap between segments, 0 <= overlap < 1.
    window : str
        ``"hann"`` or ``"boxcar"``.

    Returns
    -------
    int
        The segment length, samples.

    Raises
    ------
    RecordingError
        If the record is shorter than :data:`MIN_NPERSEG` samples.

    Examples
    --------
    >>> default_nperseg(2**20, 20000.0)  # the paper's 2**15 at 20 kHz
    32768
    """
    if n < MIN_NPERSEG:
        raise RecordingError(f"the record has {n} samples; at least {MIN_NPERSEG} are needed")
    length = 2 ** int(round(np.log2(max(fs_hz / resolution_hz, 1.0))))
    length = max(MIN_NPERSEG, length)
    while length > n:
        length //= 2
    while length > MIN_NPERSEG and record_averages(n, length, overlap, window) < min_averages:
        length //= 2
    return max(length, MIN_NPERSEG)


def h1(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    nperseg: int | None = H1["nperseg"],
    overlap: float = H1["overlap"],
    window: str = H1["window"],
    resolution_hz: float = PAPER_RESOLUTION_HZ,
    min_averages: float = MIN_AVERAGES,
) -> FRF:
    """H1 estimate of the FRF from input ``u`` to output ``y`` (Eq. 2) by Welch averaging.

    Parameters
    ----------
    u, y : array
        Input and output, sampled together at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz.
    nperseg : int or None
        Segment length, samples (paper: 2**15). ``None``: :func:`default_nperseg` from
        ``resolution_hz`` and ``min_averages``.
    overlap : float
        Least fraction of overlap between segments, 0 <= overlap < 1 (paper: 0.75).
    window : str
        ``"hann"`` (the paper's) or ``"boxcar"``.
    resolution_hz : float
        Line spacing a derived segment aims at, Hz (default: the paper's 20 kHz / 2**15).
    min_averages : float
        Fewest equivalent averages a derived segment must leave (default :data:`MIN_AVERAGES`).
    """
    u, y = _check_signals(u, y)
    fs_hz = real("sampling rate (fs_hz)", fs_hz, positive=True, unit="Hz")
    overlap = real("overlap (overlap)", overlap, minimum=0.0)
    if overlap >= 1:
        raise ConfigError(f"overlap (overlap) must be below 1, got {overlap:g}")
    text("window (window)", window, WINDOWS)
    if nperseg is None:
        nperseg = default_nperseg(u.size, fs_hz, resolution_hz, min_averages, overlap, window)
    nperseg = integer("segment length (nperseg)", nperseg, minimum=8)
    if u.size < nperseg:
        raise RecordingError(
            f"the record has {u.size} samples, fewer than one segment of {nperseg}; give a smaller nperseg "
            f"(or leave it out to derive it from the record)"
        )
    starts = segment_starts(u.size, nperseg, overlap)
    w = get_window(window, nperseg)
    n_bins = nperseg // 2 + 1
    Suu, Syy = np.zeros(n_bins), np.zeros(n_bins)
    Suy = np.zeros(n_bins, dtype=complex)
    uw = np.lib.stride_tricks.sliding_window_view(u, nperseg)
    yw = np.lib.stride_tricks.sliding_window_view(y, nperseg)
    block = max(1, 2**18 // nperseg)  # bounded memory: about 256 k samples per block
    for i in range(0, starts.size, block):
        idx = starts[i : i + block]
        su, sy = uw[idx], yw[idx]  # copies
        su -= su.mean(axis=1, keepdims=True)
        su *= w
        sy -= sy.mean(axis=1, keepdims=True)
        sy *= w
        U = sfft.rfft(su, axis=1)
        Y = sfft.rfft(sy, axis=1)
        Suu += np.sum(U.real**2 + U.imag**2, axis=0)
        Syy += np.sum(Y.real**2 + Y.imag**2, axis=0)
        Suy += np.sum(np.conj(U) * Y, axis=0)
    scale = 1.0 / (fs_hz * np.sum(w**2) * starts.size)
    one_sided = np.full(n_bins, 2.0)
    one_sided[0] = 1.0
    if nperseg % 2 == 0:
        one_sided[-1] = 1.0
    Puu, Pyy, Puy = Suu * scale * one_sided, Syy * scale * one_sided, Suy * scale * one_sided
    if not np.any(Puu[1:] > 0):
        raise IdentificationError("the input is constant: it has no energy to identify anything with")
    n_avg = averages_of(w, starts)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(Puu > 0, Puy / Puu, np.nan)
        coherence = np.where((Puu > 0) & (Pyy > 0), np.abs(Puy) ** 2 / (Puu * Pyy), 0.0)
        coherence = np.clip(coherence, 0.0, 1.0)
        variance = np.where(Puu > 0, (1 - coherence) * Pyy / (n_avg * Puu), np.inf)
    f = np.arange(n_bins) * fs_hz / nperseg
    return FRF(f, H, coherence, int(starts.size), float(n_avg), Puu, variance, fs_hz, "welch", window, nperseg)


def detect_period(u: np.ndarray, min_periods: int = 2, threshold: float = 0.8, max_samples: int = 2**20) -> int | None:
    """The period of a periodic input, in samples, or None.

    The normalised autocorrelation rho(k) of the mean-removed input is computed by FFT (over at
    most ``max_samples`` samples) for lags up to n / ``min_periods``. Past its main lobe (the
    first lag where rho < 0.5), the highest value rho_max must reach ``threshold`` (0.8: an
    input SNR of about 6 dB still passes; broadband noise and chirps give rho far below). The
    period is the smallest lag that is a local maximum with rho >= rho_max - max(1e-4,
    1 - rho_max), so that noise does not choose a multiple of the period, and a period that
    is not a whole number of samples loses to a multiple that is.

    Parameters
    ----------
    u : numpy.ndarray
        The input, any unit.
    min_periods : int
        Fewest whole periods the record must hold.
    threshold : float
        Least autocorrelation past the main lobe, 0 to 1.
    max_samples : int
        Samples used at most (the first ones).

    Returns
    -------
    int or None
        The period, samples (at least :data:`MIN_PERIOD`), or None if the input is not periodic.

    Examples
    --------
    >>> import numpy as np
    >>> detect_period(np.tile(np.random.default_rng(0).standard_normal(100), 5))
    100
    """
    u = np.asarray(u, dtype=float)[:max_samples]
    n = u.size
    if n < 2 * min_periods * 8:
        return None
    x = (u - u.mean()).astype(np.float32)  # single precision: rho to about 1e-6, half the memory
    energy = np.cumsum(x * x, dtype=np.float64)
    if energy[-1] <= 0:
        return None
    max_lag = n // min_periods
    nfft = sfft.next_fast_len(2 * n, real=True)
    nfft += nfft % 2
    X = sfft.rfft(x, nfft)
    del x
    P = X.real * X.real
    P += X.imag * X.imag
    del X
    # |X|^2 is real and even: its inverse DFT (the autocorrelation) is a DCT-I, without a complex copy
    r = sfft.dct(P, type=1)[: max_lag + 1].astype(np.float64) / nfft
    del P
    # normalise by the energies of the overlapping parts: sum x[:n-k]^2 and sum x[k:]^2
    head = energy[n - 1 - max_lag :][::-1].copy()
    tail = energy[-1] - np.concatenate([[0.0], energy[:max_lag]])
    del energy
    head *= tail
    np.sqrt(head, out=head)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = r / head
    del r, head, tail
    below = np.flatnonzero(rho < 0.5)
    if below.size == 0:
        return None
    k0 = int(below[0])
    if k0 >= max_lag:
        return None
    tail_rho = rho[k0:]
    best = float(np.max(tail_rho))
    if not best >= threshold:
        return None
    limit = best - max(1e-4, 1.0 - best)
    padded = np.concatenate([rho, [-np.inf]])
    k = np.arange(max(k0, MIN_PERIOD), max_lag + 1)
    peaks = k[(rho[k] >= limit) & (rho[k] >= rho[k - 1]) & (rho[k] >= padded[k + 1])]
    return int(peaks[0]) if peaks.size else None


def periodic_frf(u: np.ndarray, y: np.ndarray, fs_hz: float, period: int, drop_first: bool | None = None) -> FRF:
    """Period-synchronous FRF estimate for an input of period ``period`` samples.

    Uses the last M whole periods of the record (M >= 2), dropping the first of them when
    ``drop_first`` (default: when M >= 3). ``H = mean_m Y_m / mean_m U_m``; its variance,
    from the sample (co)variances of U and Y over the periods (Pintelon & Schoukens),
    ``(s_Y^2 + |H|^2 s_U^2 - 2 Re(conj(H) s_YU)) / (M |U|^2)``.

    Parameters
    ----------
    u, y : numpy.ndarray
        Input and output, sampled together at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz.
    period : int
        The input's period, samples (at least 8; :func:`detect_period`).
    drop_first : bool, optional
        Drop the first of the whole periods (the start transient); default: when there are 3 or more.

    Returns
    -------
    FRF
        The estimate (``method="periodic"``, ``window="boxcar"``, ``nperseg=period``), output
        unit per input unit.

    Raises
    ------
    RecordingError
        If the signals are not 1-D of equal length, not finite, or hold fewer than 2 periods.
    ConfigError
        If ``fs_hz`` or ``period`` is invalid.
    """
    u, y = _check_signals(u, y)
    fs_hz = real("sampling rate (fs_hz)", fs_hz, positive=True, unit="Hz")
    period = integer("period", period, minimum=8)
    m = u.size // period
    if drop_first is None:
        drop_first = m >= 3
    if drop_first:
        m -= 1
    if m < 2:
        raise RecordingError(
            f"the record holds {u.size / period:.2f} periods of {period} samples; periodic averaging needs 2 "
            '(give periodic="no" to use Welch averaging)'
        )
    start = u.size - m * period
    U = sfft.rfft(u[start:].reshape(m, period), axis=1)  # the mean only affects bin 0
    Y = sfft.rfft(y[start:].reshape(m, period), axis=1)
    U[:, 0] = 0
    Y[:, 0] = 0
    Um, Ym = U.mean(axis=0), Y.mean(axis=0)
    Puu_raw = np.mean(U.real**2 + U.imag**2, axis=0)
    Pyy_raw = np.mean(Y.real**2 + Y.imag**2, axis=0)
    Puy_raw = np.mean(np.conj(U) * Y, axis=0)
    U -= Um  # in place: deviations from the mean over the periods
    Y -= Ym
    s_uu = np.sum(U.real**2 + U.imag**2, axis=0) / (m - 1)
    s_yy = np.sum(Y.real**2 + Y.imag**2, axis=0) / (m - 1)
    s_yu = np.sum(Y * np.conj(U), axis=0) / (m - 1)
    del U, Y
    scale = 1.0 / (fs_hz * period)
    one_sided = np.full(Um.size, 2.0)
    one_sided[0] = 1.0
    if period % 2 == 0:
        one_sided[-1] = 1.0
    Puu = Puu_raw * scale * one_sided
    Pyy = Pyy_raw * scale * one_sided
    Puy = Puy_raw * scale * one_sided
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(np.abs(Um) > 0, Ym / Um, np.nan)
        coherence = np.where((Puu > 0) & (Pyy > 0), np.abs(Puy) ** 2 / (Puu * Pyy), 0.0)
        # Pintelon & Schoukens: var(H) = (s_Y^2 + |H|^2 s_U^2 - 2 Re(conj(H) s_YU)) / (M |U|^2)
        variance = (s_yy + np.abs(H) ** 2 * s_uu - 2 * np.real(np.conj(H) * s_yu)) / (m * np.abs(Um) ** 2)
        variance = np.where(np.abs(Um) > 0, np.maximum(variance, 0.0), np.inf)
    f = np.arange(Um.size) * fs_hz / period
    return FRF(
        f, H, np.clip(coherence, 0, 1), int(m), float(m), Puu, variance, fs_hz, "periodic", "boxcar", int(period)
    )


def estimate_frf(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    *,
    periodic: str = "auto",
    nperseg: int | None = None,
    overlap: float = 0.75,
    window: str = "hann",
    resolution_hz: float = PAPER_RESOLUTION_HZ,
    min_averages: float = MIN_AVERAGES,
    max_line_spacing_hz: float | None = None,
) -> FRF:
    """The FRF estimate the identification uses.

    Parameters
    ----------
    u, y : array
        Input and output, sampled together at ``fs_hz``.
    fs_hz : float
        Sampling rate, Hz.
    periodic : ``"auto"``, ``"yes"`` or ``"no"``
        ``"auto"``: period-synchronous averaging when :func:`detect_period` finds a periodic
        input with at least 2 whole periods whose lines are at most ``max_line_spacing_hz``
        apart (and ``nperseg`` is not given), Welch averaging (:func:`h1`) otherwise; ``"yes"``
        requires a periodic input; ``"no"``: Welch.
    nperseg, overlap, window, resolution_hz, min_averages
        Welch's options, as :func:`h1` takes them.
    max_line_spacing_hz : float, optional
        Widest line spacing a periodic estimate may have, Hz (None: any).

    Returns
    -------
    FRF
        The estimate, with its coherence, variance and method.
    """
    text("periodic (periodic)", periodic, ("auto", "yes", "no"))
    if periodic == "yes" and nperseg is not None:
        raise ConfigError('nperseg sets Welch segments: it cannot be combined with periodic="yes"')
    u, y = _check_signals(u, y)
    if periodic != "no" and (periodic == "yes" or nperseg is None):
        period = detect_period(u)
        if period is not None and max_line_spacing_hz is not None and fs_hz / period > max_line_spacing_hz:
            period = None  # e.g. a pure sine: periodic, but with no lines in the band
        if period is not None and u.size // period >= 2:
            return periodic_frf(u, y, fs_hz, period)
        if periodic == "yes":
            raise RecordingError(
                'periodic="yes": the input is not periodic with 2 or more whole periods (give periodic="auto" or '
                'periodic="no")'
            )
    return h1(u, y, fs_hz, nperseg, overlap, window, resolution_hz, min_averages)
