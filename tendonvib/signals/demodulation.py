"""Synchronous (lock-in) demodulation at a reference's instantaneous phase, streaming.

A signal ``y(t) = a sin(phi(t) + theta)`` that follows a reference phase ``phi(t)`` (e.g. the
frequency profile of Fig. 5, ``phi = 2 pi int f dt``) has the complex amplitude
``Y = a exp(j theta)``, ``y = Im(Y exp(j phi))``. Multiplying by ``2j exp(-j phi)`` gives

    z = 2j y exp(-j phi) = Y - conj(Y) exp(-2j phi),

the amplitude plus a ripple at twice the reference phase, which a low-pass removes. The
low-pass here is a cascade of ``stages`` moving averages, each over the last ``periods``
cycles *of the reference phase*:

    m(phi) = 1 / (2 pi P) int_{phi - 2 pi P}^{phi} z(phi') dphi'

(trapezoidal rule in phi over the samples, the lower limit interpolated linearly between two
samples). Averaging over whole cycles of phi, not of time, makes the ripple's integral vanish
even while the frequency sweeps; each stage has zeros at every multiple of the reference
frequency, so harmonics of y and a constant offset are removed too, and a cascade of two
stages has double zeros there, so a linear drift of y (e.g. a high-pass transient of an
integrated acceleration) is removed as well. This is the comb ("sinc^k") filter of lock-in
amplifiers with synchronous integration over whole reference cycles (e.g. Stanford Research
Systems, "About lock-in amplifiers", application note 3; M. L. Meade, "Lock-in amplifiers:
principles and applications", Peregrinus, 1983).

Settling: the filter is a finite average over the last ``stages * periods`` reference cycles,
so after a step of the amplitude the output reaches the new value exactly ``stages * periods``
cycles later (0.1 s at 20 Hz, 20 ms at 100 Hz for the default 2 x 1); its delay (centroid) is
half that, ``stages * periods / 2`` cycles. Until the first ``stages * periods`` cycles have
been seen the output is NaN.

Streaming: the state is the recent history of each stage; a signal processed in blocks of any
size gives the same numbers as processed whole (the running integral is one sequential sum).
"""

from __future__ import annotations

import numpy as np

from tendonvib.checks import integer
from tendonvib.errors import ConfigError

__all__ = ["LockIn", "PhaseAverage", "demodulate"]

TWO_PI = 2.0 * np.pi


class PhaseAverage:
    """One stage: the moving average of ``z`` over the last ``periods`` cycles of the phase.

    Inputs are complex columns (``(n, m)``); rows before the first full window are NaN. A
    stage starts at its first finite input row (earlier rows, NaN from a previous stage, are
    passed through as NaN).

    Parameters
    ----------
    periods : int
        Reference cycles the average spans (at least 1).

    Raises
    ------
    ConfigError
        If ``periods`` is not a positive integer.
    """

    def __init__(self, periods: int = 1):
        self.span = TWO_PI * integer("lock-in periods", periods, minimum=1)
        self.reset()

    def reset(self) -> None:
        """Forget everything."""
        self.phase = np.zeros(0)  # history: phases, rad
        self.z = np.zeros((0, 0), dtype=complex)  # history: inputs
        self.integral = np.zeros((0, 0), dtype=complex)  # running trapezoidal integral of z dphi

    def state(self) -> dict[str, np.ndarray]:
        """The history, as real arrays.

        Returns
        -------
        dict of str to numpy.ndarray
            ``phase`` (rad), and ``z`` and ``integral`` as stacked real and imaginary parts.
        """
        return {
            "phase": self.phase.copy(),
            "z": np.stack([self.z.real, self.z.imag]),
            "integral": np.stack([self.integral.real, self.integral.imag]),
        }

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a history saved by :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        self.phase = np.array(state["phase"], dtype=float)
        self.z = np.asarray(state["z"][0]) + 1j * np.asarray(state["z"][1])
        self.integral = np.asarray(state["integral"][0]) + 1j * np.asarray(state["integral"][1])

    def process(self, phase: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Averages at each of the new samples.

        Parameters
        ----------
        phase : numpy.ndarray
            Reference phase of the new samples, rad, shape ``(n,)``; it must increase.
        z : numpy.ndarray
            The new complex inputs, shape ``(n, m)``.

        Returns
        -------
        numpy.ndarray
            The averages, complex, shape ``(n, m)``; NaN before the first full window.

        Raises
        ------
        ConfigError
            If the phase does not increase at every sample.
        """
        out = np.full(z.shape, np.nan + 0j)
        if self.phase.size == 0:  # not started: skip rows that are not finite yet
            good = np.flatnonzero(np.all(np.isfinite(z), axis=1))
            if good.size == 0:
                return out
            first = int(good[0])
            phase, z = phase[first:], z[first:]
            self.integral = np.zeros((1, z.shape[1]), dtype=complex)
            self.phase, self.z = phase[:1].copy(), z[:1].copy()
            phase, z, offset = phase[1:], z[1:], first + 1
            out[first] = np.nan
        else:
            offset = 0
        if len(phase) == 0:
            return out
        all_phase = np.concatenate([self.phase, phase])
        all_z = np.concatenate([self.z, z])
        steps = np.diff(all_phase[len(self.phase) - 1 :])
        if np.any(steps <= 0) or not np.all(np.isfinite(steps)):
            raise ConfigError("lock-in: the reference phase must increase at every sample (a positive frequency)")
        increments = steps[:, None] * 0.5 * (all_z[len(self.phase) - 1 : -1] + all_z[len(self.phase) :])
        # one sequential running sum, continued from the history's last value: block-size invariant
        new_integral = np.cumsum(np.concatenate([self.integral[-1:], increments]), axis=0)[1:]
        all_integral = np.concatenate([self.integral, new_integral])
        lower = phase - self.span
        j = np.searchsorted(all_phase, lower, side="right") - 1  # all_phase[j] <= lower < all_phase[j + 1]
        valid = j >= 0
        jv = j[valid]
        s = ((lower[valid] - all_phase[jv]) / (all_phase[jv + 1] - all_phase[jv]))[:, None]
        z_low = all_z[jv] + s * (all_z[jv + 1] - all_z[jv])
        # integral from the lower limit to sample jv + 1 (trapezoid of the interpolated segment)
        part = (all_phase[jv + 1] - lower[valid])[:, None] * 0.5 * (z_low + all_z[jv + 1])
        k = len(self.phase) + np.flatnonzero(valid)
        out[offset + np.flatnonzero(valid)] = (all_integral[k] - all_integral[jv + 1] + part) / self.span
        # keep what later windows need: from the sample at or before the last lower limit
        keep = max(int(np.searchsorted(all_phase, all_phase[-1] - self.span, side="right")) - 1, 0)
        self.phase, self.z, self.integral = all_phase[keep:], all_z[keep:], all_integral[keep:]
        return out


class LockIn:
    """Lock-in demodulator: complex amplitudes of signals at a reference phase, streaming.

    Parameters
    ----------
    periods : int
        Reference cycles per averaging stage (default 1).
    stages : int
        Averaging stages in cascade (default 2: rejects offsets, harmonics and linear drift).

    ``process(phase, signals, averaged=None)`` returns the complex amplitude ``Y`` of each
    signal column (``y = Im(Y exp(j phi))``, in the signal's unit), and the same window's
    plain average of the optional ``averaged`` columns (e.g. time or frequency, to know when
    and where the estimate applies: its centroid).
    """

    def __init__(self, periods: int = 1, stages: int = 2):
        self.periods = integer("lock-in periods", periods, minimum=1)
        self.stages = [PhaseAverage(self.periods) for _ in range(integer("lock-in stages", stages, minimum=1))]

    @property
    def settling_cycles(self) -> int:
        """Reference cycles after which a step of the amplitude is fully in the output."""
        return self.periods * len(self.stages)

    @property
    def delay_cycles(self) -> float:
        """Delay of the estimate (the window's centroid), in reference cycles."""
        return 0.5 * self.settling_cycles

    def reset(self) -> None:
        """Forget everything (every stage)."""
        for stage in self.stages:
            stage.reset()

    def state(self) -> dict[str, np.ndarray]:
        """Every stage's :meth:`PhaseAverage.state`, keyed ``"<stage>.<name>"``.

        Returns
        -------
        dict of str to numpy.ndarray
            The stages' histories.
        """
        return {f"{i}.{k}": v for i, s in enumerate(self.stages) for k, v in s.state().items()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        for i, s in enumerate(self.stages):
            s.set_state({k: state[f"{i}.{k}"] for k in ("phase", "z", "integral")})

    def process(
        self, phase: np.ndarray, signals: np.ndarray, averaged: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Amplitudes at each new sample: ``(Y, mean)``, shapes like ``signals`` and ``averaged``.

        NaN until ``settling_cycles`` cycles have been seen.

        Parameters
        ----------
        phase : numpy.ndarray
            Reference phase of the new samples, rad; it must increase.
        signals : numpy.ndarray
            Signals to demodulate, ``len(phase)`` rows (1-D for one column), any unit.
        averaged : numpy.ndarray, optional
            Columns to average over the same window (e.g. time in s or frequency in Hz, to
            know when and where the estimate applies), ``len(phase)`` rows (1-D for one).

        Returns
        -------
        Y : numpy.ndarray
            Complex amplitude of each signal, ``y = Im(Y exp(j phi))``, in the signal's unit.
        mean : numpy.ndarray or None
            The window's plain average of ``averaged`` (None without it).

        Raises
        ------
        ConfigError
            If the phase does not increase at every sample.
        """
        phase = np.asarray(phase, dtype=float)
        y = np.asarray(signals)
        one = y.ndim == 1
        y2 = y.reshape(len(phase), -1)
        z = 2j * y2 * np.exp(-1j * phase)[:, None]
        m = 0
        if averaged is not None:
            a = np.asarray(averaged, dtype=float)
            a_one = a.ndim == 1
            a2 = a.reshape(len(phase), -1)
            m = a2.shape[1]
            z = np.concatenate([z, a2.astype(complex)], axis=1)
        for stage in self.stages:
            z = stage.process(phase, z)
        amplitude = z[:, : y2.shape[1]]
        amplitude = amplitude[:, 0] if one else amplitude
        if averaged is None:
            return amplitude, None
        mean = z[:, y2.shape[1] :].real
        return amplitude, (mean[:, 0] if a_one and m == 1 else mean)


def demodulate(phase: np.ndarray, signal: np.ndarray, periods: int = 1, stages: int = 2) -> np.ndarray:
    """Complex amplitude of a recorded ``signal`` at the reference ``phase``, sample by sample.

    :class:`LockIn` over the whole record (NaN for the first ``periods * stages`` cycles).

    Parameters
    ----------
    phase : numpy.ndarray
        Reference phase, rad; it must increase.
    signal : numpy.ndarray
        The record, ``len(phase)`` rows (1-D for one column), any unit.
    periods : int
        Reference cycles per averaging stage.
    stages : int
        Averaging stages in cascade.

    Returns
    -------
    numpy.ndarray
        Complex amplitude ``Y`` (``y = Im(Y exp(j phi))``), in the signal's unit.

    Raises
    ------
    ConfigError
        If the phase does not increase, or ``periods`` or ``stages`` is not a positive integer.

    Examples
    --------
    >>> import numpy as np
    >>> phase = 2 * np.pi * 20 * np.arange(2000) / 1000.0  # 20 Hz at 1 kHz
    >>> Y = demodulate(phase, 0.5 * np.sin(phase + 0.3))
    >>> bool(np.isnan(Y[:99]).all()), round(float(abs(Y[-1])), 6), round(float(np.angle(Y[-1])), 6)
    (True, 0.5, 0.3)
    """
    return LockIn(periods, stages).process(phase, signal)[0]
