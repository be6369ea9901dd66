"""What the paper reports (Celik, Gilbert & O'Malley, IEEE/ASME Trans. Mechatronics, 2013), and
nothing else: its tables, its Eq. (4), its experiment settings, its filter choices and the
statements the report tests, for side-by-side comparison. tendonvib's own values (calibrated
parameters, amplifier settings, every value the paper does not give) live in the Modelica
sources and the ready systems' TOML files, never here; :mod:`.register` lists them.
"""

from typing import Any

from tendonvib.analysis import settings as _settings
from tendonvib.signals.second_order import SecondOrder

__all__ = [
    "MAX_LOOP_RATE_HZ",
    "SPEAKER",
    "ENCODER_RESOLUTION_M",
    "ACCELEROMETER_MV_PER_G",
    "ACCELEROMETER_FULL_SCALE_G",
    "CONDITIONING_HIGH_PASS_HZ",
    "ANALOG_CORNERS_HZ",
    "ANTI_ALIAS",
    "GAIN_STAGE",
    "TABLE1_SWEEP",
    "TABLE1",
    "FIG2_INSET_S",
    "SMALL_DISPLACEMENT_T_S",
    "MULTISINE",
    "H1",
    "FIT",
    "TABLE2",
    "EQ4",
    "EQ4_MODEL",
    "RESONANCE_HZ",
    "FILTER_CHOICES",
    "PAPER_FILTER",
    "FEEDFORWARD",
    "STATEMENTS",
]

#: Section II-A: the loop rates the host-target configuration ran, up to this (Hz).
MAX_LOOP_RATE_HZ = 20000.0
#: Section II-A: the actuator, a speaker: nominal impedance (ohm) and diameter (inch).
SPEAKER = {"impedance_ohm": 8.0, "diameter_in": 4.0}
#: Section II-A: the encoder's resolution (m); the accelerometers' sensitivities (mV/g) and full scale (g).
ENCODER_RESOLUTION_M = 1e-6
ACCELEROMETER_MV_PER_G = {"cone": 4.045, "base": 2.860}
ACCELEROMETER_FULL_SCALE_G = 25.0
#: Section II-B: the common conditioning's first-order high-pass (Hz).
CONDITIONING_HIGH_PASS_HZ = 0.488
#: Section II-C: the analog double integrator's corners, "close to" these (Hz).
ANALOG_CORNERS_HZ = {"high_pass": 0.5, "integrator": 1.5}
#: Section II-D: the digital path's low-pass (pass-band gain, cut-off in Hz; its order is not given) and gain stage.
ANTI_ALIAS = {"gain": 10.0, "fc_hz": 250.0}
GAIN_STAGE = 2.0

#: Section III-A, Table I: the sweep its rows come from. Its law is not given beyond "swept sine".
TABLE1_SWEEP = {"f0_hz": 1.0, "f1_hz": 50.0, "duration_s": 30.0, "discard_s": 3.0}

#: Table I: sampling rate as printed (Hz) -> percent error, Eq. (1), of (analog, digital) integration.
TABLE1 = {
    20000: (33.8, 29.7),
    1000: (33.7, 29.4),
    500: (33.8, 29.6),
    200: (33.6, 29.2),
    100: (33.7, 31.5),
    66.7: (34.0, 75.9),
    50: (34.1, 91.0),
}

#: Fig. 2: the inset's span (s); section III-A: the time near which digital integration is less
#: accurate for very small displacements (s).
FIG2_INSET_S = (8.2, 8.6)
SMALL_DISPLACEMENT_T_S = 24.0

#: Section II-E: the identification input, a Schroeder multisine at 20 kHz.
MULTISINE = {"f_min_hz": 1.0, "f_max_hz": 100.0, "duration_s": 60.0}
#: Section II-E: the H1 estimate, Eq. (2) (Hann window of 2**15 samples, 75 % overlap), and the
#: least-squares fit of Eq. (3), weighted 6 : 1 in 10-100 Hz over the 1-100 Hz band. Defined with
#: the identification's defaults (:mod:`tendonvib.analysis.settings`), which take them from there.
H1, FIT = _settings.H1, _settings.FIT

#: Table II, encoder attached: K (mm/V), zeta (-), wn (rad/s), by the displacement measured.
TABLE2 = {
    "encoder": {"K_mm_per_V": -0.6789, "zeta": 0.2499, "wn_rad_s": 80.09},
    "analog": {"K_mm_per_V": -0.5820, "zeta": 0.2287, "wn_rad_s": 86.47},
    "digital": {"K_mm_per_V": -0.5842, "zeta": 0.2213, "wn_rad_s": 85.61},
}

#: Eq. (4), encoder detached, by digital integration: G(s) = -3560 / (s^2 + 83.99 s + 56246), mm/V.
EQ4 = {"num": -3560.0, "a1": 83.99, "a0": 56246.0}
#: Eq. (4) as the Eq. (3) model (K in mm/V).
EQ4_MODEL = SecondOrder.from_polynomial(**EQ4)

#: Section III-B: the resonance with and without the encoder, Hz ("around 13" and "around 38").
RESONANCE_HZ = {"attached": 13.0, "detached": 38.0}

#: Section II-D: the Butterworth (order, cut-off Hz) choices tested; the paper's pick is (2, 1.0).
FILTER_CHOICES = ((1, 0.25), (1, 0.5), (2, 0.25), (2, 0.5), (2, 1.0), (2, 1.5))
PAPER_FILTER = (2, 1.0)

#: Section III-B-3, Fig. 5: feedforward, a sustained +-1 mm over a 20 -> 100 Hz profile.
FEEDFORWARD: dict[str, Any] = {"amplitude_mm": 1.0, "freqs_hz": (20.0, 100.0)}


def _statements() -> dict[str, str]:
    inset, (order, fc), f = FIG2_INSET_S, PAPER_FILTER, FEEDFORWARD["freqs_hz"]
    amplitude = f"+-{FEEDFORWARD['amplitude_mm']:g} mm"
    return {
        "table1": "Table I: the percent errors of analog and digital integration against the encoder",
        "fig2": f"Fig. 2: in the {inset[0]:g}-{inset[1]:g} s inset the three signals are indistinguishable",
        "filters": f"Section II-D: order n = {order} at {fc:g} Hz gave the most accurate double integration",
        "noise": "Section III-A: digital integration was always less noisy than analog integration",
        "small": "Section III-A: digital integration was less accurate for very small displacements, "
        f"near t = {SMALL_DISPLACEMENT_T_S:g} s of Fig. 2",
        "table2": "Table II: Eq. (3)'s parameters from the encoder's, the analog and the digital displacements",
        "eq4": "Eq. (4): the detached vibrator, identified by digital integration",
        "resonance": "Section III-B-2: detaching the encoder moves the resonance from around "
        f"{RESONANCE_HZ['attached']:g} to around {RESONANCE_HZ['detached']:g} Hz",
        "fig5": f"Fig. 5: under feedforward with model (4) the amplitude is sustained at {amplitude} "
        f"over {f[0]:g}-{f[1]:g} Hz",
        "drive": f"Section III-B-3: model (4)'s inverse 1/|G(j w)| drives {amplitude} up to {f[1]:g} Hz",
    }


#: The paper's statements the report tests, in its words (the numbers from the values above).
STATEMENTS = _statements()
