"""The reproduction's figures (matplotlib), saved as PNG; an existing file is replaced only with ``force``.

Bode figures unwrap every phase from :data:`PHASE_REFERENCE_HZ`, inside the 10-100 Hz band
where Fig. 3 shows the channels agreeing, and put each curve on the branch nearest the first
curve's there: the integrated channels' noisy bins near 1 Hz cannot move a whole curve by 360
degrees, and curves that agree in the band overlay as in the paper.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tendonvib.reproduction import paper

__all__ = [
    "PHASE_REFERENCE_HZ",
    "NAMES",
    "inset",
    "fig2",
    "table1_plot",
    "filters_plot",
    "fig3",
    "fig4",
    "fig5",
    "mass_plot",
    "small_plot",
]

#: Where the Bode phases are unwrapped from, Hz (inside 10-100 Hz).
PHASE_REFERENCE_HZ = 20.0
#: Every file the figures below write, by figure.
NAMES = {
    "fig2": "fig2_traces.png",
    "table1": "table1.png",
    "filters": "filters.png",
    "fig3": "fig3_bode_attached.png",
    "fig3_compensated": "fig3_compensated.png",
    "fig4": "fig4_bode_detached.png",
    "fig5a": "fig5a_feedforward.png",
    "fig5b": "fig5b_spectrogram.png",
    "encoder_mass": "encoder_mass.png",
    "small_displacement": "small_displacement.png",
    "realism_filters": "realism_filters.png",
    "realism_noise": "realism_noise.png",
    "realism_small": "realism_small.png",
    "realism_rigs": "realism_rigs.png",
}


def _bode(frfs, fits, path, title, force):
    from tendonvib.analysis.plots import bode_plot

    fig = bode_plot(frfs, fits, path=path, title=title, force=force, phase_reference_hz=PHASE_REFERENCE_HZ)
    _close(fig)
    return path


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)


def _sine_fit(x: np.ndarray, phase: np.ndarray) -> complex:
    """The complex amplitude A of ``x = Im(A exp(j phase)) + c`` by least squares."""
    basis = np.column_stack([np.sin(phase), np.cos(phase), np.ones_like(phase)])
    (a_sin, a_cos, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(a_sin, a_cos)


def inset(run20k) -> dict:
    """What Fig. 2's inset shows, measured: over :data:`~.paper.FIG2_INSET_S` of the sweep, each
    integrated trace's lead over the encoder's (degrees and ms) and its amplitude ratio, from
    least-squares fits at the sweep's phase; and the lead its chain's analytic response gives
    at the sweep's mean frequency there (the rig of the run's configuration).

    Parameters
    ----------
    run20k : Channels
        Table I's first row's run.

    Returns
    -------
    dict
        ``window_s`` (s), ``f_hz`` (the mean frequency, Hz), and per side (``analog``,
        ``digital``): ``lead_deg`` (degrees), ``lead_ms`` (ms), ``amplitude_ratio`` and
        ``chain_lead_deg`` (degrees).
    """
    from tendonvib.cosim.rig import Rig
    from tendonvib.signals.sources import SweptSine

    t = run20k["time_s"]
    window = (t >= paper.FIG2_INSET_S[0]) & (t <= paper.FIG2_INSET_S[1])
    sweep = SweptSine(**run20k.config["components"]["source"]["options"])
    phase, f = sweep.phase(t[window]), float(np.mean(sweep.frequency(t[window])))
    encoder = _sine_fit(run20k["encoder_mm"][window], phase)
    rig = Rig.from_config(run20k.config, fs_hz=float(run20k.attrs["daq_rate_hz"]))
    out: dict[str, Any] = {"window_s": list(paper.FIG2_INSET_S), "f_hz": f}
    for key in ("lead_deg", "lead_ms", "amplitude_ratio", "chain_lead_deg"):
        out[key] = {}
    for side in ("analog", "digital"):
        ratio = _sine_fit(run20k[f"{side}_mm"][window], phase) / encoder
        lead = float(np.degrees(np.angle(ratio)))
        out["lead_deg"][side], out["lead_ms"][side] = lead, lead / 360.0 / f * 1e3
        out["amplitude_ratio"][side] = float(abs(ratio))
        out["chain_lead_deg"][side] = float(np.degrees(np.angle(rig.channel(f"{side}_mm").response(f))))
    return out


def fig2(run20k, out: Path, force: bool = False) -> Path:
    """Fig. 2: the first row's encoder, analog and digital traces, with the paper's inset.

    Parameters
    ----------
    run20k : Channels
        Table I's first row's run.
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import time_traces

    t = run20k["time_s"]
    traces = {"encoder": run20k["encoder_mm"], "analog": run20k["analog_mm"], "digital": run20k["digital_mm"]}
    fig = time_traces(
        t,
        traces,
        inset=paper.FIG2_INSET_S if t[-1] > paper.FIG2_INSET_S[1] else None,
        path=out / NAMES["fig2"],
        title=f"Fig. 2: the Table I sweep at {run20k.attrs['daq_rate_hz']:g} Hz, encoder attached",
        force=force,
    )
    _close(fig)
    return out / NAMES["fig2"]


def table1_plot(t1: dict, out: Path, force: bool = False) -> Path:
    """Table I: every column and the paper's against the loop rate.

    Parameters
    ----------
    t1 : dict
        Table I's data (:func:`~.table1.table1`).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import new_figure, save_figure

    fig, axes = new_figure(2, 5.6)
    r = t1["rates_hz"]
    for ax, side in zip(axes, ("analog", "digital"), strict=True):
        key = f"{side}_pct"
        ax.semilogx(r, t1["held"][key], "o-", label="held drive (main column)")
        ax.semilogx(r, t1["decimated"][key], "s-.", label=f"{r[0]:g}-Hz record decimated offline")
        ax.semilogx(r, t1["swept_cosine"][key], "^:", label="held drive, swept-cosine law")
        ax.semilogx(r, t1["paper"][key], "kD--", mfc="none", label="paper")
        ax.set_ylabel(f"{side}: Eq. (1) (%)")
        ax.set_ylim(0, min(200, 1.1 * max(100, *t1["held"][key])))
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("loop rate (Hz)")
    axes[0].set_title("Table I: percent error of integration against the encoder")
    path = save_figure(fig, out / NAMES["table1"], force=force)
    _close(fig)
    return path


def filters_plot(fs: dict, out: Path, force: bool = False) -> Path:
    """The filter study: each Butterworth choice's error, without and with noise.

    Parameters
    ----------
    fs : dict
        The filter study's data (:func:`~.experiments.filter_study`).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import new_figure, save_figure

    fig, ax = new_figure(1, 3.0)
    labels = [f"n={c['order']}\n{c['fc_hz']} Hz" + ("" if c["paper_tested"] else "*") for c in fs["choices"]]
    ax.bar(labels, [c["pct"] for c in fs["choices"]], color="C0", label="noise-free")
    noise = fs["noisy"]["noise_mps2_per_rtHz"]
    ax.plot(
        labels, [c["pct"] for c in fs["noisy"]["choices"]], "ks", label=f"accelerometer noise {noise:g} m/s^2/sqrt(Hz)"
    )
    ax.set_ylabel("percent error (%)")
    ax.set_title("Butterworth choices of section II-D (* not among the paper's)")
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", alpha=0.3)
    path = save_figure(fig, out / NAMES["filters"], force=force)
    _close(fig)
    return path


def fig3(arrays: dict, out: Path, force: bool = False) -> tuple[Path, Path]:
    """Fig. 3 by the paper's method (H1, the fits of both bands of Table II's rows), and the
    pipeline's chain-compensated estimates.

    Parameters
    ----------
    arrays : dict
        The attached identification's arrays (``paper_method`` and ``pipeline``: ``frfs`` and
        ``fits``).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        The two figures.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    lit = arrays["paper_method"]
    fits = {f"{k}, fit {band}": v for band, by in lit["fits"].items() for k, v in by.items()}
    a = _bode(lit["frfs"], fits, out / NAMES["fig3"], "Fig. 3: encoder attached (the paper's method)", force)
    exact = arrays["pipeline"]
    frfs = {"encoder" if k == "encoder" else f"{k} / its chain": v for k, v in exact["frfs"].items()}
    fits = {f"{k}, fit": v for k, v in exact["fits"].items()}
    title = "Encoder attached: integrated channels with their chains' responses divided out"
    b = _bode(frfs, fits, out / NAMES["fig3_compensated"], title, force)
    return a, b


def fig4(arrays: dict, out: Path, force: bool = False) -> Path:
    """Fig. 4 by the paper's method: the analog and digital fits of its band, the true cone, Eq. (4).

    Parameters
    ----------
    arrays : dict
        The detached identification's arrays (``paper_method`` and ``pipeline``).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    lit, exact = arrays["paper_method"], arrays["pipeline"]
    frfs = dict(lit["frfs"]) | {"true cone": exact["frfs"]["cone"]}
    band = next(iter(lit["fits"]))
    fits = {f"{k}, fit {band}": v for k, v in lit["fits"][band].items()} | {"Eq. (4), paper": paper.EQ4_MODEL.response}
    return _bode(frfs, fits, out / NAMES["fig4"], "Fig. 4: encoder detached (the paper's method)", force)


def fig5(extra: dict, out: Path, force: bool = False) -> tuple[Path, Path]:
    """Fig. 5(a) the displacement under feedforward, (b) its spectrogram with the profile.

    Parameters
    ----------
    extra : dict
        The feedforward's arrays (:func:`~.experiments.feedforward`).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    (pathlib.Path, pathlib.Path)
        Figs. 5(a) and 5(b).

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import spectrogram_plot, time_traces

    run = extra["run"]
    fig = time_traces(
        run["time_s"],
        {"analog integration": run["analog_mm"], "true cone": run["cone_mm"]},
        path=out / NAMES["fig5a"],
        title=f"Fig. 5(a): feedforward ({extra['label']} model), +-1 mm, 20 -> 100 Hz",
        force=force,
    )
    _close(fig)
    fig = spectrogram_plot(
        extra["spec"],
        (np.array(extra["times"]), np.array(extra["freqs"])),
        path=out / NAMES["fig5b"],
        title="Fig. 5(b): spectrogram of the analog displacement",
        force=force,
    )
    _close(fig)
    return out / NAMES["fig5a"], out / NAMES["fig5b"]


def mass_plot(em: dict, out: Path, force: bool = False) -> Path:
    """The encoder-mass sweep: resonance, damping and bandwidth against mass.

    Parameters
    ----------
    em : dict
        The sweep's data (:func:`~.experiments.encoder_mass`).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import new_figure, save_figure

    fig, axes = new_figure(3, 6.0)
    m = [r["mass_kg"] * 1e3 for r in em["rows"]]
    for ax, key, label in zip(
        axes,
        ("resonance_hz", "zeta", "bandwidth_hz"),
        ("resonance (Hz)", "damping ratio (-)", "-3 dB bandwidth (Hz)"),
        strict=True,
    ):
        ax.plot(m, [r[key] for r in em["rows"]], "o-")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[2].set_xlabel("encoder mass (g); 0 = detached")
    axes[0].set_title("Encoder-mass sweep (fits to simulated FRFs)")
    path = save_figure(fig, out / NAMES["encoder_mass"], force=force)
    _close(fig)
    return path


def small_plot(sd: dict, out: Path, force: bool = False) -> Path:
    """Small displacements: the errors against ADC bits and accelerometer noise.

    Parameters
    ----------
    sd : dict
        The study's data (:func:`~.experiments.small_displacement`).
    out : pathlib.Path
        Folder of the figures.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import new_figure, save_figure

    fig, axes = new_figure(2, 5.0, sharex=False)
    axes[0].plot(sd["adc_bits"], sd["by_bits"]["analog_pct"], "o-", label="analog")
    axes[0].plot(sd["adc_bits"], sd["by_bits"]["digital_pct"], "s-", label="digital")
    axes[0].set_xlabel("ADC resolution (bits)")
    axes[0].legend(fontsize=7)
    n = np.array(sd["noise_mps2_per_rtHz"])
    x = np.where(n > 0, n, n[n > 0].min() / 3)
    axes[1].semilogx(x, sd["by_noise"]["analog_pct"], "o-", label="analog")
    axes[1].semilogx(x, sd["by_noise"]["digital_pct"], "s-", label="digital")
    axes[1].set_xlabel("accelerometer noise density (m/s^2/sqrt(Hz); leftmost point: none)")
    for ax in axes:
        ax.set_ylabel("percent error (%)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Small displacements: {sd['window_s'][0]:g}-{sd['window_s'][1]:g} s of the sweep")
    path = save_figure(fig, out / NAMES["small_displacement"], force=force)
    _close(fig)
    return path
