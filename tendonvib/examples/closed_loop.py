"""A closed-loop block: proportional feedback of the encoder position, built in Python.

Run: ``python -m tendonvib.examples.closed_loop``
"""

from __future__ import annotations

from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_system

__all__ = ["closed_loop"]


def closed_loop(
    gain_V_per_mm: float = -2.0, reference_mm: float = 0.2, rate_hz: float = 2000.0, duration_s: float = 0.25
) -> float:
    """Step the reference of a P controller on the encoder; returns the final position, mm.
    The gain is negative because the plant's static gain is (K = -0.68 mm/V).

    Parameters
    ----------
    gain_V_per_mm : float, optional
        Proportional gain, V/mm.
    reference_mm : float, optional
        Reference position of the encoder head, mm.
    rate_hz : float, optional
        DAQ rate, Hz.
    duration_s : float, optional
        Simulated duration, s.

    Returns
    -------
    float
        The encoder position at the end of the run, mm.
    """
    config = {
        "name": "p-control",
        "duration_s": duration_s,
        "connections": [
            "speaker.x_cone -> slide.x_cone",
            "speaker.v_cone -> slide.v_cone",
            "slide.F_joint -> speaker.F_ext",
            "slide.x_head -> encoder.head",
            "encoder.head -> control.in",
            "control.out -> dac.command",
            "dac.command -> speaker.u",
        ],
        "daq": {"rate_hz": rate_hz},
        "components": {
            "speaker": {"fmu": "Vibrator.Speaker"},
            "slide": {"fmu": "Vibrator.EncoderSlide"},
            "control": {
                "block": "proportional",
                "options": {"gain_V_per_m": gain_V_per_mm * 1e3, "reference_m": reference_mm * 1e-3},
            },
        },
        "record": {"position_mm": {"from": "encoder.head", "scale": 1e3, "unit": "mm"}},
    }
    run = simulate(load_system(config))
    final = float(run["position_mm"][-1])
    print(f"final position {final:.4f} mm for a {reference_mm} mm reference")
    return final


if __name__ == "__main__":
    closed_loop()
