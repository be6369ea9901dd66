"""Figures (matplotlib): Bode plots with fits and coherence, time traces, spectrograms.

Each function returns the ``Figure``; with ``path`` it also saves it (written to a temporary
file and renamed, so no half-written image is left behind).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tendonvib.analysis.fit import FitResult
from tendonvib.analysis.frf import FRF
from tendonvib.analysis.timefreq import Spectrogram


def new_figure(nrows: int, height: float, sharex: bool = True):
    """A column of ``nrows`` axes, 7 inches wide (Agg backend when there is no display)."""
    import matplotlib

    if not os.environ.get("DISPLAY") and matplotlib.get_backend().lower() not in (
        "agg",
        "module://matplotlib_inline.backend_inline",
    ):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, 1, figsize=(7.0, height), sharex=sharex, constrained_layout=True)


def save_figure(fig, path: Path | str, dpi: int = 110) -> Path:
    """Save atomically; the format follows the file suffix."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def bode_plot(
    frfs: dict[str, FRF],
    fits: dict[str, FitResult] | None = None,
    unit: str = "mm/V",
    band: tuple[float, float] = (1.0, 100.0),
    path: Path | str | None = None,
    title: str = "",
):
    """Magnitude, phase and coherence of FRF estimates, with fitted models as lines (Fig. 3, 4)."""
    fig, (ax_m, ax_p, ax_c) = new_figure(3, 7.0)
    for label, frf in frfs.items():
        e = frf.band(*band)
        line = ax_m.loglog(e.f_hz, np.abs(e.H), ".", ms=3, label=f"{label} (H1)")[0]
        ax_p.semilogx(e.f_hz, np.degrees(np.unwrap(np.angle(e.H))), ".", ms=3, color=line.get_color())
        ax_c.semilogx(e.f_hz, e.coherence, "-", lw=1, color=line.get_color(), label=label)
    f = np.logspace(np.log10(band[0]), np.log10(band[1]), 400)
    for label, fit in (fits or {}).items():
        g = fit.response(f)
        line = ax_m.loglog(f, np.abs(g), "-", lw=1.2, label=label)[0]
        ax_p.semilogx(f, np.degrees(np.unwrap(np.angle(g))), "-", lw=1.2, color=line.get_color())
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
        save_figure(fig, path)
    return fig


def time_traces(
    t_s: np.ndarray,
    traces: dict[str, np.ndarray],
    unit: str = "mm",
    inset: tuple[float, float] | None = None,
    path: Path | str | None = None,
    title: str = "",
):
    """Time traces on one axis, optionally with a zoomed second panel over ``inset`` seconds (Fig. 2)."""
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
        save_figure(fig, path)
    return fig


def spectrogram_plot(
    spec: Spectrogram,
    profile: tuple[np.ndarray, np.ndarray] | None = None,
    f_max_hz: float = 150.0,
    ridge: np.ndarray | None = None,
    unit: str = "mm",
    path: Path | str | None = None,
    title: str = "",
):
    """Spectrogram in dB with the desired frequency profile and the measured ridge overlaid (Fig. 5(b))."""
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
        save_figure(fig, path)
    return fig
