"""Identify the vibrator from a simulated multisine run, as in section II-E and Table II.

Run: ``python -m tendonvib.examples.identify_simulated``
"""

from __future__ import annotations

from tendonvib.analysis.fit import fit_second_order
from tendonvib.analysis.frf import h1
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system


def identify_simulated(duration_s: float = 60.0, channels=("encoder_mm", "analog_mm", "digital_mm")) -> dict:
    """Simulate the 1-100 Hz Schroeder multisine with the encoder attached and fit Eq. (3) to the
    H1 estimate of each displacement channel. Returns channel -> (K in mm/V, zeta, wn in rad/s)."""
    run = simulate(load_system("multisine-encoder", duration_s=duration_s), progress=True)
    out = {}
    for name in channels:
        fit = fit_second_order(h1(run["command_V"], run[name], fs_hz=20000.0))
        out[name] = (fit.params["K"], fit.params["zeta"], fit.params["wn_rad_s"])
        print(f"{name:12s} K = {out[name][0]:+.4f} mm/V  zeta = {out[name][1]:.4f}  wn = {out[name][2]:.2f} rad/s")
    return out


if __name__ == "__main__":
    identify_simulated()
