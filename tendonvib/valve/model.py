"""The valve actuator's equations as the controllers use them: the nominal parameters of
``Valve.Actuator`` (``tendonvib/models/Valve.mo``; sources and ranges in
``tendonvib/models/valve/README.md``), the spring and friction forces, and the magnets' static
force ``F(i, g)`` and its inverse.

Position ``x`` (m) is the valve lift: 0 on the seat, ``x_stroke`` on the opening magnet's pole
face. The closing magnet's gap is ``x + g_res``, the opening magnet's ``x_stroke - x + g_res``.
Flux linkage ``lambda(i, g) = lambda_s tanh(L(g) i / lambda_s) + L_s i`` with
``L(g) = K_L / (g + g_0)``; the force is the derivative of the co-energy with respect to the gap,

``F = (lambda_s i tanh(u) / L - (lambda_s / L)^2 log cosh u) K_L / (g + g_0)^2``, ``u = L i / lambda_s``,

which is ``i^2 K_L / (2 (g + g_0)^2)`` unsaturated and tends to ``lambda_s^2 log 2 / K_L`` in deep
saturation.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from tendonvib.checks import real
from tendonvib.errors import ConfigError

__all__ = ["ActuatorModel"]


@dataclass(frozen=True)
class ActuatorModel:
    """Nominal parameters of ``Valve.Actuator`` (SI units; the Modelica defaults).

    Parameters
    ----------
    m : float
        Moving mass (armature, valve and a third of the springs), kg.
    k : float
        Stiffness of the two springs together, N/m.
    x_stroke : float
        Stroke, valve seat (``x = 0``) to the opening magnet's pole face, m.
    c : float
        Viscous friction, N s/m.
    F_c : float
        Dry friction force, N.
    v_c : float
        Velocity scale of the smoothed dry friction ``F_c tanh(v / v_c)``, m/s.
    g_res : float
        Residual gap at either stop, m.
    K_L : float
        Gap coefficient of the unsaturated inductance ``L(g) = K_L / (g + g_0)``, m H.
    g_0 : float
        Equivalent iron path length of the unsaturated inductance, m.
    lambda_s : float
        Saturation flux linkage, Wb.
    L_s : float
        Leakage inductance (flux outside the gap, not saturating), H.
    G_i : float
        Transconductance of the current amplifiers, A/V.
    F_gas0 : float
        Gas force on the valve, closing direction, N.
    R_20 : float
        Coil resistance at 20 degC, Ohm.
    alpha_R : float
        Temperature coefficient of the copper resistance, 1/K.
    T_coil : float
        Coil temperature, K.
    K_p : float
        Proportional gain of the current loop, V/A.
    V_supply : float
        Supply voltage of the H-bridges, V.
    """

    m: float = 0.1  # kg
    k: float = 1.0e5  # N/m, the two springs together
    x_stroke: float = 8e-3  # m
    c: float = 5.0  # N s/m
    F_c: float = 2.0  # N
    v_c: float = 0.01  # m/s
    g_res: float = 5e-5  # m
    K_L: float = 1.56e-5  # m H
    g_0: float = 2.6e-4  # m
    lambda_s: float = 0.111  # Wb
    L_s: float = 5e-4  # H
    G_i: float = 2.0  # A/V
    F_gas0: float = 0.0  # N, closing direction
    R_20: float = 0.5  # Ohm
    alpha_R: float = 0.0039  # 1/K
    T_coil: float = 353.15  # K
    K_p: float = 100.0  # V/A, the current loop's gain
    V_supply: float = 42.0  # V

    @classmethod
    def from_options(cls, options: dict | None) -> ActuatorModel:
        """The nominal model with ``options`` applied.

        Parameters
        ----------
        options : dict or None
            Parameter name -> value, SI units (None: the nominal model).

        Returns
        -------
        ActuatorModel

        Raises
        ------
        ConfigError
            An unknown parameter name, or a value that is not a real number.
        """
        options = dict(options or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ConfigError(f"valve model: unknown parameter {unknown[0]!r} (known: {', '.join(sorted(names))})")
        return cls(**{k: real(f"valve model {k}", v) for k, v in options.items()})

    def gaps(self, x):
        """The closing and the opening magnet's gaps at lift ``x``.

        Parameters
        ----------
        x : float or array_like
            Valve lift, m (0 on the seat).

        Returns
        -------
        closing, opening : numpy.ndarray
            ``x + g_res`` and ``x_stroke - x + g_res``, m.

        Examples
        --------
        >>> closing, opening = ActuatorModel().gaps(0.0)
        >>> float(closing), float(opening)
        (5e-05, 0.00805)
        """
        x = np.asarray(x, dtype=float)
        return x + self.g_res, self.x_stroke - x + self.g_res

    def passive_force(self, x, v):
        """Springs, friction and gas force on the valve.

        Parameters
        ----------
        x : float or array_like
            Valve lift, m.
        v : float or array_like
            Valve velocity, m/s (opening positive).

        Returns
        -------
        float or numpy.ndarray
            ``k (x_stroke / 2 - x) - c v - F_c tanh(v / v_c) - F_gas0``, N (opening positive).

        Examples
        --------
        >>> float(ActuatorModel().passive_force(0.0, 0.0))  # the springs at the seat
        400.0
        """
        return self.k * (self.x_stroke / 2 - x) - self.c * v - self.F_c * np.tanh(v / self.v_c) - self.F_gas0

    def magnet_force(self, i, g):
        """Attractive force of one magnet, the derivative of the co-energy (see the module).

        Parameters
        ----------
        i : float or array_like
            Coil current, A.
        g : float or array_like
            Gap, m.

        Returns
        -------
        numpy.ndarray
            Force, N: ``i^2 K_L / (2 (g + g_0)^2)`` unsaturated, tending to :meth:`max_force`.
        """
        i, g = np.asarray(i, dtype=float), np.asarray(g, dtype=float)
        L = self.K_L / (g + self.g_0)
        u = L * i / self.lambda_s
        au = np.abs(u)
        lncosh = au + np.log1p(np.exp(-2 * au)) - np.log(2.0)
        return (self.lambda_s / L * i * np.tanh(u) - (self.lambda_s / L) ** 2 * lncosh) * self.K_L / (g + self.g_0) ** 2

    def flux_linkage(self, i, g):
        """Flux linkage of one coil, ``lambda_s tanh(L(g) i / lambda_s) + L_s i``.

        Parameters
        ----------
        i : float or array_like
            Coil current, A.
        g : float or array_like
            Gap, m.

        Returns
        -------
        numpy.ndarray
            Flux linkage, Wb.
        """
        L = self.K_L / (np.asarray(g, dtype=float) + self.g_0)
        return self.lambda_s * np.tanh(L * np.asarray(i, dtype=float) / self.lambda_s) + self.L_s * i

    def coenergy(self, i, g):
        """Magnetic co-energy of one coil, ``integral of lambda di`` at fixed gap: the work the
        magnet does on the armature between two gaps at a constant current is its change.

        Parameters
        ----------
        i : float or array_like
            Coil current, A.
        g : float or array_like
            Gap, m.

        Returns
        -------
        numpy.ndarray
            Co-energy, J.
        """
        i = np.asarray(i, dtype=float)
        L = self.K_L / (np.asarray(g, dtype=float) + self.g_0)
        au = np.abs(L * i / self.lambda_s)
        lncosh = au + np.log1p(np.exp(-2 * au)) - np.log(2.0)
        return self.lambda_s**2 / L * lncosh + 0.5 * self.L_s * i**2

    def loop_command(self, i, g, dg):
        """The current command under which the proportional current loop holds a current.

        The loop gives ``V tanh(K_p e / V)`` for an error ``e``, and holding ``i`` takes ``R i``
        plus the motional EMF ``-i sech^2(u) K_L / (g + g_0)^2 dg`` (the electromechanical
        coupling it decouples); the voltage asked is clipped to 0.95 of the supply.

        Parameters
        ----------
        i : float or array_like
            Current to hold, A.
        g : float or array_like
            Gap, m.
        dg : float or array_like
            Rate of the gap, m/s (negative while it closes).

        Returns
        -------
        numpy.ndarray
            Current command, A.
        """
        L = self.K_L / (np.asarray(g, dtype=float) + self.g_0)
        u = L * i / self.lambda_s
        need = self.resistance() * i - i * (1 - np.tanh(u) ** 2) * self.K_L / (g + self.g_0) ** 2 * dg
        ratio = np.clip(need / self.V_supply, -0.95, 0.95)
        return i + self.V_supply * np.arctanh(ratio) / self.K_p

    def resistance(self) -> float:
        """Coil resistance at the nominal coil temperature, Ohm."""
        return self.R_20 * (1.0 + self.alpha_R * (self.T_coil - 293.15))

    def max_force(self) -> float:
        """The force a magnet reaches in deep saturation, N (``lambda_s^2 log 2 / K_L``)."""
        return self.lambda_s**2 * np.log(2.0) / self.K_L

    def current_for(self, force, g, i_max: float):
        """The smallest current ``i >= 0`` giving an attractive force at a gap: the inverse of
        :meth:`magnet_force`, by bisection on the monotone ``F(i, g)`` (40 halvings: i_max / 2^40).

        Parameters
        ----------
        force : float or array_like
            Attractive force, N (0 or less: no current).
        g : float or array_like
            Gap, m (broadcast with ``force``).
        i_max : float
            Largest current, A: a force beyond ``F(i_max, g)`` gets ``i_max``.

        Returns
        -------
        numpy.ndarray
            Current, A (upper end of the last bisection interval).

        Examples
        --------
        >>> md = ActuatorModel()
        >>> i = md.current_for(400.0, md.g_res, 20.0)
        >>> round(float(md.magnet_force(i, md.g_res)), 6)
        400.0
        """
        force, g = np.broadcast_arrays(np.asarray(force, dtype=float), np.asarray(g, dtype=float))
        lo, hi = np.zeros(force.shape), np.full(force.shape, float(i_max))
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            low = self.magnet_force(mid, g) < force
            lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
        return np.where(force > 0, hi, 0.0)
