"""The paper's reported values (Celik, Gilbert, O'Malley 2013), for side-by-side comparison."""

#: Table I: sampling rate (Hz) -> percent error of (analog, digital) integration vs the encoder.
TABLE1 = {
    20000: (33.8, 29.7),
    1000: (33.7, 29.4),
    500: (33.8, 29.6),
    200: (33.6, 29.2),
    100: (33.7, 31.5),
    66.7: (34.0, 75.9),
    50: (34.1, 91.0),
}

#: Table II, encoder attached: K (mm/V), zeta (-), wn (rad/s).
TABLE2 = {
    "encoder": {"K_mm_per_V": -0.6789, "zeta": 0.2499, "wn_rad_s": 80.09},
    "analog": {"K_mm_per_V": -0.5820, "zeta": 0.2287, "wn_rad_s": 86.47},
    "digital": {"K_mm_per_V": -0.5842, "zeta": 0.2213, "wn_rad_s": 85.61},
}

#: Eq. (4), encoder detached, by digital integration: G(s) = -3560 / (s^2 + 83.99 s + 56246).
EQ4 = {"num": -3560.0, "a1": 83.99, "a0": 56246.0}
EQ4_PARAMS = {"K_mm_per_V": -3560.0 / 56246.0, "zeta": 83.99 / (2 * 56246.0**0.5), "wn_rad_s": 56246.0**0.5}

#: Section III-B: resonance with and without the encoder, Hz (approximate).
RESONANCE_HZ = {"attached": 13.0, "detached": 38.0}

#: Section II-D: the Butterworth choices tested; the paper's pick is (2, 1.0).
FILTER_CHOICES = ((1, 0.25), (1, 0.5), (2, 0.25), (2, 0.5), (2, 1.0), (2, 1.5), (3, 1.0))
PAPER_FILTER = (2, 1.0)

#: Amplifier transconductance of the two setups (A/V), see tendonvib/models/README.md.
KA_ATTACHED = -0.13483
KA_DETACHED = -0.012570
