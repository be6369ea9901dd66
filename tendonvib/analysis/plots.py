"""Figures (matplotlib): Bode plots with fits and coherence, time traces, spectrograms.

Each function returns the ``Figure``; with ``path`` it also saves it through
:func:`tendonvib.files.atomic_output` (written to a temporary file and renamed, so no
half-written image is left behind; an existing file is replaced only with ``force``).

Phase in Bode figures is unwrapped from a reference frequency inside the band (by default
the band's geometric centre, 10 Hz for 1-100 Hz), not from its first bin: the noisy bins
near 1 Hz of an integrated channel then cannot shift a whole curve by 360 degrees. Every
curve takes the branch nearest to the first curve's phase at the reference, so curves that
agree in the band overlay.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tendonvib.analysis.fit import FitResult
from tendonvib.analysis.frf import FRF
from tendonvib.analysis.timefreq import Spectrogram
from tendonvib.errors import OutputError
from tendonvib.files import atomic_output, check_output

__all__ = [
    "bode_plot",
    "check_figure_path",
    "new_figure",
    "save_figure",
    "spectrogram_plot",
    "time_traces",
    "unwrap_from",
]


def new_figure(nrows: int, height: float, sharex: bool = True):
    """A column of ``nrows`` axes, 7 inches wide (Agg backend when there is no display).

    Parameters
    ----------
    nrows : int
        Number of axes.
    height : float
        Figure height, inches.
    sharex : bool
        Share the x axis.

    Returns
    -------
    fig, axes
        The ``Figure`` and its axes, as ``matplotlib.pyplot.subplots`` gives them.
    """
    import matplotlib

    if not os.environ.get("DISPLAY") and matplotlib.get_backend().lower() not in (
        "agg",
        "module://matplotlib_inline.backend_inline",
    ):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(7.0, height), sharex=sharex, constrained_layout=True)


def check_figure_path(path: Path | str, force: bool = False) -> tuple[Path, str]:
    """The figure file and its format, refused before any work if it cannot be written.

    Parameters
    ----------
    path : pathlib.Path or str
        The figure file; its suffix gives the format (PNG without one).
    force : bool
        Replace an existing file.

    Returns
    -------
    path : pathlib.Path
        The file.
    format : str
        The format, e.g. ``"png"``.

    Raises
    ------
    OutputError
        If the path is a folder, an existing file without ``force``, or of a format matplotlib
        does not write.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    path = check_output(path, force)
    fmt = path.suffix.lstrip(".").lower() or "png"
    formats = FigureCanvasBase.get_supported_filetypes()
    if fmt not in formats:
        raise OutputError(f"{path}: matplotlib cannot write {fmt!r} figures; use one of {', '.join(sorted(formats))}")
    return path, fmt


def save_figure(fig, path: Path | str, dpi: int = 110, force: bool = False) -> Path:
    """Save atomically; the format follows the file suffix. An existing file needs ``force``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : pathlib.Path or str
        The file (:func:`check_figure_path`).
    dpi : int
        Resolution, dots per inch.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    OutputError
        If the file cannot be written (:func:`check_figure_path`).
    """
    path, fmt = check_figure_path(path, force)
    with atomic_output(path, force) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return path


def unwrap_from(f_hz: np.ndarray, H: np.ndarray, f_ref_hz: float, anchor_rad: float | None = None) -> np.ndarray:
    """Phase of ``H``, unwrapped along frequency and placed on the 2 pi branch nearest an anchor.

    Parameters
    ----------
    f_hz : numpy.ndarray
        Frequencies, Hz.
    H : numpy.ndarray
        Complex response at ``f_hz``.
    f_ref_hz : float
        Reference frequency, Hz: the branch is chosen at the bin nearest it.
    anchor_rad : float, optional
        The phase there to be closest to, rad (default: its principal value).

    Returns
    -------
    numpy.ndarray
        The phase, rad.

    Examples
    --------
    >>> import numpy as np
    >>> H = np.exp(1j * np.array([3.0, 3.5, 4.0]))  # crosses pi
    >>> unwrap_from([1.0, 2.0, 3.0], H, 2.0, anchor_rad=3.5)
    array([3. , 3.5, 4. ])
    """
    f_hz = np.asarray(f_hz, dtype=float)
    phase = np.unwrap(np.angle(H))
    if phase.size == 0:
        return phase
    i = int(np.argmin(np.abs(f_hz - f_ref_hz)))
    anchor = np.angle(H[i]) if anchor_rad is None else anchor_rad
    return phase - 2 * np.pi * np.round((phase[i] - anchor) / (2 * np.pi))


def _stem(label: str) -> str:
    """An estimate's or a fit's name: its label up to " / " or ","."""
    return label.split(" / ")[0].split(",")[0].strip()


def bode_plot(
    frfs: dict[str, FRF],
    fits: dict | None = None,
    unit: str = "mm/V",
    band: tuple[float, float] = (1.0, 100.0),
    path: Path | str | None = None,
    title: str = "",
    force: bool = False,
    phase_reference_hz: float | None = None,
):
    """Magnitude, phase and coherence of FRF estimates, with fitted models as lines (Fig. 3, 4).

    Parameters
    ----------
    frfs : dict of str to FRF
        Label -> estimate, drawn as points.
    fits : dict, optional
        Label -> :class:`FitResult` (its plant response is drawn) or a function ``f_hz ->
        complex response``; a fit whose label starts with an estimate's name (its label up to
        " / " or ",") is drawn in that estimate's colour, each further fit of it dashed, then dotted.
    unit : str
        The magnitude's unit, for the axis label.
    band : tuple of float
        Frequency band drawn, Hz.
    path : pathlib.Path or str, optional
        Save the figure there (:func:`save_figure`).
    title : str
        Figure title.
    force : bool
        Replace an existing file.
    phase_reference_hz : float, optional
        Where the phases are unwrapped from, Hz (default: the geometric centre of ``band``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    f_ref = phase_reference_hz or float(np.sqrt(max(band[0], 1e-3) * band[1]))
    fig, (ax_m, ax_p, ax_c) = new_figure(3, 7.0)
    anchor = None
    colours: dict[str, str] = {}
    for label, frf in frfs.items():
        e = frf.band(*band)
        if e.f_hz.size == 0:
            continue
        phase = unwrap_from(e.f_hz, e.H, f_ref, anchor)
        if anchor is None:
            anchor = float(phase[int(np.argmin(np.abs(e.f_hz - f_ref)))])
        estimate = "H1, Welch" if frf.method == "welch" else "H1, periodic averaging"
        line = ax_m.loglog(e.f_hz, np.abs(e.H), ".", ms=3, label=f"{label} ({estimate})")[0]
        colours[_stem(label)] = line.get_color()
        ax_p.semilogx(e.f_hz, np.degrees(phase), ".", ms=3, color=line.get_color())
        ax_c.semilogx(e.f_hz, e.coherence, "-", lw=1, color=line.get_color(), label=label)
    f = np.logspace(np.log10(max(band[0], 1e-3)), np.log10(band[1]), 400)
    drawn: dict[str, int] = {}
    for label, fit in (fits or {}).items():
        g = fit.response(f) if isinstance(fit, FitResult) else np.asarray(fit(f))
        phase = unwrap_from(f, g, f_ref, anchor)
        if anchor is None:
            anchor = float(phase[int(np.argmin(np.abs(f - f_ref)))])
        stem = _stem(label)
        style = {"color": colours[stem]} if stem in colours else {}
        style["ls"] = ("-", "--", ":", "-.")[drawn.get(stem, 0) % 4]
        drawn[stem] = drawn.get(stem, 0) + 1
        line = ax_m.loglog(f, np.abs(g), lw=1.2, label=label, **style)[0]
        ax_p.semilogx(f, np.degrees(phase), lw=1.2, color=line.get_color(), ls=style["ls"])
    ax_m.set_ylabel(f"|G| ({unit})")
    ax_p.set_ylabel("phase (deg)")
    ax_c.set_ylabel("coherence (-)")
    ax_c.set_ylim(0, 1.05)
    ax_c.set_xlabel("frequency (Hz)")
    ax_m.legend(fontsize=7)
    for ax in (ax_m, ax_p, ax_c):
        ax.grid(True, which="both", alpha=0.3)
    if title:
        ax_m.set_title(title)
    if path is not None:
        save_figure(fig, path, force=force)
    return fig


def time_traces(
    t_s: np.ndarray,
    traces: dict[str, np.ndarray],
    unit: str = "mm",
    inset: tuple[float, float] | None = None,
    path: Path | str | None = None,
    title: str = "",
    force: bool = False,
):
    """Time traces on one axis, optionally with a zoomed second panel over ``inset`` seconds (Fig. 2).

    Parameters
    ----------
    t_s : numpy.ndarray
        Times, s.
    traces : dict of str to numpy.ndarray
        Label -> displacement at ``t_s``, in ``unit``.
    unit : str
        The displacement's unit, for the axis label.
    inset : tuple of float, optional
        Start and end of the zoomed panel, s.
    path : pathlib.Path or str, optional
        Save the figure there (:func:`save_figure`).
    title : str
        Figure title.
    force : bool
        Replace an existing file.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = new_figure(2 if inset else 1, 5.5 if inset else 3.2, sharex=False)
    axes = np.atleast_1d(axes)
    for label, x in traces.items():
        axes[0].plot(t_s, x, lw=0.6, label=label)
        if inset:
            m = (t_s >= inset[0]) & (t_s <= inset[1])
            axes[1].plot(t_s[m], x[m], lw=1.0, label=label)
    for ax in axes:
        ax.set_ylabel(f"displacement ({unit})")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    if inset:
        axes[1].set_xlim(*inset)
        axes[1].set_title(f"{inset[0]}-{inset[1]} s", fontsize=8)
    if title:
        axes[0].set_title(title)
    if path is not None:
        save_figure(fig, path, force=force)
    return fig


def spectrogram_plot(
    spec: Spectrogram,
    profile: tuple[np.ndarray, np.ndarray] | None = None,
    f_max_hz: float = 150.0,
    ridge: np.ndarray | None = None,
    unit: str = "mm",
    path: Path | str | None = None,
    title: str = "",
    force: bool = False,
):
    """Spectrogram in dB with the desired frequency profile and the measured ridge overlaid (Fig. 5(b)).

    Parameters
    ----------
    spec : Spectrogram
        The power spectral density over time, ``unit``^2/Hz.
    profile : tuple of numpy.ndarray, optional
        ``(times_s, freqs_hz)`` of the desired profile (s, Hz).
    f_max_hz : float
        Highest frequency drawn, Hz.
    ridge : numpy.ndarray, optional
        Measured instantaneous frequency at ``spec.t_s``, Hz.
    unit : str
        The signal's unit, for the colour bar.
    path : pathlib.Path or str, optional
        Save the figure there (:func:`save_figure`).
    title : str
        Figure title.
    force : bool
        Replace an existing file.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, ax = new_figure(1, 3.6)
    m = spec.f_hz <= f_max_hz
    power_db = 10 * np.log10(np.maximum(spec.power[m], 1e-30))
    mesh = ax.pcolormesh(
        spec.t_s, spec.f_hz[m], power_db, shading="auto", cmap="viridis", vmin=power_db.max() - 60, vmax=power_db.max()
    )
    fig.colorbar(mesh, ax=ax, label=f"PSD (dB re 1 {unit}^2/Hz)")
    if profile is not None:
        ax.plot(profile[0], profile[1], "w--", lw=1.2, label="desired profile")
    if ridge is not None:
        ax.plot(spec.t_s, ridge, "r:", lw=1.0, label="ridge (instantaneous frequency)")
    if profile is not None or ridge is not None:
        ax.legend(fontsize=7, loc="upper left")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    if title:
        ax.set_title(title)
    if path is not None:
        save_figure(fig, path, force=force)
    return fig
