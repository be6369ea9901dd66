"""The paper's findings that rest on the rig's imperfections, on a drawn rig beside the ideal
one: section II-D's filter choice (:mod:`.filter_study`), section III-A's noise and small-
displacement observations (:mod:`.noise_study`). :func:`study` runs them (``realism.json``),
:func:`comparisons` adds their claims and causes to the report's (:mod:`.comparisons`'
:class:`~.comparisons.Ledger`), :func:`section` words them, :func:`figures` draws them.

The drawn rig is :data:`SEED`'s (``--rig 1``: cosim/imperfections.py); every record on one rig
shares one draw of its noise (run seed 0).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tendonvib.reproduction import comparisons as cmp
from tendonvib.reproduction import filter_study as fst
from tendonvib.reproduction import noise_study as nst
from tendonvib.reproduction import paper
from tendonvib.reproduction.rig_signals import RigPaths

__all__ = [
    "SEED",
    "NOISE_TOL",
    "PREDICTED_TOL",
    "DRIFT_TOL",
    "PHASE_TOL_DEG",
    "FIGURES",
    "RIGS",
    "study",
    "comparisons",
    "explain",
    "section",
    "figures",
]

#: The drawn rig's seed.
SEED = 1
#: Digital against analog noise: an RMS from a few Welch segments of one noise draw spreads by
#: about this fraction (assumed: 1/sqrt(K) for K = 15 half-overlapping segments is 26 %, over
#: the band's many bins much less; 20 % is taken).
NOISE_TOL = 0.20
#: The measured noise against its closed form: the Welch estimate's spread and the digital
#: path's start transient after 3 s (assumed).
PREDICTED_TOL = 0.25
#: The paper's filter against the best: within cmp.FLAT_POINTS (5 points of Eq. (1)), as the
#: co-simulated filter study's claims; the what-if's rows ask whether it is the best (0 points).
#: Small displacements: digital above analog (0 points), as the co-simulated study's claim.
#: A drift "more than twice" the paper's pick's: a relative difference above this.
DRIFT_TOL = 1.0
#: A phase error larger than the paper's pick's: above it by more than this, degrees.
PHASE_TOL_DEG = 1.0
#: Figure file names (registered in :data:`tendonvib.reproduction.figures.NAMES`).
FIGURES = {"realism_filters": "realism_filters.png", "realism_noise": "realism_noise.png",
           "realism_small": "realism_small.png"}  # fmt: skip
PICK = fst.label(*paper.PAPER_FILTER)
RIGS = ("ideal", "realistic")


def _noise_json(floors: dict, pred: dict | None) -> dict:
    out = {}
    for p in nst.PATHS:
        out[p] = {f"{k}_{key}": floors[k][p][key] for k in ("rest", "driven") for key in nst.BANDS_HZ}
        if pred is not None:
            out[p] |= {f"predicted_rest_{key}": pred[p][key] for key in nst.BANDS_HZ}
    return out


def study(quick: bool = False) -> tuple[dict, dict]:
    """The three studies on the ideal rig and on :data:`SEED`'s: realism.json's content and the
    arrays of the figures.

    Parameters
    ----------
    quick : bool
        The quick reproduction's shorter records (:func:`.filter_study.duration`) and its one-row
        what-if (:data:`.filter_study.WHAT_IF_QUICK`).

    Returns
    -------
    data : dict
        realism.json's content: ``seed``, ``duration_s`` and ``discard_s`` (s), ``paper_filter``,
        ``filters`` (per rig of :data:`RIGS`, :func:`.filter_study.study_rig`; ``what_if`` and
        ``best``), ``noise`` (per rig and path, the RMS in each band of
        :data:`.noise_study.BANDS_HZ` at rest and driven, um, and on the drawn rig the closed
        form's at rest; ``driven_amplitude_mm``, mm; the drawn rig's paths also at the top;
        ``drive_hz`` and ``bands_hz``, Hz), ``small`` (per rig,
        :func:`.noise_study.small_study`), ``offset_at_adc_V`` (V) and
        ``declared_sensitivity_V_per_mps2`` (V/(m/s^2)) of the drawn rig.
    arrays : dict
        Per rig, :func:`.noise_study.noise_study`'s floors (the PSDs of :func:`figures`).
    """
    sigs = fst.signals(quick)
    n = len(sigs[0]["x"])
    out: dict[str, Any]
    out = {"seed": SEED, "duration_s": fst.duration(quick), "discard_s": paper.TABLE1_SWEEP["discard_s"],
           "paper_filter": PICK, "filters": {}, "noise": {}, "small": {}}  # fmt: skip
    arrays = {}
    for rig, seed in zip(RIGS, (None, SEED), strict=True):
        paths = RigPaths.make(seed)
        added = paths.added(n)
        out["filters"][rig] = fst.study_rig(paths, sigs, added)
        floors = nst.noise_study(paths, n, added)
        arrays[rig] = floors
        out["noise"][rig] = _noise_json(floors, floors.get("predicted"))
        out["noise"][rig]["driven_amplitude_mm"] = floors["driven"]["amplitude_mm"]
        out["small"][rig] = nst.small_study(paths, sigs[0], n, added)
        if seed is not None:
            out["offset_at_adc_V"] = float(np.median(added["accel"]))
            out["declared_sensitivity_V_per_mps2"] = paths.sensitivity
            rows = fst.WHAT_IF_QUICK if quick else fst.WHAT_IF
            out["filters"]["what_if"] = fst.what_if(paths, sigs, added, rows)
    out["filters"]["best"] = out["filters"]["realistic"]["best"]
    out["noise"] |= {p: out["noise"]["realistic"][p] for p in nst.PATHS}
    out["noise"] |= {"drive_hz": nst.DRIVE_HZ, "bands_hz": {k: [lo, hi or nyquist_hz()] for k, (lo, hi)
                     in nst.BANDS_HZ.items()}}  # fmt: skip
    return out, arrays


def nyquist_hz() -> float:
    """The DAQ's Nyquist frequency, Hz (the top of the broadband RMS)."""
    from tendonvib.reproduction.rig_signals import daq_settings

    return daq_settings()["fs_hz"] / 2


# -- the claims and causes --


def _filter_claims(L: cmp.Ledger) -> None:
    fl = L.results["realism"]["filters"]
    for rig in RIGS:
        best = fl[rig]["best"]
        L.claim(f"realism.filters.{rig}", "filters", f"the paper's filter against the best, {rig} rig",
                f"realism.filters.{rig}.filters.{PICK}.score_pct", f"realism.filters.{rig}.filters.{best}.score_pct",
                cmp.FLAT_POINTS, test="at_most", against="model", reference_label=f"the best ({best})'s {{r}}",
                short=f"{rig} rig")  # fmt: skip
    low = [k for k, v in fl["realistic"]["filters"].items() if v["fc_hz"] < paper.PAPER_FILTER[1]]
    L.cause("realism.filters.drift", "filters", [f"realism.filters.realistic.filters.{k}.max_drift_um" for k in low],
            lambda: [L.claim(f"realism.filters.drift.{k}", "filters.drift", f"drift of {k} over the paper's filter's",
                             f"realism.filters.realistic.filters.{k}.max_drift_um",
                             f"realism.filters.realistic.filters.{PICK}.max_drift_um", DRIFT_TOL, measure="relative",
                             test="above", against="model", reference_label="the paper's filter's {r} um")
                     for k in low])  # fmt: skip
    high = [k for k, v in fl["realistic"]["filters"].items() if (v["fc_hz"], v["order"]) > paper.PAPER_FILTER[::-1]]
    band = f"{fst.BAND_HZ[0]:g} Hz"
    L.cause("realism.filters.phase", "filters",
            [f"realism.filters.realistic.filters.{k}.signals.{band}.phase_error_deg" for k in high],
            lambda: [L.claim(f"realism.filters.phase.{k}", "filters.phase", f"{band} phase error of {k}",
                             f"realism.filters.realistic.filters.{k}.signals.{band}.phase_error_deg",
                             f"realism.filters.realistic.filters.{PICK}.signals.{band}.phase_error_deg", PHASE_TOL_DEG,
                             measure="absolute", unit="deg", test="above", against="model",
                             reference_label="the paper's filter's {r}") for k in high])  # fmt: skip
    for i, row in enumerate(fl["what_if"]["rows"]):
        L.claim(f"realism.filters.what_if.{i}", "filters.what_if", f"the paper's filter, best: {row['name']}",
                f"realism.filters.what_if.rows[{i}].scores_pct.{PICK}",
                f"realism.filters.what_if.rows[{i}].scores_pct.{row['best']}", 0.0, test="at_most", against="model",
                reference_label=f"the best ({row['best']})'s {{r}}")  # fmt: skip


def _noise_claims(L: cmp.Ledger) -> None:
    for cid, key, what in (("noise", "rest_rms_um", "at rest"),
                           ("noise.band", "rest_band_rms_um", "at rest, 20-100 Hz"),
                           ("noise.driven", "driven_rms_um", "driven"),
                           ("noise.driven.band", "driven_band_rms_um", "driven, 20-100 Hz")):  # fmt: skip
        L.claim(cid, "noise", f"drawn rig, digital noise RMS against analog, {what}", f"realism.noise.digital.{key}",
                f"realism.noise.analog.{key}", NOISE_TOL, measure="relative", test="at_most", unit="um",
                against="model", reference_label="the analog path's {r} um", short=what)  # fmt: skip
    L.cause("noise.closed_form", "noise", [f"realism.noise.{p}.predicted_rest_rms_um" for p in nst.PATHS], lambda: [
        L.claim(f"noise.closed_form.{p}", "noise.closed_form", f"drawn rig, {p} noise RMS at rest, closed form",
                f"realism.noise.{p}.rest_rms_um", f"realism.noise.{p}.predicted_rest_rms_um", PREDICTED_TOL,
                measure="relative", unit="um", against="model", reference_label="the closed form's {r} um")
        for p in nst.PATHS])  # fmt: skip


def _small_claims(L: cmp.Ledger) -> None:
    sm = L.results["realism"]["small"]
    for rig in RIGS:
        L.claim(
            f"small.{rig}.window",
            "small",
            f"{rig} rig, Fig. 2's window, digital error against analog",
            f"realism.small.{rig}.window.digital",
            f"realism.small.{rig}.window.analog",
            0.0,
            test="above",
            against="model",
            reference_label="the analog's {r}",
            short=f"{rig} rig, window",
        )
        amplitude = sm[rig]["sines"]["amplitude_mm"][0]
        L.claim(f"small.{rig}.smallest", "small", f"{rig} rig, {amplitude:g} mm at {nst.DRIVE_HZ:g} Hz, digital "
                "error against analog", f"realism.small.{rig}.sines.digital_pct[0]",
                f"realism.small.{rig}.sines.analog_pct[0]", 0.0, test="above", against="model",
                reference_label="the analog's {r}", short=f"{rig} rig, {amplitude * 1e3:g} um")  # fmt: skip


def comparisons(results: dict, found: dict) -> None:
    """Add the studies' claims and causes to ``found`` (:func:`~.comparisons.all_comparisons`'),
    in place; the tested noise claims replace the untested one (nothing without ``realism``).

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file (``realism``: :func:`study`'s).
    found : dict
        The computed comparisons; its ``claims`` and ``causes`` (by id) get the studies'.
    """
    if "realism" not in results:
        return
    L = cmp.Ledger(results)
    _filter_claims(L)
    _noise_claims(L)
    _small_claims(L)
    found["claims"] |= L.claims
    found["causes"] |= L.causes


# -- the report's sections --


def _words():
    from tendonvib.reproduction import sections

    return sections


def explain(rep, r: dict, c: dict, group: str) -> str | None:
    """The studies' explanation of a gap of the paper's statement ``group`` (None: they have none).

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``realism``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims and causes).
    group : str
        The claim group of :mod:`.comparisons` with the gap (``filters...`` and ``noise...`` have
        an explanation).

    Returns
    -------
    str or None
        The explanation in words, with the runs that show it.
    """
    s = _words()
    causes = c["causes"]
    if group.startswith("filters") and "realism.filters.drift" in causes:
        return f"on the drawn rig, {_why_filters(rep, c)}"
    if group.startswith("noise") and "noise.closed_form" in causes:
        return (
            s.because(
                rep,
                causes["noise.closed_form"],
                "each path's noise is its data-sheet sources through its stages and the ADC",
                "the noise is not what the data-sheet sources give",
            )
            + f"; {_low_share(r)}"
        )
    return None


def _low_share(r: dict) -> str:
    """How much of each path's noise at rest on the drawn rig is in 0.5-5 Hz, in words."""
    nz = r["realism"]["noise"]
    parts = [f"{p} {nz[p]['rest_low_rms_um']:.3g} of {nz[p]['rest_rms_um']:.3g} um" for p in nst.PATHS]
    return "the part in 0.5-5 Hz, where the double integration passes the most: " + ", ".join(parts)


def _why_filters(rep, c: dict) -> str:
    s = _words()
    drift = [c["claims"][k] for k in c["causes"]["realism.filters.drift"]["support"]]
    phase = [c["claims"][k] for k in c["causes"]["realism.filters.phase"]["support"]]
    d = "; ".join(f"{x['label'].split(' ')[2]} {s.said(rep, x)}" for x in drift)
    p = "; ".join(f"{x['label'].split(' ')[-1]} {s.said(rep, x)}" for x in phase)
    return (
        s.because(rep, c["causes"]["realism.filters.drift"], f"the lower corners lose on drift: they pass more of "
                  f"what the rig adds below {fst.DRIFT_HZ:g} Hz, its offsets' start transient, thermal drift and 1/f "
                  f"noise ({d})", f"the lower corners do not lose on drift alone ({d})")
        + "; " + s.because(rep, c["causes"]["realism.filters.phase"], f"the higher corners and order lose on phase "
                           f"({p})", f"the higher corners do not lose on phase alone ({p})")
    )  # fmt: skip


def _filters_table(rep, fl: dict) -> None:
    band = f"{fst.BAND_HZ[0]:g} Hz"
    rows = []
    for k, v in fl["realistic"]["filters"].items():
        i = fl["ideal"]["filters"][k]
        tested = (v["order"], v["fc_hz"]) in paper.FILTER_CHOICES
        rows.append([v["order"], v["fc_hz"], "yes" if tested else "no", i["score_pct"], v["score_pct"],
                     v["max_amplitude_error_pct"], v["signals"][band]["phase_error_deg"],
                     i["max_drift_um"], v["max_drift_um"]])  # fmt: skip
    rep.table(["n", "fc (Hz)", "tested by the paper", "score, ideal (%)", "score, drawn (%)",
               "amplitude error 20-100 Hz, drawn (%)", f"phase error at {band}, drawn (deg)",
               "drift, ideal (um)", "drift, drawn (um)"], rows)  # fmt: skip


def filters_section(rep, r: dict, c: dict) -> None:
    """Section II-D's filters on the ideal and the drawn rig, why the best wins, and the offset what-if.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``realism``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims and causes).
    """
    s, re_ = _words(), r["realism"]
    fl, claims = re_["filters"], c["claims"]
    rep.h2(f"Filter study on a drawn rig (section II-D, rig seed {re_['seed']})")
    _filters_table(rep, fl)
    sens = re_["offset_at_adc_V"] / re_["declared_sensitivity_V_per_mps2"]
    sines = ", ".join(f"{f:g}" for f in (*fst.BELOW_HZ, *fst.BAND_HZ))
    text = (
        f"Every filter of section II-D and n = 3 at 1 Hz integrate the same records: the Table I sweep and sines at "
        f"{sines} Hz, {re_['duration_s']:g} s each, the sweep's 1-V command through the attached plant (Table II's "
        "encoder row), the board and the ADC, on the ideal rig and on the drawn one, whose offsets, thermal drift, "
        f"1/f and white noise reach the ADC as in the co-simulation (a DC offset of {re_['offset_at_adc_V']:.3f} V at "
        f"the acceleration channel, about {sens:.2f} m/s^2). Each filter starts from rest; errors are against the "
        f"true displacement after the first {re_['discard_s']:g} s. The score is the mean Eq. (1) over the sweep and "
        f"the {', '.join(f'{f:g}' for f in fst.BAND_HZ)} Hz sines (assumed: the paper names no figure of merit "
        f"beyond amplitude and phase); drift is the RMS of the estimate below {fst.DRIFT_HZ:g} Hz. "
        f"On the drawn rig the best is {fl['realistic']['best']}, and the paper's filter (n = 2 at 1 Hz) gives "
        f"{s.said(rep, claims['realism.filters.realistic'])}; on the ideal rig the best is {fl['ideal']['best']}, and "
        f"it gives {s.said(rep, claims['realism.filters.ideal'])}. Why, on the drawn rig: {_why_filters(rep, c)}. "
    )
    held = []
    for i, row in enumerate(fl["what_if"]["rows"]):
        x = claims[f"realism.filters.what_if.{i}"]
        held.append(f"{row['name']} (DC {row['offset_V']:.4f} V), best {row['best']}: {s.said(rep, x)}")
    text += ("What the rig needs for the paper's filter to be the best: the drawn rig again with its DC offset at the "
             "acceleration channel, and the rest it adds there (drift, 1/f and white noise), scaled: "
             + "; ".join(held) + ". " + _threshold(fl["what_if"]["rows"], fl["realistic"]["best"]))  # fmt: skip
    rep.p(text)
    rep.img(FIGURES["realism_filters"], "Score and drift of each filter, ideal and drawn rig.")


def _threshold(rows: list[dict], drawn_best: str) -> str:
    """From which scale of everything the drawn rig adds the paper's filter is the best, in words."""
    scaled = sorted((r for r in rows if r["dc_scale"] == r["rest_scale"]), key=lambda r: r["rest_scale"])
    if not scaled:
        return ""
    picks = [r["best"] == PICK for r in scaled] + [drawn_best == PICK]  # x1: the drawn rig's own study
    first = next((i for i in range(len(picks)) if all(picks[i:])), None)
    if first is None:
        return "The paper's filter is not the best on the drawn rig itself."
    if first == 0:
        return f"The paper's filter is the best at every scale tried, from x{scaled[0]['rest_scale']:g}."
    below = scaled[first - 1]
    at = "x1 (the drawn rig)" if first == len(scaled) else f"x{scaled[first]['rest_scale']:g}"
    return (f"The paper's filter is the best from {at} of what the drawn rig adds up; at x{below['rest_scale']:g} "
            f"the best is {below['best']}.")  # fmt: skip


def _noise_table(rep, nz: dict) -> None:
    rows = []
    for rig in RIGS:
        for p in nst.PATHS:
            x = nz[rig][p]
            rows.append([rig, p, x["rest_rms_um"], x["rest_band_rms_um"], x["driven_rms_um"], x["driven_band_rms_um"],
                         x.get("predicted_rest_rms_um", "")])  # fmt: skip
    rep.table(["rig", "path", "at rest (um)", "at rest, 20-100 Hz (um)", "driven (um)", "driven, 20-100 Hz (um)",
               "closed form at rest (um)"], rows)  # fmt: skip


def noise_section(rep, r: dict, c: dict) -> None:
    """Analog against digital displacement noise, at rest and driven, on both rigs (section III-A).

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``realism``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims and causes).
    """
    s, re_ = _words(), r["realism"]
    nz, claims = re_["noise"], c["claims"]
    rep.h2("Analog against digital noise (section III-A)")
    _noise_table(rep, nz)
    hi = nz["bands_hz"]["rms_um"][1]
    text = (
        f"Each path's displacement error as a PSD, its RMS over 0.5-{hi:g} Hz and over 20-100 Hz, at rest and driven "
        f"at {nz['drive_hz']:g} Hz ({nz['realistic']['driven_amplitude_mm']:.3f} mm; its own amplitude and phase "
        "error removed). The analog path's noise is every data-sheet source of the board and of the analog "
        "integrator's own five stages (LF412 25 nV/sqrt(Hz) with its 50 Hz 1/f corner, their resistors' 4 k T R and "
        "bias currents; AD620 9 nV/sqrt(Hz), 2.7 Hz corner), then the ADC (0.5 LSB rms and its quantisation); the "
        "digital path's is the board's to the ADC through the section II-D cascade. On the drawn rig, digital "
        f"against analog: at rest {s.said(rep, claims['noise'])}; at rest in 20-100 Hz "
        f"{s.said(rep, claims['noise.band'])}; driven {s.said(rep, claims['noise.driven'])}; driven in 20-100 Hz "
        f"{s.said(rep, claims['noise.driven.band'])}. "
    )
    cause = c["causes"]["noise.closed_form"]
    words = "; ".join(f"{p} {s.said(rep, claims[f'noise.closed_form.{p}'])}" for p in nst.PATHS)
    text += s._cap(s.because(rep, cause, f"the measured floors are the closed form's ({words})",
                             f"the measured floors are not the closed form's ({words})")) + ". "  # fmt: skip
    ideal = nz["ideal"]
    text += (f"On the ideal rig nothing moves the ADC at rest (both read 0 um), and driven only quantisation "
             f"remains: analog {ideal['analog']['driven_rms_um']:.3g} um, digital "
             f"{ideal['digital']['driven_rms_um']:.3g} um.")  # fmt: skip
    rep.p(text)
    rep.img(FIGURES["realism_noise"], "Displacement-noise PSD of both paths on the drawn rig, with the closed form.")


def small_section(rep, r: dict, c: dict) -> None:
    """Small displacements on both rigs: Fig. 2's window and 40-Hz sines of falling amplitude.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``realism``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims).
    """
    s, re_ = _words(), r["realism"]
    sm, claims = re_["small"], c["claims"]
    rep.h2("Small displacements on a drawn rig (Fig. 2 near t = 24 s)")
    amps = sm["realistic"]["sines"]["amplitude_mm"]
    rows = [[rig, p, sm[rig]["window"][p], *sm[rig]["sines"][f"{p}_pct"]] for rig in RIGS for p in nst.PATHS]
    rep.table(["rig", "path", "Fig. 2 window (%)", *[f"{a * 1e3:g} um (%)" for a in amps]], rows)
    w = sm["realistic"]["window_s"]
    text = (
        f"Eq. (1) of each path in Fig. 2's window ({w[0]:.2f}-{w[1]:.2f} s of the sweep, "
        f"{sm['realistic']['window']['rms_mm']:.3f} mm RMS) and on {nst.DRIVE_HZ:g}-Hz sines of "
        f"{amps[0] * 1e3:g} um to {amps[-1]:g} mm. The paper found the digital path the less accurate there. Digital "
        f"against analog in the window: drawn rig {s.said(rep, claims['small.realistic.window'])}; ideal rig "
        f"{s.said(rep, claims['small.ideal.window'])}. At {amps[0] * 1e3:g} um: drawn rig "
        f"{s.said(rep, claims['small.realistic.smallest'])}; ideal rig {s.said(rep, claims['small.ideal.smallest'])}."
    )
    sines = sm["realistic"]["sines"]
    worse = [a for a, d, an in zip(amps, sines["digital_pct"], sines["analog_pct"], strict=True) if d > an]
    text += (
        f" On the drawn rig the digital error exceeds the analog at {', '.join(f'{a * 1e3:g}' for a in worse)} um"
        if worse
        else " On the drawn rig the digital error exceeds the analog at none of these amplitudes"
    )
    rep.p(text + ".")
    rep.img(FIGURES["realism_small"], "Eq. (1) against amplitude at 40 Hz, both paths, both rigs.")


def section(rep, r: dict, c: dict) -> None:
    """The three studies' sections: filters, noise, small displacements.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``realism``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims and causes).
    """
    filters_section(rep, r, c)
    noise_section(rep, r, c)
    small_section(rep, r, c)


# -- the figures --


def figures(re_: dict, arrays: dict, out: Path, force: bool = False) -> list[Path]:
    """The three figures of :data:`FIGURES` into ``out``.

    Parameters
    ----------
    re_ : dict
        realism.json's content (:func:`study`'s data).
    arrays : dict
        :func:`study`'s arrays (each rig's noise PSDs).
    out : Path
        Folder of the figures.
    force : bool
        Replace existing files.

    Returns
    -------
    list of Path
        The figures: filters, noise, small displacements.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.analysis.plots import new_figure, save_figure
    from tendonvib.reproduction.figures import _close

    paths = []
    fig, axes = new_figure(2, 5.0)
    fl = re_["filters"]
    keys = list(fl["realistic"]["filters"])
    names = ("score: mean Eq. (1) (%)", "drift (um)")
    for ax, key, name in zip(axes, ("score_pct", "max_drift_um"), names, strict=True):
        for j, rig in enumerate(RIGS):
            ax.bar(np.arange(len(keys)) + 0.4 * j - 0.2, [fl[rig]["filters"][k][key] for k in keys], 0.4, label=rig)
        ax.set_yscale("log")
        ax.set_ylabel(name)
        ax.grid(True, axis="y", alpha=0.3)
    axes[1].set_xticks(np.arange(len(keys)), keys, fontsize=7)
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"Section II-D filters on the ideal rig and rig seed {re_['seed']}")
    paths.append(save_figure(fig, out / FIGURES["realism_filters"], force=force))
    _close(fig)
    paths.append(_noise_figure(arrays, out, force))
    paths.append(_small_figure(re_, out, force))
    return paths


def _noise_figure(arrays: dict, out: Path, force: bool) -> Path:
    from tendonvib.analysis.plots import new_figure

    fig, ax = new_figure(1, 4.0)
    a = arrays["realistic"]
    f = a["rest"]["analog"]["f_hz"]
    shown = np.unique(np.geomspace(1, len(f) - 1, 600).astype(int))  # log-spaced bins: a light figure
    for p, style in zip(nst.PATHS, ("C0", "C1"), strict=True):
        for state, ls in (("rest", "-"), ("driven", ":")):
            psd = a[state][p]["psd_m2_per_hz"]
            ax.loglog(f[shown], np.sqrt(psd[shown]), ls, color=style, lw=0.8, label=f"{p}, {state}")
        pr = a["predicted"][p]["psd_m2_per_hz"]
        ax.loglog(f[shown], np.sqrt(pr[shown]), "--", color="k" if p == "analog" else "0.5", lw=0.8,
                  label=f"{p}, closed form")  # fmt: skip
    ax.set_ylim(1e-14, None)  # the trapezoids' zero at fs/2 takes the digital path to nothing there
    labels = ("frequency (Hz)", "displacement noise (m/sqrt(Hz))", "Displacement noise, analog and digital paths "
              "(drawn rig)")  # fmt: skip
    return _finish(fig, ax, labels, out / FIGURES["realism_noise"], force)


def _small_figure(re_: dict, out: Path, force: bool) -> Path:
    from tendonvib.analysis.plots import new_figure

    fig, ax = new_figure(1, 3.6)
    for rig, ls in (("ideal", ":"), ("realistic", "-")):
        sines = re_["small"][rig]["sines"]
        a = np.array(sines["amplitude_mm"]) * 1e3
        for p, marker in zip(nst.PATHS, ("o", "s"), strict=True):
            ax.loglog(a, sines[f"{p}_pct"], ls + marker, label=f"{p}, {rig} rig")
    labels = (f"displacement amplitude at {nst.DRIVE_HZ:g} Hz (um)", "Eq. (1) (%)",
              "Small displacements: both paths on both rigs")  # fmt: skip
    return _finish(fig, ax, labels, out / FIGURES["realism_small"], force)


def _finish(fig, ax, labels: tuple[str, str, str], path: Path, force: bool) -> Path:
    """Label a log-log figure (x label, y label, title), grid and legend it, save it to ``path``."""
    from tendonvib.analysis.plots import save_figure
    from tendonvib.reproduction.figures import _close

    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(labels[2])
    saved = save_figure(fig, path, force=force)
    _close(fig)
    return saved
