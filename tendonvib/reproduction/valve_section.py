"""The second system's section of the report: the valve actuator's (EMVA) impact velocities,
open loop and decoupling feedback, exact (the FMU's state events) and fitted (a line through the
position before each impact), beside the bench figures of the EMVA study that the fragment
gives (:data:`tendonvib.valve.experiment.FRAGMENT`).

Every number of the section is a claim of :class:`~.comparisons.Ledger` with its tolerance:

- the fragment's "mean value of 0.5 m/s": one significant figure, so within
  :data:`MEAN_TOL` (0.05 m/s, half its last digit);
- "about 85 %" in 0.2-0.8 m/s: within :data:`ABOUT_POINTS` (5 points; "about" is read so, an
  assumption);
- the decoupling's "less than 0.1 m/s", "more than 55 %" below 0.1 m/s and "never exceed the
  0.5 m/s": the bounds themselves (tolerance 0);
- "reduced to about five times": the ratio of the means within :data:`RATIO_TOL` (1, an
  assumption);
- the model's own: the fitted mean against the exact one within the fit's error bound at
  1000 m/s^2 (:func:`tendonvib.valve.impacts.fit_error_bound`), and the decoupling's mean at most
  the open loop's.

The causes of the differences are the modelling choices the models README names; none is varied
by a run here, so each is stated as a hypothesis. The quick reproduction runs
:data:`QUICK_CYCLES` cycles of each controller (the full one, every cycle of the ready systems).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tendonvib.files import atomic_output
from tendonvib.reproduction import comparisons as cmp

__all__ = [
    "QUICK_CYCLES",
    "MEAN_TOL",
    "ABOUT_POINTS",
    "RATIO_TOL",
    "FIGURE",
    "CHOICE_WORDS",
    "study",
    "figure",
    "comparisons",
    "section",
]

QUICK_CYCLES = 2  # 4 landings per controller: about 4 s of co-simulation for both (CPU)
MEAN_TOL = 0.05  # m/s, half the last digit of the fragment's 0.5 m/s
ABOUT_POINTS = 5.0  # points, the assumed reading of "about 85 %"
RATIO_TOL = 1.0  # the assumed reading of "about five times"
FIGURE = "valve_histogram.png"
CONTROLLERS = ("open-loop", "decoupling")
KINDS = ("exact", "fitted")


def study(quick: bool = False) -> dict:
    """Both controllers' impact velocities and the fragment's figures, as ``valve.json`` holds them.

    Parameters
    ----------
    quick : bool
        :data:`QUICK_CYCLES` cycles of each controller instead of every cycle of the ready systems.

    Returns
    -------
    dict
        ``cycles``, ``seed``, ``controllers`` (:func:`tendonvib.valve.experiment.run_controllers`),
        ``percent`` (the shares in percent), ``reduction`` (the open loop's mean over the
        decoupling's), ``fit``, and the fragment's figures (``fragment``, ``fragment_pct``,
        ``fragment_ratio``).
    """
    from tendonvib.valve import cycles
    from tendonvib.valve.experiment import FRAGMENT, fit_settings, run_controllers

    n = QUICK_CYCLES if quick else cycles.CYCLES
    found = run_controllers(n)
    percent = {
        c: {k: {"in_band_pct": 100 * found[c][k]["fraction_in_band"],
                "below_soft_pct": 100 * found[c][k]["fraction_below_soft"]} for k in KINDS}
        for c in CONTROLLERS
    }  # fmt: skip
    ratio = {k: found["open-loop"][k]["mean_mps"] / found["decoupling"][k]["mean_mps"] for k in KINDS}
    return {
        "cycles": n,
        "seed": cycles.SEED,
        "controllers": found,
        "percent": percent,
        "reduction": ratio,
        "fit": fit_settings(),
        "fragment": FRAGMENT,
        "fragment_pct": {"open-loop": {"in_band_pct": 85.0}, "decoupling": {"below_soft_pct": 55.0}},
        "fragment_ratio": 5.0,
    }


def figure(valve: dict, out: Path, force: bool = False) -> Path:
    """The histogram of both controllers' exact impact velocities into ``out`` (:data:`FIGURE`).

    Parameters
    ----------
    valve : dict
        :func:`study`'s data.
    out : path-like
        Folder of the figure.
    force : bool
        Replace an existing file.

    Returns
    -------
    pathlib.Path
        The figure.

    Raises
    ------
    OutputError
        The figure exists and ``force`` is false, or it cannot be written.
    """
    from tendonvib.valve.experiment import histogram

    path = Path(out) / FIGURE
    with atomic_output(path, force) as partial:
        histogram(valve["controllers"], partial)
    return path


def _fragment_claims(L: cmp.Ledger, kind: str) -> None:
    v, f = f"valve.controllers.{{c}}.{kind}", "valve.fragment"
    ol, dc = v.format(c="open-loop"), v.format(c="decoupling")
    mps: dict[str, Any] = {"measure": "absolute", "unit": "m/s"}  # keywords of Ledger.claim
    L.claim(
        f"valve.open-loop.{kind}.mean",
        "valve.open-loop",
        f"open loop, mean, {kind}",
        f"{ol}.mean_mps",
        f"{f}.open-loop.mean_mps",
        MEAN_TOL,
        reference_label="the fragment's {r}",
        **mps,
    )
    L.claim(
        f"valve.open-loop.{kind}.band",
        "valve.open-loop",
        f"open loop, share in 0.2-0.8 m/s, {kind}",
        f"valve.percent.open-loop.{kind}.in_band_pct",
        "valve.fragment_pct.open-loop.in_band_pct",
        ABOUT_POINTS,
        reference_label="the fragment's about {r}",
    )
    L.claim(
        f"valve.decoupling.{kind}.mean",
        "valve.decoupling",
        f"decoupling, mean, {kind}",
        f"{dc}.mean_mps",
        f"{f}.decoupling.mean_below_mps",
        test="at_most",
        reference_label="the fragment's less than {r}",
        **mps,
    )
    L.claim(
        f"valve.decoupling.{kind}.soft",
        "valve.decoupling",
        f"decoupling, share below 0.1 m/s, {kind}",
        f"valve.percent.decoupling.{kind}.below_soft_pct",
        "valve.fragment_pct.decoupling.below_soft_pct",
        test="above",
        reference_label="the fragment's more than {r}",
    )
    L.claim(
        f"valve.decoupling.{kind}.max",
        "valve.decoupling",
        f"decoupling, largest, {kind}",
        f"{dc}.max_mps",
        f"{f}.decoupling.max_below_mps",
        test="at_most",
        reference_label="the fragment's never above {r}",
        **mps,
    )
    L.claim(f"valve.reduction.{kind}", "valve.reduction", f"open-loop mean over decoupling mean, {kind}",
            f"valve.reduction.{kind}", "valve.fragment_ratio", RATIO_TOL, measure="absolute", unit="",
            reference_label="the fragment's about {r} times")  # fmt: skip


def comparisons(results: dict, found: dict) -> None:
    """Add the valve section's claims and causes to ``found``, in place (nothing without its results).

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file (``valve``: :func:`study`'s).
    found : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`); its ``claims`` and
        ``causes`` get the section's.
    """
    if "valve" not in results:
        return
    L = cmp.Ledger(results)
    for kind in KINDS:
        _fragment_claims(L, kind)
    bound = float(results["valve"]["fit"]["error_bound_mps_at_1000_mps2"])
    for c in CONTROLLERS:
        base = f"valve.controllers.{c}"
        L.claim(f"valve.fit.{c}", "valve.fit", f"{c}, fitted mean against the exact", f"{base}.fitted.mean_mps",
                f"{base}.exact.mean_mps", bound, measure="absolute", unit="m/s", against="model",
                reference_label="the exact mean, {r}")  # fmt: skip
    ol, dc = "valve.controllers.open-loop.exact.mean_mps", "valve.controllers.decoupling.exact.mean_mps"
    L.cause("valve.lower", "valve.model", [ol, dc], lambda: [
        L.claim("valve.lower", "valve.model", "decoupling mean against the open loop's", dc, ol, test="at_most",
                measure="absolute", unit="m/s", against="model", reference_label="the open loop's {r}")])  # fmt: skip
    for cid in CHOICE_WORDS:
        L.cause(cid, "valve.model", [])
    found["claims"] |= L.claims
    found["causes"] |= L.causes


# -- the report's section --

#: The modelling choices a difference rests on, by cause (tendonvib/models/valve/README.md).
CHOICE_WORDS = {
    "valve.supply": "the 42-V supply against the coil's holding flux (about 0.1 Wb, 2.5 ms of the full 42 V, "
    "most of the 3.1-ms flight) leaves the feedback a tenth of the supply to correct a landing with, which puts "
    "the decoupling's typical landing near 0.1 m/s rather than below it",
    "valve.stall": "the landing law has no integral action: where a gas force above the model's mean and the dry "
    "friction balance the magnet force it asks for, a landing stalls short of the stop and the next release comes "
    "before it lands",
    "valve.recovery": "a catch the feedback misses is swung back up by energy pumping, whose landings are not soft: "
    "they make the decoupling's largest impact velocities",
    "valve.parameters": "the magnet, coil and spring values are typical ones chosen for the model, not the bench's "
    "(no published parameter set of this actuator was found)",
    "valve.stops": "the stops are rigid impacts with a constant restitution of 0.3, without the seat's damping or "
    "the valve lash, and the cycle-to-cycle spreads of gas force, supply, coil temperature and friction are typical, "
    "not measured",
}


def _rows(r: dict) -> list[list]:
    """The statistics table: per controller and statistic, the exact and fitted values and the fragment's."""
    v, rows = r["valve"], []
    frag = {
        "open-loop": {"mean": "0.5", "band": "about 85", "soft": "", "max": ""},
        "decoupling": {"mean": "less than 0.1", "band": "", "soft": "more than 55", "max": "never above 0.5"},
    }
    for c in CONTROLLERS:
        ex, fi = v["controllers"][c]["exact"], v["controllers"][c]["fitted"]
        pe, pf = v["percent"][c]["exact"], v["percent"][c]["fitted"]
        rows += [
            [c, "mean (m/s)", ex["mean_mps"], fi["mean_mps"], frag[c]["mean"]],
            [c, "in 0.2-0.8 m/s (%)", pe["in_band_pct"], pf["in_band_pct"], frag[c]["band"]],
            [c, "below 0.1 m/s (%)", pe["below_soft_pct"], pf["below_soft_pct"], frag[c]["soft"]],
            [c, "largest (m/s)", ex["max_mps"], fi["max_mps"], frag[c]["max"]],
            [c, "landings", ex["n"], fi["n"], ""],
        ]  # fmt: skip
    return rows


def section(rep, r: dict, c: dict) -> None:
    """The valve actuator's impact velocities against the fragment's bench figures.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``valve``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`, with :func:`comparisons`'
        claims and causes).
    """
    from tendonvib.reproduction import sections as s

    v, claims, causes = r["valve"], c["claims"], c["causes"]
    rep.h2("Second system: valve actuator (EMVA) impact velocities")
    rep.p(
        f"The double-magnet valve actuator of tendonvib/models/Valve.mo runs {v['cycles']} cycles (seed {v['seed']}) "
        "under each controller: the open-loop current levels (tuned by trial and error on another seed) and the "
        "decoupling feedback (a flux plan the 42-V supply can follow, feedback linearisation of the magnet force "
        "through the inverse of its static map over the last millimetre, an observer of lift and velocity on the "
        "position sensor; its gains tuned on another seed). Impact velocities are exact, from the FMU's state events, "
        f"and fitted, as the bench measured them: a line through the last {v['fit']['samples']} position samples "
        f"({1e3 * v['fit']['window_s']:.2f} ms) before each impact."
    )
    rep.table(["controller", "statistic", "model, exact", "model, fitted", "fragment"], _rows(r))
    for kind in KINDS:
        said = [s.said(rep, claims[f"valve.{k}.{kind}.{q}"]) for k, q in
                (("open-loop", "mean"), ("open-loop", "band"), ("decoupling", "mean"), ("decoupling", "soft"),
                 ("decoupling", "max"))]  # fmt: skip
        rep.p(
            f"{kind.capitalize()} velocities. Open loop: mean {said[0]}; share in 0.2-0.8 m/s {said[1]}. "
            f"Decoupling: mean {said[2]}; share below 0.1 m/s {said[3]}; largest {said[4]}. The open-loop mean over "
            f"the decoupling's: {s.said(rep, claims[f'valve.reduction.{kind}'])}."
        )
    fits = "; ".join(f"{k}: {s.said(rep, claims[f'valve.fit.{k}'])}" for k in CONTROLLERS)
    bound = v["fit"]["error_bound_mps_at_1000_mps2"]
    rep.p(
        f"The fitted means against the exact ones, with the fit's error bound at 1000 m/s^2 ({bound:.3g} m/s) as the "
        f"tolerance: {fits}. The feedback against the open loop: "
        + s.because(rep, causes["valve.lower"], "the decoupling lowers the mean impact velocity below the open "
                    "loop's", "the decoupling does not lower the mean impact velocity below the open loop's")
        + f" ({s.said(rep, claims['valve.lower'])})."
    )  # fmt: skip
    rep.p(
        "Where the model differs from the fragment, it rests on these modelling choices: "
        + "; ".join(s.because(rep, causes[k], words) for k, words in CHOICE_WORDS.items())
        + ". The fragment's figures are a check of the model; neither controller was tuned to them."
    )
    rep.img(FIGURE, "Exact impact velocities of both controllers, with the fragment's 0.2-0.8 m/s band and 0.1 m/s.")
