"""Analytic transfer functions of the vibrator parts, written from the physics and the
component values alone (not from the Modelica source), with python-control.

Mechanics: Newton's second law for lumped masses, ``M x'' + D x' + K x = F``.
Circuits: ideal op-amp stages, from their R and C values:
  buffered RC high-pass  s R C / (1 + s R C)
  inverting lossy integrator  -(Rf / Rin) / (1 + s Rf Cf)
  inverting amplifier  -Rf / Rin
  AD620  1 + 49.4 kOhm / RG  (three-op-amp topology with 24.7 kOhm feedback resistors)
"""

import control
import numpy as np

s = control.tf("s")


def high_pass(R, C):
    return R * C * s / (1 + R * C * s)


def inverting_low_pass(Rin, Rf, Cf):
    return -(Rf / Rin) / (1 + Rf * Cf * s)


def ad620_gain(RG, R1=24.7e3):
    return 1 + 2 * R1 / RG


def mechanical_ss(M, D, K, B):
    """State space of ``M x'' + D x' + K x = B u`` with state [x, x'] and output [x, x']."""
    M, D, K, B = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K, B))
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ D]])
    Bs = np.vstack([np.zeros((n, B.shape[1])), Minv @ B])
    return control.ss(A, Bs, np.eye(2 * n), np.zeros((2 * n, B.shape[1])))


def speaker_tf(p, encoder=None):
    """Command voltage -> (cone displacement, base displacement[, read-head displacement]) in m/V.

    ``p``: Speaker parameters; ``encoder``: EncoderSlide parameters or None (detached).
    Degrees of freedom: cone, base[, carriage]. The coil current follows the command through
    the first-order current loop: i = Ka wb / (s + wb) u.
    """
    kc, dc, km, dm = p["k_susp"], p["d_susp"], p["k_mount"], p["d_mount"]
    M = [[p["m_cone"], 0], [0, p["m_base"]]]
    K = [[kc, -kc], [-kc, kc + km]]
    D = [[dc, -dc], [-dc, dc + dm]]
    B = [[p["Bl"]], [-p["Bl"]]]
    if encoder is not None:
        kj, dj, ds = encoder["k_joint"], encoder["d_joint"], encoder["d_slide"]
        M = [[M[0][0], 0, 0], [0, M[1][1], 0], [0, 0, encoder["m_slide"]]]
        K = [[kc + kj, -kc, -kj], [-kc, kc + km, 0], [-kj, 0, kj]]
        D = [[dc + dj, -dc, -dj], [-dc, dc + dm, 0], [-dj, 0, dj + ds]]
        B = [[p["Bl"]], [-p["Bl"]], [0]]
    mech = mechanical_ss(M, D, K, B)  # force per ampere
    wb = 2 * np.pi * p["f_bw"]
    current = p["Ka"] * wb / (s + wb)
    n = len(M)
    return [control.ss2tf(mech[i, 0]) * current for i in range(n)]
