"""``tendonvib summary``: the vibrator's command -> displacement response, from the linearised
FMUs of the two ready identification systems, beside the paper's values."""

from __future__ import annotations

from dataclasses import dataclass

from tendonvib.reproduction import paper

__all__ = ["SummaryRow", "summary", "format_summary"]


@dataclass
class SummaryRow:
    """Dominant mode of one setup: K (m/V), zeta, wn (rad/s), resonance peak (Hz, m/V).

    Parameters
    ----------
    setup : str
        The setup's name (a key of :data:`SETUPS`).
    K_m_per_V : float
        Static gain, m/V.
    zeta : float
        Damping ratio.
    wn_rad_s : float
        Natural frequency, rad/s.
    fn_hz : float
        Natural frequency, Hz.
    peak_hz : float
        Frequency of the resonance peak, Hz.
    peak_m_per_V : float
        Gain at the peak, m/V.
    paper : dict
        The paper's values: ``K_mm_per_V`` (mm/V), ``zeta``, ``wn_rad_s`` (rad/s).
    """

    setup: str
    K_m_per_V: float
    zeta: float
    wn_rad_s: float
    fn_hz: float
    peak_hz: float
    peak_m_per_V: float
    paper: dict


#: setup -> (ready system whose speaker parameters are used, monolithic model, displacement output, paper's values)
SETUPS = {
    "with encoder (read head)": ("multisine-encoder", "Vibrator.VibratorWithEncoder", "x_head", "speaker.", "table2"),
    "without encoder (cone)": ("multisine-detached", "Vibrator.Speaker", "x_cone", "", "eq4"),
}


def summary() -> list[SummaryRow]:
    """Linearise each setup's FMU with the amplifier setting of its ready system."""
    from tendonvib.analysis.linearize import linearize_fmu, modal_summary
    from tendonvib.cosim.system import load_config
    from tendonvib.fmus import build_fmu

    rows = []
    for label, (system, model, output, prefix, reference) in SETUPS.items():
        speaker = load_config(system)["components"]["speaker"].get("parameters", {})
        params = {prefix + name: value for name, value in speaker.items()}
        s = modal_summary(linearize_fmu(build_fmu(model), ["u"], [output], params))
        eq4 = paper.EQ4_MODEL
        ref = (
            paper.TABLE2["encoder"]
            if reference == "table2"
            else {"K_mm_per_V": eq4.K, "zeta": eq4.zeta, "wn_rad_s": eq4.wn_rad_s}
        )
        rows.append(SummaryRow(label, s.static_gain, s.zeta, s.wn_rad_s, s.fn_hz, s.peak_hz, s.peak_gain, ref))
    return rows


def format_summary(rows: list[SummaryRow]) -> str:
    """The summary as the table ``tendonvib summary`` prints.

    Parameters
    ----------
    rows : list of SummaryRow
        :func:`summary`'s rows.

    Returns
    -------
    str
        The table, gains in mm/V.
    """
    lines = [
        "Frequency response of the vibrator, command voltage -> displacement (linearised FMUs)",
        f"{'setup':28s} {'K (mm/V)':>10s} {'zeta (-)':>9s} {'wn (rad/s)':>11s} {'fn (Hz)':>8s} "
        f"{'peak (Hz)':>10s} {'|G| peak (mm/V)':>16s}",
    ]
    for r in rows:
        lines.append(
            f"{r.setup:28s} {r.K_m_per_V * 1e3:10.4f} {r.zeta:9.4f} {r.wn_rad_s:11.2f} {r.fn_hz:8.2f} "
            f"{r.peak_hz:10.2f} {r.peak_m_per_V * 1e3:16.4f}"
        )
        p = r.paper
        lines.append(
            f"{'':28s} paper: K = {p['K_mm_per_V']:.4f} mm/V, zeta = {p['zeta']:.4f}, wn = {p['wn_rad_s']:.2f} rad/s"
        )
    return "\n".join(lines)
