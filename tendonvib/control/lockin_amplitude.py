"""Closed-loop amplitude control by lock-in demodulation: an adaptive inverse of the plant.

The section III-B-3 feedforward inverts a model ``G0`` of the plant (Eq. 3, identified
unloaded): ``u = Im(X / G0(j w) exp(j phi))`` for the displacement ``x = X sin(phi)``,
``phi = 2 pi int f dt`` along the reference profile. On a tissue load the plant is ``G``, not
``G0``, and the amplitude is off by ``|G / G0|`` (tens of percent, models/README.md). This
controller starts from that feedforward and adapts its complex gain ``P`` (V per m: gain and
phase of the plant's inverse at the reference frequency) from the accelerometers alone
(encoder detached), by adding an adapted correction ``D`` to the model's inverse:

    u(t) = Im(X P(t) exp(j phi(t))),   P(t) = 1 / G0(j w(t)) + D(t),   D = 0 at the start.

1. **Sensing.** The ADC's acceleration channel is integrated by the section II-D cascade
   (:class:`~tendonvib.control.sensing.DigitalSensing`); each sample of the sensed
   displacement ``y_k`` is divided by the chain's known response ``S(f_k)`` at the reference
   frequency of that sample (the cascade at the DAQ rate, and the conditioning board with its
   anti-alias low-pass), so that it estimates the true displacement.
2. **Demodulation.** A lock-in (:class:`~tendonvib.signals.demodulation.LockIn`, two stages
   of one reference cycle) gives, through one and the same window, the complex amplitudes
   ``Y`` of ``y / S``, ``U`` of the command as sent and ``W`` of ``u G0(j w)`` (the displacement
   the model predicts). The inverse plant's error at the window's centroid ``t_m`` (one
   reference cycle back) is then measured as

       D_m = U / Y - U / W,

   the inverse of the plant minus the inverse of the model, over the same samples: the
   window's delay cancels, and with a right model ``D_m`` is 0 even while the frequency sweeps.
3. **Adaptive law.** ``D`` is tracked by a critically damped alpha-beta filter (a type-2
   tracker: level ``a`` and rate ``b``, fading memory ``theta = exp(-N T / tau)``,
   ``alpha = 1 - theta^2``, ``beta = (1 - theta)^2``: the critically damped g-h filter of
   E. Brookner, "Tracking and Kalman filtering made easy", Wiley, 1998, ch. 1), updated every N
   DAQ periods:

       a_pred = a + b dt,  r = D_m - a_pred,  a = a_pred + alpha r,  b = b + beta r / dt,

   with ``dt`` the time between successive centroids, starting at the first measurement
   (``a = D_m``, ``b = 0``; before it ``D = 0``). The command uses the
   prediction at the time it is applied, ``D(t) = a + b (t - t_m)``: the rate carries the
   estimate across the window's delay while the profile sweeps. The law corrects the inverse
   additively because that error is smooth in frequency (for second-order plant and model it
   is a polynomial in j w: its imaginary part follows a linear sweep exactly), whereas the
   ratio ``G0 / G`` inherits the sharp resonance of ``G0``; and the model's own variation along
   the profile, ``1 / G0(j w(t))``, is applied at once, not tracked.
4. **Memory.** A change of the command's envelope reaches the output after the plant's group
   delay ``tau_g`` (up to ``1 / (zeta wn)``, 24 ms at the unloaded resonance), and the measured
   ``U / Y`` then contains ``tau_g`` times the command's own rate of change: a loop, which the
   first-order analysis of this tracker keeps stable for ``tau > 2 tau_g``. The default
   ``tau = 0.06 s`` is 2.5 times the unloaded resonance's group delay (the tissue loads damp
   the plant and lower it to 9-13 ms).
5. **Saturation.** The command's amplitude ``|X P|`` is limited to ``u_max_V`` (below the
   +-10 V DAC), sample by sample. The law estimates the plant from the command actually sent
   (``U`` is demodulated from the limited ``u``), so nothing integrates the unreachable part of
   the error: there is no windup, and the amplitude returns as soon as the demand fits again.

Fixed point: at a constant frequency the law settles where ``D_m = D``, i.e. ``P = U / Y``
with ``U = X P``, so ``Y = X``: the sensed displacement corrected by ``S`` has the amplitude X
and the reference's phase, whatever ``G0`` (a model error changes the path, not the end point). The true amplitude
is then ``X S_model / S`` with ``S`` the chain's actual response (1 when the sensing model is
right, up to the base's motion, which the differential accelerometers do not see).

Limits: the rate keeps extrapolating across a corner of the profile (a ramp that stops) until
the window sees it, so a type-2 overshoot follows that corner, in proportion to the correction's
rate: below 0.6 % on the tissue loads along Fig. 5's profile at 10-20 Hz/s; 4 % on the unloaded
vibrator with a model 30 % off in gain at the end of a 100 -> 50 Hz ramp of 25 Hz/s. At the start the first measurement
is taken whole, and the plant's response to that jump overshoots by about 10 % on the stiff load
for 0.1 s.

Latency: the block updates its law every ``update_periods`` DAQ periods (default 100, 5 ms at
20 kHz) and gives the commands of the next ``update_periods`` periods at once, so the master
advances the loop that many periods per call.
"""

from __future__ import annotations

import numpy as np

from tendonvib.checks import integer, real
from tendonvib.control.sensing import SensingController
from tendonvib.signals.demodulation import LockIn

__all__ = ["LockInAmplitudeBlock"]


def alpha_beta_gains(update_s: float, time_constant_s: float) -> tuple[float, float]:
    """Critically damped (fading-memory) alpha-beta gains for an update period and a memory time constant.

    Parameters
    ----------
    update_s : float
        Update period ``N T``, s.
    time_constant_s : float
        Memory time constant ``tau``, s.

    Returns
    -------
    alpha, beta : float
        ``1 - theta^2`` and ``(1 - theta)^2``, ``theta = exp(-N T / tau)``.
    """
    theta = float(np.exp(-update_s / time_constant_s))
    return 1.0 - theta**2, (1.0 - theta) ** 2


class LockInAmplitudeBlock(SensingController):
    """The ``lockin_amplitude`` controller block.

    Ports: input ``accel`` (V, the ADC's acceleration channel); outputs ``out`` (V, to the
    DAC), ``acc`` (m/s^2, the measured acceleration), ``displacement`` (m, the sensed
    displacement), ``amplitude`` (m, the sensed amplitude ``|Y|`` at the last update; 0 before
    the first full window), ``gain`` (-) and ``phase`` (rad): the correction ``P G0`` of the
    feedforward at the last update (1 and 0 before it).

    The law updates at every ``update_periods``-th DAQ sample of the run, so the master may
    also run it in chunks that divide ``update_periods`` (another controller's smaller latency)
    with the same numbers.

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz.
    update_periods : int
        DAQ periods between updates of the law (the block's latency).
    time_constant_s : float
        Memory tau of the adaptive law, s.
    lockin_periods, lockin_stages : int
        The demodulator's window: stages of this many reference cycles.
    **shared
        ``model``, ``profile``, ``sensitivity_V_per_mps2``, ``sensing``, ``amplitude_m`` and
        ``u_max_V`` (the largest command amplitude, V): see :class:`SensingController`.

    Raises
    ------
    ConfigError
        If an option is missing or out of range.
    """

    block_type = "lockin_amplitude"

    inputs = {"accel": "V"}
    outputs = {"out": "V", "acc": "m/s2", "displacement": "m", "amplitude": "m", "gain": "1", "phase": "rad"}

    def __init__(
        self,
        fs_hz: float,
        *,
        update_periods: int = 100,
        time_constant_s: float = 0.06,
        lockin_periods: int = 1,
        lockin_stages: int = 2,
        **shared,
    ):
        super().__init__(fs_hz, **shared)
        self.latency = integer("lockin_amplitude update_periods", update_periods, minimum=1)
        self.time_constant_s = real("lockin_amplitude time_constant_s", time_constant_s, positive=True, unit="s")
        self.lockin = LockIn(lockin_periods, lockin_stages)
        self.alpha, self.beta = alpha_beta_gains(self.latency / self.fs_hz, self.time_constant_s)
        # law: level a and rate b of P at the centroid t_m (NaN before the first), |Y|, the correction P G0
        self.law = np.array([0.0, 0.0, 0.0, 0.0, np.nan, 0.0, 1.0, 0.0])
        self.sent = np.zeros(0)  # the commands of the periods being run, V
        self.count = 0  # samples since the last update of the law

    def inverse(self, t: np.ndarray) -> np.ndarray:
        """``P(t) = 1 / G0 + D(t)``: the command's complex gain the law gives at times ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            Times, s.

        Returns
        -------
        numpy.ndarray
            ``P``, V/m, complex (the model's inverse alone before the first update).
        """
        t = np.asarray(t, dtype=float)
        model = 1.0 / self.model.response(self.profile.frequency(t))
        if np.isnan(self.law[4]):
            return model
        a, b = complex(self.law[0], self.law[1]), complex(self.law[2], self.law[3])
        return model + a + b * (t - self.law[4])

    def command(self, t):
        """The commands ``Im(X P(t) exp(j phi(t)))``, amplitude limited to ``u_max_V`` (step 5).

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``, ``n`` the latency.

        Returns
        -------
        dict of str to numpy.ndarray
            ``out``: the commands, V, shape ``(n,)``.
        """
        t = np.asarray(t, dtype=float)
        demand = self.amplitude * self.inverse(t)
        size = np.abs(demand)
        demand = np.where(size > self.u_max, demand * (self.u_max / np.maximum(size, 1e-300)), demand)
        self.sent = np.imag(demand * np.exp(1j * self.profile.phase(t)))
        return {"out": self.sent.copy()}

    def process(self, t, inputs):
        """Sense and demodulate the periods at ``t``; update the law at every ``update_periods``-th sample.

        Parameters
        ----------
        t : numpy.ndarray
            The periods' DAQ instants, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            ``accel``: the ADC's acceleration channel, V, shape ``(n,)``.

        Returns
        -------
        dict of str to numpy.ndarray
            ``acc`` (m/s^2), ``displacement`` (m), ``amplitude`` (m), ``gain`` (-) and ``phase``
            (rad), as the class describes.
        """
        t = np.asarray(t, dtype=float)
        f = self.profile.frequency(t)
        G0 = self.model.response(f)
        acc = inputs["accel"] / self.sensing.sensitivity
        y = self.sensing.displacement(inputs["accel"])
        signals = np.column_stack([y / self.sensing.response(f), self.sent, self.sent * G0])
        amp, mean = self.lockin.process(self.profile.phase(t), signals, np.column_stack([t, f]))
        n = len(t)
        # the law updates at every N-th sample of the run, whatever the chunks it is given
        ends = np.flatnonzero((self.count + np.arange(1, n + 1)) % self.latency == 0)
        gain, phase, sensed = np.empty(n), np.empty(n), np.empty(n)
        start = 0
        for i in [*ends, n - 1]:
            gain[start : i + 1], phase[start : i + 1], sensed[start : i + 1] = self.law[6], self.law[7], self.law[5]
            start = i + 1
            if i not in ends:
                break
            Y, U, W = amp[i]
            if np.all(np.isfinite(amp[i])) and abs(Y) > 0 and abs(W) > 0:
                self._update(U / Y - U / W, float(mean[i, 0]), float(mean[i, 1]))
                self.law[5] = abs(Y)
        self.count = (self.count + n) % self.latency
        return {"acc": acc, "displacement": y, "amplitude": sensed, "gain": gain, "phase": phase}

    def _update(self, measured: complex, t_m: float, f_m: float) -> None:
        if np.isnan(self.law[4]):  # the first estimate: taken as it is, at rest
            a, b, dt = complex(measured), 0j, 0.0
        else:
            a, b = complex(self.law[0], self.law[1]), complex(self.law[2], self.law[3])
            dt = t_m - self.law[4]
            if dt <= 0:
                return
        a_pred = a + b * dt
        r = measured - a_pred
        a = a_pred + self.alpha * r
        if dt > 0:
            b = b + self.beta * r / dt
        c = 1.0 + a * self.model.response(f_m)[0]  # P G0: the correction of the feedforward
        self.law[:] = [a.real, a.imag, b.real, b.imag, t_m, self.law[5], abs(c), np.angle(c)]

    # -- checkpoints --

    def state(self):
        """The law's, the sensing's and the lock-in's state.

        Returns
        -------
        dict of str to numpy.ndarray
            ``law``, ``sent`` (the commands being run, V), ``count``, the integrator's ``zi`` and
            the lock-in's history under ``lockin.``.
        """
        lockin = {f"lockin.{k}": v for k, v in self.lockin.state().items()}
        count = np.array(self.count, dtype=float)
        return {"law": self.law.copy(), "sent": self.sent.copy(), "count": count, **self.sensing.state(), **lockin}

    def set_state(self, state):
        """Continue from :meth:`state`.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            What :meth:`state` returned.
        """
        self.law = np.array(state["law"], dtype=float)
        self.sent = np.array(state["sent"], dtype=float)
        self.count = int(state["count"])
        self.sensing.set_state(state)
        self.lockin.set_state({k[len("lockin.") :]: v for k, v in state.items() if k.startswith("lockin.")})
