"""Feedforward displacement controller of section III-B-3.

For a reference frequency profile f(t) and a displacement amplitude X, the command is

    u(t) = X / |G(j 2 pi f(t))| * sin(phi(t) - compensate * angle G(j 2 pi f(t))),
    phi(t) = 2 pi int f dt,

with G the plant model from command voltage to displacement (Eq. 3, in m/V, e.g. the one
identified from the multisine run): "the controller scales the control effort online based on
the desired instantaneous frequency effectively by multiplying it by 1/|G(jw)|". With
``compensate_phase`` the phase of G is removed too, so the displacement follows X sin(phi(t)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonvib.checks import boolean, real, reject_unknown
from tendonvib.cosim.blocks import SourceBlock, profile_option
from tendonvib.errors import ConfigError
from tendonvib.signals.second_order import SecondOrder
from tendonvib.signals.sources import FrequencyProfile

__all__ = ["Feedforward", "feedforward_block", "model_option"]


@dataclass
class Feedforward:
    """Feedforward controller: a source of DAC commands, V.

    Parameters
    ----------
    model : SecondOrder
        Plant, command (V) -> displacement (m), Eq. (3); any object with ``response(f_hz)``.
    profile : FrequencyProfile
        Reference frequency profile (paper, Fig. 5: 20 -> 100 Hz).
    amplitude_m : float
        Displacement amplitude, m (paper: 1e-3, i.e. 2 mm peak to peak).
    compensate_phase : bool
        Also remove the model's phase.

    Raises
    ------
    ConfigError
        If the model has no ``response`` method, the amplitude is not positive or
        ``compensate_phase`` is not a boolean.
    """

    model: SecondOrder
    profile: FrequencyProfile
    amplitude_m: float = 1e-3
    compensate_phase: bool = False

    def __post_init__(self):
        if not callable(getattr(self.model, "response", None)):
            raise ConfigError("feedforward: the model needs a response(f_hz) method, e.g. a SecondOrder")
        self.amplitude_m = real("feedforward amplitude_m", self.amplitude_m, positive=True, unit="m")
        self.compensate_phase = boolean("feedforward compensate_phase", self.compensate_phase)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        g = self.model.response(self.profile.frequency(t))
        phase = self.profile.phase(t) - (np.angle(g) if self.compensate_phase else 0.0)
        return self.amplitude_m / np.abs(g) * np.sin(phase)


def model_option(model) -> SecondOrder:
    """The ``model`` table of a controller block: Eq. (3) as ``K_m_per_V``, ``zeta``, ``wn_rad_s``.

    Parameters
    ----------
    model : dict
        ``K_m_per_V`` (static gain, m/V), ``zeta`` (damping ratio, -) and ``wn_rad_s`` (natural
        frequency, rad/s), and nothing else.

    Returns
    -------
    SecondOrder
        The plant model, command (V) -> displacement (m).

    Raises
    ------
    ConfigError
        If ``model`` is not a table, lacks a key, holds another key, or a value is invalid.

    Examples
    --------
    >>> model_option({"K_m_per_V": -2e-3, "zeta": 0.1, "wn_rad_s": 200.0})
    SecondOrder(K=-0.002, zeta=0.1, wn_rad_s=200.0)
    """
    if not isinstance(model, dict):
        raise ConfigError("the controller needs a 'model' table with K_m_per_V, zeta and wn_rad_s (Eq. 3, m/V)")
    keys = ("K_m_per_V", "zeta", "wn_rad_s")
    reject_unknown("model", model, keys)
    missing = [k for k in keys if k not in model]
    if missing:
        raise ConfigError(f"the controller's model lacks {', '.join(missing)} (Eq. 3: K in m/V, zeta, wn in rad/s)")
    return SecondOrder(real("model.K_m_per_V", model["K_m_per_V"]), model["zeta"], model["wn_rad_s"])


def feedforward_block(
    fs_hz: float, *, model=None, profile=None, amplitude_m: float = 1e-3, compensate_phase: bool = False
) -> SourceBlock:
    """The ``feedforward`` block: a :class:`Feedforward` source driving the DAC.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz (unused: the source is evaluated at the DAQ instants).
    model : dict
        The plant model table, Eq. (3) in m/V (:func:`model_option`); required.
    profile : dict
        Reference frequency profile, ``times_s`` and ``freqs_hz`` (Fig. 5: 20 -> 100 Hz); required.
    amplitude_m : float
        Displacement amplitude X, m (paper: 1e-3).
    compensate_phase : bool
        Also remove the model's phase.

    Returns
    -------
    SourceBlock
        The block, with one output ``out`` in V.

    Raises
    ------
    ConfigError
        If an option is missing or invalid.
    """
    return SourceBlock(Feedforward(model_option(model), profile_option(profile), amplitude_m, compensate_phase))
