"""The reproduction's figures (matplotlib), saved as PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tendonvib.analysis.plots import bode_plot, new_figure, save_figure, spectrogram_plot, time_traces
from tendonvib.reproduction import paper


def fig2(run, out: Path) -> Path:
    t = run["time_s"]
    traces = {"encoder": run["encoder_mm"], "analog": run["analog_mm"], "digital": run["digital_mm"]}
    time_traces(
        t,
        traces,
        inset=(8.2, 8.6) if t[-1] > 8.6 else None,
        path=out / "fig2_traces.png",
        title="Fig. 2: 1-50 Hz sweep at 20 kHz, encoder attached",
    )
    return out / "fig2_traces.png"


def table1_plot(t1: dict, out: Path) -> Path:
    fig, ax = new_figure(1, 3.4)
    r = t1["rates_hz"]
    ax.semilogx(r, t1["analog_pct"], "o-", label="analog (sim)")
    ax.semilogx(r, t1["digital_pct"], "s-", label="digital (sim)")
    ax.semilogx(r, t1["paper_analog_pct"], "o--", mfc="none", label="analog (paper)")
    ax.semilogx(r, t1["paper_digital_pct"], "s--", mfc="none", label="digital (paper)")
    ax.semilogx(r, t1["slow_current_loop"]["digital_pct"], "^:", label="digital, 100 Hz current loop (sim)")
    ax.set_xlabel("sampling rate (Hz)")
    ax.set_ylabel("percent error, Eq. (1) (%)")
    ax.set_ylim(0, min(200, 1.1 * max(max(t1["digital_pct"]), 100)))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Table I")
    return save_figure(fig, out / "table1.png")


def filters_plot(fs: dict, out: Path) -> Path:
    fig, ax = new_figure(1, 3.0)
    labels = [f"n={c['order']}\n{c['fc_hz']} Hz" for c in fs["choices"]]
    ax.bar(labels, [c["pct"] for c in fs["choices"]], color="C0", label="noise-free")
    if "noisy" in fs:
        ax.plot(labels, [c["pct"] for c in fs["noisy"]["choices"]], "ks", label=fs["noisy"]["label"])
    ax.set_ylabel("percent error (%)")
    ax.set_title("Butterworth choices of section II-D (20 kHz sweep)")
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", alpha=0.3)
    return save_figure(fig, out / "filters.png")


def fig3(data: dict, out: Path) -> Path:
    bode_plot(
        data["frfs"]["attached"],
        {f"{k} fit": v for k, v in data["fits"]["attached"].items()},
        path=out / "fig3_bode_attached.png",
        title="Fig. 3: encoder attached",
    )
    return out / "fig3_bode_attached.png"


def fig4(data: dict, out: Path) -> Path:
    import control

    from tendonvib.analysis.fit import FitResult

    frfs = {k: v for k, v in data["frfs"]["detached"].items() if k != "true"}
    fits = {f"{k} fit": v for k, v in data["fits"]["detached"].items() if k != "true"}
    eq4 = control.tf([paper.EQ4["num"]], [1.0, paper.EQ4["a1"], paper.EQ4["a0"]])
    fits["Eq. (4), paper"] = FitResult(eq4, {}, {}, 0.0)
    bode_plot(frfs, fits, path=out / "fig4_bode_detached.png", title="Fig. 4: encoder detached")
    return out / "fig4_bode_detached.png"


def fig5(ff: dict, extra: dict, out: Path) -> tuple[Path, Path]:
    run = extra["run"]
    time_traces(
        run["time_s"],
        {"analog integration": run["analog_mm"], "true cone": run["cone_mm"]},
        path=out / "fig5a_feedforward.png",
        title="Fig. 5(a): feedforward, +-1 mm, 20 -> 100 Hz",
    )
    times = extra["times"]
    spectrogram_plot(
        extra["spec"],
        (np.array(times), np.array([20.0, 20.0, 100.0, 100.0])),
        path=out / "fig5b_spectrogram.png",
        title="Fig. 5(b): spectrogram of the analog displacement",
    )
    return out / "fig5a_feedforward.png", out / "fig5b_spectrogram.png"


def mass_plot(em: dict, out: Path) -> Path:
    fig, axes = new_figure(3, 6.0)
    m = [r["mass_kg"] * 1e3 for r in em["rows"]]
    axes[0].plot(m, [r["resonance_hz"] for r in em["rows"]], "o-")
    axes[0].set_ylabel("resonance (Hz)")
    axes[1].plot(m, [r["zeta"] for r in em["rows"]], "o-")
    axes[1].set_ylabel("damping ratio (-)")
    axes[2].plot(m, [r["bandwidth_hz"] for r in em["rows"]], "o-")
    axes[2].set_ylabel("-3 dB bandwidth (Hz)")
    axes[2].set_xlabel("encoder mass (g); 0 = detached")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Encoder-mass sweep (fits to simulated FRFs)")
    return save_figure(fig, out / "encoder_mass.png")


def small_plot(sd: dict, out: Path) -> Path:
    fig, axes = new_figure(2, 5.0, sharex=False)
    axes[0].plot(sd["adc_bits"], sd["by_bits"]["analog_pct"], "o-", label="analog")
    axes[0].plot(sd["adc_bits"], sd["by_bits"]["digital_pct"], "s-", label="digital")
    axes[0].set_xlabel("ADC resolution (bits)")
    axes[0].set_ylabel("percent error (%)")
    axes[0].legend(fontsize=7)
    n = np.array(sd["noise_mps2_per_rtHz"])
    x = np.where(n > 0, n, n[n > 0].min() / 3)
    axes[1].semilogx(x, sd["by_noise"]["analog_pct"], "o-", label="analog")
    axes[1].semilogx(x, sd["by_noise"]["digital_pct"], "s-", label="digital")
    axes[1].set_xlabel("accelerometer noise density (m/s^2/sqrt(Hz); leftmost point: none)")
    axes[1].set_ylabel("percent error (%)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Small displacements: {sd['window_s'][0]:g}-{sd['window_s'][1]:g} s of the sweep")
    return save_figure(fig, out / "small_displacement.png")
