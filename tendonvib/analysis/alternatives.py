"""What a refused fit's message offers: the options tried before refusing, and the one that passes.

A fit of Eq. (3) that is not credible (:func:`tendonvib.analysis.fit.refuse_if_not_credible`)
names what failed. Before the refusal is raised, the options its message would suggest are
run through the whole pipeline, each alone, in this order: the other intersample behaviour
(``intersample``), a fitted delay (``delay=True``), a narrower fit band (``band_hz`` with its
upper end halved, then quartered; the paper fits 1-100 Hz, section II-E) and a rational model
of a higher order (``model_order=(0, 3)``, ``(2, 4)``: two modes; each also with ``delay=True``).
Only a refused residual is offered these (a resonance outside the data or at a bound has its
own advice in the message). An option passes when the
pipeline accepts its fit and the normalised residual is within what the noise explains:
at most ``max(0.02, 2 x noise residual)``, the test the delay is kept by. The refusal then
names the first that passes, with its residual, and the others that pass; that option, given,
gives that fit. When none passes, the refusal says so. The options are named as in Python
(``delay=True``); ``tendonvib identify`` shows its flags instead (``--delay``).
"""

from __future__ import annotations

import numpy as np

from tendonvib.errors import ConfigError, IdentificationError

__all__ = ["refusal"]

#: A residual is within what the noise explains at or below max(MISFIT, NOISE_FACTOR x noise).
MISFIT, NOISE_FACTOR = 0.02, 2.0
#: Rational orders tried, (numerator, denominator) degrees.
ORDERS = ((0, 3), (2, 4))


def within_noise(fit) -> tuple[bool, float]:
    """Whether the fit's residual is within what the noise explains, and that noise residual."""
    noise = fit.noise_residual if np.isfinite(fit.noise_residual) else 0.0
    return fit.residual <= max(MISFIT, NOISE_FACTOR * noise), noise


def candidates(job, refused) -> list[tuple[str, dict]]:
    """(the Python keywords, changes to the job's settings) for each alternative worth trying."""
    out: list[tuple[str, dict]] = []
    if job.settings.model_order is None:
        other = "bl" if refused.intersample == "zoh" else "zoh"
        out.append((f'intersample="{other}"', {"intersample": other}))
        if job.settings.delay is not True and "delay_s" not in refused.params:
            out.append(("delay=True", {"delay": True}))
    lo, hi = job.settings.band_hz
    for top in (hi / 2, hi / 4):
        if top > 4 * max(lo, job.fs / 2**20) and job.settings.weight_band_hz[0] < top:
            out.append((f"band_hz=({lo:g}, {top:g})", {"band_hz": (lo, top)}))
    if job.chain is None:
        for order in ORDERS:
            if job.settings.model_order is None or sum(order) > sum(job.settings.model_order):
                out.append((f"model_order={order}", {"model_order": order}))
                if job.settings.delay is not True:
                    out.append((f"model_order={order} and delay=True", {"model_order": order, "delay": True}))
    return out


def misfit(refused) -> bool:
    """Whether the refusal is of a residual the model does not explain (the alternatives are
    for that; a resonance outside the data or at a bound has its own advice)."""
    return any(problem.startswith("the normalised residual") for problem in refused.problems)


def refusal(exc: IdentificationError, job, run_job) -> IdentificationError:
    """``exc`` with the alternatives that pass (module docstring), if it refused a fit.

    Parameters
    ----------
    exc : IdentificationError
        The refusal; its ``fit`` attribute is the refused fit (without one, nothing is tried).
    job : tendonvib.analysis.identify.Job
        What the refused fit was run with.
    run_job : callable
        ``run_job(job, notes) -> (frf, fit, intersample)``, the pipeline each alternative is run
        through (:func:`tendonvib.analysis.identify.run_job`).

    Returns
    -------
    IdentificationError
        ``exc`` itself if it refused no residual; otherwise a new refusal naming the first
        alternative that passes, with its residual, and the others (or saying none does),
        with the refused fit as its ``fit``.
    """
    refused = getattr(exc, "fit", None)
    if refused is None or not misfit(refused):
        return exc
    passing = []
    for keyword, changes in candidates(job, refused):
        try:
            _, fit, _ = run_job(job.but(**changes), [])
        except (IdentificationError, ConfigError):
            continue
        ok, noise = within_noise(fit)
        if ok:
            passing.append((keyword, fit, noise))
    if not passing:
        tried = ", ".join(keyword for keyword, _ in candidates(job, refused)) or "none"
        error = IdentificationError(
            f"{exc}. No alternative tried brings the residual within what the noise explains (tried: {tried})"
        )
    else:
        keyword, fit, noise = passing[0]
        also = "; also " + ", ".join(p[0] for p in passing[1:]) if len(passing) > 1 else ""
        error = IdentificationError(
            f"{exc}. With {keyword} the fit passes: normalised residual {fit.residual:.3g}, "
            f"the noise explains {noise:.3g}{also}"
        )
    error.fit = refused
    return error
