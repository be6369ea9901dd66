"""How the command behaved between its samples, decided from the data (``intersample="auto"``).

Eq. (3) is fitted either as the zero-order-hold equivalent of the continuous model at the
data's rate (``"zoh"``: exact for a command a DAC holds between samples, the paper's
experiment, section II-E) or as the continuous model itself (``"bl"``: exact for a
band-limited input, such as a measured command sampled by an ADC behind an anti-alias filter).
The two differ by about half a sample of delay and the hold's sinc droop: at 500 Hz, 1-2 % in
wn and more in zeta when the wrong one is fitted. :func:`choose` decides, in two steps:

1. Staircase. The fraction of consecutive input samples that repeat exactly: a DAC updated
   slower than the recording (or a held command recorded digitally) repeats most of them, a
   band-limited signal sampled by an ADC none. At or above :data:`STAIRCASE_FRACTION` the
   command is held: ``"zoh"``.
2. Both models fitted to the same estimate (with the delay setting given; with ``delay=None``
   both without a delay, and both with one when neither fits within what the noise explains).
   With the normalised residuals r_zoh and r_bl over m complex bins, the statistic

       S = (r_zoh^2 - r_bl^2) / (min(r_zoh, r_bl)^2 / (2 m - 3))

   is the cost one model loses to the other in units of the better one's residual variance
   per degree of freedom (a likelihood-ratio statistic of two non-nested models with the same
   number of parameters). ``S > +SEPARATION`` chooses ``"bl"``, ``S < -SEPARATION`` ``"zoh"``;
   in between the data do not tell them apart (noise covers the half-sample difference, as at
   high rates), and ``"zoh"``, the paper's DAC-driven experiment, is kept, with the two fits'
   parameters in the note and their difference in its standard errors. :data:`SEPARATION` is
   25, a one-degree chi-square at five standard deviations (5^2).

The note says which was chosen and why: the statistic and its threshold.
"""

from __future__ import annotations

import numpy as np

from tendonvib.errors import IdentificationError

__all__ = ["SEPARATION", "choose", "repeated_fraction", "separation"]

#: Fraction of repeated consecutive samples at or above which the command is a staircase.
STAIRCASE_FRACTION = 0.5
#: |S| above which one model is chosen over the other (see the module docstring).
SEPARATION = 25.0
#: A comparison without a delay is repeated with one when both residuals exceed this and
#: twice what the noise explains (as the pipeline's own delay test, :mod:`tendonvib.analysis.identify`).
MISFIT = 0.02


def repeated_fraction(u: np.ndarray) -> float:
    """The fraction of consecutive samples of ``u`` that are equal (0 to 1).

    Parameters
    ----------
    u : numpy.ndarray
        The input samples, any unit.

    Returns
    -------
    float
        The fraction, 0 to 1.

    Examples
    --------
    >>> import numpy as np
    >>> repeated_fraction(np.array([1.0, 1.0, 2.0, 2.0, 2.0]))
    0.75
    """
    return float(np.count_nonzero(np.diff(u) == 0) / max(u.size - 1, 1))


def separation(r_zoh: float, r_bl: float, bins: int) -> float:
    """The statistic S of the module docstring: > 0 when the continuous model fits better.

    Parameters
    ----------
    r_zoh, r_bl : float
        Normalised residuals of the hold-equivalent and the continuous fits, -.
    bins : int
        Complex frequency bins ``m`` both were fitted to.

    Returns
    -------
    float
        ``S = (r_zoh^2 - r_bl^2) / (min(r_zoh, r_bl)^2 / (2 m - 3))``, -.

    Examples
    --------
    >>> separation(0.01, 0.01, 100)
    0.0
    """
    best = max(min(r_zoh, r_bl), 1e-300)
    return float((r_zoh**2 - r_bl**2) / (best**2 / max(2 * bins - 3, 1)))


def choose(u: np.ndarray, fit_to, delay: bool | None) -> tuple[str, str, dict]:
    """The intersample behaviour of the input ``u``, decided in the module docstring's two steps.

    Parameters
    ----------
    u : numpy.ndarray
        The input samples, any unit.
    fit_to : callable
        ``fit_to(intersample, with_delay, start=None)`` fits Eq. (3) to the estimate without
        refusing (a :class:`~tendonvib.analysis.fit.FitResult`), from ``start`` (zeta, wn in
        rad/s) if given.
    delay : bool or None
        The delay setting: fitted (True), not (False), or either (None: both without, and both
        with one when neither fits within what the noise explains).

    Returns
    -------
    intersample : str
        ``"zoh"`` or ``"bl"``.
    note : str
        Which was chosen and why: the statistic and its threshold.
    spread : dict
        Empty unless the data do not tell the two apart: then the difference of the two fits'
        ``K``, ``zeta`` and ``wn_rad_s``, for the standard errors to include.
    """
    q = repeated_fraction(u)
    if q >= STAIRCASE_FRACTION:
        return (
            "zoh",
            (
                f"intersample auto: zoh, the input is a staircase ({100 * q:.3g} % of consecutive samples repeat, "
                f"threshold {100 * STAIRCASE_FRACTION:g} %)"
            ),
            {},
        )
    fits = _both(fit_to, bool(delay))
    if fits is None:
        return "zoh", "intersample auto: zoh, the paper's held command (the two models could not both be fitted)", {}
    if delay is None and min(_misfit(f) for f in fits.values()) > 0:
        with_delay = _both(fit_to, True)
        fits = with_delay if with_delay is not None else fits
    zoh, bl = fits["zoh"], fits["bl"]
    s = separation(zoh.residual, bl.residual, zoh.f_hz.size)
    residuals = f"normalised residuals {zoh.residual:.3g} (zoh) and {bl.residual:.3g} (bl)"
    if s > SEPARATION:
        why = "the input is band-limited (a sampled continuous signal): the continuous model fits better"
        return "bl", f"intersample auto: bl, {why}: {residuals}, S = {s:.3g} > {SEPARATION:g}", {}
    if s < -SEPARATION:
        why = "the input is held between samples (a DAC's staircase): the hold equivalent fits better"
        return "zoh", f"intersample auto: zoh, {why}: {residuals}, S = {s:.3g} < -{SEPARATION:g}", {}
    spread = ", ".join(f"{name} {zoh.params[name]:.5g} or {bl.params[name]:.5g}" for name in ("K", "zeta", "wn_rad_s"))
    return (
        "zoh",
        (
            f"intersample auto: zoh, the paper's held command; the data do not tell it from a band-limited input "
            f"({residuals}, |S| = {abs(s):.3g} <= {SEPARATION:g}; {spread}; the standard errors include the "
            'difference; intersample="bl" to fit the other)'
        ),
        {name: abs(zoh.params[name] - bl.params[name]) for name in ("K", "zeta", "wn_rad_s")},
    )


def _both(fit_to, with_delay: bool) -> dict | None:
    """Both models' fits, or None if either cannot be fitted: the hold equivalent from every
    start, the continuous model from the hold equivalent's (zeta, wn) (the two differ by about
    half a sample)."""
    try:
        zoh = fit_to("zoh", with_delay)
        return {"zoh": zoh, "bl": fit_to("bl", with_delay, (zoh.params["zeta"], zoh.params["wn_rad_s"]))}
    except IdentificationError:
        return None


def _misfit(fit) -> float:
    """How far the residual exceeds both :data:`MISFIT` and twice the noise (0: it does not)."""
    noise = fit.noise_residual if np.isfinite(fit.noise_residual) else 0.0
    return max(0.0, fit.residual - max(MISFIT, 2 * noise))
