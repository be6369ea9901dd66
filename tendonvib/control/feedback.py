"""Feedback controllers on a measured displacement."""

from __future__ import annotations

import numpy as np

from tendonvib.checks import real
from tendonvib.cosim.blocks import Controller

__all__ = ["ProportionalBlock"]


class ProportionalBlock(Controller):
    """Proportional feedback ``out = gain (reference - in)``, V; ``in`` in m.

    The command over a DAQ period uses the measurement of the instant before it (one period of
    computation delay); it is 0 V until the first measurement.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz (unused: the law has no time constant).
    gain_V_per_m : float
        Proportional gain, V/m.
    reference_m : float
        Constant reference position, m.

    Raises
    ------
    ConfigError
        If the gain or the reference is not a finite number.
    """

    inputs = {"in": "m"}
    outputs = {"out": "V"}

    def __init__(self, fs_hz: float, *, gain_V_per_m: float, reference_m: float = 0.0):
        self.gain = real("proportional gain_V_per_m", gain_V_per_m, unit="V/m")
        self.reference = real("proportional reference_m", reference_m, unit="m")
        self.last = np.array(np.nan)  # the last measurement, m; NaN before the first

    def command(self, t):
        """The command over the periods at ``t``, from the last measurement (0 V before any).

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``.

        Returns
        -------
        dict of str to numpy.ndarray
            ``out``: ``gain (reference - last)``, V, shape ``(n,)``.
        """
        u = 0.0 if np.isnan(self.last) else self.gain * (self.reference - float(self.last))
        return {"out": np.full(len(t), u)}

    def process(self, t, inputs):
        """Keep the last measurement of the periods at ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            ``in``: the measured position, m, shape ``(n,)``.

        Returns
        -------
        dict
            Empty: the block has no other outputs.
        """
        self.last = np.array(inputs["in"][-1])
        return {}

    def state(self):
        """The last measurement.

        Returns
        -------
        dict of str to numpy.ndarray
            ``last``: the last measurement, m (NaN before the first).
        """
        return {"last": self.last.copy()}

    def set_state(self, state):
        """Continue from :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        self.last = np.array(state["last"], dtype=float)
