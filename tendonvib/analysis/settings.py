"""Every option of the identification pipeline in one typed, frozen object: :class:`IdentifySettings`.

The defaults are the paper's where it gives one (section II-E: the H1 estimate's Hann window
and 75 % overlap, a line spacing of 2**15 samples at 20 kHz, the 1-100 Hz fit band weighted
6 : 1 in 10-100 Hz; :data:`H1` and :data:`FIT`, which :mod:`tendonvib.reproduction.paper`
re-exports) and tendonvib's own otherwise (the intersample behaviour and the sampling instant
decided from the data, a delay fitted when the misfit shows one, variance weights, the
credibility limit of :mod:`tendonvib.analysis.fit`).

Each field's metadata says how ``tendonvib identify`` offers it: its flag, its help text and
how the flag reads its value; the command's flags are generated from them
(:mod:`tendonvib.cli`), so a new field gets its flag without another edit. Errors name the
field as it is spelled in Python (``band_hz``); the command shows the flag (``--band``) instead.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TypedDict

from tendonvib.checks import boolean, integer, pair, real, reject_unknown, text
from tendonvib.errors import ConfigError

__all__ = [
    "FIT",
    "H1",
    "INTERSAMPLE_OPTIONS",
    "PAPER_RESOLUTION_HZ",
    "PERIODIC_OPTIONS",
    "WINDOWS",
    "IdentifySettings",
    "check_bands",
]


class _WelchOptions(TypedDict):
    """The keywords of :func:`tendonvib.analysis.frf.h1` that :data:`H1` sets."""

    nperseg: int
    overlap: float
    window: str


class _FitOptions(TypedDict):
    """The fit band, weighted band (Hz) and weight that :data:`FIT` sets."""

    band_hz: tuple[float, float]
    weight_band_hz: tuple[float, float]
    weight: float


#: Section II-E: the H1 estimate, Eq. (2): Hann window of 2**15 samples, 75 % overlap.
H1: _WelchOptions = {"nperseg": 2**15, "overlap": 0.75, "window": "hann"}
#: The paper's line spacing: 2**15 samples at 20 kHz (section II-E), Hz.
PAPER_RESOLUTION_HZ = 20000.0 / H1["nperseg"]
#: The Welch windows :func:`tendonvib.analysis.frf.h1` offers.
WINDOWS = ("hann", "boxcar")
#: Section II-E: the least-squares fit of Eq. (3), weighted 6 : 1 in 10-100 Hz over the 1-100 Hz band.
FIT: _FitOptions = {"band_hz": (1.0, 100.0), "weight_band_hz": (10.0, 100.0), "weight": 6.0}
#: The values of ``intersample``: decided from the data, held by a DAC, band-limited.
INTERSAMPLE_OPTIONS = ("auto", "zoh", "bl")
#: The values of ``periodic``: detected from the input, period-synchronous, Welch.
PERIODIC_OPTIONS = ("auto", "yes", "no")
#: Smallest Welch segment identify accepts (samples).
MIN_NPERSEG = 16
#: Largest weight of the weighted band relative to the rest (the paper's is 6).
MAX_WEIGHT = 1e6
#: When sample k is taken relative to the command of instant k (see
#: :class:`tendonvib.analysis.fit.MeasuredModel`).
SAMPLED = ("before", "after", "auto")
#: Normalised residual above which a fit is refused, unless the estimated noise explains it.
MAX_RESIDUAL = 0.1


def check_bands(band, weight_band, weight, names: tuple[str, str, str] = ("band", "weight_band", "weight")) -> None:
    """Refuse a fit band, weighted band or weight that is malformed or out of range.

    Parameters
    ----------
    band : (float, float) or None
        Fit band, Hz (low to high).
    weight_band : (float, float) or None
        Weighted band, Hz, overlapping ``band``.
    weight : float
        Weight of ``weight_band`` (positive, at most :data:`MAX_WEIGHT`).
    names : (str, str, str)
        The three arguments as the caller spells them, which the errors name.

    Raises
    ------
    ConfigError
        Naming the argument and the reason.
    """
    band_name, weight_band_name, weight_name = names
    band = None if band is None else pair(f"fit band ({band_name})", band)
    weight_band = None if weight_band is None else pair(f"weighted band ({weight_band_name})", weight_band)
    if band is not None:
        lo = real(f"fit band ({band_name}) lower end", band[0], nonnegative=True, unit="Hz")
        hi = real(f"fit band ({band_name}) upper end", band[1], positive=True, unit="Hz")
        if not lo < hi:
            raise ConfigError(f"fit band ({band_name}) must run from low to high, got {lo:g} to {hi:g} Hz")
    if weight_band is not None:
        lo = real(f"weighted band ({weight_band_name}) lower end", weight_band[0], nonnegative=True, unit="Hz")
        hi = real(f"weighted band ({weight_band_name}) upper end", weight_band[1], positive=True, unit="Hz")
        if not lo <= hi:
            raise ConfigError(f"weighted band ({weight_band_name}) must run from low to high, got {lo:g} to {hi:g} Hz")
        if band is not None and (hi < band[0] or lo > band[1]):
            raise ConfigError(
                f"weighted band ({weight_band_name}) {lo:g}-{hi:g} Hz lies outside the fit band ({band_name}) "
                f"{band[0]:g}-{band[1]:g} Hz: it would weigh nothing"
            )
    real(f"weight ({weight_name})", weight, positive=True, maximum=MAX_WEIGHT)


def _option(default, flag: str, help: str, **cli):
    """A field with its command-line form: ``flag``, ``help`` and argparse's keywords in ``cli``
    (``type``, ``nargs``, ``metavar``, ``choices``, ``action``)."""
    return field(default=default, metadata={"flag": flag, "help": help, "cli": cli})


@dataclass(frozen=True)
class IdentifySettings:
    """The options of the FRF estimate and of the fit of Eq. (3), with their defaults.

    Parameters
    ----------
    nperseg : int or None
        Welch segment length (samples, at least 16); ``None`` (default): derived from the
        record and ``resolution_hz``, and doubled when the resonance needs finer lines. Giving
        it selects Welch averaging. Section II-E uses 2**15 (:data:`H1`).
    overlap : float
        Least overlap of Welch segments, fraction in [0, 1) (default 0.75, section II-E).
    window : str
        Welch window, ``"hann"`` (default, section II-E) or ``"boxcar"``.
    periodic : str
        ``"auto"`` (default): period-synchronous averaging when the input is periodic with two
        or more whole periods, else Welch; ``"yes"``: require it; ``"no"``: Welch.
    resolution_hz : float
        Requested line spacing of a derived Welch segment (Hz; default 0.61, the paper's 2**15
        samples at 20 kHz, section II-E).
    band_hz : (float, float)
        Fit band (Hz; default 1-100, section II-E).
    weight_band_hz : (float, float)
        Band weighted by ``weight``, inside ``band_hz`` (Hz; default 10-100, section II-E).
    weight : float
        Weight of ``weight_band_hz`` relative to the rest of the band (default 6, section
        II-E; at most 1e6).
    intersample : str
        How the input behaved between samples: ``"auto"`` (default: decided from the data,
        :mod:`tendonvib.analysis.intersample`), ``"zoh"`` (held by a DAC, the hold equivalent of
        Eq. 3) or ``"bl"`` (band-limited, the continuous model the paper fits).
    sampled : str
        Whether each output sample was taken just ``"before"`` or just ``"after"`` the command
        of its instant took effect (it matters for an acceleration); ``"auto"`` (default): fit
        both and keep the lower cost.
    model_order : (int, int) or None
        Fit a rational model of these (numerator, denominator) degrees instead of Eq. (3)
        (default ``None``: Eq. 3).
    delay : bool or None
        Fit a pure delay too: ``True`` always, ``False`` never, ``None`` (default) when the
        misfit shows one (a note says so).
    wn_range_hz : (float, float) or None
        Allowed range of the natural frequency (Hz; default ``None``: the fit band).
    max_residual : float
        Largest credible normalised residual (default 0.1), unless the noise explains more.
    variance_weights : bool
        Weight each bin by the inverse of its estimated variance (default ``True``; ``False``
        gives the paper's band weights alone).
    allow_nonstationary : bool
        Fit a record whose halves differ (the plant changed), with their spread in the standard
        errors (default ``False``: refused).

    Raises
    ------
    ConfigError
        From the constructor, for a value of the wrong type or out of range, naming the field.

    Examples
    --------
    >>> from tendonvib.analysis.settings import IdentifySettings
    >>> settings = IdentifySettings(band_hz=(1.0, 80.0), delay=True)
    >>> settings.band_hz, settings.weight
    ((1.0, 80.0), 6.0)
    """

    nperseg: int | None = _option(
        None, "--nperseg", "Welch segment length, samples (default: from the record and --resolution); selects Welch "
        "averaging", type=int,
    )  # fmt: skip
    overlap: float = _option(H1["overlap"], "--overlap", "least overlap of Welch segments (default 0.75)", type=float)
    window: str = _option(H1["window"], "--window", "Welch window (default hann)", choices=WINDOWS)
    periodic: str = _option(
        "auto", "--periodic", "period-synchronous averaging of a periodic (multisine) input: auto detects it (default)",
        choices=PERIODIC_OPTIONS,
    )  # fmt: skip
    resolution_hz: float = _option(
        PAPER_RESOLUTION_HZ, "--resolution",
        "requested frequency resolution, Hz (default 0.61, the paper's 2^15 samples at 20 kHz)", type=float,
    )  # fmt: skip
    band_hz: tuple[float, float] = _option(
        FIT["band_hz"], "--band", "fit band, Hz (default 1 100)", type=float, nargs=2, metavar=("F0", "F1")
    )
    weight_band_hz: tuple[float, float] = _option(
        FIT["weight_band_hz"], "--weight-band", "weighted band, Hz (default 10 100)", type=float, nargs=2,
        metavar=("F0", "F1"),
    )  # fmt: skip
    weight: float = _option(FIT["weight"], "--weight", "weight inside the weighted band (default 6)", type=float)
    intersample: str = _option(
        "auto", "--intersample",
        "auto (default): decided from the data, with a note saying which and why; zoh: the command is held by a "
        "DAC between samples (exact for DAC-driven data); bl: a band-limited input sampled by an ADC (continuous "
        "model)", choices=INTERSAMPLE_OPTIONS,
    )  # fmt: skip
    sampled: str = _option(
        "auto", "--sampled",
        "whether each sample was taken just before or just after the command of its instant took effect; it "
        "matters for an acceleration (default auto: fit both, keep the better)", choices=("auto", *SAMPLED[:2]),
    )  # fmt: skip
    model_order: tuple[int, int] | None = _option(
        None, "--order", "fit a rational model instead", type=int, nargs=2, metavar=("NNUM", "NDEN")
    )
    delay: bool | None = _option(
        None, "--delay", "also fit a pure delay (--no-delay: never; default: when the misfit shows one, with a note)",
        action="boolean-optional",
    )  # fmt: skip
    wn_range_hz: tuple[float, float] | None = _option(
        None, "--wn-range", "allowed range of the natural frequency, Hz (default: the fit band)", type=float, nargs=2,
        metavar=("F0", "F1"),
    )  # fmt: skip
    max_residual: float = _option(
        MAX_RESIDUAL, "--max-residual", "largest credible normalised residual (default 0.1)", type=float
    )
    variance_weights: bool = _option(
        True, "--variance-weights",
        "weight each bin by its estimated variance (default; --no-variance-weights: the band weights alone)",
        action="boolean-optional",
    )  # fmt: skip
    allow_nonstationary: bool = _option(
        False, "--allow-nonstationary",
        "fit a record whose halves differ (the plant changed), the spread of the halves in the uncertainty",
        action="store_true",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if self.nperseg is not None:
            integer("segment length (nperseg)", self.nperseg, minimum=MIN_NPERSEG)
        overlap = real("overlap (overlap)", self.overlap, minimum=0.0)
        if overlap >= 1:
            raise ConfigError(f"overlap (overlap) must be below 1, got {overlap:g}")
        text("window (window)", self.window, WINDOWS)
        text("periodic (periodic)", self.periodic, PERIODIC_OPTIONS)
        object.__setattr__(
            self, "resolution_hz", real("frequency resolution (resolution_hz)", self.resolution_hz, positive=True,
                                        unit="Hz")
        )  # fmt: skip
        check_bands(self.band_hz, self.weight_band_hz, self.weight, names=("band_hz", "weight_band_hz", "weight"))
        object.__setattr__(self, "band_hz", tuple(self.band_hz))
        object.__setattr__(self, "weight_band_hz", tuple(self.weight_band_hz))
        text("intersample (intersample)", self.intersample, INTERSAMPLE_OPTIONS)
        text("sample instant (sampled)", self.sampled, SAMPLED)
        if self.model_order is not None:
            object.__setattr__(self, "model_order", pair("model order (model_order)", self.model_order, integer))
        if self.delay is not None:
            boolean("delay (delay)", self.delay)
        if self.wn_range_hz is not None:
            object.__setattr__(self, "wn_range_hz", pair("resonance range (wn_range_hz)", self.wn_range_hz))
        real("maximum residual (max_residual)", self.max_residual, positive=True)
        boolean("variance_weights", self.variance_weights)
        boolean("allow_nonstationary", self.allow_nonstationary)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The fields' names, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def but(self, **changes) -> IdentifySettings:
        """These settings with some fields changed (checked again).

        Parameters
        ----------
        **changes
            Fields and their new values.

        Returns
        -------
        IdentifySettings
            The new settings.

        Raises
        ------
        ConfigError
            For a value of the wrong type or out of range, naming the field.

        Examples
        --------
        >>> IdentifySettings().but(weight=3.0).weight
        3.0
        """
        return dataclasses.replace(self, **changes)

    @classmethod
    def given(cls, settings: IdentifySettings | None, where: str, options: dict) -> IdentifySettings:
        """``settings`` (default: the defaults) with the keyword ``options`` of ``where`` applied;
        a keyword that is no field is refused with the nearest name."""
        reject_unknown(where, options, cls.names())
        if settings is None:
            return cls(**options)
        if not isinstance(settings, cls):
            raise ConfigError(f"settings must be an IdentifySettings, got {type(settings).__name__}")
        return dataclasses.replace(settings, **options) if options else settings
