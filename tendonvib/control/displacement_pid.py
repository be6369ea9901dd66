"""Displacement feedback for comparison: the section III-B-3 feedforward plus a PID on the error of
the digitally integrated displacement, computed in the DAQ loop with its delay.

The command is

    u_k = u_ff(t_k) + v_k,   u_ff = Im(X / G0(j w) exp(j phi))   (the model's inverse, phase included),

and the feedback ``v`` is a discrete PID (backward-Euler integral and filtered derivative, with
conditional integration at the limit: K. J. Astrom and T. Hagglund, "Advanced PID control",
ISA, 2006) on the error

    e_k = r_k - y_k,   r_k = Im(S(f_k) X exp(j phi_k)),

where ``y`` is the sensed displacement (the section II-D cascade on the ADC's acceleration,
:class:`~tendonvib.control.sensing.DigitalSensing`) and ``r`` the reference as that sensing would
report it (S its known response), so that a right displacement leaves no error:

    P_n = Kp e_n,
    D_n = (Tf D_{n-1} + Kp Td (e_n - e_{n-1})) / (Tf + h),   Tf = Td / N_d,
    I_n = I_{n-1} + Kp h / Ti e_n                 (held while the command is at its limit and e
                                                   would push it further: no windup),
    v = P_n + D_n + I_n,

updated at every ``update_periods``-th DAQ sample (``h`` = that many periods; the block's
latency) from the error of that sample, and applied from the next period on, held until the next
update: one period of computation delay plus the hold. The total command is limited to
``u_max_V``.

What it can do is set by the loop: above the resonance the plant falls as 1/w^2 with -180 degrees,
the sensing adds up to 20 degrees of lag at 100 Hz and the delay (h/2 + one period) more, so the
loop gain in 20-100 Hz stays of order 1 and the feedback removes only part of the feedforward's
error (and amplifies it where |1 + L| < 1). The default gains (Kp = -1000 V/m, Td = 2 ms,
N_d = 10, at 2 kHz) keep the Nyquist plot of the linearised plants (unloaded and the three
tissue loads, sensing and delay included) at least 0.35 from -1. The default has no integral
(``ti_s = 0``): the sensed displacement is high-passed (no static part: four high-passes, +540
degrees of lead below 1 Hz), so an integral of its error closes a loop there that is unstable
(measured: the command runs into the limit within 2 s unloaded at Ti = 5 ms).
"""

from __future__ import annotations

import numpy as np

from tendonvib.checks import integer, real
from tendonvib.control.sensing import SensingController

__all__ = ["DisplacementPIDBlock"]


class DisplacementPIDBlock(SensingController):
    """The ``displacement_pid`` controller block.

    Ports: input ``accel`` (V, the ADC's acceleration channel); outputs ``out`` (V, to the
    DAC), ``acc`` (m/s^2, the measured acceleration), ``displacement`` (m, the sensed
    displacement) and ``error`` (m, ``r - y``).

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz.
    kp_V_per_m : float
        Proportional gain, V/m (negative: the plant's static gain is).
    td_s, ti_s : float
        Derivative and integral times, s (``ti_s = 0``: no integral).
    derivative_filter : float
        N_d: the derivative's filter time is ``td_s / N_d``.
    update_periods : int
        DAQ periods between updates (the block's latency).
    **shared
        ``model``, ``profile``, ``sensitivity_V_per_mps2``, ``sensing``, ``amplitude_m`` and
        ``u_max_V`` (the limit of the total command, V): see :class:`SensingController`.

    Raises
    ------
    ConfigError
        If an option is missing or out of range.
    """

    block_type = "displacement_pid"

    inputs = {"accel": "V"}
    outputs = {"out": "V", "acc": "m/s2", "displacement": "m", "error": "m"}

    def __init__(
        self,
        fs_hz: float,
        *,
        kp_V_per_m: float = -1000.0,
        td_s: float = 2e-3,
        ti_s: float = 0.0,
        derivative_filter: float = 10.0,
        update_periods: int = 10,
        **shared,
    ):
        super().__init__(fs_hz, **shared)
        self.kp = real("displacement_pid kp_V_per_m", kp_V_per_m, unit="V/m")
        self.td = real("displacement_pid td_s", td_s, nonnegative=True, unit="s")
        self.ti = real("displacement_pid ti_s", ti_s, nonnegative=True, unit="s")
        self.n_d = real("displacement_pid derivative_filter", derivative_filter, positive=True)
        self.latency = integer("displacement_pid update_periods", update_periods, minimum=1)
        self.h = self.latency / self.fs_hz
        # state: last error, derivative term, integral term, feedback v, saturation sign of the last command
        self.pid = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
        self.count = 0
        self.sent = np.zeros(0)
        self._ref: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (t, f, exp(j phi)) of the chunk being run

    def _reference(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f, exp(j phi)) at the DAQ instants ``t``, computed once per chunk for command and process."""
        if self._ref is None or len(self._ref[0]) != len(t) or not np.array_equal(self._ref[0], t):
            self._ref = (t, self.profile.frequency(t), np.exp(1j * self.profile.phase(t)))
        return self._ref[1], self._ref[2]

    def feedforward(self, t: np.ndarray) -> np.ndarray:
        """``u_ff(t) = Im(X / G0(j w) exp(j phi))``: the model's inverse with its phase.

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants, s.

        Returns
        -------
        numpy.ndarray
            The feedforward command, V.
        """
        f, rotation = self._reference(np.asarray(t, dtype=float))
        return np.imag(self.amplitude / self.model.response(f) * rotation)

    def command(self, t):
        """The feedforward plus the feedback of the last update, limited to ``u_max_V``.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``, ``n`` the latency.

        Returns
        -------
        dict of str to numpy.ndarray
            ``out``: the commands, V, shape ``(n,)``.
        """
        u = self.feedforward(t) + self.pid[3]
        self.sent = np.clip(u, -self.u_max, self.u_max)
        saturated = np.flatnonzero(self.sent != u)
        self.pid[4] = np.sign(u[saturated[-1]]) if saturated.size else 0.0
        return {"out": self.sent.copy()}

    def process(self, t, inputs):
        """Sense the displacement of the periods at ``t`` and update the PID every ``update_periods``.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            ``accel``: the ADC's acceleration channel, V, shape ``(n,)``.

        Returns
        -------
        dict of str to numpy.ndarray
            ``acc`` (m/s^2), ``displacement`` (the sensed ``y``, m) and ``error`` (``r - y``, m).
        """
        t = np.asarray(t, dtype=float)
        acc = inputs["accel"] / self.sensing.sensitivity
        y = self.sensing.displacement(inputs["accel"])
        f, rotation = self._reference(t)
        r = np.imag(self.sensing.response(f) * self.amplitude * rotation)
        e = r - y
        n = len(t)
        for i in np.flatnonzero((self.count + np.arange(1, n + 1)) % self.latency == 0):
            self._update(float(e[i]))
        self.count = (self.count + n) % self.latency
        return {"acc": acc, "displacement": y, "error": e}

    def _update(self, e: float) -> None:
        last, d, i_term, _, sat = self.pid
        p = self.kp * e
        tf = self.td / self.n_d
        d = (tf * d + self.kp * self.td * (e - last)) / (tf + self.h) if self.td > 0 else 0.0
        if self.ti > 0:
            step = self.kp * self.h / self.ti * e
            if sat == 0 or np.sign(step) != sat:  # conditional integration: no windup at the limit
                i_term += step
        self.pid[:4] = [e, d, i_term, p + d + i_term]

    def state(self):
        """The PID's and the sensing's state.

        Returns
        -------
        dict of str to numpy.ndarray
            ``pid`` (last error in m, derivative, integral and feedback terms in V, saturation
            sign), ``count`` (samples since the last update) and the integrator's ``zi``.
        """
        return {"pid": self.pid.copy(), "count": np.array(self.count, dtype=float), **self.sensing.state()}

    def set_state(self, state):
        """Continue from :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        self.pid = np.array(state["pid"], dtype=float)
        self.count = int(state["count"])
        self.sensing.set_state(state)
