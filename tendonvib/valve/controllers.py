"""The valve actuator's controllers, as co-simulation blocks (:mod:`tendonvib.cosim.blocks`).

Both drive the two current amplifiers of ``Valve.Actuator`` through the DAC (``u_c``, ``u_o``:
command volts, ``G_i`` amperes per volt) on the same cycle schedule (:class:`Schedule`): held
closed, released at ``first_release_s + k period_s`` (the valve opens), released again
``open_s`` later (it closes).

- :class:`OpenLoopSequence` (block ``valve_open_loop``): the sequence of current levels a test
  bench uses (as the bench study of the EMVA that validates the 2008 model puts it, in its
  section VI: "a sequence of proper levels of currents designed via a trial and error
  approach"): on release the holding coil's current goes to zero; after a delay the catching
  coil gets a catch current for a while, then the holding current. The levels are tuned by
  :mod:`tendonvib.valve.tuning`.
- :class:`DecouplingController` (block ``valve_decoupling``): model-based feedback on the position
  measurement and the coil currents, after di Gaeta, Giglio and Police, "Model-based decoupling
  control of a magnet engine valve actuator" (SAE Int. J. Engines 2(2), 2010), whose exact law is
  not in the sources available here; this is the closest form its description gives (feedback
  linearisation of the magnetic force through the inverse of its static map, a reference of
  position and velocity over the last millimetre, an observer for the velocity), stated as ours.
  An observer of lift and velocity runs on the actuator's model, driven by the measured coil
  currents. The reference is a flux plan the 42-V supply can follow
  (:mod:`tendonvib.valve.trajectory`): beyond ``land_m`` from the stop the catching coil's flux
  follows the plan's at the present distance; within it, the law takes the acceleration that
  tracks the reference speed (the plan's, or the final approach ``touch_mps + s / approach_s``
  near the stop), the magnet force for it with the model's springs, friction and gas force
  removed (the mechanics decoupled from the magnet), and its flux through the inverse force map at
  the present gap. A flux loop then asks for the coil voltage ``R i + (lambda_des - lambda) /
  flux_time_s`` (the motional EMF is inside the flux linkage, so this decouples the electrical
  dynamics from the motion) through the command under which the proportional current loop gives
  it. Resting on its stop (:data:`REST_M`) the valve gets the holding current, after leaving it
  a re-catching current until it rests; a missed catch is swung back up by energy pumping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonvib.checks import real, reject_unknown
from tendonvib.cosim.blocks import Block, Controller
from tendonvib.errors import ConfigError
from tendonvib.valve.model import ActuatorModel
from tendonvib.valve.trajectory import Transition, nominal_transition

__all__ = ["REST_M", "Schedule", "Levels", "OpenLoopSequence", "DecouplingController"]

#: The estimate within this of the target stop, slower than 5 cm/s, rests on it (m): two steps of
#: the ADC's 1.22 um, so the holding current does not pull in the last micrometres of a landing.
REST_M = 2.5e-6


@dataclass(frozen=True)
class Schedule:
    """The cycle: held closed until ``first_release_s``; each ``period_s`` an opening release,
    and ``open_s`` after it a closing release.

    Parameters
    ----------
    period_s : float
        Length of a cycle, s.
    first_release_s : float
        Time of the first opening release, s.
    open_s : float
        Time from an opening release to the closing release, s (shorter than ``period_s``).

    Raises
    ------
    ConfigError
        A value that is not a positive time (``first_release_s``: not negative), or ``open_s`` not
        shorter than ``period_s``.
    """

    period_s: float = 0.02
    first_release_s: float = 0.005
    open_s: float = 0.009

    def __post_init__(self):
        real("valve schedule period_s", self.period_s, positive=True, unit="s")
        real("valve schedule first_release_s", self.first_release_s, minimum=0.0, unit="s")
        real("valve schedule open_s", self.open_s, positive=True, unit="s")
        if not self.open_s < self.period_s:
            raise ConfigError(f"valve schedule: open_s = {self.open_s:g} s must be shorter than period_s")

    @classmethod
    def from_options(cls, options: dict | None) -> Schedule:
        """The schedule of a block's ``schedule`` option.

        Parameters
        ----------
        options : dict or None
            ``period_s``, ``first_release_s``, ``open_s`` (s); None or missing: the defaults.

        Returns
        -------
        Schedule

        Raises
        ------
        ConfigError
            An unknown option, or a value the class refuses.
        """
        options = dict(options or {})
        reject_unknown("valve schedule", options, ("period_s", "first_release_s", "open_s"))
        return cls(**options)

    def phase(self, t):
        """Where times fall in the cycle.

        Parameters
        ----------
        t : float or array_like
            Time, s.

        Returns
        -------
        k : numpy.ndarray
            Cycle index (negative before the first release).
        tau : numpy.ndarray
            Time since the cycle's opening release, s; before the first, the (negative) time to it.

        Examples
        --------
        >>> k, tau = Schedule().phase([0.0, 0.026])
        >>> k.tolist(), [round(x, 9) for x in tau.tolist()]
        ([-1.0, 1.0], [-0.005, 0.001])
        """
        t = np.asarray(t, dtype=float) - self.first_release_s
        k = np.floor(t / self.period_s)
        return k, np.where(t < 0, t, t - k * self.period_s)


@dataclass(frozen=True)
class Levels:
    """One transition of the open-loop sequence: the catching coil's ``catch_A`` from ``delay_s``
    after the release for ``catch_s``, then its ``hold_A`` until the next release.

    Parameters
    ----------
    delay_s : float
        Delay of the catch current after the release, s.
    catch_A : float
        Catch current, A.
    catch_s : float
        Length of the catch current, s.
    hold_A : float
        Holding current after the catch, A.
    """

    delay_s: float
    catch_A: float
    catch_s: float
    hold_A: float

    @classmethod
    def from_options(cls, name: str, options) -> Levels:
        """The levels of one of the block's options.

        Parameters
        ----------
        name : str
            The option's name (``"opening"``, ``"closing"``), for the messages.
        options : dict
            ``delay_s``, ``catch_A``, ``catch_s``, ``hold_A`` (s, A), none negative.

        Returns
        -------
        Levels

        Raises
        ------
        ConfigError
            Not a table, an unknown or missing key, or a negative value.
        """
        if not isinstance(options, dict):
            raise ConfigError(f"valve_open_loop {name}: a table with delay_s, catch_A, catch_s, hold_A")
        reject_unknown(f"valve_open_loop {name}", options, ("delay_s", "catch_A", "catch_s", "hold_A"))
        values = {
            k: real(f"valve_open_loop {name}.{k}", options.get(k), minimum=0.0)
            for k in ("delay_s", "catch_A", "catch_s", "hold_A")
        }
        return cls(**values)

    def current(self, tau):
        """The catching coil's current after the release.

        Parameters
        ----------
        tau : float or numpy.ndarray
            Time since the release, s.

        Returns
        -------
        numpy.ndarray
            Current, A: 0 before ``delay_s``, then ``catch_A`` for ``catch_s``, then ``hold_A``.

        Examples
        --------
        >>> import numpy as np
        >>> Levels(2e-3, 8.0, 6e-3, 4.0).current(np.array([1e-3, 3e-3, 9e-3])).tolist()
        [0.0, 8.0, 4.0]
        """
        return np.where(tau < self.delay_s, 0.0, np.where(tau < self.delay_s + self.catch_s, self.catch_A, self.hold_A))


class OpenLoopSequence(Block):
    """Current levels in open loop (a source: no measurement). Outputs ``u_c``, ``u_o`` (V).

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz (the block contract's; the sequence does not use it).
    opening, closing : dict
        :class:`Levels` of the opening transition (the opening coil catches) and of the closing
        one (the closing coil catches and then holds the valve closed).
    schedule : dict
        :class:`Schedule` options.
    G_i_A_per_V : float
        The amplifiers' transconductance, A/V.
    """

    outputs = {"u_c": "V", "u_o": "V"}

    def __init__(self, fs_hz: float, *, opening, closing, schedule=None, G_i_A_per_V: float = 2.0):
        self.opening, self.closing = Levels.from_options("opening", opening), Levels.from_options("closing", closing)
        self.schedule = Schedule.from_options(schedule)
        self.gain = real("valve_open_loop G_i_A_per_V", G_i_A_per_V, positive=True, unit="A/V")

    def currents(self, t):
        """The coil currents the sequence commands.

        Parameters
        ----------
        t : float or array_like
            Time, s.

        Returns
        -------
        closing, opening : numpy.ndarray
            The closing and the opening coil's current commands, A.
        """
        k, tau = self.schedule.phase(t)
        open_s = self.schedule.open_s
        opening = np.where((tau >= 0) & (tau < open_s), self.opening.current(tau), 0.0)
        closing = np.where(
            tau < 0, self.closing.hold_A, np.where(tau >= open_s, self.closing.current(tau - open_s), 0.0)
        )
        return closing, opening

    def process(self, t, inputs):
        """The amplifiers' command voltages (:meth:`tendonvib.cosim.blocks.Block.process`).

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants, s.
        inputs : dict
            Unused: the sequence has no inputs.

        Returns
        -------
        dict
            ``u_c``, ``u_o``: the closing and the opening coil's commands, V.
        """
        i_c, i_o = self.currents(t)
        return {"u_c": i_c / self.gain, "u_o": i_o / self.gain}


class DecouplingController(Controller):
    """Soft-landing feedback on the position measurement (see the module). Inputs ``x`` (V, the
    position sensor through the ADC), ``i_c`` and ``i_o`` (V, the current sensors); outputs
    ``u_c``, ``u_o`` (V) and, for recording, ``x_est_m``, ``v_est_mps`` and ``force_N`` (the
    magnet force the landing law asks for; 0 outside the landing zone).

    Parameters
    ----------
    fs_hz : float
        DAQ rate, Hz: the observer's and the law's step is ``1 / fs_hz``.
    sensitivity_V_per_m : float
        The position sensor's sensitivity (1000 V/m: 1 V/mm).
    current_sensitivity_V_per_A : float
        The current sensors' sensitivity (0.5 V/A).
    schedule : dict
        :class:`Schedule` options (the same cycle as the open-loop sequence).
    land_m : float
        Distance from the target stop within which the landing law acts, m.
    touch_mps : float
        Speed the reference touches the stop at, and the plan's aim, m/s.
    approach_s : float
        Time constant of the final approach ``touch_mps + s / approach_s``, s.
    margin_N : float
        Force the plan's end flux holds beyond the springs and the mean gas force at the stop, N.
    plan_share : float
        Share of the supply the plan drives the catching coil with (the rest is the feedback's).
    velocity_gain_1_s : float
        Gain on the speed error within the landing zone, 1/s.
    flux_time_s : float
        Time constant of the flux loop, s.
    hold_A : float
        Holding current once the valve rests on a stop, A.
    max_A : float
        Largest current command, A.
    observer_rad_s : float
        Bandwidth of the lift and velocity observer, rad/s.
    pump_A : float
        Current of the recovery's pulls, A.
    recatch_A : float
        Current that pulls the valve back onto its stop after it touched it and bounced, A.
    recover_s : float
        Time after a release from which a mass not yet landed is taken as a missed catch and
        swung back up (:meth:`_pump`), s.
    model : dict
        Overrides of the nominal :class:`~tendonvib.valve.model.ActuatorModel` parameters (the
        ready system gives the mean gas force, ``F_gas0`` = 5 N).

    Raises
    ------
    ConfigError
        An option out of its range, an unknown model parameter or schedule option.
    """

    inputs = {"x": "V", "i_c": "V", "i_o": "V"}
    outputs = {"u_c": "V", "u_o": "V", "x_est_m": "m", "v_est_mps": "m/s", "force_N": "N"}

    def __init__(
        self,
        fs_hz: float,
        *,
        sensitivity_V_per_m: float = 1000.0,
        current_sensitivity_V_per_A: float = 0.5,
        schedule=None,
        land_m: float = 1e-3,
        touch_mps: float = 0.05,
        approach_s: float = 2e-3,
        margin_N: float = 10.0,
        plan_share: float = 0.9,
        velocity_gain_1_s: float = 1000.0,
        flux_time_s: float = 1e-4,
        hold_A: float = 4.0,
        max_A: float = 20.0,
        observer_rad_s: float = 12000.0,
        recover_s: float = 6e-3,
        pump_A: float = 10.0,
        recatch_A: float = 9.0,
        model=None,
    ):
        self.h = 1.0 / real("valve_decoupling fs_hz", fs_hz, positive=True, unit="Hz")
        self.sensitivity = real("valve_decoupling sensitivity_V_per_m", sensitivity_V_per_m, positive=True)
        self.current_sensitivity = real(
            "valve_decoupling current_sensitivity_V_per_A", current_sensitivity_V_per_A, positive=True
        )
        self.schedule = Schedule.from_options(schedule)
        self.land = real("valve_decoupling land_m", land_m, positive=True, unit="m")
        self.touch = real("valve_decoupling touch_mps", touch_mps, positive=True, unit="m/s")
        self.approach = real("valve_decoupling approach_s", approach_s, positive=True, unit="s")
        self.margin = real("valve_decoupling margin_N", margin_N, minimum=0.0, unit="N")
        self.share = real("valve_decoupling plan_share", plan_share, positive=True)
        self.kv = real("valve_decoupling velocity_gain_1_s", velocity_gain_1_s, minimum=0.0, unit="1/s")
        self.flux_s = real("valve_decoupling flux_time_s", flux_time_s, positive=True, unit="s")
        self.hold = real("valve_decoupling hold_A", hold_A, minimum=0.0, unit="A")
        self.max = real("valve_decoupling max_A", max_A, positive=True, unit="A")
        w = real("valve_decoupling observer_rad_s", observer_rad_s, positive=True, unit="rad/s")
        self.l1, self.l2 = min(1.0, 2 * w * self.h), (w * self.h) ** 2
        self.recover_s = real("valve_decoupling recover_s", recover_s, positive=True, unit="s")
        self.pump = real("valve_decoupling pump_A", pump_A, minimum=0.0, unit="A")
        self.recatch = real("valve_decoupling recatch_A", recatch_A, minimum=0.0, unit="A")
        self.touched = False  # the valve has touched its target stop since the last release
        self.missed = False  # a catch was missed and the valve is being swung back up
        self.side = -1  # the present target stop: -1 the seat, +1 the opening magnet
        self.model = ActuatorModel.from_options(model)
        self.f_max = 0.95 * self.model.max_force()
        self.est = np.array([0.0, 0.0])  # lift (m), velocity (m/s): starts resting on the seat
        self.cmd = np.array([self.hold, 0.0])  # (closing, opening) current commands of the coming period, A
        self.force = np.array(0.0)
        self.current = np.array([self.hold, 0.0])  # measured (closing, opening) currents, A

    def command(self, t):
        """The DAC's commands over the coming periods (:meth:`tendonvib.cosim.blocks.Controller.command`):
        the current commands the last :meth:`process` decided, held.

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants the periods start at, s.

        Returns
        -------
        dict
            ``u_c``, ``u_o``: the closing and the opening coil's commands, V (``G_i`` A/V).
        """
        i_c, i_o = self.cmd
        n = len(t)
        return {"u_c": np.full(n, i_c / self.model.G_i), "u_o": np.full(n, i_o / self.model.G_i)}

    def _target(self, tau: float) -> int:
        """+1 while the valve is to be open, -1 while closed (after the first release)."""
        return 1 if 0.0 <= tau < self.schedule.open_s else -1

    def _observe(self, y: float) -> None:
        """One observer step: model prediction with the measured currents, then the correction."""
        md, (x, v) = self.model, self.est
        g_c, g_o = md.gaps(x)
        i_c, i_o = self.current
        force = md.passive_force(x, v) + md.magnet_force(i_o, g_o) - md.magnet_force(i_c, g_c)
        x, v = x + self.h * v, v + self.h * float(force) / md.m
        error = y - x
        x, v = x + self.l1 * error, v + self.l2 / self.h * error
        if x <= 0.0 or x >= md.x_stroke:  # on a stop: the position is known and the mass rests
            x, v = min(max(x, 0.0), md.x_stroke), 0.0
        self.est = np.array([x, v])

    def _law(self, tau: float) -> tuple[float, float]:
        """The (closing, opening) current commands for the coming period, A."""
        md, (x, v) = self.model, self.est
        side = self._target(tau)
        distance = max(md.x_stroke - x if side > 0 else x, 0.0)
        if distance < REST_M and abs(v) < 0.05:  # resting on the target stop: hold it
            self.force, self.missed, self.touched = np.array(0.0), False, True
            return (self.hold, 0.0) if side < 0 else (0.0, self.hold)
        if self.touched:  # it has rested on the stop and left it: pull it back in
            self.force, self.touched = np.array(0.0), True
            return (self.recatch, 0.0) if side < 0 else (0.0, self.recatch)
        if distance > self.land and (self.missed or self._since_release(tau) > self.recover_s):
            self.missed = True
            return self._pump(x, v, side)  # a missed catch: swing it back up (within land_m, the landing law)
        command = self._tracking(x, v, side, distance)
        return (0.0, command) if side > 0 else (command, 0.0)

    def plan(self, side: int) -> Transition:
        """The nominal transition towards a stop (:func:`~tendonvib.valve.trajectory.nominal_transition`
        with the controller's model, ``touch_mps``, ``margin_N``, ``max_A``, ``hold_A`` and
        ``plan_share``).

        Parameters
        ----------
        side : int
            The target stop: +1 the opening magnet, -1 the seat.

        Returns
        -------
        Transition
        """
        return nominal_transition(self.model, side, self.touch, self.margin, self.max, self.hold, self.share)

    def reference(self, side: int, s: float) -> tuple[float, float, float, float]:
        """The reference at a distance from the stop: the plan's speed, and within the last
        ``approach_s x`` speed the approach ``touch_mps + s / approach_s`` (an exponential
        approach at ``touch_mps``), whichever is lower.

        Parameters
        ----------
        side : int
            The target stop: +1 the opening magnet, -1 the seat.
        s : float
            Distance from the stop, m.

        Returns
        -------
        speed : float
            Reference speed towards the stop, m/s.
        speed_slope : float
            Its derivative in the distance, 1/s.
        flux : float
            The plan's flux linkage, Wb.
        flux_slope : float
            Its derivative in the distance, Wb/m.
        """
        w, dw, lam, dlam = self.plan(side).at_distance(s)
        w_end = self.touch + s / self.approach
        return (w_end, 1.0 / self.approach, lam, dlam) if w_end < w else (w, dw, lam, dlam)

    def _tracking(self, x: float, v: float, side: int, s: float) -> float:
        """The catching coil's current command (A): beyond ``land_m`` the plan's flux at the present
        distance; within it, feedback linearisation: the acceleration that tracks the reference
        speed, the magnet force for it (the model's springs, friction and gas force removed), and
        its flux through the inverse of the static force map. Then the coil voltage that takes the
        flux there in ``flux_time_s`` (``d lambda / dt = v - R i``: the motional EMF is inside the
        flux, so this decouples the electrical dynamics from the motion), and the current command
        under which the proportional loop gives that voltage."""
        md = self.model
        w = side * v  # speed towards the stop
        w_ref, dw_ref, lam_plan, dlam_plan = self.reference(side, s)
        g = s + md.g_res
        feedforward = 0.0
        if s > self.land:
            lam_des, force, feedforward = lam_plan, 0.0, -dlam_plan * w
        else:
            accel = -dw_ref * w - self.kv * (w - w_ref)  # towards the stop, m/s^2
            force = float(np.clip(md.m * accel - side * float(md.passive_force(x, v)), 0.0, self.f_max))
            lam_des = float(md.flux_linkage(md.current_for(force, g, self.max), g))
        self.force = np.array(force)
        i_now = self.current[1] if side > 0 else self.current[0]
        lam = float(md.flux_linkage(i_now, g))
        u = md.resistance() * i_now + feedforward + (lam_des - lam) / self.flux_s
        ratio = np.clip(u / md.V_supply, -0.999, 0.999)
        return float(np.clip(i_now + md.V_supply * np.arctanh(ratio) / md.K_p, 0.0, self.max))

    def _resting(self) -> bool:
        """True if the estimate rests on either stop."""
        x, v = self.est
        return (x < 2e-5 or x > self.model.x_stroke - 2e-5) and abs(v) < 0.05

    def _since_release(self, tau: float) -> float:
        """Time since the last release, s."""
        return tau if tau < self.schedule.open_s else tau - self.schedule.open_s

    def _pump(self, x: float, v: float, side: int) -> tuple[float, float]:
        """Recovery after a missed catch, in the manner of the energy-based key-on of di Bernardo et
        al. (IEEE TCST, doi 10.1109/TCST.2011.2162332): the magnet the mass moves towards pulls at
        ``pump_A``, adding energy each half swing, until the mass comes within ``land_m``
        of its target stop (then the landing law); the other stop's magnet stops pulling within
        ``land_m`` of its own stop."""
        md = self.model
        self.force = np.array(0.0)
        if v * side >= 0:  # towards the target
            return (0.0, self.pump) if side > 0 else (self.pump, 0.0)
        other = x if side > 0 else md.x_stroke - x  # distance to the stop it swings towards
        current = self.pump if other > self.land else 0.0
        return (current, 0.0) if side > 0 else (0.0, current)

    def process(self, t, inputs):
        """Observe the periods' measurements and decide the next commands
        (:meth:`tendonvib.cosim.blocks.Controller.process`), sample by sample.

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants, s.
        inputs : dict
            ``x`` (the position sensor, V), ``i_c`` and ``i_o`` (the current sensors, V), at ``t``.

        Returns
        -------
        dict
            ``x_est_m`` (m), ``v_est_mps`` (m/s): the observer's lift and velocity; ``force_N``: the
            magnet force the landing law asks for (N; 0 outside the landing zone).
        """
        x_m = np.asarray(inputs["x"], dtype=float) / self.sensitivity
        currents = np.column_stack([inputs["i_c"], inputs["i_o"]]) / self.current_sensitivity
        out = {"x_est_m": np.zeros(len(t)), "v_est_mps": np.zeros(len(t)), "force_N": np.zeros(len(t))}
        for j, (tj, yj) in enumerate(zip(t, x_m, strict=True)):
            self.current = currents[j]
            self._observe(float(yj))
            _, tau = self.schedule.phase(tj + self.h)  # the period the command is for
            side = self._target(float(tau)) if tau >= 0 else -1
            if side != self.side:  # a release (the target changed; no window on rounded times)
                self.side, self.touched = side, False
                self.missed = self.missed or not self._resting()  # not resting: the last catch failed
            self.cmd = np.array([self.hold, 0.0]) if tau < 0 else np.array(self._law(float(tau)))
            out["x_est_m"][j], out["v_est_mps"][j], out["force_N"][j] = self.est[0], self.est[1], self.force
        return out

    def state(self):
        """Internal state as named arrays (:meth:`tendonvib.cosim.blocks.Block.state`): the
        observer's estimate, the commands, the asked force, the measured currents and the flags."""
        return {
            "est": self.est.copy(),
            "cmd": self.cmd.copy(),
            "force": np.array(self.force),
            "current": self.current.copy(),
            "missed": np.array(float(self.missed)),
            "touched": np.array(float(self.touched)),
            "side": np.array(float(self.side)),
        }

    def set_state(self, state):
        """Restore what :meth:`state` returned.

        Parameters
        ----------
        state : dict
            Named arrays, as :meth:`state` gives them.
        """
        self.est = np.array(state["est"], dtype=float)
        self.cmd = np.array(state["cmd"], dtype=float)
        self.force = np.array(state["force"], dtype=float)
        self.current = np.array(state["current"], dtype=float)
        self.missed = bool(np.asarray(state["missed"]))
        self.touched = bool(np.asarray(state["touched"]))
        self.side = int(np.asarray(state["side"]))
