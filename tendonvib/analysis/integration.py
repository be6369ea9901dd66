"""Offline double integration of a recorded acceleration, with the co-simulation's own block."""

from __future__ import annotations

import numpy as np

from tendonvib.cosim.integrator import DigitalDoubleIntegrator


def integrate_acceleration(acceleration: np.ndarray, fs_hz: float, order: int = 2, fc_hz: float = 1.0) -> np.ndarray:
    """Displacement from acceleration by the section II-D cascade (HPF, trapezoid, HPF, trapezoid, HPF).

    ``acceleration`` in L/s^2 gives a displacement in L (m/s^2 -> m). Defaults are the
    paper's choice, n = 2, fc = 1 Hz.
    """
    return DigitalDoubleIntegrator(fs_hz, order, fc_hz).process(np.asarray(acceleration, dtype=float))
