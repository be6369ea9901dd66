"""Feedforward displacement control over a 20 -> 100 Hz profile, as in section III-B-3 and Fig. 5.

Run: ``python -m tendonvib.examples.feedforward_tracking``
"""

from __future__ import annotations

import numpy as np

from tendonvib.analysis.timefreq import envelope
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system

__all__ = ["feedforward_tracking"]


def feedforward_tracking(duration_s: float = 10.0, amplitude_mm: float = 1.0, compensate_phase: bool = False) -> dict:
    """Run the ready ``feedforward`` system and return the true cone envelope's min and max (mm)
    after the first 1.2 s and before the last 0.1 s.

    Parameters
    ----------
    duration_s : float, optional
        Simulated duration, s.
    amplitude_mm : float, optional
        Displacement amplitude the feedforward aims at, mm.
    compensate_phase : bool, optional
        Also remove the model's phase, so the displacement follows X sin(phi(t)).

    Returns
    -------
    dict
        ``envelope_min_mm`` and ``envelope_max_mm`` (mm), and ``max_command_V``, the largest
        command (V).
    """
    system = load_system(
        "feedforward",
        [
            f"components.source.options.amplitude_m={amplitude_mm * 1e-3}",
            f"components.source.options.compensate_phase={str(compensate_phase).lower()}",
        ],
        duration_s=duration_s,
    )
    run = simulate(system, progress=True)
    t = run["time_s"]
    keep = (t > 1.2) & (t < t[-1] - 0.1)  # past the start transient, clear of the Hilbert edge effect
    env = envelope(run["cone_mm"], 20000.0)[keep]
    result = {
        "envelope_min_mm": float(env.min()),
        "envelope_max_mm": float(env.max()),
        "max_command_V": float(np.max(np.abs(run["command_V"]))),
    }
    print(result)
    return result


if __name__ == "__main__":
    feedforward_tracking()
