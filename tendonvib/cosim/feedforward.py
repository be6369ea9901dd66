"""Feedforward displacement controller of section III-B-3.

For a reference frequency profile f(t) and a displacement amplitude X, the command is

    u(t) = X / |G(j 2 pi f(t))| * sin(phi(t) - compensate * angle G(j 2 pi f(t))),
    phi(t) = 2 pi int f dt,

with G the plant model from command voltage to displacement (a python-control transfer
function in m/V, e.g. the one identified from the multisine run). With ``compensate`` the
phase of G is removed too, so the displacement follows ``X sin(phi(t))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from tendonvib.cosim.sources import FrequencyProfile
from tendonvib.errors import TendonvibError


@dataclass
class Feedforward:
    """Feedforward controller: a source of DAC commands, V.

    Parameters
    ----------
    model : control.TransferFunction
        Plant, command (V) -> displacement (m).
    profile : FrequencyProfile
        Reference frequency profile (paper, Fig. 5: 20 -> 100 Hz).
    amplitude_m : float
        Displacement amplitude, m (paper: 1e-3, i.e. 2 mm peak to peak).
    compensate_phase : bool
        Also remove the model's phase.
    """

    model: control.TransferFunction
    profile: FrequencyProfile
    amplitude_m: float = 1e-3
    compensate_phase: bool = False

    def __post_init__(self):
        if not isinstance(self.model, control.TransferFunction | control.StateSpace):
            raise TendonvibError("feedforward: the model must be a python-control transfer function or state space")
        if not (self.model.ninputs == 1 and self.model.noutputs == 1):
            raise TendonvibError("feedforward: the model must be single-input single-output")

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """G(j 2 pi f), m/V."""
        return np.atleast_1d(np.squeeze(self.model(2j * np.pi * np.atleast_1d(f_hz))))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g = self.response(self.profile.frequency(t))
        phase = self.profile.phase(t) - (np.angle(g) if self.compensate_phase else 0.0)
        return self.amplitude_m / np.abs(g) * np.sin(phase)
