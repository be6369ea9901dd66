"""Digital double integrator of section II-D: HPF -> trapezoid -> HPF -> trapezoid -> HPF.

Three discrete Butterworth high-pass stages (order ``n``, cut-off ``fc``, bilinear transform
with pre-warping, as ``scipy.signal.butter``) and two trapezoidal integrators
``T/2 (1 + z^-1) / (1 - z^-1)`` in cascade, all in one second-order-section array. The
paper's choice, n = 2 and fc = 1 Hz, is the default; the other choices it tried are listed in
:data:`tendonvib.reproduction.paper.FILTER_CHOICES`.

The filter streams: its state is kept between calls, so a signal processed in blocks of any
size gives the result of processing it whole.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from tendonvib.errors import ConfigError

__all__ = ["DigitalDoubleIntegrator", "double_integrator_sos", "integrate_acceleration"]


def double_integrator_sos(fs_hz: float, order: int = 2, fc_hz: float = 1.0) -> np.ndarray:
    """Second-order sections of HPF -> integral -> HPF -> integral -> HPF (section II-D).

    Input in m/s^2, output in m.

    Parameters
    ----------
    fs_hz : float
        Sampling rate, Hz.
    order : int
        Butterworth order of each of the three high-pass stages (paper: 2).
    fc_hz : float
        Their cut-off, Hz (paper: 1), between 0 and ``fs_hz / 2``.

    Returns
    -------
    numpy.ndarray
        Second-order sections, shape ``(sections, 6)``, as ``scipy.signal.sosfilt`` takes.

    Raises
    ------
    ConfigError
        If ``order`` is not a positive integer or ``fc_hz`` is not below the Nyquist frequency.

    Examples
    --------
    >>> double_integrator_sos(20000.0).shape  # three order-2 high-passes, two trapezoids
    (5, 6)
    """
    if order < 1 or int(order) != order:
        raise ConfigError(f"digital integrator: the Butterworth order must be a positive integer, got {order!r}")
    if not 0 < fc_hz < fs_hz / 2:
        raise ConfigError(
            f"digital integrator: the cut-off {fc_hz} Hz must lie between 0 and the Nyquist frequency {fs_hz / 2} Hz"
        )
    hpf = signal.butter(int(order), fc_hz, btype="highpass", fs=fs_hz, output="sos")
    T = 1.0 / fs_hz
    trapezoid = np.array([[T / 2, T / 2, 0.0, 1.0, -1.0, 0.0]])
    return np.vstack([hpf, trapezoid, hpf, trapezoid, hpf])


class DigitalDoubleIntegrator:
    """Streaming digital double integrator (section II-D).

    Parameters
    ----------
    fs_hz : float
        DAQ sampling rate, Hz.
    order : int
        Butterworth order of each of the three high-pass stages (paper: 2).
    fc_hz : float
        Their cut-off, Hz (paper: 1).
    """

    def __init__(self, fs_hz: float, order: int = 2, fc_hz: float = 1.0):
        self.fs_hz, self.order, self.fc_hz = float(fs_hz), int(order), float(fc_hz)
        self.sos = double_integrator_sos(fs_hz, order, fc_hz)
        self.reset()

    def reset(self) -> None:
        """Zero the filter state."""
        self.zi = np.zeros((self.sos.shape[0], 2))

    def process(self, acceleration: np.ndarray) -> np.ndarray:
        """Integrate a block of accelerations into displacements, keeping the state.

        Parameters
        ----------
        acceleration : numpy.ndarray
            The block's accelerations, m/s^2, 1-D.

        Returns
        -------
        numpy.ndarray
            Displacements, m, one per sample.
        """
        y, self.zi = signal.sosfilt(self.sos, np.asarray(acceleration, dtype=float), zi=self.zi)
        return y


def integrate_acceleration(acceleration: np.ndarray, fs_hz: float, order: int = 2, fc_hz: float = 1.0) -> np.ndarray:
    """Displacement from a recorded acceleration by the section II-D cascade, offline.

    The same filter as the co-simulation's ``double_integrator`` block, started from rest.

    Parameters
    ----------
    acceleration : numpy.ndarray
        Recorded acceleration, L/s^2 (e.g. m/s^2), 1-D.
    fs_hz : float
        Sampling rate, Hz.
    order : int
        Butterworth order of each high-pass stage (paper: 2).
    fc_hz : float
        Their cut-off, Hz (paper: 1).

    Returns
    -------
    numpy.ndarray
        Displacement, L (m/s^2 -> m).

    Raises
    ------
    ConfigError
        If ``order`` or ``fc_hz`` is out of range (see :func:`double_integrator_sos`).
    """
    return DigitalDoubleIntegrator(fs_hz, order, fc_hz).process(np.asarray(acceleration, dtype=float))
