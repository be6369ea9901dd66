"""Whether one model describes the whole record: the parts of the record fitted apart.

Eq. (3) is a linear, time-invariant model (section II-E fits one to a whole record). A plant
that changes during the record (a tendon relaxing, a loose mount) or responds differently to
larger commands (a hardening suspension) gives a fit of the whole record that is none of the
plants it saw, with standard errors that say nothing of it. So after the fit:

1. The record is split. When the excitation level (the input's RMS) of its thirds differs by a
   factor :data:`LEVEL_RATIO` or more, the parts are the thirds, each at its level (a
   linearity check); otherwise they are the two halves (a stationarity check).
2. The parts must be excited alike: when the input's power is distributed over the fit band
   differently (the largest difference of the cumulative distributions, a Kolmogorov-Smirnov
   distance, above :data:`SPECTRUM_DISTANCE`, as in a sweep, whose halves cover different
   frequencies), the parts cannot be compared and the note says so.
3. Each part is estimated and fitted as the whole was (the intersample behaviour and the
   delay as decided for the whole). A part that cannot be fitted leaves a note.
4. Each parameter p of Eq. (3) is compared between every two parts a, b:
   ``d = |p_a - p_b| / sqrt(se_a^2 + se_b^2)``. The parts differ when ``d >`` :data:`Z_LIMIT`
   and the relative difference exceeds :data:`FLOORS` (differences below those are within the
   accuracy asked of the method).

Differing halves: the plant changed, and the fit is refused naming ``allow_nonstationary``
(``--allow-nonstationary`` in the command), which accepts it. Differing levels: the FRF depends on the level,
reported in a note with the parameters per level. Either way the reported standard error of
each parameter becomes ``sqrt(se^2 + max_i (p_i - p)^2)``, so that the uncertainty covers
every part's value.
"""

from __future__ import annotations

import numpy as np

from tendonvib.errors import ConfigError, IdentificationError, RecordingError

__all__ = ["check"]

#: Ratio of the largest to the smallest RMS input of the thirds above which the level varies.
LEVEL_RATIO = 1.25
#: Largest Kolmogorov-Smirnov distance of the parts' input spectra in the band for a comparison.
SPECTRUM_DISTANCE = 0.2
#: Parts differ beyond this many combined standard errors ...
Z_LIMIT = 5.0
#: ... and by more than these relative differences.
FLOORS = {"K": 0.02, "zeta": 0.04, "wn_rad_s": 0.01}
NAMES = {"K": "K", "zeta": "zeta", "wn_rad_s": "wn"}


def split(u: np.ndarray) -> tuple[str, list[slice], list[float]]:
    """``("levels", thirds, RMS)`` when the level varies, else ``("halves", halves, RMS)``."""
    n = u.size
    thirds = [slice(i * (n // 3), (i + 1) * (n // 3)) for i in range(3)]
    levels = [float(np.std(u[s])) for s in thirds]
    if min(levels) > 0 and max(levels) / min(levels) >= LEVEL_RATIO:
        return "levels", thirds, levels
    halves = [slice(0, n // 2), slice(n // 2, 2 * (n // 2))]
    return "halves", halves, [float(np.std(u[s])) for s in halves]


def spectrum_distance(u: np.ndarray, parts: list[slice], fs: float, band_hz) -> float:
    """The largest Kolmogorov-Smirnov distance between the parts' input power distributions
    over the band (0: alike, 1: disjoint)."""
    cumulative = []
    for s in parts:
        x = u[s] - np.mean(u[s])
        f = np.fft.rfftfreq(x.size, 1 / fs)
        p = np.abs(np.fft.rfft(x)) ** 2
        p = p[(f >= band_hz[0]) & (f <= band_hz[1])]
        if not p.size or p.sum() <= 0:
            return 1.0
        cumulative.append(np.cumsum(p) / p.sum())
    size = min(c.size for c in cumulative)
    return float(max(np.max(np.abs(a[:size] - b[:size])) for a in cumulative for b in cumulative))


def check(job, fit, run_job, allow_nonstationary: bool) -> tuple[list[str], dict]:
    """The notes of the check (module docstring) and its record for the report.

    Refuses a plant that changed unless ``allow_nonstationary``, and widens ``fit.stderr`` by the
    spread of the parts.

    Parameters
    ----------
    job : tendonvib.analysis.identify.Job
        The whole record's job, with what its fit decided (``Job.fixed``).
    fit : FitResult
        The whole record's fit; its ``stderr`` is widened in place when the parts differ.
    run_job : callable
        ``run_job(job, notes) -> (frf, fit, intersample)``, run on each part.
    allow_nonstationary : bool
        Accept halves that differ (their spread then enters the standard errors).

    Returns
    -------
    notes : list of str
        What the check found.
    record : dict
        ``mode`` (``"levels"`` or ``"halves"``), ``checked`` and, when checked, each part's
        times (s), input RMS and parameters with their standard errors.

    Raises
    ------
    IdentificationError
        If the halves differ and ``allow_nonstationary`` is false.
    """
    mode, parts, levels = split(job.u)
    record = {"mode": mode, "checked": False, "parts": []}
    what = "the excitation levels" if mode == "levels" else "the two halves"
    if job.settings.model_order is not None:
        return [f"{what} are not compared for a rational model (--order)"], record
    distance = spectrum_distance(job.u, parts, job.fs, job.settings.band_hz)
    if distance > SPECTRUM_DISTANCE:
        return [
            f"{what} of the record are not compared: the input's spectrum changes over the record (a sweep?; "
            f"distance {distance:.2g} > {SPECTRUM_DISTANCE:g}), so time-invariance and linearity are not checked"
        ], record
    fits = []
    for i, s in enumerate(parts):
        try:
            fits.append(run_job(job.but(u=job.u[s], y=job.y[s]), [])[1])
        except (IdentificationError, RecordingError, ConfigError) as exc:
            return [f"{what} of the record are not compared: part {i + 1} cannot be fitted alone ({exc})"], record
    record |= {"checked": True, "stderr_fit": dict(fit.stderr)}
    record["parts"] = [
        {"start_s": s.start / job.fs, "stop_s": s.stop / job.fs, "input_rms": level, **f.params, "stderr": f.stderr}
        for s, level, f in zip(parts, levels, fits, strict=True)
    ]
    differing = _differing(fits, fit)
    if not differing:
        agree = f"each parameter within {Z_LIMIT:g} standard errors or {_floors()}"
        return [f"{what} of the record agree ({agree})"], record
    table = "; ".join(_part_text(mode, s, level, f, job.fs) for s, level, f in zip(parts, levels, fits, strict=True))
    if mode == "halves" and not allow_nonstationary:
        raise IdentificationError(
            f"the plant changes over the record: {table} ({differing}); one model cannot describe it. Give "
            "allow_nonstationary=True to fit it anyway, the spread of the halves in its "
            "uncertainty, or identify each part apart"
        )
    _widen(fit, fits)
    if mode == "levels":
        return [f"the FRF depends on the excitation level (the plant is not linear): {table} ({differing}); "
                "the standard errors include the spread of the levels"], record  # fmt: skip
    return [f"the plant changes over the record (--allow-nonstationary): {table} ({differing}); the standard "
            "errors include the spread of the halves"], record  # fmt: skip


def _floors() -> str:
    return ", ".join(f"{100 * v:g} % in {NAMES[k]}" for k, v in FLOORS.items())


def _differing(fits: list, whole) -> str:
    """What differs between parts beyond the limits, as text ('' when nothing does)."""
    found = []
    for name, floor in FLOORS.items():
        worst = (0.0, 0.0)
        for a in fits:
            for b in fits:
                diff = abs(a.params[name] - b.params[name])
                se = np.hypot(a.stderr[name], b.stderr[name])
                d = diff / se if se > 0 else np.inf
                rel = diff / abs(whole.params[name])
                if d > Z_LIMIT and rel > floor and rel > worst[0]:
                    worst = (rel, d)
        if worst[0] > 0:
            found.append(f"{NAMES[name]} by {100 * worst[0]:.3g} %, {worst[1]:.3g} standard errors")
    return "; ".join(found)


def _part_text(mode: str, s: slice, level: float, f, fs: float) -> str:
    p = f.params
    where = f"input RMS {level:.3g}" if mode == "levels" else f"{s.start / fs:.3g}-{s.stop / fs:.3g} s"
    return f"{where}: K {p['K']:.5g}, zeta {p['zeta']:.4g}, wn {p['wn_rad_s']:.5g} rad/s"


def _widen(fit, fits: list) -> None:
    """Each standard error widened by the largest distance of a part's value from the fit's."""
    for name in FLOORS:
        spread = max(abs(f.params[name] - fit.params[name]) for f in fits)
        fit.stderr[name] = float(np.hypot(fit.stderr[name], spread))
