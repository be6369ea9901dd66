"""Digital double integrator of section II-D: HPF -> trapezoid -> HPF -> trapezoid -> HPF.

Three discrete Butterworth high-pass stages (order ``n``, cut-off ``fc``, bilinear transform
with pre-warping, as ``scipy.signal.butter``) and two trapezoidal integrators
``T/2 (1 + z^-1) / (1 - z^-1)`` in cascade, all in one second-order-section array. The
paper's choice is n = 2, fc = 1 Hz; it also tried n = 1 at 0.25 and 0.5 Hz and n = 2 at
0.25, 0.5, 1 and 1.5 Hz.

The filter streams: its state is kept between calls, so a signal processed in blocks of any
size gives the result of processing it whole.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from tendonvib.errors import TendonvibError

#: The filter choices the paper tested, (order, fc in Hz); the first is its pick.
PAPER_CHOICES = ((2, 1.0), (1, 0.25), (1, 0.5), (2, 0.25), (2, 0.5), (2, 1.5))


def double_integrator_sos(fs_hz: float, order: int = 2, fc_hz: float = 1.0) -> np.ndarray:
    """Second-order sections of HPF -> integral -> HPF -> integral -> HPF at sampling rate ``fs_hz``.

    Input in m/s^2, output in m.
    """
    if order < 1 or int(order) != order:
        raise TendonvibError(f"digital integrator: the Butterworth order must be a positive integer, got {order!r}")
    if not 0 < fc_hz < fs_hz / 2:
        raise TendonvibError(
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
        """Integrate a block of accelerations (m/s^2) into displacements (m), keeping the state."""
        y, self.zi = signal.sosfilt(self.sos, np.asarray(acceleration, dtype=float), zi=self.zi)
        return y
