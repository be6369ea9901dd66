"""The nominal transition the decoupling controller tracks: a flux plan that the 42-V supply can
follow, and the position and velocity it produces on the nominal model.

Why a plan and not any reference: with the force a function of the flux linkage (unsaturated,
``F = lambda^2 / (2 K_L)`` whatever the gap), and the flux moving only as fast as the supply allows
(``d lambda / dt = v - R i``, ``|v| <= V_supply``), the holding flux (about 0.10 Wb, 400 N
against the springs at the stop) takes ``lambda / V`` = 2.5 ms to build at 42 V: nearly the
whole 3.1-ms flight. A reference of position and velocity for the last millimetre whose force
the coil cannot reach in time is useless; the reference here is the trajectory of a flux plan the
coil can follow, so that the feedback only corrects the cycle-to-cycle deviations.

The plan (:func:`nominal_transition`): from rest on one stop, the holding coil released (its
current command zero), the catching coil's current loop driven at its full voltage (command
``i_max``) from ``t_on`` after the release until its flux reaches the flux that balances the
springs and the mean gas force at the stop with ``margin_N`` to spare (:func:`end_flux`), then that
flux held (``v = R i``). ``t_on`` is found by bisection so that the nominal model touches the stop
at ``touch_mps``. The model's equations are those of ``Valve.Actuator``
(:class:`~tendonvib.valve.model.ActuatorModel`); the integration is semi-implicit Euler at
``dt`` (2 us: the coil's fastest time constant at the far stop, ``L / K_p`` = 24 us, over 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tendonvib.errors import ConfigError
from tendonvib.valve.model import ActuatorModel

__all__ = ["DT", "Transition", "end_flux", "nominal_transition"]

DT = 2e-6  # s, the planner's integration step (see the module)
HORIZON = 8e-3  # s, longest transition the planner integrates


@dataclass(frozen=True)
class Transition:
    """A nominal transition towards one stop, sampled at the planner's steps (:data:`DT`), from
    when the valve starts moving towards the stop.

    Parameters
    ----------
    t_s : numpy.ndarray
        Time since the release, s.
    distance_m : numpy.ndarray
        Distance to the target stop, m.
    speed_mps : numpy.ndarray
        Speed towards the stop, m/s.
    flux_Wb : numpy.ndarray
        The catching coil's flux linkage, Wb.
    force_N : numpy.ndarray
        The catching magnet's force, N.
    t_on_s : float
        When the full voltage starts, s after the release.
    """

    t_s: np.ndarray
    distance_m: np.ndarray
    speed_mps: np.ndarray
    flux_Wb: np.ndarray
    force_N: np.ndarray
    t_on_s: float

    def at_distance(self, s: float) -> tuple[float, float, float, float]:
        """The plan at a distance from the stop, on its approach (the distance decreases
        monotonically after the last turn), interpolated linearly between the planner's steps.

        Parameters
        ----------
        s : float
            Distance from the target stop, m.

        Returns
        -------
        speed : float
            Speed towards the stop, m/s.
        speed_slope : float
            d speed / d distance, 1/s.
        flux : float
            The catching coil's flux linkage, Wb.
        flux_slope : float
            d flux / d distance, Wb/m.
        """
        d, w, lam = self.distance_m, self.speed_mps, self.flux_Wb
        j = int(np.clip(np.searchsorted(-d, -s), 1, len(d) - 1))  # d[j-1] >= s > d[j]
        span = d[j - 1] - d[j]
        f = (d[j - 1] - s) / span if span > 0 else 0.0
        slope = (w[j - 1] - w[j]) / span if span > 0 else 0.0
        flux_slope = (lam[j - 1] - lam[j]) / span if span > 0 else 0.0
        return (
            float(w[j - 1] + f * (w[j] - w[j - 1])),
            float(slope),
            float(lam[j - 1] + f * (lam[j] - lam[j - 1])),
            float(flux_slope),
        )


def end_flux(md: ActuatorModel, side: int, margin_N: float, i_max: float) -> float:
    """The catching coil's flux linkage whose force at the stop's residual gap balances the
    springs and the model's gas force there, plus ``margin_N``.

    Parameters
    ----------
    md : ActuatorModel
        The nominal model.
    side : int
        The target stop: +1 the opening magnet, -1 the seat.
    margin_N : float
        Force beyond the springs and the gas force at the stop, N.
    i_max : float
        Largest current, A (the bound of :meth:`ActuatorModel.current_for`).

    Returns
    -------
    float
        Flux linkage, Wb.

    Raises
    ------
    ConfigError
        The force to hold reaches the magnet's saturated force (:meth:`ActuatorModel.max_force`).

    Examples
    --------
    >>> round(end_flux(ActuatorModel(), +1, 10.0, 20.0), 4)  # 410 N at the pole face
    0.1034
    """
    x_stop = md.x_stroke if side > 0 else 0.0
    need = -side * float(md.passive_force(x_stop, 0.0)) + margin_N
    if need >= md.max_force():
        raise ConfigError(
            f"valve trajectory: holding {need:.0f} N at the stop exceeds the magnet's saturated {md.max_force():.0f} N"
        )
    return float(md.flux_linkage(md.current_for(need, md.g_res, i_max), md.g_res))


def _force_flux(md: ActuatorModel, i: float, g: float) -> tuple[float, float, float]:
    """(force N, flux linkage Wb, incremental inductance H) of one magnet at current ``i`` (A),
    gap ``g`` (m): :meth:`ActuatorModel.magnet_force` and :meth:`~ActuatorModel.flux_linkage`
    in scalar arithmetic (the planner calls them some 10^5 times)."""
    L = md.K_L / (g + md.g_0)
    u = L * i / md.lambda_s
    th = math.tanh(u)
    au = abs(u)
    lncosh = au + math.log1p(math.exp(-2 * au)) - math.log(2.0)
    force = (md.lambda_s / L * i * th - (md.lambda_s / L) ** 2 * lncosh) * md.K_L / (g + md.g_0) ** 2
    return force, md.lambda_s * th + md.L_s * i, L * (1 - th * th) + md.L_s


def _di(md: ActuatorModel, i: float, g: float, dg: float, u: float, R: float) -> float:
    """The coil current's rate (A/s) under the voltage ``u`` (V) at gap ``g`` (m) opening at
    ``dg`` (m/s): ``Valve.Electromagnet``'s ``der(i)``."""
    L = md.K_L / (g + md.g_0)
    sech2 = 1.0 - math.tanh(L * i / md.lambda_s) ** 2
    return (u - R * i + i * sech2 * md.K_L / (g + md.g_0) ** 2 * dg) / (L * sech2 + md.L_s)


def _simulate(md: ActuatorModel, side: int, t_on: float, lam_end: float, i_max: float, i_hold: float, share: float):
    """One planned transition (see the module); rows of (t, distance, speed, flux, force), and
    whether it reached the stop."""
    R, V, Kp = md.resistance(), md.V_supply, md.K_p
    x = 0.0 if side > 0 else md.x_stroke  # starts resting on the other stop
    v, t, i_rel, i_cat, holding = 0.0, 0.0, i_hold, 0.0, False
    rows = []
    while t < HORIZON:
        g_c, g_o = x + md.g_res, md.x_stroke - x + md.g_res
        g_cat, g_rel = (g_o, g_c) if side > 0 else (g_c, g_o)
        f_cat, lam, _ = _force_flux(md, i_cat, g_cat)
        f_rel = _force_flux(md, i_rel, g_rel)[0]
        s = g_cat - md.g_res
        rows.append((t, s, side * v, lam, f_cat))
        if s <= 0.0:
            return np.array(rows), True
        if side * v < 0 and t > 1e-3:  # turned back before the stop: it will not land
            return np.array(rows), False
        holding = holding or lam >= lam_end
        if t < t_on:
            u = 0.0
        elif holding:
            u = R * i_cat  # the flux held
        else:
            u = min(V * math.tanh(Kp * (i_max - i_cat) / V), share * V)  # the planned share of the supply
        i_cat = max(i_cat + DT * _di(md, i_cat, g_cat, -side * v, u, R), 0.0)
        u_rel = V * math.tanh(-Kp * i_rel / V)
        i_rel = max(i_rel + DT * _di(md, i_rel, g_rel, side * v, u_rel, R), 0.0)
        force = md.k * (md.x_stroke / 2 - x) - md.c * v - md.F_c * math.tanh(v / md.v_c) - md.F_gas0
        v += DT * (force + side * (f_cat - f_rel)) / md.m
        x += DT * v
        t += DT
    return np.array(rows), False


@lru_cache(maxsize=16)
def nominal_transition(
    md: ActuatorModel, side: int, touch_mps: float, margin_N: float, i_max: float, i_hold: float, share: float
) -> Transition:
    """The planned transition (see the module) towards ``side`` landing at ``touch_mps`` on the
    nominal model: bisection of ``t_on`` over 0-4 ms (16 halvings, 61 ns). Cached (16 plans).

    Parameters
    ----------
    md : ActuatorModel
        The nominal model.
    side : int
        The target stop: +1 the opening magnet, -1 the seat.
    touch_mps : float
        Landing speed the plan aims at, m/s.
    margin_N : float
        Force the end flux holds beyond the springs and the gas force at the stop, N (:func:`end_flux`).
    i_max : float
        The catching coil's current command during the full-voltage part, A.
    i_hold : float
        The releasing coil's current at the release, A.
    share : float
        Share of the supply voltage the plan may use (the rest is the feedback's).

    Returns
    -------
    Transition

    Raises
    ------
    ConfigError
        Even ``t_on`` = 0 does not land at ``touch_mps`` (the supply is too low for the coil), or
        the end flux is beyond saturation (:func:`end_flux`).
    """
    lam_end = end_flux(md, side, margin_N, i_max)
    rows, landed = _simulate(md, side, 0.0, lam_end, i_max, i_hold, share)
    if not landed or rows[-1, 2] < touch_mps:
        raise ConfigError(
            f"valve trajectory: the full {md.V_supply:g} V from the release does not land the valve on "
            f"the {'opening magnet' if side > 0 else 'seat'} at {touch_mps:g} m/s (the supply is too low for the coil)"
        )
    lo, hi = 0.0, 4e-3  # landing speed falls as t_on grows
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        rows_mid, landed = _simulate(md, side, mid, lam_end, i_max, i_hold, share)
        if landed and rows_mid[-1, 2] >= touch_mps:
            lo, rows = mid, rows_mid
        else:
            hi = mid
    turn = int(np.argmax(rows[:, 2] > 0))  # from when it moves towards the stop
    rows = rows[turn:]
    return Transition(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], lo)
