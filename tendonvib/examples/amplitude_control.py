"""Amplitude control on a tendon load: Fig. 5's +-1 mm over 20 -> 100 Hz, feedforward against
the lock-in closed loop, sensed by the accelerometers alone.

Run: ``python -m tendonvib.examples.amplitude_control``
"""

from __future__ import annotations

from tendonvib.reproduction.control import CONTROLLERS, LOADS, run_experiment


def amplitude_control(
    load: str = "stiff", duration_s: float = 10.0, controllers: tuple[str, ...] = CONTROLLERS, model: dict | None = None
) -> dict:
    """Run the profile on ``load`` (``unloaded``, ``soft``, ``nominal``, ``stiff`` or ``step``:
    soft, then stiff from the middle) under each of ``controllers`` (``feedforward``,
    ``amplitude``), optionally with another feedforward model (``K_m_per_V``, ``zeta``,
    ``wn_rad_s``). Prints and returns, per controller, the true amplitude's largest and RMS
    deviation from 1 mm (%, from 0.5 s after the start and the step), the peak command (V), the
    time from which it stays within +-5 % (s), and the largest error of the accelerometers'
    amplitude against the true one (%).

    Parameters
    ----------
    load : str, optional
        One of :data:`LOADS`: ``unloaded``, ``soft``, ``nominal``, ``stiff`` or ``step`` (soft,
        then stiff from the middle).
    duration_s : float, optional
        Simulated duration of each run, s.
    controllers : tuple of str, optional
        Controllers to run (``feedforward``, ``amplitude``, ``displacement``).
    model : dict or None, optional
        Another model of Eq. (3) for the controller, in m/V: ``K_m_per_V``, ``zeta``,
        ``wn_rad_s`` (rad/s); None: the one identified unloaded.

    Returns
    -------
    dict
        Controller -> its figures (``max_dev_pct``, ``rms_dev_pct``, ``max_command_V``,
        ``settling_s`` (None if never), ``sensed_vs_true_pct``, ...).

    Raises
    ------
    ConfigError
        An unknown load or controller, or a duration that is not positive.
    """
    out = {}
    for controller in controllers:
        figures, _ = run_experiment(load, controller, duration_s, model)
        out[controller] = figures
        settled = "never" if figures["settling_s"] is None else f"{figures['settling_s']:.2f} s"
        print(
            f"{load:8s} {controller:11s} max deviation {figures['max_dev_pct']:6.2f} %  "
            f"RMS {figures['rms_dev_pct']:5.2f} %  peak command {figures['max_command_V']:4.1f} V  "
            f"within 5 % from {settled}  sensed vs true {figures['sensed_vs_true_pct']:.2f} %"
        )
    return out


__all__ = ["amplitude_control", "LOADS"]

if __name__ == "__main__":
    amplitude_control()
