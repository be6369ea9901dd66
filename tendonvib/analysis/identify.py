"""The identification pipeline of section II-E for a recording: read, estimate the FRF, fit
Eq. (3) to what was recorded, check the fit, report. Used by ``tendonvib identify`` and from
Python alike.

What is fitted depends on the output channel:

- a displacement (m, mm, µm, or a unit not given): Eq. (3) itself, K in output unit per
  input unit;
- an acceleration (g, m/s², mm/s², µm/s²): ``s^2 G(s)`` times the unit conversion, directly on
  the acceleration FRF (no integration, so no integrator response to bias it); K in m per
  input unit for g and m/s², in mm for mm/s²;
- an integrated displacement with ``chain="analog"`` or ``"digital"``: ``G(s) H_chain``, with
  the integrator circuit or the digital integrator divided out analytically
  (:mod:`tendonvib.analysis.chain`), K in the channel's length unit per input unit.

How the input behaved between samples is decided from the data (``intersample="auto"``, the
default; :mod:`tendonvib.analysis.intersample`), with a note saying which and why: ``"zoh"``,
held by a DAC (the hold equivalent of Eq. 3, exact for a DAC-driven experiment at any rate),
or ``"bl"``, band-limited (the continuous response, exact for an input sampled by an ADC
behind an anti-alias filter); either can be given. An acceleration responds to the held command
at once, so it matters whether sample k is taken just before or just after the command of
instant k takes effect (``sampled``; ``"auto"``, the default, fits both and keeps the better).

Resolution. A Welch estimate smooths the FRF over about one line spacing, which widens a
lightly damped peak: zeta comes out high by about (df / B)^2 / 2 for a line spacing df and the
half-power bandwidth B = 2 zeta fn (measured on noise-free data: +0.8 % at df = B/8, +2.8 %
at B/4, +8.5 % at B/2). When the segment length is derived from the record and the fit gives
df > B / 8, segments are doubled (down to :data:`MIN_AVERAGES_RESOLVED` averages) and the fit
repeated; a final df > B / 4 is refused. The standard error of zeta includes that bias,
zeta (df / B)^2 / 2. A period-synchronous estimate has no such smoothing.

Delay. A lab's DAQ delays the output against the command (anti-alias filters, an ADC's
pipeline): a fraction of a millisecond biases wn and zeta by percents while the fit still looks
good. With ``delay=None`` (the default) a fit whose normalised residual exceeds 0.02 and twice
what the noise explains is repeated with a delay, which is kept, with a note, when it at
least halves the residual and brings it below 0.02 (or twice the noise, if larger);
``delay=True`` always fits one, ``False`` never.

One model for the record. After the fit, the record's halves (or its thirds, where the input's
level varies) are fitted apart and compared (:mod:`tendonvib.analysis.stationarity`): a plant
that changed is refused unless ``allow_nonstationary``, a level-dependent FRF is reported, and
either way the standard errors include the parts' spread.

Refusals. Before a misfit is refused, the options its message suggests are tried and the one
that passes is named with its residual (:mod:`tendonvib.analysis.alternatives`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tendonvib import units as _units
from tendonvib.analysis import alternatives, stationarity
from tendonvib.analysis import intersample as _intersample
from tendonvib.analysis.chain import CHAINS, MeasurementChain, acceleration_chain, chain_for, is_chain_file
from tendonvib.analysis.fit import FitResult, fit_rational, fit_second_order, refuse_if_not_credible
from tendonvib.analysis.frf import FRF, MIN_AVERAGES, estimate_frf, h1, record_averages
from tendonvib.analysis.recordings import check_magnitude, read_recording, uniform_signals
from tendonvib.analysis.settings import INTERSAMPLE_OPTIONS, IdentifySettings
from tendonvib.channels import Channels
from tendonvib.checks import boolean, real, suggestion, text
from tendonvib.errors import ConfigError, IdentificationError, RecordingError
from tendonvib.files import write_json

__all__ = ["INTERSAMPLE_OPTIONS", "Identification", "IdentifySettings", "identify", "identify_signals", "write_json"]

#: Fewest equivalent averages a longer Welch segment may leave when the resonance needs it.
MIN_AVERAGES_RESOLVED = 4.0
#: Line spacing, as a fraction of the half-power bandwidth 2 zeta fn, aimed at (zeta high by
#: about 1 %) and the largest accepted (about 3 %); see the module docstring.
RESOLVED_FRACTION, MAX_RESOLUTION_FRACTION = 1 / 8, 1 / 4
#: Kinds of output unit identify fits (a velocity is not one: Eq. 3 is a displacement's).
OUTPUT_KINDS = ("length", "acceleration", "voltage", "dimensionless")
#: A fit is tried with a delay when its normalised residual exceeds both (``delay=None``).
DELAY_MISFIT, DELAY_NOISE_FACTOR = 0.02, 2.0


@dataclass
class Identification:
    """Result of :func:`identify`: the fit of the plant, the FRF estimate, and what was assumed.

    Parameters
    ----------
    fit : FitResult
        The fit of the plant.
    frf : FRF
        The FRF estimate it was fitted to.
    fs_hz : float
        Sampling rate of the data, Hz.
    input_name, output_name : str
        The columns identified.
    units : str
        The unit of ``K`` (output unit per input unit).
    settings : dict
        The settings used.
    output_kind : str
        What the output measures (e.g. ``"displacement"``).
    notes : list of str
        What was assumed or decided on the way.
    """

    fit: FitResult
    frf: FRF
    fs_hz: float
    input_name: str
    output_name: str
    units: str
    settings: dict
    output_kind: str = "displacement"
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        """The JSON report: K (``K_unit``), zeta, wn (rad/s), fn (Hz), standard errors, quality, settings."""
        p, se = self.fit.params, self.fit.stderr
        out: dict[str, Any] = {k: p[k] for k in p}
        if "wn_rad_s" in p:
            out["fn_hz"] = p["wn_rad_s"] / (2 * np.pi)
        f = self.fit.f_hz
        band = self.frf.band(*self.settings["band_hz"])
        out |= {
            "K_unit": self.units,
            "stderr": dict(se),
            "residual": self.fit.residual,
            "noise_residual": self.fit.noise_residual if np.isfinite(self.fit.noise_residual) else None,
            "mean_coherence_in_band": float(np.mean(band.coherence)) if band.f_hz.size else None,
            "bins_fitted": int(f.size),
            "data_band_hz": [float(f.min()), float(f.max())],
            "optimiser": self.fit.status,
            "output_kind": self.output_kind,
            "estimator": {
                "method": self.frf.method,
                "window": self.frf.window,
                "nperseg": self.frf.nperseg,
                "n_segments": self.frf.n_segments,
                "n_averages": self.frf.n_averages,
                "frequency_resolution_hz": self.frf.resolution_hz,
            },
            "n_segments": self.frf.n_segments,
            "n_averages": self.frf.n_averages,
            "frequency_resolution_hz": self.frf.resolution_hz,
            "fs_hz": self.fs_hz,
            "input": self.input_name,
            "output": self.output_name,
            "notes": list(self.notes),
            "settings": self.settings,
        }
        if self.fit.chain is not None:
            out["chain"] = self.fit.chain.describe()
        return out


def _k_unit(kind: str, out_unit: _units.Unit, in_unit: _units.Unit) -> str:
    denominator = in_unit.name or "input unit"
    if kind == "acceleration":
        numerator = out_unit.length if out_unit.known else "output unit·s²"
    elif out_unit.kind == "length":
        numerator = out_unit.name
    else:
        numerator = out_unit.name or "output unit"
    return f"{numerator}/{denominator}"


def _nyquist_checked(band_hz: tuple[float, float], fs: float) -> None:
    """Refuse a fit band that reaches the data's Nyquist frequency ``fs / 2`` (Hz)."""
    if not band_hz[1] < fs / 2:
        raise ConfigError(
            f"fit band (band_hz) {band_hz[0]:g}-{band_hz[1]:g} Hz reaches the data's Nyquist frequency {fs / 2:g} Hz"
            + (" (a time column in ms or µs? name its unit in the header, e.g. 'time [ms]')" if fs < 1000 else "")
        )


def identify_signals(
    u: np.ndarray,
    y: np.ndarray,
    fs_hz: float,
    *,
    settings: IdentifySettings | None = None,
    input_unit: str | None = None,
    output_unit: str | None = None,
    output_kind: str | None = None,
    chain: str | MeasurementChain = "none",
    config: dict | None = None,
    config_file: str | None = None,
    input_name: str = "input",
    output_name: str = "output",
    **options,
) -> Identification:
    """Identify Eq. (3) from sampled input ``u`` and output ``y`` (the core of :func:`identify`).

    Parameters
    ----------
    u, y : array_like
        The input (e.g. the command, V) and the output (a displacement, an acceleration or an
        integrated displacement), 1-D, sampled together at ``fs_hz``.
    fs_hz : float
        Sampling rate (Hz).
    settings : IdentifySettings, optional
        The options of the estimate and of the fit (default: ``IdentifySettings()``, the
        paper's section II-E where it gives one).
    input_unit, output_unit : str, optional
        The signals' units (V, mm, g, m/s², ...); an output in an acceleration unit is fitted as
        ``s^2 G(s)``. Default: none (K in output unit per input unit).
    output_kind : ``"displacement"`` or ``"acceleration"``, optional
        What the output is; default: from ``output_unit``.
    chain : ``"none"``, ``"analog"``, ``"digital"`` or MeasurementChain
        Divide out the integrator chain of an integrated displacement, built from ``config``,
        the run configuration stored in ``config_file``, or the Modelica start values.
    config : dict, optional
        A run's configuration (the rig's component values, the DAQ rate), for ``chain``.
    config_file : str, optional
        The file ``config`` was stored in (named by errors and the report's provenance).
    input_name, output_name : str
        The signals' names, as errors and the report name them.
    **options
        Fields of :class:`~tendonvib.analysis.settings.IdentifySettings` to change (e.g.
        ``band_hz=(1, 80)``, ``delay=True``), applied to ``settings``.

    Returns
    -------
    Identification
        The fit, the FRF estimate and what was assumed (``summary()`` is the JSON report).

    Raises
    ------
    ConfigError
        An option out of range or of the wrong type, named as in Python.
    RecordingError
        A signal that is not a 1-D array of finite real numbers, or a record too short.
    IdentificationError
        Data that cannot support Eq. (3), or a fit that is not credible.

    Examples
    --------
    >>> import numpy as np, scipy.signal
    >>> from tendonvib.analysis.identify import identify_signals
    >>> fs = 2000.0
    >>> u = np.random.default_rng(0).standard_normal(2**15)
    >>> plant = scipy.signal.cont2discrete(([-0.68 * 80.0**2], [1, 40.0, 80.0**2]), 1 / fs)
    >>> y = scipy.signal.dlsim((plant[0].ravel(), plant[1], 1 / fs), u)[1].ravel()
    >>> result = identify_signals(u, y, fs, output_unit="mm", input_unit="V", band_hz=(1, 100))
    >>> round(result.fit.params["wn_rad_s"])
    80
    """
    settings = IdentifySettings.given(settings, "identify_signals()", options)
    fs = real("sampling rate (fs_hz)", fs_hz, positive=True, unit="Hz")
    _nyquist_checked(settings.band_hz, fs)
    u, y = _samples(input_name, u), _samples(output_name, y)
    units = (input_unit, output_unit)
    return _identified(u, y, fs, settings, units, output_kind, chain, (config, config_file), (input_name, output_name))


def _identified(u, y, fs: float, settings: IdentifySettings, units, output_kind, chain, config, names):
    """:func:`identify_signals` once its arguments are checked: ``units`` (input, output),
    ``config`` (the run's configuration, its file), ``names`` (input, output)."""
    (input_unit, output_unit), (input_name, output_name) = units, names
    _kinds_checked(input_unit, output_unit)
    out_u, in_u = _units.parse_unit(output_unit), _units.parse_unit(input_unit)
    _units.check_kind("input_unit", in_u, ("voltage", "length", "acceleration"))
    output_kind = _output_kind(output_kind, out_u)
    _check_record(u, y, input_name, output_name, settings.nperseg)
    notes: list[str] = []
    chain_obj, out_u = _chain(chain, output_kind, out_u, fs, config, output_name, notes)
    job = Job(u, y, fs, settings, chain_obj, input_name)
    try:
        frf, fit, used = run_job(job, notes)
    except IdentificationError as exc:
        raise alternatives.refusal(exc, job, run_job) from None
    checked, parts = stationarity.check(job.fixed(used, fit), fit, run_job, settings.allow_nonstationary)
    notes += checked
    report = _settings(job, output_kind, fit, used)
    report |= {"allow_nonstationary": settings.allow_nonstationary, "parts": parts}
    units = _k_unit(output_kind, out_u, in_u)
    return Identification(fit, frf, fs, input_name, output_name, units, report, output_kind, notes)


def _settings(job: Job, output_kind: str, fit: FitResult, used: str) -> dict:
    """The report's ``settings``: what was asked and what was decided (``intersample``: used)."""
    chain, s = job.chain, job.settings
    return {
        "output_kind": output_kind,
        **job.estimator,
        "band_hz": [float(b) for b in s.band_hz],
        "weight_band_hz": [float(b) for b in s.weight_band_hz],
        "weight": s.weight,
        "variance_weights": s.variance_weights,
        "intersample": used,
        "intersample_given": s.intersample,
        "sampled": fit.sampled,
        "model_order": list(s.model_order) if s.model_order else [0, 2],
        "delay": "delay_s" in fit.params,
        "chain": chain.name if chain is not None and chain.name != "acceleration" else "none",
        "wn_range_hz": list(s.wn_range_hz) if s.wn_range_hz else None,
        "max_residual": s.max_residual,
    }


@dataclass(frozen=True)
class Job:
    """What one estimate and fit is run with: the signals (``fs``, Hz), the settings (whose
    ``intersample`` may be ``"auto"``), the measurement chain, and a start for the optimiser."""

    u: np.ndarray
    y: np.ndarray
    fs: float
    settings: IdentifySettings
    chain: MeasurementChain | None
    input_name: str
    start: tuple[float, float] | None = None

    @property
    def estimator(self) -> dict:
        """The options of :func:`~tendonvib.analysis.frf.estimate_frf` from the settings."""
        s = self.settings
        return dict(periodic=s.periodic, nperseg=s.nperseg, overlap=s.overlap, window=s.window,
                    resolution_hz=s.resolution_hz)  # fmt: skip

    def but(self, **changes) -> Job:
        """This job with some settings (fields of :class:`IdentifySettings`) or signals changed."""
        names = set(IdentifySettings.names())
        settings = self.settings.but(**{k: v for k, v in changes.items() if k in names})
        return replace(self, settings=settings, **{k: v for k, v in changes.items() if k not in names})

    def fixed(self, intersample: str, fit: FitResult) -> Job:
        """This job with what the whole record's ``fit`` decided (for parts of the record): the
        intersample behaviour, the delay, the sampling instant, and its (zeta, wn) as the start."""
        start = (fit.params["zeta"], fit.params["wn_rad_s"]) if "wn_rad_s" in fit.params else None
        sampled = fit.sampled or self.settings.sampled
        return replace(self.but(intersample=intersample, delay="delay_s" in fit.params, sampled=sampled), start=start)


def run_job(job: Job, notes: list[str]) -> tuple[FRF, FitResult, str]:
    """The FRF estimate and the fit of ``job``, refused if not credible, and the intersample
    behaviour used (decided from the data for ``"auto"``: :mod:`tendonvib.analysis.intersample`)."""
    s = job.settings
    frf = _estimate(job.u, job.y, job.fs, job.estimator, s.band_hz, job.input_name)
    fit_args = (s.band_hz, s.weight_band_hz, s.weight)
    fit_options: dict[str, Any] = {"variance_weights": s.variance_weights, "max_residual": s.max_residual}
    if s.model_order is not None:
        _check_rational(job.chain, s.intersample, notes)
        n_num, n_den = s.model_order
        fit = fit_rational(frf, n_num, n_den, *fit_args, bool(s.delay), check=True, **fit_options)
        return frf, fit, "bl"
    fit_options |= {"chain": job.chain, "fs_hz": job.fs, "wn_range_hz": s.wn_range_hz, "sampled": s.sampled}
    fit_options["start"] = job.start
    used, memo = s.intersample, {}
    if used == "auto":

        def trial(name: str, with_delay: bool, start=None) -> FitResult:
            options: dict[str, Any] = fit_options | {"intersample": name, "start": start or job.start}
            result = fit_second_order(frf, *fit_args, with_delay, **options)
            memo[(id(frf), name, with_delay)] = (frf, result)
            return result

        used, note, spread = _intersample.choose(job.u, trial, s.delay)
        notes.append(note)
    fit_options["intersample"] = used
    nperseg = job.estimator["nperseg"]
    frf, fit = _fit_eq3(job.u, job.y, frf, fit_args, fit_options, s.delay, job.estimator, nperseg, notes, memo)
    if s.intersample == "auto":  # undecided: the other model's values are as likely
        fit.stderr = {name: float(np.hypot(se, spread.get(name, 0.0))) for name, se in fit.stderr.items()}
    return frf, fit, used


def _fit_eq3(
    u,
    y,
    frf: FRF,
    fit_args: tuple[Any, Any, Any],
    fit_options: dict,
    delay,
    estimator: dict,
    nperseg,
    notes: list[str],
    memo,
):
    """Eq. (3) fitted (:func:`fit_second_order`), with a delay when asked or when the data show
    one (``delay=None``, see :func:`_delay_shown`), and a Welch estimate resolved for the resonance.
    ``memo``: (estimate, fit) already made, by (the estimate's id, intersample, delay)."""

    def fit_to(estimate: FRF, with_delay: bool, check: bool = True) -> FitResult:
        key = (id(estimate), fit_options["intersample"], with_delay)
        if key not in memo or memo[key][0] is not estimate:  # the trial fits of "auto" are not made twice
            memo[key] = (estimate, fit_second_order(estimate, *fit_args, with_delay, **fit_options))
        refuse_if_not_credible(memo[key][1], check)
        return memo[key][1]

    fit = fit_to(frf, bool(delay), check=delay is not None)
    if delay is None:
        fit, delay = _delay_shown(frf, fit, fit_to, notes)
        refuse_if_not_credible(fit)
    if frf.method == "welch":
        frf, fit = _resolved(
            u, y, frf, fit, lambda estimate: fit_to(estimate, delay), estimator, derived=nperseg is None, notes=notes
        )
        smoothing = 0.5 * _line_spacing_fraction(frf, fit) ** 2 * fit.params["zeta"]  # zeta's bias, module docstring
        fit.stderr["zeta"] = float(np.hypot(fit.stderr["zeta"], smoothing))
    if fit.sampled is not None and fit_options["sampled"] == "auto":
        notes.append(f"the output fits best as sampled just {fit.sampled} the command of its instant (sampled)")
    return frf, fit


def _delay_shown(frf: FRF, fit: FitResult, fit_to, notes: list[str]) -> tuple[FitResult, bool]:
    """The fit with a delay instead of ``fit`` when the data show one: a misfit above
    :data:`DELAY_MISFIT` and :data:`DELAY_NOISE_FACTOR` times what the noise explains (as an
    anti-alias filter or an ADC pipeline leaves), which a delay at least halves and brings below
    both. A misfit a delay only reduces (an unmodelled filter, a second mode) stays as it was."""
    noise = fit.noise_residual if np.isfinite(fit.noise_residual) else 0.0
    if not (fit.residual > DELAY_MISFIT and fit.residual > DELAY_NOISE_FACTOR * noise):
        return fit, False
    try:
        trial = fit_to(frf, True, check=False)
    except IdentificationError:
        return fit, False
    if not (trial.residual < 0.5 * fit.residual and trial.residual <= max(DELAY_MISFIT, DELAY_NOISE_FACTOR * noise)):
        return fit, False
    notes.append(
        f"a delay of {1e3 * trial.delay_s:.3g} ms is fitted: without it the normalised residual is {fit.residual:.3g} "
        f"(noise explains {noise:.2g}), with it {trial.residual:.3g} (delay=False to leave it out)"
    )
    return trial, True


def _line_spacing_fraction(frf: FRF, fit: FitResult) -> float:
    """The estimate's line spacing over the fitted resonance's half-power bandwidth 2 zeta fn."""
    bandwidth_hz = 2 * fit.params["zeta"] * fit.params["wn_rad_s"] / (2 * np.pi)
    return frf.resolution_hz / bandwidth_hz


def _resolved(u, y, frf: FRF, fit: FitResult, fit_to, estimator: dict, *, derived: bool, notes: list[str]):
    """The Welch estimate and fit with lines fine enough for the resonance (module docstring):
    segments doubled while the fit asks for it and the record allows it (only when the segment
    length was derived), then refused if the lines are still too coarse."""
    first = frf.nperseg
    while derived and _line_spacing_fraction(frf, fit) > RESOLVED_FRACTION:
        longer = 2 * frf.nperseg
        if longer > u.size or record_averages(u.size, longer, estimator["overlap"], frf.window) < MIN_AVERAGES_RESOLVED:
            break
        assert frf.fs_hz is not None  # a Welch estimate has its rate
        frf = h1(u, y, frf.fs_hz, longer, estimator["overlap"], frf.window)
        fit = fit_to(frf)
    if frf.nperseg != first:
        notes.append(
            f"Welch segments of {frf.nperseg} samples, not {first} ({frf.n_averages:.1f} averages), to resolve the "
            "resonance's half-power bandwidth"
        )
    fraction = _line_spacing_fraction(frf, fit)
    bandwidth_hz = frf.resolution_hz / fraction
    if fraction > MAX_RESOLUTION_FRACTION:
        raise IdentificationError(
            f"the estimate's lines are {frf.resolution_hz:.3g} Hz apart, more than a quarter of the resonance's "
            f"half-power bandwidth 2 zeta fn = {bandwidth_hz:.3g} Hz: zeta would come out too high. Give a longer "
            "record, a periodic (multisine) excitation, or a longer nperseg"
        )
    if fraction > RESOLVED_FRACTION:
        notes.append(
            f"lines {frf.resolution_hz:.3g} Hz apart for a half-power bandwidth of {bandwidth_hz:.3g} Hz: zeta may be "
            "high by up to 3 %"
        )
    return frf, fit


def _kinds_checked(input_unit, output_unit) -> None:
    """Refuse a unit that is no text."""
    for option, unit in (("input_unit", input_unit), ("output_unit", output_unit)):
        if unit is not None:
            text(f"unit ({option})", unit)


def _samples(name: str, values) -> np.ndarray:
    """A signal as a 1-D float array, or a :class:`RecordingError` naming it."""
    x = np.asarray(values)
    if x.ndim != 1 or x.dtype.kind not in "biuf":
        raise RecordingError(
            f"{name!r} must be a 1-D array of real numbers, got {'shape ' + str(x.shape) if x.ndim != 1 else x.dtype}"
        )
    return x.astype(float)


def _output_kind(output_kind: str | None, out_u: _units.Unit) -> str:
    """``"displacement"`` or ``"acceleration"``: as given, checked against the output's unit, or
    from the unit (an acceleration unit means an acceleration)."""
    velocity = out_u.kind == "velocity"
    if out_u.known and out_u.kind not in OUTPUT_KINDS:
        raise ConfigError(
            f"the output's unit {out_u.name!r} is a unit of {out_u.kind} (output_unit): identify accepts a "
            "displacement (m, mm, µm, in, mil; Eq. 3, or an integrated channel with a chain), an acceleration (g, mg, "
            "m/s², mm/s², in/s²; fitted as s² G), a channel in V or one without a unit"
            + ("; integrate the velocity, or record the displacement or the acceleration" if velocity else "")
        )
    if output_kind is None:
        output_kind = "acceleration" if out_u.kind == "acceleration" else "displacement"
    text("output kind (output_kind)", output_kind, ("displacement", "acceleration"))
    if output_kind == "displacement" and out_u.kind == "acceleration":
        raise ConfigError(f'output_kind="displacement", but the output\'s unit {out_u.name!r} is an acceleration')
    if output_kind == "acceleration" and out_u.kind in ("length", "voltage"):
        raise ConfigError(f'output_kind="acceleration", but the output\'s unit {out_u.name!r} is not an acceleration')
    return output_kind


def _check_record(u: np.ndarray, y: np.ndarray, input_name: str, output_name: str, nperseg: int | None) -> None:
    """Refuse a record that is too short, holds non-finite samples, or has a constant input or output."""
    if u.size < 64:
        raise RecordingError(f"the record has {u.size} samples; at least 64 are needed")
    for name, x in ((input_name, u), (output_name, y)):
        bad = np.count_nonzero(~np.isfinite(x))
        if bad:
            raise RecordingError(f"column {name!r} has {bad} NaN or infinite samples")
        check_magnitude(name, x)
    if np.ptp(y) == 0:
        raise IdentificationError(
            f"the output {output_name!r} is constant ({float(y[0]) + 0.0:g}) over the whole record: "
            "nothing to identify (check output_column, or the sensor)"
        )
    if np.ptp(u) == 0:
        raise IdentificationError(
            f"the input {input_name!r} is constant ({u[0]:g}): it excites nothing (check input_column)"
        )
    if nperseg is not None and u.size < nperseg:
        raise RecordingError(
            f"the record has {u.size} samples, fewer than one segment of {nperseg} (nperseg); give a smaller "
            "nperseg, or leave it out to derive it from the record"
        )


def _chain(
    chain: str | Path | MeasurementChain,
    output_kind: str,
    out_u: _units.Unit,
    fs: float,
    config,
    output_name: str,
    notes,
) -> tuple[MeasurementChain | None, _units.Unit]:
    """The known response between the plant's displacement and the output (None: there is none),
    and the output's unit as K then has it: an integrated channel's length unit (mm unless
    given). ``config`` is the run's configuration and the file it was stored in. What is assumed
    is added to ``notes``."""
    if isinstance(chain, MeasurementChain):
        chain_obj = chain
    elif is_chain_file(chain):
        from tendonvib.analysis.calibration import calibrated_chain

        length = out_u.name if out_u.kind == "length" else "mm"
        chain_obj = calibrated_chain(chain, output_name, length)
        where = chain.get("file", "given") if isinstance(chain, dict) else chain
        notes.append(f"chain: the calibration of {where} for {output_name} (K in {length} per input unit)")
        out_u = _units.parse_unit(length)
    else:
        chain = text("chain (chain)", chain)
        if chain not in CHAINS:
            raise ConfigError(
                f"chain (chain) must be one of {', '.join(CHAINS)} or a chain file (.json), got {chain!r}"
                f"{suggestion(chain, CHAINS)}"
            )
        chain_obj = None
        if chain != "none":
            if output_kind == "acceleration":
                raise ConfigError(
                    f'chain="{chain}" applies to an integrated displacement channel, not to an acceleration'
                )
            length = out_u.name if out_u.kind == "length" else "mm"
            if not out_u.known:
                notes.append(f"the output's unit is not given: the {chain} chain assumes {length}")
            chain_obj = chain_for(chain, fs, config[0], output_name, out_u.name if out_u.known else "", config[1])
            out_u = _units.parse_unit(length)
    if output_kind == "acceleration" and chain_obj is None:
        chain_obj = acceleration_chain(out_u.acceleration_factor)
        if not out_u.known:
            notes.append("the acceleration's unit is not given: K is in output unit·s² per input unit")
    return chain_obj, out_u


def _estimate(u: np.ndarray, y: np.ndarray, fs: float, estimator: dict, band_hz, input_name: str) -> FRF:
    """The FRF estimate (``estimator``: the options of :func:`estimate_frf`), refused unless it has
    at least 4 frequencies and input energy in the fit band."""
    frf = estimate_frf(
        u, y, fs, min_averages=MIN_AVERAGES, max_line_spacing_hz=(band_hz[1] - band_hz[0]) / 4, **estimator
    )
    inband = (frf.f_hz >= band_hz[0]) & (frf.f_hz <= band_hz[1]) & (frf.f_hz > 0)
    if np.count_nonzero(inband) < 4:
        raise IdentificationError(
            f"only {np.count_nonzero(inband)} frequencies of the estimate ({frf.resolution_hz:.3g} Hz apart) lie in "
            f"the band {band_hz[0]:g}-{band_hz[1]:g} Hz; widen band_hz, or give a longer nperseg or a longer record"
        )
    if np.sum(frf.Puu[inband]) <= 1e-8 * np.sum(frf.Puu[1:]):
        raise IdentificationError(
            f"the input {input_name!r} has no energy in the band {band_hz[0]:g}-{band_hz[1]:g} Hz (band_hz)"
        )
    return frf


def _check_rational(chain_obj: MeasurementChain | None, held: str, notes: list[str]) -> None:
    """A rational model (``--order``) fits the plant's own, continuous FRF."""
    if chain_obj is not None:
        raise ConfigError("model_order fits the plant's own FRF: it cannot be combined with a chain or an acceleration")
    if held == "zoh":
        notes.append('model_order fits a continuous model: the hold of the command is not modelled (intersample="bl")')


def _column(rec: Channels, key, option: str) -> str:
    try:
        return rec.column(key)[0]
    except RecordingError as exc:
        raise RecordingError(f"{exc} ({option})") from None


def identify(
    source: Path | str | Channels,
    input_column: str | int,
    output_column: str | int,
    *,
    settings: IdentifySettings | None = None,
    output_kind: str | None = None,
    output_unit: str | None = None,
    input_unit: str | None = None,
    fs_hz: float | None = None,
    time_column: str | int | None = None,
    resample: bool = False,
    encoding: str = "utf-8",
    chain: str | Path | dict = "none",
    allow_incomplete: bool = False,
    **options,
) -> Identification:
    """Identify the vibrator's model from a recording of command and displacement (or acceleration).

    Parameters
    ----------
    source : path or Channels
        A CSV, MAT or HDF5 recording or run file, or channels already read (a run's result).
    input_column, output_column : str or int
        Column names or 0-based indices.
    settings : IdentifySettings, optional
        The options of the estimate and of the fit (default: section II-E's estimate and band,
        the intersample behaviour and sampling instant decided from the data).
    output_kind : ``"displacement"`` or ``"acceleration"``, optional
        Default: from the output's unit (an acceleration unit means acceleration).
    output_unit, input_unit : str, optional
        Declare or override the units (g, m/s², mm/s², m, mm, µm, V, ...).
    fs_hz : float, optional
        Sampling rate (Hz), when there is no time column.
    time_column : str or int, optional
        The time column (``"none"``: there is none); default: by name, or a strictly
        increasing first column.
    resample : bool
        Interpolate non-uniform time stamps onto a uniform grid.
    encoding : str
        Text encoding of a CSV file.
    chain : ``"none"``, ``"analog"``, ``"digital"``, a chain file or a calibration
        Divide out the nominal integrator chain (from the run file's configuration, else the
        Modelica start values), or the output's calibrated chain from a chain file or a
        calibration (:func:`~tendonvib.analysis.calibration.calibrate_chain`).
    allow_incomplete : bool
        Identify a run file marked incomplete (an interrupted run) from what it holds, with a
        note saying how much of the run that is; refused otherwise.
    **options
        Fields of :class:`~tendonvib.analysis.settings.IdentifySettings` to change, applied to
        ``settings``: ``nperseg``, ``overlap``, ``window``, ``periodic``, ``resolution_hz``,
        ``band_hz``, ``weight_band_hz``, ``weight``, ``intersample``, ``sampled``,
        ``model_order``, ``delay``, ``wn_range_hz``, ``max_residual``, ``variance_weights``,
        ``allow_nonstationary``.

    Returns
    -------
    Identification
        The fit, the FRF estimate, the notes and the settings used (``summary()``: the JSON report).

    Raises
    ------
    ConfigError
        An argument or setting out of range or of the wrong type, named as in Python.
    RecordingError
        A file that cannot be read, a missing column, bad samples or time stamps.
    IdentificationError
        Data that cannot support Eq. (3), or a fit that is not credible (naming what failed).

    Examples
    --------
    >>> from tendonvib.analysis.identify import identify
    >>> from tendonvib.analysis.settings import IdentifySettings
    >>> result = identify("RUN.h5", "command_V", "encoder_mm", settings=IdentifySettings(delay=False))  # doctest: +SKIP
    >>> result = identify("RUN.h5", "command_V", "analog_mm", chain="analog", band_hz=(1, 80))  # doctest: +SKIP
    """
    settings = IdentifySettings.given(settings, "identify()", options)
    reading = dict(fs_hz=fs_hz, resample=resample, time_column=time_column, encoding=encoding)
    return _identified_recording(source, (input_column, output_column), (input_unit, output_unit), reading, settings,
                                 output_kind=output_kind, chain=chain, allow_incomplete=allow_incomplete)  # fmt: skip


def _identified_recording(source, columns, units, reading: dict, settings, *, output_kind, chain, allow_incomplete):
    """:func:`identify` once its settings are made: ``columns`` and ``units`` (input, output),
    ``reading``: how the recording's time base is found and its text decoded."""
    (input_column, output_column), (input_unit, output_unit) = columns, units
    fs_hz, resample, time_column, encoding = (reading[k] for k in ("fs_hz", "resample", "time_column", "encoding"))
    from tendonvib.analysis.recordings import check_complete

    rec = source if isinstance(source, Channels) else read_recording(source, encoding)
    incomplete = check_complete(rec, boolean("allow_incomplete (allow_incomplete)", allow_incomplete))
    in_name, out_name = _column(rec, input_column, "input_column"), _column(rec, output_column, "output_column")
    fs, signals = uniform_signals(
        rec,
        [input_column, output_column],
        fs_hz=fs_hz,
        resample=resample,
        time_column=time_column,
        declared_units={in_name: input_unit, out_name: output_unit},
    )
    if in_name == out_name:
        raise ConfigError(f"input_column and output_column name the same column {in_name!r}")
    u, y = signals.pop(in_name), signals.pop(out_name)
    described = _described(rec, in_name, out_name, input_unit, output_unit)
    path = rec.path
    if not isinstance(source, Channels):
        del rec  # the file's columns: only the two copies are kept from here on
    result = identify_signals(u, y, fs, settings=settings, output_kind=output_kind, chain=chain, **described)
    if incomplete is not None:
        result.notes.insert(0, incomplete)
    result.settings["file"] = str(path) if path is not None else None
    result.settings["time_column"] = None if time_column is None else str(time_column)
    return result


def _described(rec: Channels, in_name: str, out_name: str, input_unit: str | None, output_unit: str | None) -> dict:
    """What :func:`identify_signals` is told of the two columns: their names, their units (as
    declared, which are checked, else as recorded) and the run's configuration if it has one."""
    if output_unit is not None:
        _units.user_unit("output_unit", output_unit)
    if input_unit is not None:
        _units.user_unit("input_unit", input_unit)
    config = rec.attrs.get("config")
    return {
        "input_name": in_name,
        "output_name": out_name,
        "input_unit": input_unit if input_unit is not None else rec.units.get(in_name, ""),
        "output_unit": output_unit if output_unit is not None else rec.units.get(out_name, ""),
        "config": config if isinstance(config, dict) else None,
        "config_file": str(rec.path) if isinstance(config, dict) and rec.path is not None else None,
    }
