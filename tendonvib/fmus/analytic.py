"""Analytic models of the exported models, from the physics and their parameter values.

Parameters go by their FMU names (``R_hp``, ``ampCone.R_stage1``, ``speaker.Ka``). This is the one
place where the circuits' and the mechanics' equations are written: the reference results
(:mod:`tendonvib.fmus.reference`), the rig's signal path (:mod:`tendonvib.cosim.rig`) and the
tests' models build on it, and tests/test_rig.py checks it against the FMUs' linearisation.

Circuits (ideal op-amps; Fig. 1(c) of the paper; tendonvib/models/README.md) as rational
transfer functions ``(num, den)`` in s (rad/s), descending powers:

* buffered RC high-pass ``s R C / (1 + s R C)``;
* inverting lossy integrator (and the anti-alias low-pass) ``-(R_f / R_in) / (1 + s R_f C_f)``;
* inverting amplifier ``-R_f / R_in``;
* AD620 instrumentation amplifier ``G = 1 + 2 R_stage1 / RG`` (49.4 kOhm / RG with its 24.7 kOhm
  feedback resistors).

Mechanics: Newton's second law for the lumped masses and the first-order current loop of the
amplifier, as state-space matrices. numpy only (no python-control, which imports matplotlib).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "CONDITIONING_INPUTS",
    "CONDITIONING_OUTPUTS",
    "StateSpace",
    "ad620_gain",
    "adc_sensitivity",
    "analog_integrator",
    "conditioning",
    "gain",
    "high_pass",
    "lossy_integrator",
    "series",
    "slide",
    "speaker",
    "vibrator",
]

#: A rational transfer function: numerator and denominator in descending powers of s.
Rational = tuple[np.ndarray, np.ndarray]

CONDITIONING_INPUTS = ("a_cone", "a_base")
CONDITIONING_OUTPUTS = ("v_cone_amp", "v_base_amp", "v_diff", "v_adc")


class StateSpace(NamedTuple):
    """``x' = A x + B u``, ``y = C x + D u``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


# ------------------------------------------------------------------------------------------
# Circuits
# ------------------------------------------------------------------------------------------
def gain(k: float) -> Rational:
    """A constant gain ``k``.

    Parameters
    ----------
    k : float
        The gain (output unit per input unit).

    Returns
    -------
    num, den : numpy.ndarray
        The transfer function in descending powers of s.

    Examples
    --------
    >>> gain(-2)
    (array([-2.]), array([1.]))
    """
    return np.array([float(k)]), np.array([1.0])


def high_pass(R: float, C: float) -> Rational:
    """Buffered RC high-pass ``s R C / (1 + s R C)``.

    Parameters
    ----------
    R : float
        Resistance, ohm.
    C : float
        Capacitance, F.

    Returns
    -------
    num, den : numpy.ndarray
        The transfer function in descending powers of s (rad/s); corner ``1 / (2 pi R C)`` Hz.

    Examples
    --------
    >>> high_pass(1e6, 1e-6)
    (array([1., 0.]), array([1., 1.]))
    """
    return np.array([R * C, 0.0]), np.array([R * C, 1.0])


def lossy_integrator(R_in: float, R_f: float, C_f: float) -> Rational:
    """Inverting lossy integrator ``-(R_f / R_in) / (1 + s R_f C_f)`` (also the anti-alias low-pass).

    Parameters
    ----------
    R_in : float
        Input resistance, ohm.
    R_f : float
        Feedback resistance, ohm.
    C_f : float
        Feedback capacitance, F.

    Returns
    -------
    num, den : numpy.ndarray
        The transfer function in descending powers of s (rad/s).
    """
    return np.array([-R_f / R_in]), np.array([R_f * C_f, 1.0])


def ad620_gain(R_gain: float, R_stage1: float) -> float:
    """AD620 gain ``1 + 2 R_stage1 / RG`` (three op-amps, feedback resistors R_stage1).

    Parameters
    ----------
    R_gain : float
        The gain resistor RG, ohm.
    R_stage1 : float
        Each feedback resistor of the input stage, ohm (24.7 kOhm in the AD620).

    Returns
    -------
    float
        The gain, V/V.

    Examples
    --------
    >>> ad620_gain(49.4e3 / 9, 24.7e3)
    10.0
    """
    return 1.0 + 2.0 * R_stage1 / R_gain


def series(*parts: Rational) -> Rational:
    """The product of transfer functions in series.

    Parameters
    ----------
    *parts : tuple of (numpy.ndarray, numpy.ndarray)
        The transfer functions ``(num, den)``, descending powers of s.

    Returns
    -------
    num, den : numpy.ndarray
        Their product.

    Examples
    --------
    >>> series(gain(2.0), high_pass(1e6, 1e-6))
    (array([2., 0.]), array([1., 1.]))
    """
    num, den = np.array([1.0]), np.array([1.0])
    for n, d in parts:
        num, den = np.polymul(num, n), np.polymul(den, d)
    return num, den


def _accelerometer_gains(p: dict) -> dict[str, float]:
    """V per m/s^2 after each accelerometer's AD620 stage: ``S G``."""
    return {
        "a_cone": p["S_cone"] * ad620_gain(p["RG_cone"], p["ampCone.R_stage1"]),
        "a_base": p["S_base"] * ad620_gain(p["RG_base"], p["ampBase.R_stage1"]),
    }


def conditioning(p: dict) -> dict[str, dict[str, Rational]]:
    """``Vibrator.AccelerometerConditioning``: output -> input -> transfer function.

    From the accelerations ``a_cone`` and ``a_base`` (m/s^2) to ``v_cone_amp``, ``v_base_amp``
    (V: accelerometer ``S a`` and its AD620), ``v_diff`` (the unity-gain differential AD620 of
    cone minus base and the buffered 0.488 Hz high-pass) and ``v_adc`` (the 250 Hz anti-alias
    low-pass with gain -10 and the gain stage ``-R_g2_f / R_g2_in``, -2): Fig. 1(c).

    Parameters
    ----------
    p : dict
        The model's parameter values by FMU name (``S_cone`` V per m/s^2, ``RG_cone`` ohm,
        ``ampCone.R_stage1`` ohm, ``R_hp`` ohm, ``C_hp`` F, ...), SI units.

    Returns
    -------
    dict
        Output (:data:`CONDITIONING_OUTPUTS`) -> input (:data:`CONDITIONING_INPUTS`) ->
        ``(num, den)`` in s (rad/s), V per m/s^2.
    """
    amplified = _accelerometer_gains(p)
    g_diff = ad620_gain(p["RG_diff"], p["ampDiff.R_stage1"])
    zero = gain(0.0)
    out = {"v_cone_amp": {"a_cone": gain(amplified["a_cone"]), "a_base": zero},
           "v_base_amp": {"a_cone": zero, "a_base": gain(amplified["a_base"])},
           "v_diff": {}, "v_adc": {}}  # fmt: skip
    for name, sign in (("a_cone", 1.0), ("a_base", -1.0)):
        diff = series(gain(sign * amplified[name] * g_diff), high_pass(p["R_hp"], p["C_hp"]))
        out["v_diff"][name] = diff
        out["v_adc"][name] = series(
            diff, lossy_integrator(p["R_lp_in"], p["R_lp_f"], p["C_lp_f"]), gain(-p["R_g2_f"] / p["R_g2_in"])
        )
    return out


def adc_sensitivity(p: dict) -> float:
    """The board's pass-band sensitivity of ``v_adc`` to the cone acceleration, V per m/s^2: what
    the model declares as its output ``adc_sensitivity`` (20 mV/g times 10 and 2: 0.0408).

    Parameters
    ----------
    p : dict
        ``Vibrator.AccelerometerConditioning``'s parameter values by FMU name, SI units.

    Returns
    -------
    float
        Sensitivity, V per m/s^2.
    """
    return (
        p["S_cone"]
        * ad620_gain(p["RG_cone"], p["ampCone.R_stage1"])
        * ad620_gain(p["RG_diff"], p["ampDiff.R_stage1"])
        * (p["R_lp_f"] / p["R_lp_in"])
        * (p["R_g2_f"] / p["R_g2_in"])
    )


def analog_integrator(p: dict) -> Rational:
    """``Vibrator.AnalogDoubleIntegrator``, ``v_in`` -> ``v_out``: high-pass, lossy integrator,
    high-pass, lossy integrator, high-pass (two inverting stages: non-inverting).

    Parameters
    ----------
    p : dict
        The model's parameter values by FMU name: ``R_hp`` ohm, ``C_hp`` F, ``R_in`` ohm,
        ``R_f`` ohm, ``C_f`` F.

    Returns
    -------
    num, den : numpy.ndarray
        The transfer function in descending powers of s (rad/s), V/V.
    """
    hp = high_pass(p["R_hp"], p["C_hp"])
    li = lossy_integrator(p["R_in"], p["R_f"], p["C_f"])
    return series(hp, li, hp, li, hp)


# ------------------------------------------------------------------------------------------
# Mechanics
# ------------------------------------------------------------------------------------------
def _strip(p: dict, prefix: str) -> dict:
    return {k[len(prefix) :]: v for k, v in p.items() if k.startswith(prefix)}


def speaker(p: dict, prefix: str = "") -> StateSpace:
    """``Vibrator.Speaker``: (u, F_ext) -> (x_cone, v_cone, a_cone, a_base, x_base, i_coil, v_coil);
    states i, x_c, v_c, x_b, v_b.

    Parameters
    ----------
    p : dict
        Parameter values by FMU name, SI units (``Ka`` A/V, ``f_bw`` Hz, ``m_cone`` kg, ``Bl``
        N/A, ``k_susp`` N/m, ``d_susp`` N.s/m, ``Re`` ohm, ...).
    prefix : str, optional
        The prefix of the speaker's names in ``p`` (``"speaker."`` within a composed model).

    Returns
    -------
    StateSpace
        Inputs u (V) and F_ext (N); outputs in m, m/s, m/s^2, m/s^2, m, A, V.
    """
    q = _strip(p, prefix)
    wb = 2 * np.pi * q["f_bw"]
    mc, mb, bl = q["m_cone"], q["m_base"], q["Bl"]
    ks, ds, km, dm = q["k_susp"], q["d_susp"], q["k_mount"], q["d_mount"]
    # cone: mc a_c = Bl i - ks (x_c - x_b) - ds (v_c - v_b) + F_ext
    # base: mb a_b = -Bl i + ks (x_c - x_b) + ds (v_c - v_b) - km x_b - dm v_b
    a_c = np.array([bl, -ks, -ds, ks, ds]) / mc
    a_b = np.array([-bl, ks, ds, -ks - km, -ds - dm]) / mb
    A = np.array([[-wb, 0, 0, 0, 0], [0, 0, 1, 0, 0], a_c, [0, 0, 0, 0, 1], a_b])
    B = np.array([[q["Ka"] * wb, 0.0], [0, 0], [0, 1 / mc], [0, 0], [0, 0]])
    v_coil = [q["Re"], 0, bl, 0, -bl]
    C = np.array([[0, 1, 0, 0, 0], [0, 0, 1, 0, 0], a_c, a_b, [0, 0, 0, 1, 0], [1, 0, 0, 0, 0], v_coil])
    D = np.zeros((7, 2))
    D[2, 1] = 1 / mc
    return StateSpace(A, B, C, D)


def slide(p: dict, prefix: str = "") -> StateSpace:
    """``Vibrator.EncoderSlide``: (x_cone, v_cone) -> (F_joint, x_head, v_head); states x_h, v_h
    (no Coulomb friction).

    Parameters
    ----------
    p : dict
        Parameter values by FMU name: ``k_joint`` N/m, ``d_joint`` N.s/m, ``d_slide`` N.s/m,
        ``m_slide`` kg.
    prefix : str, optional
        The prefix of the slide's names in ``p`` (``"slide."`` within a composed model).

    Returns
    -------
    StateSpace
        Inputs in m, m/s; outputs in N, m, m/s.
    """
    q = _strip(p, prefix)
    k, dj, ds, m = q["k_joint"], q["d_joint"], q["d_slide"], q["m_slide"]
    A = np.array([[0, 1], [-k / m, -(dj + ds) / m]])
    B = np.array([[0, 0], [k / m, dj / m]])
    C = np.array([[k, dj], [1, 0], [0, 1]])  # rod force on the cone k (x_h - x_c) + dj (v_h - v_c)
    D = np.array([[-k, -dj], [0, 0], [0, 0]])
    return StateSpace(A, B, C, D)


def vibrator(p: dict) -> StateSpace:
    """``Vibrator.VibratorWithEncoder``: u -> (x_head, x_cone, a_cone, a_base), the speaker with
    the slide on its cone.

    Parameters
    ----------
    p : dict
        Parameter values by FMU name (``speaker.Ka``, ``slide.k_joint``, ...), SI units.

    Returns
    -------
    StateSpace
        Input u (V); outputs in m, m, m/s^2, m/s^2; states those of :func:`speaker`, then
        those of :func:`slide`.
    """
    sp, sl = speaker(p, "speaker."), slide(p, "slide.")
    # close F_ext = F_joint(x_c, v_c, x_h, v_h) around the stacked states [speaker; slide]
    A = np.block([[sp.A, np.zeros((5, 2))], [sl.B @ sp.C[[0, 1]], sl.A]])
    coupling = np.hstack([sl.D[0] @ sp.C[[0, 1]], sl.C[0]])  # F_joint per state
    A[:5] += np.outer(sp.B[:, 1], coupling)
    B = np.vstack([sp.B[:, [0]], np.zeros((2, 1))])
    a_c = np.hstack([sp.C[2], np.zeros(2)]) + sp.D[2, 1] * coupling
    a_b = np.hstack([sp.C[3], np.zeros(2)])
    C = np.vstack([[0, 0, 0, 0, 0, 1, 0], np.hstack([sp.C[0], [0, 0]]), a_c, a_b])
    return StateSpace(A, B, C, np.zeros((4, 1)))
