"""Excitation signals: Schroeder multisine, swept sines, constant sines, frequency profiles.

Each source is a callable ``source(t) -> values`` (t in s, values in the source's unit,
usually V at the DAC), vectorised over ``t``. Phases are closed-form functions of t, so a
source evaluated in blocks gives the same samples as evaluated whole.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from tendonvib.errors import ConfigError

__all__ = ["FrequencyProfile", "Multisine", "ProfileSine", "Sine", "SweptSine", "schroeder_phases"]


def schroeder_phases(n_lines: int) -> np.ndarray:
    """Schroeder phases ``phi_k = -pi k (k - 1) / K`` for K consecutive lines, k = 1..K.

    Parameters
    ----------
    n_lines : int
        Number of lines ``K``.

    Returns
    -------
    numpy.ndarray
        The phases, rad, one per line.

    Examples
    --------
    >>> import numpy as np
    >>> schroeder_phases(4) / np.pi
    array([-0. , -0.5, -1.5, -3. ])
    """
    k = np.arange(1, n_lines + 1)
    return -np.pi * k * (k - 1) / n_lines


@dataclass
class Multisine:
    """Schroeder multisine: flat amplitude on every line of ``1/period_s`` spacing in the band.

    Parameters
    ----------
    f_min_hz, f_max_hz : float
        Band, Hz (paper: 1-100 Hz). Lines ``k / period_s`` inside the band are excited.
    amplitude : float
        Peak value of the signal (its unit, e.g. V).
    period_s : float
        Period. The default 2**15 / 20 kHz = 1.6384 s matches the paper's H1 window of 2**15
        samples at 20 kHz, so a matching-window H1 estimate has no leakage.
    fs_hz : float
        The sampling rate at which the peak is normalised, Hz.

    Raises
    ------
    ConfigError
        If the band is empty, negative, reaches the Nyquist frequency or holds no line.
    """

    f_min_hz: float = 1.0
    f_max_hz: float = 100.0
    amplitude: float = 1.0
    period_s: float = 2**15 / 20000.0
    fs_hz: float = 20000.0
    lines: np.ndarray = field(init=False, repr=False)
    phases: np.ndarray = field(init=False, repr=False)
    _scale: float = field(init=False, repr=False)
    _table: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self):
        if not 0 < self.f_min_hz < self.f_max_hz:
            raise ConfigError(f"multisine band {self.f_min_hz}-{self.f_max_hz} Hz is empty or negative")
        if self.f_max_hz >= self.fs_hz / 2:
            raise ConfigError(
                f"multisine band top {self.f_max_hz} Hz is at or above the Nyquist frequency {self.fs_hz / 2} Hz"
            )
        k = np.arange(np.ceil(self.f_min_hz * self.period_s - 1e-9), np.floor(self.f_max_hz * self.period_s + 1e-9) + 1)
        if k.size == 0:
            raise ConfigError(f"multisine band {self.f_min_hz}-{self.f_max_hz} Hz holds no line of {self.period_s} s")
        self.lines = k / self.period_s
        self.phases = schroeder_phases(k.size)
        n = self.period_s * self.fs_hz
        if abs(n - round(n)) < 1e-9 and np.allclose(k, np.round(k)):
            # whole lines on an integer number of samples: one period by inverse FFT
            spectrum = np.zeros(int(round(n)) // 2 + 1, dtype=complex)
            spectrum[k.astype(int)] = np.exp(1j * self.phases)
            one_period = np.fft.irfft(spectrum, n=int(round(n))) * (int(round(n)) / 2)
            self._table = one_period
        else:
            one_period = self._unit(np.arange(int(round(n))) / self.fs_hz)
            self._table = None
        self._scale = self.amplitude / np.max(np.abs(one_period))

    def _unit(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(np.shape(t))
        for start in range(0, len(self.lines), 32):
            f = self.lines[start : start + 32, None]
            phi = self.phases[start : start + 32, None]
            out += np.cos(2 * np.pi * f * np.asarray(t)[None, :] + phi).sum(axis=0)
        return out

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self._table is not None:
            index = np.rint(t * self.fs_hz)
            if np.all(np.abs(t * self.fs_hz - index) < 1e-6):  # on the sampling grid: look up
                return self._scale * self._table[index.astype(np.int64) % self._table.size]
        return self._scale * self._unit(t)

    @property
    def crest_factor(self) -> float:
        """Peak over RMS of one period (sqrt(2) for one line; about 1.7 for many Schroeder lines)."""
        rms = np.sqrt(0.5 * len(self.lines)) * self._scale
        return self.amplitude / rms


@dataclass
class SweptSine:
    """Swept sine ``amplitude sin(phi(t))`` from ``f0_hz`` to ``f1_hz`` over ``duration_s``.

    Paper, Table I: linear, 1-50 Hz, 30 s.

    Parameters
    ----------
    f0_hz, f1_hz : float
        Start and end frequencies, Hz (positive).
    duration_s : float
        Sweep duration ``T``, s (positive).
    amplitude : float
        Peak value (the source's unit, e.g. V).
    law : str
        ``"linear"`` (f = f0 + (f1 - f0) t / T) or ``"log"`` (f = f0 (f1/f0)^(t/T)).

    Raises
    ------
    ConfigError
        If ``law`` is neither, or a frequency or the duration is not positive.

    Examples
    --------
    >>> sweep = SweptSine(f0_hz=1.0, f1_hz=50.0, duration_s=30.0)
    >>> sweep.frequency([0.0, 15.0, 30.0])
    array([ 1. , 25.5, 50. ])
    """

    f0_hz: float = 1.0
    f1_hz: float = 50.0
    duration_s: float = 30.0
    amplitude: float = 1.0
    law: str = "linear"

    def __post_init__(self):
        if self.law not in ("linear", "log"):
            raise ConfigError(f"swept sine law must be 'linear' or 'log', got {self.law!r}")
        if not (self.f0_hz > 0 and self.f1_hz > 0 and self.duration_s > 0):
            raise ConfigError("swept sine frequencies and duration must be positive")

    def frequency(self, t: np.ndarray) -> np.ndarray:
        """Instantaneous frequency.

        Parameters
        ----------
        t : array_like
            Times, s.

        Returns
        -------
        numpy.ndarray
            Frequencies, Hz.
        """
        x = np.asarray(t, dtype=float) / self.duration_s
        if self.law == "linear":
            return self.f0_hz + (self.f1_hz - self.f0_hz) * x
        return self.f0_hz * (self.f1_hz / self.f0_hz) ** x

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Instantaneous phase ``2 pi int_0^t f dt``.

        Parameters
        ----------
        t : array_like
            Times, s.

        Returns
        -------
        numpy.ndarray
            Phases, rad.
        """
        t = np.asarray(t, dtype=float)
        T, f0, f1 = self.duration_s, self.f0_hz, self.f1_hz
        if self.law == "linear":
            return 2 * np.pi * (f0 * t + (f1 - f0) * t**2 / (2 * T))
        r = np.log(f1 / f0)
        if abs(r) < 1e-12:
            return 2 * np.pi * f0 * t
        return 2 * np.pi * f0 * T / r * (np.exp(r * t / T) - 1)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.amplitude * np.sin(self.phase(np.atleast_1d(t)))


@dataclass
class Sine:
    """Constant sine ``amplitude sin(2 pi f t + phase_rad)``.

    Parameters
    ----------
    f_hz : float
        Frequency, Hz.
    amplitude : float
        Peak value (the source's unit, e.g. V).
    phase_rad : float
        Phase at t = 0, rad.
    """

    f_hz: float = 20.0
    amplitude: float = 1.0
    phase_rad: float = 0.0

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.amplitude * np.sin(2 * np.pi * self.f_hz * np.atleast_1d(t) + self.phase_rad)


@dataclass(init=False)
class FrequencyProfile:
    """A piecewise-linear frequency profile f(t), held at its end values outside its times.

    Paper, Fig. 5: from 20 to 100 Hz.

    Parameters
    ----------
    times_s : array_like
        Times of the points, s; two or more, increasing.
    freqs_hz : array_like
        Frequencies at those times, Hz (positive), as many as ``times_s``.

    Raises
    ------
    ConfigError
        If the counts differ or are below two, the times do not increase, or a frequency is
        not positive.

    Examples
    --------
    >>> profile = FrequencyProfile([0.0, 1.0], [20.0, 100.0])
    >>> profile.frequency([0.0, 0.5, 2.0])
    array([ 20.,  60., 100.])
    """

    times_s: np.ndarray
    freqs_hz: np.ndarray

    def __init__(self, times_s: npt.ArrayLike, freqs_hz: npt.ArrayLike):
        self.times_s = np.asarray(times_s, dtype=float)
        self.freqs_hz = np.asarray(freqs_hz, dtype=float)
        if self.times_s.shape != self.freqs_hz.shape or self.times_s.size < 2:
            raise ConfigError("a frequency profile needs two or more (time, frequency) points of equal count")
        if np.any(np.diff(self.times_s) <= 0):
            raise ConfigError("frequency profile times must increase")
        if np.any(self.freqs_hz <= 0):
            raise ConfigError("frequency profile frequencies must be positive")
        seg = np.diff(self.times_s) * 0.5 * (self.freqs_hz[1:] + self.freqs_hz[:-1])
        self._cycles = np.concatenate([[0.0], np.cumsum(seg)])

    def frequency(self, t: npt.ArrayLike) -> np.ndarray:
        """``f(t)``, held at the end values outside the profile's times.

        Parameters
        ----------
        t : array_like
            Times, s.

        Returns
        -------
        numpy.ndarray
            Frequencies, Hz.
        """
        return np.interp(np.asarray(t, dtype=float), self.times_s, self.freqs_hz)

    def phase(self, t: np.ndarray) -> np.ndarray:
        """2 pi times the integral of f from the profile's first time to t (exact).

        Parameters
        ----------
        t : array_like
            Times, s.

        Returns
        -------
        numpy.ndarray
            Phases, rad (negative before the first time).
        """
        t = np.asarray(t, dtype=float)
        t0, tn = self.times_s[0], self.times_s[-1]
        tc = np.clip(t, t0, tn)
        i = np.clip(np.searchsorted(self.times_s, tc, side="right") - 1, 0, len(self.times_s) - 2)
        dt = tc - self.times_s[i]
        slope = (self.freqs_hz[i + 1] - self.freqs_hz[i]) / (self.times_s[i + 1] - self.times_s[i])
        cycles = self._cycles[i] + self.freqs_hz[i] * dt + 0.5 * slope * dt**2
        cycles += np.minimum(t - t0, 0.0) * self.freqs_hz[0] + np.maximum(t - tn, 0.0) * self.freqs_hz[-1]
        return 2 * np.pi * cycles


@dataclass
class ProfileSine:
    """Sine following a frequency profile: ``amplitude sin(2 pi int_0^t f dt)``.

    Parameters
    ----------
    profile : FrequencyProfile
        The frequency profile; the phase is :meth:`FrequencyProfile.phase`.
    amplitude : float
        Peak value (the source's unit, e.g. V).
    """

    profile: FrequencyProfile
    amplitude: float = 1.0

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return self.amplitude * np.sin(self.profile.phase(np.atleast_1d(t)))
