"""Parametric fits of a frequency response with CasADi: Eq. (3) and general rational models.

The fit minimises the weighted complex output error

    J = sum_i w_i |G(j w_i; theta) - H_i|^2

over the frequencies of the fit band, with ``w_i = weight`` inside ``weight_band`` and 1
elsewhere (paper: 6 : 1 for 10-100 Hz). The problem is solved by IPOPT through CasADi, in
scaled variables (each parameter divided by its initial value), from initial values given by
a linear Levy fit refined by Sanathanan-Koerner iterations (the equation error
``B(s) - H A(s)`` weighted by ``1 / |A_prev(s)|``), in a frequency-normalised basis.

Standard errors come from the Jacobian of the residual at the optimum,
``cov = s^2 (J^T J)^-1`` with ``s^2 = J / (2 m - p)`` for m complex points and p parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np

from tendonvib.analysis.frf import FRF
from tendonvib.errors import TendonvibError


@dataclass
class FitResult:
    """A fitted model.

    ``params``: for Eq. (3) ``K`` (output unit per input unit), ``zeta`` (-), ``wn_rad_s``
    (rad/s); for a rational model ``b0..bm`` and ``a0..a(n-1)`` (``B(s) / A(s)``, A monic,
    coefficients of ascending powers of s); ``delay_s`` when a delay is fitted.
    ``residual``: sqrt(sum w |G - H|^2 / sum w |H|^2), the normalised fit error.
    """

    model: control.TransferFunction
    params: dict[str, float]
    stderr: dict[str, float]
    residual: float
    delay_s: float = 0.0
    f_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """G(j 2 pi f) exp(-j 2 pi f delay), complex."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        return np.atleast_1d(np.squeeze(self.model(s))) * np.exp(-s * self.delay_s)

    def peak_and_bandwidth_hz(self, f_max_hz: float = 500.0, n: int = 100000) -> tuple[float, float]:
        """Resonance (frequency of the largest |G|, Hz) and -3 dB bandwidth (first frequency where
        |G| < |G(0)| / sqrt(2), Hz; NaN if none up to ``f_max_hz``), on a grid of ``n`` points."""
        f = np.linspace(0.01, f_max_hz, n)
        g = np.abs(self.response(f))
        below = np.flatnonzero(g < g[0] / np.sqrt(2))
        return float(f[np.argmax(g)]), float(f[below[0]]) if below.size else float("nan")


def _weights(f: np.ndarray, weight_band: tuple[float, float] | None, weight: float) -> np.ndarray:
    w = np.ones_like(f)
    if weight_band is not None:
        w[(f >= weight_band[0]) & (f <= weight_band[1])] = weight
    return w


def _select(frf: FRF | tuple, band: tuple[float, float] | None):
    f, H = (frf.f_hz, frf.H) if isinstance(frf, FRF) else (np.asarray(frf[0], float), np.asarray(frf[1], complex))
    if f.shape != H.shape:
        raise TendonvibError("fit: frequencies and response differ in length")
    m = np.isfinite(H) & (f > 0)
    if band is not None:
        m &= (f >= band[0]) & (f <= band[1])
    if np.count_nonzero(m) < 3:
        raise TendonvibError(f"fit: fewer than 3 usable frequencies in the band {band} Hz")
    return f[m], H[m]


def levy_sk(
    f_hz: np.ndarray, H: np.ndarray, n_num: int, n_den: int, weights: np.ndarray, iterations: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Linear initial fit of ``B(s)/A(s)`` (A monic): Levy, then Sanathanan-Koerner iterations.

    Returns ascending coefficients ``b`` (n_num + 1) and ``a`` (n_den + 1, a[-1] = 1).
    """
    w0 = 2 * np.pi * np.max(f_hz)
    x = 1j * 2 * np.pi * f_hz / w0  # normalised s
    sk = np.ones_like(H)
    for _ in range(iterations):
        cols = [x**k for k in range(n_num + 1)] + [-H * x**k for k in range(n_den)]
        A = np.column_stack(cols) * (np.sqrt(weights) / np.abs(sk))[:, None]
        rhs = H * x**n_den * np.sqrt(weights) / np.abs(sk)
        M = np.vstack([A.real, A.imag])
        v = np.concatenate([rhs.real, rhs.imag])
        theta, *_ = np.linalg.lstsq(M, v, rcond=None)
        b_t, a_t = theta[: n_num + 1], np.append(theta[n_num + 1 :], 1.0)
        sk = np.polyval(a_t[::-1], x)
    # back to s: coefficient of s^k is c_k / w0^k; then make A monic in s
    b = b_t / w0 ** np.arange(n_num + 1)
    a = a_t / w0 ** np.arange(n_den + 1)
    return b / a[-1], a / a[-1]


def _solve(residual_fn, x0: np.ndarray):
    x = ca.MX.sym("x", x0.size)
    r = residual_fn(x)
    nlp = {"x": x, "f": 0.5 * ca.sumsqr(r)}
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.tol": 1e-14,
        "ipopt.acceptable_tol": 1e-12,
        "ipopt.max_iter": 500,
        "ipopt.sb": "yes",
    }
    solver = ca.nlpsol("fit", "ipopt", nlp, opts)
    sol = solver(x0=x0)
    status = solver.stats()["return_status"]
    # with measured data the cost stops decreasing at the noise level before IPOPT's tight
    # tolerance is met; that is a converged fit, not a failure
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small"):
        raise TendonvibError(f"fit: the optimiser failed ({status})")
    x_opt = np.array(sol["x"]).ravel()
    jacobian = ca.Function("residual_jacobian", [x], [r, ca.jacobian(r, x)])
    r_opt, J = (np.array(v) for v in jacobian(x_opt))
    return x_opt, r_opt.ravel(), J


def _stderr(r: np.ndarray, J: np.ndarray, scale: np.ndarray) -> np.ndarray:
    dof = max(r.size - J.shape[1], 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(J.T @ J)
    return np.sqrt(np.clip(np.diag(cov), 0, None)) * np.abs(scale)


def fit_second_order(
    frf: FRF | tuple,
    band: tuple[float, float] | None = (1.0, 100.0),
    weight_band: tuple[float, float] | None = (10.0, 100.0),
    weight: float = 6.0,
    delay: bool = False,
) -> FitResult:
    """Fit Eq. (3), ``G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2)``, to an FRF.

    Parameters
    ----------
    frf : FRF or (f_hz, H)
        The estimate (e.g. from :func:`tendonvib.analysis.frf.h1`).
    band : (f_min, f_max), Hz
        Frequencies used (paper: the 1-100 Hz multisine band).
    weight_band : (f_min, f_max), Hz
        Where the weight applies (paper: 10-100 Hz).
    weight : float
        Weight inside ``weight_band`` relative to 1 outside (paper: 6).
    delay : bool
        Also fit a pure delay ``exp(-s tau)``.
    """
    f, H = _select(frf, band)
    w = _weights(f, weight_band, weight)
    b, a = levy_sk(f, H, 0, 2, w)
    wn0 = np.sqrt(abs(a[0]))
    theta0 = np.array([b[0] / a[0], max(a[1] / (2 * wn0), 1e-3), wn0])
    names = ["K", "zeta", "wn_rad_s"]
    if delay:
        theta0 = np.append(theta0, 1e-4)
        names.append("delay_s")
    om, sw = ca.DM(2 * np.pi * f), ca.DM(np.sqrt(w))
    h_re, h_im = ca.DM(H.real), ca.DM(H.imag)

    def residual(x):
        K, z, wn = theta0[0] * x[0], theta0[1] * x[1], theta0[2] * x[2]
        tau = theta0[3] * x[3] if delay else 0.0
        den_re, den_im = wn**2 - om**2, 2 * z * wn * om
        d = den_re**2 + den_im**2
        g_re, g_im = K * wn**2 * den_re / d, -K * wn**2 * den_im / d
        c, sn = ca.cos(om * tau), ca.sin(om * tau)
        return ca.vertcat(sw * (g_re * c + g_im * sn - h_re), sw * (g_im * c - g_re * sn - h_im))

    x, r, J = _solve(residual, np.ones(theta0.size))
    theta = theta0 * x
    se = _stderr(r, J, theta0)
    model = control.tf([theta[0] * theta[2] ** 2], [1.0, 2 * theta[1] * theta[2], theta[2] ** 2])
    result = FitResult(
        model,
        dict(zip(names, map(float, theta), strict=True)),
        dict(zip(names, map(float, se), strict=True)),
        0.0,
        float(theta[3]) if delay else 0.0,
        f,
        w,
    )
    result.residual = float(np.sqrt(np.sum(w * np.abs(result.response(f) - H) ** 2) / np.sum(w * np.abs(H) ** 2)))
    return result


def fit_rational(
    frf: FRF | tuple,
    n_num: int,
    n_den: int,
    band: tuple[float, float] | None = (1.0, 100.0),
    weight_band: tuple[float, float] | None = (10.0, 100.0),
    weight: float = 6.0,
    delay: bool = False,
) -> FitResult:
    """Fit ``B(s) / A(s)`` with ``deg B = n_num``, ``deg A = n_den`` (A monic), optionally times a delay.

    Same options as :func:`fit_second_order`.
    """
    if n_den < 1 or n_num < 0 or n_num > n_den:
        raise TendonvibError(f"fit: need 0 <= n_num <= n_den and n_den >= 1, got ({n_num}, {n_den})")
    f, H = _select(frf, band)
    w = _weights(f, weight_band, weight)
    b0, a0 = levy_sk(f, H, n_num, n_den, w)
    theta0 = np.concatenate([b0, a0[:-1]])
    names = [f"b{k}" for k in range(n_num + 1)] + [f"a{k}" for k in range(n_den)]
    if delay:
        theta0 = np.append(theta0, 1e-4)
        names.append("delay_s")
    scale = np.where(np.abs(theta0) > 0, theta0, 1.0)
    om, sw = ca.DM(2 * np.pi * f), ca.DM(np.sqrt(w))
    h_re, h_im = ca.DM(H.real), ca.DM(H.imag)
    powers_re = [ca.DM((1j**k).real * (2 * np.pi * f) ** k) for k in range(n_den + 1)]
    powers_im = [ca.DM((1j**k).imag * (2 * np.pi * f) ** k) for k in range(n_den + 1)]

    def residual(x):
        th = [scale[i] * x[i] for i in range(theta0.size)]
        b, a = th[: n_num + 1], [*th[n_num + 1 : n_num + 1 + n_den], 1.0]
        tau = th[-1] if delay else 0.0
        nb_re = sum(b[k] * powers_re[k] for k in range(len(b)))
        nb_im = sum(b[k] * powers_im[k] for k in range(len(b)))
        na_re = sum(a[k] * powers_re[k] for k in range(len(a)))
        na_im = sum(a[k] * powers_im[k] for k in range(len(a)))
        d = na_re**2 + na_im**2
        g_re, g_im = (nb_re * na_re + nb_im * na_im) / d, (nb_im * na_re - nb_re * na_im) / d
        c, sn = ca.cos(om * tau), ca.sin(om * tau)
        return ca.vertcat(sw * (g_re * c + g_im * sn - h_re), sw * (g_im * c - g_re * sn - h_im))

    x, r, J = _solve(residual, theta0 / scale)
    theta = scale * x
    se = _stderr(r, J, scale)
    b, a = theta[: n_num + 1], np.append(theta[n_num + 1 : n_num + 1 + n_den], 1.0)
    model = control.tf(b[::-1], a[::-1])
    result = FitResult(
        model,
        dict(zip(names, map(float, theta), strict=True)),
        dict(zip(names, map(float, se), strict=True)),
        0.0,
        float(theta[-1]) if delay else 0.0,
        f,
        w,
    )
    result.residual = float(np.sqrt(np.sum(w * np.abs(result.response(f) - H) ** 2) / np.sum(w * np.abs(H) ** 2)))
    return result
