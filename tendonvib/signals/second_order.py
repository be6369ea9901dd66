"""The second-order model of Eq. (3): ``G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2)``.

One definition serves the feedforward controller, the fits and the figures.
:func:`response_parts` is written with arithmetic only, so that the same expression
evaluates numpy arrays and CasADi symbols (the fit's residual).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonvib.checks import real

__all__ = ["SecondOrder", "response_parts"]


def response_parts(K, zeta, wn, omega):
    """Real and imaginary parts of Eq. (3) at angular frequencies ``omega``.

    Works on floats, numpy arrays and CasADi expressions alike.

    Parameters
    ----------
    K : float, numpy.ndarray or casadi expression
        Static gain, output unit per input unit (e.g. m/V).
    zeta : float, numpy.ndarray or casadi expression
        Damping ratio, -.
    wn : float, numpy.ndarray or casadi expression
        Natural frequency, rad/s.
    omega : float, numpy.ndarray or casadi expression
        Angular frequencies, rad/s.

    Returns
    -------
    re, im : like the arguments
        Real and imaginary parts of ``G(j omega)``, in the unit of ``K``.

    Examples
    --------
    >>> response_parts(1.0, 0.5, 10.0, 10.0)  # at resonance: -j / (2 zeta)
    (0.0, -1.0)
    """
    den_re = wn**2 - omega**2
    den_im = 2 * zeta * wn * omega
    d = den_re**2 + den_im**2
    return K * wn**2 * den_re / d, -K * wn**2 * den_im / d


@dataclass(frozen=True)
class SecondOrder:
    """Eq. (3), ``G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2)``.

    Parameters
    ----------
    K : float
        Static gain, output unit per input unit (e.g. m/V).
    zeta : float
        Damping ratio, - (positive).
    wn_rad_s : float
        Natural frequency, rad/s (positive).

    Raises
    ------
    ConfigError
        If a value is not a finite real number, or ``zeta`` or ``wn_rad_s`` is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> g = SecondOrder(K=2e-3, zeta=0.1, wn_rad_s=2 * np.pi * 30)
    >>> round(g.fn_hz, 9), np.round(g.response([0.0, 30.0]), 9)
    (30.0, array([0.002+0.j  , 0.   -0.01j]))
    """

    K: float
    zeta: float
    wn_rad_s: float

    def __post_init__(self):
        real("K", self.K)
        real("zeta", self.zeta, positive=True)
        real("wn_rad_s", self.wn_rad_s, positive=True, unit="rad/s")

    @classmethod
    def from_polynomial(cls, num: float, a1: float, a0: float) -> SecondOrder:
        """From ``num / (s^2 + a1 s + a0)``, the form of Eq. (4).

        Parameters
        ----------
        num : float
            Numerator, output unit per input unit times (rad/s)^2.
        a1 : float
            Coefficient of ``s``, rad/s.
        a0 : float
            Constant coefficient, (rad/s)^2 (positive).

        Returns
        -------
        SecondOrder
            ``K = num / a0``, ``wn = sqrt(a0)``, ``zeta = a1 / (2 wn)``.
        """
        wn = float(np.sqrt(a0))
        return cls(num / a0, a1 / (2 * wn), wn)

    @property
    def fn_hz(self) -> float:
        """Undamped natural frequency, Hz."""
        return self.wn_rad_s / (2 * np.pi)

    @property
    def polynomial(self) -> tuple[float, float, float]:
        """``(num, a1, a0)`` of ``num / (s^2 + a1 s + a0)``."""
        return self.K * self.wn_rad_s**2, 2 * self.zeta * self.wn_rad_s, self.wn_rad_s**2

    def response(self, f_hz) -> np.ndarray:
        """``G(j 2 pi f)``, complex.

        Parameters
        ----------
        f_hz : float or array_like
            Frequencies, Hz.

        Returns
        -------
        numpy.ndarray
            The response, complex, in the unit of ``K``; at least 1-D.
        """
        re, im = response_parts(self.K, self.zeta, self.wn_rad_s, 2 * np.pi * np.asarray(f_hz, dtype=float))
        return np.atleast_1d(re + 1j * im)
