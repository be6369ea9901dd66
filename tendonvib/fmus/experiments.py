"""The experiments of the reference results (a step and a 1 -> 100 Hz chirp), and their exact
simulation on a linear model.

A :class:`Experiment` gives the input signals from t = 0 with the model at rest; :func:`simulate`
computes a state space's response to them: the inputs are interpolated by cubic Hermite
polynomials (values and derivatives at both ends of each step of :data:`SIM_DT_S`), whose
error is below (w dt)^4 / 384 = 4e-12 of the amplitude at 100 Hz, and the response to those
polynomials is exact (Van Loan's matrix exponential).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

__all__ = ["SIM_DT_S", "Chirp", "Experiment", "hermite_discretisation", "simulate"]

#: Step of the simulation of the experiments, s.
SIM_DT_S = 1e-5


@dataclass(frozen=True)
class Chirp:
    """Linear chirp ``sin(phi(t))``, ``phi = 2 pi (f0 t + (f1 - f0) t^2 / (2 T))``.

    Parameters
    ----------
    f0_hz : float, optional
        Start frequency f0, Hz.
    f1_hz : float, optional
        End frequency f1, Hz.
    duration_s : float, optional
        Sweep time T, s.
    """

    f0_hz: float = 1.0
    f1_hz: float = 100.0
    duration_s: float = 1.0

    def phase(self, t):
        """The phase ``phi(t)``, rad.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time, s.

        Returns
        -------
        float or numpy.ndarray
            ``phi(t)``, rad.

        Examples
        --------
        >>> float(Chirp(1.0, 100.0, 1.0).phase(1.0) / (2 * np.pi))
        50.5
        """
        return 2 * np.pi * (self.f0_hz * t + (self.f1_hz - self.f0_hz) * t**2 / (2 * self.duration_s))

    def rate(self, t):
        """The instantaneous angular frequency ``phi'(t)``, rad/s.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time, s.

        Returns
        -------
        float or numpy.ndarray
            ``phi'(t) = 2 pi (f0 + (f1 - f0) t / T)``, rad/s.
        """
        return 2 * np.pi * (self.f0_hz + (self.f1_hz - self.f0_hz) * t / self.duration_s)

    @property
    def acceleration(self) -> float:
        return 2 * np.pi * (self.f1_hz - self.f0_hz) / self.duration_s


@dataclass(frozen=True)
class Experiment:
    """Input signals of one reference run, from t = 0 with the model at rest.

    ``amplitudes`` maps each input to its amplitude (the others are 0). A step holds the
    amplitude for t >= 0; a chirp is ``A sin(phi(t))``, or ``A phi'(t) cos(phi(t))`` for the
    inputs in ``derivative_of`` (an input that must be the derivative of another, such as
    the slide's ``v_cone``).

    Parameters
    ----------
    name : str
        The experiment's name (``"step"``, ``"chirp"``).
    duration_s : float
        Length of the run, s.
    amplitudes : dict
        Input name -> amplitude A, in the input's unit.
    chirp : Chirp or None, optional
        The chirp; None: a step.
    derivative_of : dict, optional
        Input name -> the input it is the time derivative of.
    interval_s : float, optional
        Interval of the CSV rows, s.
    """

    name: str
    duration_s: float
    amplitudes: dict[str, float]
    chirp: Chirp | None = None
    derivative_of: dict[str, str] = field(default_factory=dict)
    interval_s: float = 1e-3  # of the CSV rows

    def times(self) -> np.ndarray:
        """The row times from 0 to ``duration_s``, every ``interval_s``, s."""
        n = int(round(self.duration_s / self.interval_s))
        return np.arange(n + 1) * self.interval_s

    def inputs(self, t, names: list[str]) -> dict[str, np.ndarray]:
        """Value of every input at the times ``t``.

        Parameters
        ----------
        t : array_like
            Times, s.
        names : list of str
            The model's inputs (those without an amplitude are 0).

        Returns
        -------
        dict
            Input name -> values at ``t``, in the input's unit.
        """
        t = np.asarray(t, dtype=float)
        values = {}
        for name in names:
            amplitude = self.amplitudes.get(name, 0.0)
            if self.chirp is None:
                values[name] = np.full(t.shape, amplitude)
            elif name in self.derivative_of:
                base = self.amplitudes.get(self.derivative_of[name], 0.0)
                values[name] = base * self.chirp.rate(t) * np.cos(self.chirp.phase(t))
            else:
                values[name] = amplitude * np.sin(self.chirp.phase(t))
        return values

    def rates(self, t, names: list[str]) -> dict[str, np.ndarray]:
        """Time derivative of every input at the times ``t`` (0 for a step after t = 0).

        Parameters
        ----------
        t : array_like
            Times, s.
        names : list of str
            The model's inputs.

        Returns
        -------
        dict
            Input name -> derivative at ``t``, in the input's unit per second.
        """
        t = np.asarray(t, dtype=float)
        values = {}
        for name in names:
            c = self.chirp
            if c is None:
                values[name] = np.zeros(t.shape)
            elif name in self.derivative_of:
                base = self.amplitudes.get(self.derivative_of[name], 0.0)
                phase, rate = c.phase(t), c.rate(t)
                values[name] = base * (c.acceleration * np.cos(phase) - rate**2 * np.sin(phase))
            else:
                values[name] = self.amplitudes.get(name, 0.0) * c.rate(t) * np.cos(c.phase(t))
        return values

    def describe(self, names: list[str], units: dict[str, str]) -> str:
        """One Markdown sentence saying what the experiment applies to each input.

        Parameters
        ----------
        names : list of str
            The model's inputs.
        units : dict
            Input name -> unit, shown after each amplitude.

        Returns
        -------
        str
            The sentence (for the reference results' readme).
        """
        parts = []
        for name in names:
            unit = f" {units.get(name, '')}".rstrip()
            if self.chirp is None:
                parts.append(f"`{name}` = {self.amplitudes.get(name, 0.0):g}{unit}")
            elif name in self.derivative_of:
                src = self.derivative_of[name]
                parts.append(f"`{name}` = d/dt of `{src}` = {self.amplitudes.get(src, 0.0):g} φ'(t) cos φ(t)")
            else:
                parts.append(f"`{name}` = {self.amplitudes.get(name, 0.0):g} sin φ(t){unit}")
        if self.chirp is None:
            what = f"Step at t = 0 (inputs held from t = 0 on), {self.duration_s:g} s"
        else:
            c = self.chirp
            what = (
                f"Linear chirp from {c.f0_hz:g} Hz to {c.f1_hz:g} Hz over {c.duration_s:g} s, "
                f"φ(t) = 2π ({c.f0_hz:g} t + {c.f1_hz - c.f0_hz:g} t² / {2 * c.duration_s:g})"
            )
        return f"{what}: " + ", ".join(parts) + f"; rows every {self.interval_s * 1e3:g} ms."


def hermite_discretisation(A, B, dt):
    """``(Ad, G)`` with ``x(t + dt) = Ad x(t) + G [u(t); u'(t); u(t + dt); u'(t + dt)]``, exact when
    ``u`` is the cubic Hermite interpolant of those values (Van Loan's matrix exponential of the
    state with the input's scaled Taylor coefficients ``v_p = u^(p) dt^p``, p = 0..3).

    Parameters
    ----------
    A : numpy.ndarray
        State matrix, n x n, 1/s.
    B : numpy.ndarray
        Input matrix, n x nu.
    dt : float
        Step, s.

    Returns
    -------
    Ad : numpy.ndarray
        ``exp(A dt)``, n x n.
    G : numpy.ndarray
        n x 4 nu, acting on ``[u(t); u'(t); u(t + dt); u'(t + dt)]``.

    Examples
    --------
    >>> Ad, G = hermite_discretisation(np.array([[0.0]]), np.array([[1.0]]), 0.5)
    >>> Ad, G @ [2.0, 0.0, 2.0, 0.0]  # an integrator of a constant 2 over 0.5 s
    (array([[1.]]), array([1.]))
    """
    n, nu = B.shape
    M = np.zeros((n + 4 * nu, n + 4 * nu))
    M[:n, :n], M[:n, n : n + nu] = A * dt, B * dt
    for p in range(3):
        M[n + p * nu : n + (p + 1) * nu, n + (p + 1) * nu : n + (p + 2) * nu] = np.eye(nu)
    phi = scipy.linalg.expm(M)
    W = [phi[:n, n + p * nu : n + (p + 1) * nu] for p in range(4)]
    # v0 = u0, v1 = dt d0, v2 = 6 (u1 - u0) - dt (4 d0 + 2 d1), v3 = 12 (u0 - u1) + 6 dt (d0 + d1)
    G = np.hstack(
        [
            W[0] - 6 * W[2] + 12 * W[3],
            dt * (W[1] - 4 * W[2] + 6 * W[3]),
            6 * W[2] - 12 * W[3],
            dt * (-2 * W[2] + 6 * W[3]),
        ]
    )
    return phi[:n, :n], G


def simulate(system, experiment: Experiment, inputs: list[str]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The response of a state space (``A, B, C, D`` attributes) to an experiment, from rest.

    Parameters
    ----------
    system : object
        A state space with attributes ``A``, ``B``, ``C``, ``D`` (such as
        :class:`~tendonvib.fmus.analytic.StateSpace`), time in s.
    experiment : Experiment
        The input signals.
    inputs : list of str
        The system's inputs, in the order of the columns of ``B`` and ``D``.

    Returns
    -------
    inputs : dict
        The inputs at the experiment's row times (name -> array).
    outputs : numpy.ndarray
        The outputs there (outputs x rows), in the system's units.
    """
    t_out = experiment.times()
    stride = int(round(experiment.interval_s / SIM_DT_S))
    t = np.arange((len(t_out) - 1) * stride + 1) * SIM_DT_S
    u = experiment.inputs(t, inputs)
    U, dU = np.vstack([u[n] for n in inputs]), np.vstack([experiment.rates(t, inputs)[n] for n in inputs])
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (system.A, system.B, system.C, system.D))
    x = np.zeros((A.shape[0], len(t_out)))
    if A.shape[0]:
        Ad, G = hermite_discretisation(A, B, SIM_DT_S)
        forcing = G @ np.vstack([U[:, :-1], dU[:, :-1], U[:, 1:], dU[:, 1:]])
        state = np.zeros(A.shape[0])
        for k in range(len(t) - 1):
            state = Ad @ state + forcing[:, k]
            if (k + 1) % stride == 0:
                x[:, (k + 1) // stride] = state
    return {name: u[name][::stride] for name in inputs}, C @ x + D @ U[:, ::stride]
