"""Identify the vibrator from a simulated multisine run, as in section II-E and Table II, from the
encoder and, with the sensing chains divided out, from the accelerometers alone.

Run: ``python -m tendonvib.examples.identify_simulated``
"""

from __future__ import annotations

from tendonvib.analysis.identify import identify
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system

__all__ = ["CHAINS", "identify_simulated"]

#: Displacement channel of the run -> the sensing chain to divide out before the fit of Eq. (3).
CHAINS = {"encoder_mm": "none", "analog_mm": "analog", "digital_mm": "digital"}


def identify_simulated(duration_s: float = 60.0, channels=tuple(CHAINS)) -> dict:
    """Simulate the 1-100 Hz Schroeder multisine with the encoder attached and fit Eq. (3) to each
    displacement channel (chain-compensated for the integrated ones). Returns channel -> (K in
    mm/V, zeta, wn in rad/s).

    Parameters
    ----------
    duration_s : float, optional
        Simulated duration, s.
    channels : iterable of str, optional
        Displacement channels to fit, keys of :data:`CHAINS`.

    Returns
    -------
    dict
        Channel -> (K, mm/V; zeta; wn, rad/s) of Eq. (3).
    """
    run = simulate(load_system("multisine-encoder", duration_s=duration_s), progress=True)
    out = {}
    for name in channels:
        p = identify(run, "command_V", name, chain=CHAINS[name]).fit.params
        out[name] = (p["K"], p["zeta"], p["wn_rad_s"])
        print(f"{name:12s} K = {out[name][0]:+.4f} mm/V  zeta = {out[name][1]:.4f}  wn = {out[name][2]:.2f} rad/s")
    return out


if __name__ == "__main__":
    identify_simulated()
