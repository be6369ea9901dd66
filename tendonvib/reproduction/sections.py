"""The report's text, one function per section.

Every number comes from the results or from :mod:`.paper`. Every sentence that compares the
model with the paper, or with a criterion, states a claim of :mod:`.comparisons` through
:func:`said`, which gives the value, the difference and the tolerance and words the outcome
from the claim's own verdict; every sentence about what makes a difference states a cause
through :func:`because`, which names the runs that show it or calls it a hypothesis. The words
each claim and cause was stated in are kept in the report (``Report.phrases``) and written to
``conclusions.json``, so that a test can check every one against its numbers.
"""

from __future__ import annotations

import math

from tendonvib.reproduction import comparisons as cmp
from tendonvib.reproduction import paper
from tendonvib.reproduction.figures import NAMES, PHASE_REFERENCE_HZ

__all__ = [
    "said",
    "because",
    "intro",
    "not_reproduced_section",
    "register_section",
    "table1_section",
    "filters_section",
    "table2_section",
    "detached_section",
    "feedforward_section",
    "encoder_mass_section",
    "small_displacement_section",
    "control_section",
]

NAME = {"held": "held drive", "decimated": "decimated record", "swept_cosine": "swept-cosine law"}
SYMBOL = cmp.SYMBOL
#: How each unit's numbers are written.
FORMAT = {"%": ".1f", "deg": ".1f", "Hz": ".1f", "V": ".3g", "s": ".2f", "N": ".2f", "": ".4g"}
#: The comparisons' groups as the report names them (the register's column).
GROUPS = {
    "table1": "Table I",
    "fig2": "Fig. 2",
    "filters": "filter choice",
    "noise": "noise observation",
    "small": "small displacements",
    "table2": "Table II",
    "eq4": "Eq. (4)",
    "resonance": "resonance shift",
    "fig5": "Fig. 5",
    "drive": "Eq. (4)'s drive",
    "control": "amplitude control",
    "encoder_mass": "encoder-mass sweep",
}


# -- numbers, claims and causes in words --


def _num(x: float | None, unit: str = "", sign: bool = False) -> str:
    """``x`` in ``unit`` as the report writes it; "never" for a value that does not exist."""
    if x is None:
        return "never"
    fmt = FORMAT.get(unit, ".4g")
    if unit in ("%", "deg") and abs(x) < 1:
        fmt = ".2f"
    text = format(x, ("+" if sign else "") + fmt)
    return f"{text} {unit}" if unit else text


def _pct(x: float, sign: bool = True) -> str:
    """A fraction as a percentage."""
    return _num(100 * x, "%", sign)


def _points(x: float) -> str:
    return f"{x:+.1f} points" if abs(x) >= 0.1 else f"{x:+.2g} points"


def _diff(c: dict) -> str:
    """A claim's difference in its measure."""
    if c["measure"] == "points":
        return _points(c["difference"])
    if c["measure"] == "relative":
        return _pct(c["difference"])
    return _num(c["difference"], c["unit"], sign=True)


def _amount(x: float, c: dict, fmt: str = "g") -> str:
    """A tolerance or a spread in the measure of claim ``c``."""
    if c["measure"] == "points":
        return f"{x:{fmt}}-point"
    if c["measure"] == "relative":
        return f"{100 * x:{fmt}} %"
    return f"{x:{fmt}} {c['unit']}".strip()


def _tol(c: dict) -> str:
    """A claim's tolerance, and the Monte Carlo spread it is widened by."""
    text = _amount(c["tolerance"], c)
    if c["spread"]:
        text += f" + {cmp.COVERAGE:g} x the {_amount(c['spread'], c, '.2g')} spread"
    return text


def _reference(c: dict) -> str:
    unit = "" if c["measure"] == "relative" else c["unit"]
    return c["reference_label"].format(r=_num(c["reference"], unit), tol=_tol(c))


def _outcome(c: dict) -> str:
    v, ok, test = _num(c["value"], "" if c["measure"] == "relative" else c["unit"]), c["holds"], c["test"]
    if test == "same_sign":
        return f"{v} against {_reference(c)}: {'the same sign' if ok else 'the opposite sign'}"
    if test == "at_most" and c["tolerance"] == 0:
        if ok:
            return f"{v}: within {_reference(c)}"
        over = "" if c["difference"] is None else f" by {_num(c['difference'], c['unit'])}"
        return f"{v}: beyond {_reference(c)}{over}"
    if test == "at_most":
        return f"{v}, {_diff(c)} from {_reference(c)}: {'within' if ok else 'beyond'} the {_tol(c)} tolerance"
    if test == "at_least":
        return f"{v}: {'at least' if ok else 'below'} {_reference(c)}"
    if c["measure"] == "absolute" and c["reference"] == 0:
        if test == "above":
            return f"{v}: {'above' if ok else 'not above'} {_reference(c)}"
        if "{tol}" in c["reference_label"]:
            return f"{v}: {'within' if ok else 'outside'} {_reference(c)}"
        return f"{v}: {'within' if ok else 'outside'} the {_tol(c)} tolerance of {_reference(c)}"
    if test == "above":
        limit = "it" if c["tolerance"] == 0 else f"it by more than the {_tol(c)} threshold"
        return f"{v}, {_diff(c)} from {_reference(c)}: {'above' if ok else 'not above'} {limit}"
    return f"{v}, {_diff(c)} from {_reference(c)}: {'within' if ok else 'outside'} the {_tol(c)} tolerance"


def said(rep, c: dict) -> str:
    """A claim in words: its value, its difference from its reference, its tolerance and its
    outcome (or "not tested" and what would test it); kept in ``rep.phrases``.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    c : dict
        The claim (an entry of the comparisons' ``claims``, :meth:`~.comparisons.Ledger.claim`).

    Returns
    -------
    str
        The words.
    """
    text = f"not tested: it needs {c['needs']}" if not c["tested"] else _outcome(c)
    if c.get("by_construction") and c["tested"]:
        text += " (by construction)"
    return rep.said("claims", c["id"], text)


def _where(paths: list[str]) -> str:
    """JSON paths as files and keys: ``table1.json: predicted.analog.total_pct, ...``."""
    files: dict[str, list[str]] = {}
    for p in paths:
        name, _, rest = p.partition(".")
        files.setdefault(f"{name}.json", []).append(rest)
    return "; ".join(f"{f}: {', '.join(keys)}" for f, keys in files.items())


def because(rep, cause: dict, claim: str, negation: str = "") -> str:
    """A cause in words: ``claim`` with the runs that show it, ``negation`` with the runs that
    contradict it, or ``claim`` as a hypothesis; kept in ``rep.phrases``.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    cause : dict
        The cause (an entry of the comparisons' ``causes``, :meth:`~.comparisons.Ledger.cause`).
    claim : str
        What the cause states.
    negation : str
        What to say when the runs contradict it (default: "not so: " and ``claim``).

    Returns
    -------
    str
        The words.
    """
    if cause["status"] == "shown":
        text = f"{claim} (shown by {_where(cause['evidence'])})"
    elif cause["status"] == "contradicted":
        text = f"{negation or 'not so: ' + claim} ({_where(cause['evidence'])})"
    elif cause["missing"]:
        text = f"hypothesis, not tested here (no run {_where(cause['missing'])}): {claim}"
    else:
        text = f"hypothesis, not tested: {claim}"
    return rep.said("causes", cause["id"], text)


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


def _within(x: float) -> str:
    """A bound on the relative deviation ``x``, as a percentage: two significant digits, rounded
    up, so that "within" is never smaller than the number (0.247 % is "within 0.25 %")."""
    pct = 100 * abs(x)
    if pct == 0:
        return "0 %"
    scale = 10 ** (math.floor(math.log10(pct)) - 1)
    return f"{math.ceil(pct / scale - 1e-9) * scale:.{max(0, -int(math.log10(scale)))}f} %"


def _hz(label) -> str:
    return f"{label:g} Hz"


def _join(items) -> str:
    items = [str(i) for i in items]
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _worst_said(rep, c: dict, prefix: str, name: str = "") -> str:
    """The largest difference among ``prefix``'s parameters, in words, named by ``name`` and its symbol."""
    x = _worst(c, prefix)
    return f"{name} {SYMBOL[x['id'].rpartition('.')[2]]} {said(rep, x)}".lstrip()


def _worst(c: dict, prefix: str) -> dict:
    """The claim of ``prefix``'s parameters with the largest difference."""
    return max((c["claims"][f"{prefix}.{k}"] for k in cmp.PARAMS), key=lambda x: abs(x["difference"]))


def _open(rep, r: dict, c: dict, name: str, title: str) -> tuple[dict, dict]:
    """Start a section: its heading; the results and the comparisons of experiment ``name``."""
    rep.h2(title)
    return r[name], c.get(name, {})


def _close(rep, text: str, *figures: tuple[str, str]) -> None:
    """End a section: its paragraph, then its figures, (key of :data:`~.figures.NAMES`, caption) each."""
    rep.p(text)
    for key, caption in figures:
        rep.img(NAMES[key], caption)


def _register_ref(r: dict, eid: str) -> str:
    """A register entry named in the text: "(assumed; register: <id>)" or its source."""
    entry = next((e for e in r.get("setup", {}).get("register", []) if e["id"] == eid), None)
    return f"({entry['source']}; register: {eid})" if entry else "(register)"


# -- the introduction, the gaps and the register --


def intro(rep, r: dict, c: dict) -> None:
    """What was simulated and on which rig, what is calibrated, and how claims are decided.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``setup`` (the rig, the calibrated values, the amplifier
        settings, the register), ``table1``'s sensitivity rows, ``wall_s`` and ``quick``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): unused (the sections' common signature).
    """
    s = r["setup"]
    rig = s.get("rig", {"name": "unnamed", "description": "not described"})
    cal = ", ".join(f"{x['parameter']} = {x['value']:.6g} {x['unit']} ({x['model']})" for x in s["calibrated"])
    ka = s["Ka_A_per_V"]
    assumed = sum(e["source"] == "assumed" for e in s.get("register", []))
    rep.p(
        "Every value below was simulated by tendonvib from the Modelica FMUs (the speaker, the encoder slide, the "
        "conditioning and the analog integrator) co-simulated with the DAQ and the digital blocks, on the "
        f"{rig['name']} rig: {rig['description']}. Wall time: {r.get('wall_s', 0):.0f} s"
        + (" (a quick run: shorter signals)." if r.get("quick") else ".")
    )
    rep.p(
        f"Calibrated, not predicted: {cal}; and the amplifier setting of each setup (Ka = {ka['multisine-encoder']:g} "
        f"A/V with the encoder, {ka['multisine-detached']:g} A/V without). The slide's mass and friction were solved "
        "so that the attached model's dominant mode is Table II's encoder row, the cone's so that the detached model "
        "is Eq. (4), and each Ka so that the static gain is the paper's: those rows and the resonance shift agree "
        "with the paper by construction, and so does every number marked so below. Every other value the model "
        f"needs and the paper does not give is in the register of modelling choices at the end "
        f"({len(s.get('register', []))} entries, {assumed} of them assumed), with the comparisons that depend on it."
    )
    rep.p(_rules(r))


def _rules(r: dict) -> str:
    """How claims are decided: the tolerances and why, the spread, the causes."""
    sens = r.get("table1", {}).get("sensitivity", [])
    corners = [x for x in sens[1:] if "corners_hz" in x]
    move = max((abs(x["analog_pct"] - sens[0]["analog_pct"]) for x in corners), default=float("nan"))
    step = max((abs(x["corners_hz"]["high_pass"] / sens[0]["corners_hz"]["high_pass"] - 1) for x in corners),
               default=float("nan"))  # fmt: skip
    two = max(abs(cmp.relative(paper.TABLE2["analog"][k], paper.TABLE2["digital"][k])) for k in cmp.PARAMS)
    hp, lp = paper.ANALOG_CORNERS_HZ["high_pass"], paper.ANALOG_CORNERS_HZ["integrator"]
    res = paper.RESONANCE_HZ
    return (
        "How claims are decided. Every comparison is computed (conclusions.json, claims) and its sentence gives the "
        f"value, the difference and the tolerance. A Table I value agrees with the paper's within {cmp.FLAT_POINTS:g} "
        f"points of Eq. (1), and a column is flat within as much: the paper gives the analog corners only as "
        f'"close to" {hp:g} and {lp:g} Hz, and +-{100 * step:.0f} % on them moves the model\'s level by up to '
        f"{move:.1f} points. An identified parameter agrees within {100 * cmp.PARAM_TOL:g} %: the paper's two "
        f"integrated rows of Table II, one plant measured twice, differ by up to {_within(two)}. The paper's "
        f'resonances "around" {res["attached"]:g} and {res["detached"]:g} Hz agree within '
        f"{cmp.RESONANCE_TOL_HZ:g} Hz. The paper gives no number for indistinguishable traces nor for a sustained "
        f"amplitude; assumed: a phase difference within {cmp.LEAD_TOL_DEG:g} degrees, an envelope within "
        f"+-{100 * cmp.ENVELOPE_TOL:g} %. Within the model, a fit through its chains recovers the plant within "
        f"{100 * cmp.EXACT_TOL:g} %, and a run its analytic prediction within {cmp.PREDICTION_POINTS:g} point. "
        f"Where the results hold a Monte Carlo spread of a value, its tolerance is widened by {cmp.COVERAGE:g} "
        "standard deviations. A cause is stated as shown only with the runs that show it (paths in the JSON files); "
        "one that no run tests is written as a hypothesis."
    )


def _span(values: list[float], unit: str) -> str:
    lo, hi = min(values), max(values)
    return _num(lo, unit) if lo == hi else f"{_num(lo, unit).removesuffix(' ' + unit)}-{_num(hi, unit)}"


def _value(x: dict, which: str) -> str:
    """A claim's value or reference as a number; a criterion's reference in words."""
    if which == "reference" and (x["against"] != "paper" or (x["measure"] == "absolute" and x["reference"] == 0)):
        return _reference(x)
    return _num(x[which], "" if x["measure"] == "relative" else x["unit"])


def _gap_cells(rep, group: str, claims: list[dict], total: int) -> list[str]:
    """The gaps' table's cells of one statement: the statement, the reference, the model, the difference."""
    key, part = cmp.STATEMENT_GROUPS[group]
    statement = paper.STATEMENTS[key] + (f" ({part})" if part else "")
    x = claims[0]
    if not x["tested"]:
        return [statement, "", said(rep, x), ""]
    if group.startswith("table1."):
        diffs = [y["difference"] for y in claims]
        gap = f"{_points(min(diffs))} to {_points(max(diffs))}; {len(claims)} of {total} rows outside"
        gap += f" the {_tol(x)} tolerance"
        return [statement, _span([y["reference"] for y in claims], "%"), _span([y["value"] for y in claims], "%"), gap]
    if len(claims) == 1:
        return [f"{statement}: {x['label']}", _value(x, "reference"), _value(x, "value"), said(rep, x)]
    cells = [[f"{y['short']}: {_value(y, k)}" for y in claims] for k in ("reference", "value")]
    gap = "; ".join(f"{y['short']} {_diff(y)}" for y in claims) + f"; each outside the {_tol(x)} tolerance"
    return [statement, "; ".join(cells[0]), "; ".join(cells[1]), gap]


def not_reproduced_section(rep, r: dict, c: dict) -> None:
    """The paper's statements whose claims do not hold or are not tested, with the best explanation.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): those the explanations name.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): the claims, grouped by
        :data:`~.comparisons.STATEMENT_GROUPS`, and the causes.
    """
    rep.h2("What the paper reports that this does not reproduce")
    rep.p(
        "Each statement of the paper whose comparison below does not hold, or that no run here tests: the paper's "
        "value (or the reference it is tested against), the model's, the difference with its tolerance, and the "
        "best explanation the runs give (a cause with the runs that show it, a hypothesis, or unexplained). Table "
        "I's rows are one line per column."
    )
    rows = []
    for group in cmp.STATEMENT_GROUPS:
        members = [x for x in c["claims"].values() if x["group"] == group]
        failing = [x for x in members if not x["holds"]]
        if failing:
            rows.append([*_gap_cells(rep, group, failing, len(members)), _explain(rep, r, c, group)])
    header = ["the paper's statement", "paper or reference", "model", "difference (tolerance)", "best explanation"]
    if rows:
        rep.table(header, rows)
    else:
        rep.p("Every statement the report tests holds within its tolerance.")


def _explain(rep, r: dict, c: dict, group: str) -> str:
    """The best explanation of a statement's gap, from its group's causes."""
    return _cap(EXPLAIN.get(group.split(".")[0], _unexplained)(rep, r, c, group))


def _unexplained(rep, r, c, group) -> str:
    return "unexplained: no run here accounts for it."


def _level_cause(rep, c: dict) -> str:
    return because(
        rep,
        c["causes"]["table1.level_is_chain"],
        "the model's level is its chain's response to the sweep, almost all of it phase",
        "the model's level is not what its chain's analytic response predicts",
    )


def _corner_cause(rep, r: dict, c: dict) -> str:
    cause = c["causes"]["table1.corners"]
    if cause["status"] == "hypothesis":
        return because(rep, cause, "the analog corners, within their uncertainty, close the analog gap")
    x = c["claims"]["table1.corners"]
    label = cmp.lookup(r, x["value_from"].rpartition(".")[0])["label"]
    text = said(rep, x)
    return because(
        rep,
        cause,
        f"the analog corners close the analog gap: {label} gives {text}",
        f"the analog corners do not close the gap: the closest variant, {label}, gives {text}",
    )


def _sweep_cause(rep, r: dict, c: dict) -> str:
    t1, cause = r["table1"], c["causes"]["table1.sweep_law"]
    first = t1["labels"][0]
    if cause["status"] == "hypothesis":
        return because(rep, cause, f"a swept-cosine law closes the gap at {_hz(first)}")
    text = "; ".join(f"{s} {said(rep, c['claims'][f'table1.swept_cosine.{s}.{first:g}'])}" for s in cmp.SIDES)
    missed = [row["label"] for row in c["table1"]["rows"] if "swept_cosine" not in row["reproduced_by"]]
    text = because(
        rep,
        cause,
        f"a swept-cosine law closes the gap at {_hz(first)} ({text})",
        f"a swept-cosine law does not close the gap at {_hz(first)} ({text})",
    )
    if cause["status"] != "shown":
        return text
    rows = f", though not at {_join(_hz(x) for x in missed)}" if missed else ""
    return f'{text}{rows}; the paper says only "swept sine": that its sweep had this law is a hypothesis'


def _hold_cause(rep, r: dict, c: dict) -> str:
    cause = c["causes"]["table1.hold"]
    rise = c["table1"]["flat"]["held"]["digital"]["first_outside"]
    claim = c["claims"].get("table1.hold")
    if claim is None:
        return because(rep, cause, f"the model's digital rise at {_hz(rise)} needs the held drive")
    text = said(rep, claim)
    return because(
        rep,
        cause,
        f"the model's digital rise at {_hz(rise)} needs the held drive: the decimated record, without it, gives {text}",
        f"the model's digital rise at {_hz(rise)} does not need the held drive: the decimated record gives {text}",
    )


MECHANISMS = {
    "table1.images": "the DAC's staircase has images at fs +- f that shake the light cone, and their accelerations "
    "alias back onto f in the accelerometer samples, while the encoder sees only their small displacement",
    "eq4.paper_bias": "Eq. (4) carries the same bias, so that the rig's plant differs from Eq. (4); the model's plant "
    "was calibrated to Eq. (4) itself, and a calibration that made the paper-method fit equal Eq. (4) would test it",
}  # a mechanism, stated only as far as the cause of the same name holds (``because``)


def _mechanism(rep, c: dict, cause: str) -> str:
    return because(rep, c["causes"][cause], MECHANISMS[cause])


def _explain_table1(rep, r: dict, c: dict, group: str) -> str:
    causes = c["causes"]
    parts = [_level_cause(rep, c)]
    if group == "table1.analog" and "table1.corners" in causes:
        parts.append(_corner_cause(rep, r, c))
    if "table1.sweep_law" in causes:
        parts.append(_sweep_cause(rep, r, c))
    if group == "table1.digital" and "table1.hold" in causes:
        parts += [_hold_cause(rep, r, c), _mechanism(rep, c, "table1.images")]
    closed = causes.get("table1.corners", {}).get("status") == "shown" and group == "table1.analog"
    parts.append("the gap is " + ("within the corners' uncertainty" if closed else "unexplained"))
    return "; ".join(parts) + "."


def _fig2_cause(rep, r: dict, c: dict) -> str:
    f = r["table1"]["fig2_inset"]["f_hz"]
    return because(
        rep,
        c["causes"]["fig2.chain"],
        f"each lead is its chain's phase at {f:.1f} Hz",
        f"the leads are not the chains' phase at {f:.1f} Hz",
    )


def _explain_fig2(rep, r: dict, c: dict, group: str) -> str:
    return f"{_fig2_cause(rep, r, c)}; the paper's traces would need chains that lead less: unexplained."


def _drift(rep, c: dict) -> str:
    low = min(order for order, _ in paper.FILTER_CHOICES)
    return because(
        rep,
        c["causes"]["filters.drift"],
        f"the paper rejected n = {low} for its low-frequency drift, which needs low-frequency sensor errors "
        "(offsets, 1/f noise) that the ideal rig does not have",
    )


def _explain_filters(rep, r: dict, c: dict, group: str) -> str:
    noisy = c["claims"]["filters.noisy"]
    tail = "" if noisy["holds"] else "; white accelerometer noise does not give the paper's ranking either"
    return f"{_drift(rep, c)}{tail}; {_realism(rep, r, c, group)}."


def _quantization(rep, r: dict, c: dict) -> str:
    sd, cause = r["small_displacement"], c["causes"]["small.quantization"]
    claim = c["claims"].get("small.quantization")
    if claim is None:
        return because(rep, cause, "quantization, the paper's cause, makes digital integration the less accurate")
    text = f"at {sd['nominal_adc_bits']} bits the digital error is {said(rep, claim)}"
    return because(rep, cause, f"quantization, the paper's cause, makes the difference: {text}",
                   f"quantization, the paper's cause, does not make it: {text}")  # fmt: skip


def _explain_small(rep, r: dict, c: dict, group: str) -> str:
    return f"{_quantization(rep, r, c)}; {_realism(rep, r, c, group)}."


def _realism(rep, r: dict, c: dict, group: str) -> str:
    """The drawn-rig studies' explanation of a gap (:func:`.realism.explain`), or "unexplained"."""
    from tendonvib.reproduction.realism import explain

    return explain(rep, r, c, group) or "unexplained"


def _explain_noise(rep, r: dict, c: dict, group: str) -> str:
    found = _realism(rep, r, c, group)
    return "unexplained: no run here has the noise it is about." if found == "unexplained" else found + "."


def _chain_cause(rep, c: dict, name: str, detail: bool = False) -> str:
    """The chains' share of the paper's method's bias; ``detail``: with each channel's largest difference."""
    cause = c["causes"][f"{name}.chain"]
    what = "the encoder's row" if name == "table2" else "the plant"
    if detail and cause["support"]:
        what += " (" + "; ".join(_worst_said(rep, c, f"{name}.chain.{n}", n) for n in cmp.SIDES) + ")"
    text = because(
        rep,
        cause,
        f"in the model the paper's method's bias is the chains' response: divided out, the fits give {what}",
        "in the model the paper's method's bias is not the chains' response alone",
    )
    if cause["status"] == "hypothesis":
        return text
    return f"{text}, by construction on this rig: the chains are the simulated circuits' own, with no noise"


def _band_cause(rep, c: dict) -> str:
    bands, (lo, hi) = c["table2"]["bands"], paper.FIT["weight_band_hz"]
    cause = c["causes"]["table2.band"]
    text = because(
        rep,
        cause,
        f"fitting {bands[-1]} instead of {bands[0]} closes the gap to Table II (every integrated parameter within "
        f"{100 * cmp.PARAM_TOL:g} %)",
        f"fitting {bands[-1]} instead of {bands[0]} does not close the gap to Table II",
    )
    if cause["status"] != "shown":
        return text
    return (
        f"{text}; that the paper's fits did so is a hypothesis, from its Fig. 3, whose fits focus on {lo:g}-{hi:g} Hz"
    )


def _explain_table2(rep, r: dict, c: dict, group: str) -> str:
    return f"{_band_cause(rep, c)}; {_chain_cause(rep, c, 'table2')}."


def _bias_text(rep, c: dict) -> str:
    differ = [SYMBOL[k] for k in cmp.PARAMS if not c["claims"][f"eq4.bias.{k}"]["holds"]]
    if not differ:
        return "the bias is Table II's, within its tolerance"
    parts = [f"{SYMBOL[k]} {said(rep, c['claims'][f'eq4.bias.{k}'])}" for k in cmp.PARAMS if SYMBOL[k] in differ]
    return f"the bias here is not Table II's in {_join(differ)} ({'; '.join(parts)})"


def _explain_eq4(rep, r: dict, c: dict, group: str) -> str:
    return f"{_chain_cause(rep, c, 'eq4')}; {_mechanism(rep, c, 'eq4.paper_bias')}; {_bias_text(rep, c)}."


def _model_cause(rep, r: dict, c: dict) -> str:
    labels = c["feedforward"]["labels"]
    cause = c["causes"].get("fig5.model")
    if cause is None:
        return f"the {labels[0]} model's run holds"
    other = said(rep, c["claims"][f"fig5.{labels[1]}"])
    return because(
        rep,
        cause,
        f"the {labels[0]} model's error is what misses: with the {labels[1]} model the same run gives {other}",
        f"the {labels[0]} model's error does not account for it: with the {labels[1]} model the run gives {other}",
    )


def _explain_fig5(rep, r: dict, c: dict, group: str) -> str:
    return (
        f"{_model_cause(rep, r, c)}; that model's error rests on the plant's calibration to Eq. (4) "
        f"{_register_ref(r, 'm_cone, d_susp')}."
    )


def _explain_drive(rep, r: dict, c: dict, group: str) -> str:
    ka = r["setup"]["Ka_A_per_V"]
    return (
        "unexplained: the paper gives no amplifier setting; the runs use "
        f"{ka['feedforward'] / ka['multisine-detached']:.2f} "
        f"times the detached one {_register_ref(r, 'Ka, Fig. 5')}."
    )


#: The best explanation of each statement's gap: statement -> (rep, results, comparisons, group) -> text.
EXPLAIN = {
    "table1": _explain_table1,
    "fig2": _explain_fig2,
    "filters": _explain_filters,
    "noise": _explain_noise,
    "small": _explain_small,
    "table2": _explain_table2,
    "eq4": _explain_eq4,
    "fig5": _explain_fig5,
    "drive": _explain_drive,
}


def register_section(rep, r: dict, c: dict) -> None:
    """The register of modelling choices (setup.json's ``register``) as a table.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``setup.register``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): unused (the sections' common signature).
    """
    rep.h2("Register of modelling choices")
    entries = r["setup"].get("register", [])
    rep.p(
        "Every value the model and the experiments use that the paper does not give: what the paper says, the "
        "value, its source (calibrated: solved to give a value of the paper; data sheet; literature; assumed: no "
        "source gives it), and the comparisons whose numbers depend on it. The same list is in setup.json."
    )
    rows = []
    for e in entries:
        affects = _join(dict.fromkeys(GROUPS.get(g, g) for g in e["affects"]))
        source = e["source"] + (f" ({e['note']})" if e["note"] else "")
        rows.append([f"{e['id']}: {e['what']}", e["paper"], e["value"], source, affects])
    rep.table(["value", "the paper", "used", "source", "comparisons that depend on it"], rows)


# -- Table I and Fig. 2 --


def _table1_table(rep, t1: dict) -> None:
    rows = []
    for i, label in enumerate(t1["labels"]):
        row = [f"{label:g}", f"{t1['loop_period_ms'][i]:.3g}"]
        for s in cmp.SIDES:
            model, ref = t1["held"][f"{s}_pct"][i], t1["paper"][f"{s}_pct"][i]
            row += [model, ref, f"{model - ref:+.1f}"]
        rows.append(row + [t1[m][f"{s}_pct"][i] for m in ("decimated", "swept_cosine") for s in cmp.SIDES])
    header = ["rate (Hz)", "loop (ms)", "analog (%)", "paper", "gap (points)", "digital (%)", "paper", "gap (points)"]
    header += [f"{s}, {m}" for m in ("decimated", "swept cosine") for s in cmp.SIDES]
    rep.table(header, rows)


def _table1_method(r: dict) -> str:
    t1 = r["table1"]
    renamed = [
        f"{label:g} Hz row is run as a {period:.3g}-ms loop"
        for label, rate, period in zip(t1["labels"], t1["rates_hz"], t1["loop_period_ms"], strict=True)
        if abs(rate - label) > 1e-9
    ]
    return (
        "Main columns: the whole loop at the row's rate, the DAC holding the drive between loop samples"
        + (f"; the paper's {_join(renamed)}" if renamed else "") + f" {_register_ref(r, 'loop')}. Decimated: the "
        f"first row's record brought offline to the row's rate ({t1['decimated']['method']}), the acceleration "
        "then integrated at that rate. Swept cosine: as the main columns with the drive cos(2 pi f(t) t), f(t) "
        f"linear from {t1['sweep']['f0_hz']:g} to {t1['sweep']['f1_hz']:g} Hz, whose instantaneous frequency runs "
        f"from {t1['swept_cosine']['f_hz'][0]:g} to {t1['swept_cosine']['f_hz'][1]:g} Hz. The decimated and "
        f"swept-cosine columns are variants that test explanations {_register_ref(r, 'Table I variants')}."
    )  # fmt: skip


def _levels_text(rep, r: dict, c: dict) -> str:
    t1, claims = r["table1"], c["claims"]
    first = t1["labels"][0]
    side = {s: said(rep, claims[f"table1.held.{s}.{first:g}"]) for s in cmp.SIDES}
    sweep = t1["sweep"]
    text = (
        f"Levels. At {_hz(first)} the model gives, analog, {side['analog']}; digital, {side['digital']}; over a "
        f"{sweep['duration_s']:g}-s {sweep['law']} sweep {_register_ref(r, 'sweep law')} with the first "
        f"{sweep['discard_s']:g} s dropped. "
    )
    if "table1.chain.analog.total" in claims:
        run = "; ".join(f"{s} {said(rep, claims[f'table1.chain.{s}.total'])}" for s in cmp.SIDES)
        phase = "; ".join(f"{s} {said(rep, claims[f'table1.chain.{s}.phase'])}" for s in cmp.SIDES)
        text += (
            f"Against its chains' analytic responses along the sweep the run gives {run}; their phase alone {phase}. "
        )
    text += (
        f"{_cap(_level_cause(rep, c))}. That explains the model's level, not the gap to the paper: the chain is the "
        f"documented one with the register's values {_register_ref(r, 'analog corners')}. "
    )
    corners = [x for x in t1["sensitivity"][1:] if "corners_hz" in x]
    if corners:
        moves = [x["analog_pct"] - t1["sensitivity"][0]["analog_pct"] for x in corners]
        text += f"The corner variants move the analog level by {min(moves):+.1f} to {max(moves):+.1f} points; "
    text += f"{_corner_cause(rep, r, c)}. {_cap(_sweep_cause(rep, r, c))}."
    return text


def _flat_phrase(f: dict) -> str:
    text = f"flat within {cmp.FLAT_POINTS:g} points down to {_hz(f['down_to'])}"
    if f["first_outside"] is not None:
        text += f", then {f['change']:+.1f} points at {_hz(f['first_outside'])}"
    return text


def _rates_text(rep, r: dict, c: dict) -> str:
    fl = c["table1"]["flat"]
    parts = []
    for side in cmp.SIDES:
        model, ref = fl["held"][side], fl["paper"][side]
        same = " (the same)" if model["down_to"] == ref["down_to"] else ""
        parts.append(f"the {side} column is {_flat_phrase(model)}; the paper's is {_flat_phrase(ref)}{same}")
    text = "Rates. With the drive held at the loop rate, " + "; ".join(parts) + ". "
    if "table1.hold" in c["causes"]:
        text += f"{_cap(_hold_cause(rep, r, c))}. {_cap(_mechanism(rep, c, 'table1.images'))}."
    return text


def _rows_text(r: dict, c: dict) -> str:
    t1, v = r["table1"], c["table1"]
    groups: dict[tuple, list] = {}
    for row in v["rows"]:
        groups.setdefault(tuple(row["reproduced_by"]), []).append(row["label"])
    parts = [f"{_join(_hz(x) for x in labels)}: {_join(NAME[m] for m in models) if models else 'no column'}"
             for models, labels in groups.items()]  # fmt: skip
    text = (
        f"Which column reproduces each of the paper's rows (both of its values within {cmp.FLAT_POINTS:g} points): "
        + "; ".join(parts) + ". "
    )  # fmt: skip
    if v["one_model_for_all_rows"]:
        return text + f"One column reproduces every row: {_join(NAME[m] for m in v['one_model_for_all_rows'])}."
    text += "No one column reproduces every row. "
    closest = []
    for label in v["rows_no_model_reproduces"]:
        i = t1["labels"].index(label)
        gaps = {m: [t1[m][f"{s}_pct"][i] - t1["paper"][f"{s}_pct"][i] for s in cmp.SIDES] for m in cmp.MODELS}
        m = min(gaps, key=lambda k: max(abs(g) for g in gaps[k]))
        closest.append(f"{_hz(label)} (closest, the {NAME[m]}: {_points(gaps[m][0])} and {_points(gaps[m][1])})")
    if closest:
        text += f"Rows that no column reproduces, unexplained: {'; '.join(closest)}."
    return text


def _cosine_text(t1: dict, c: dict) -> str:
    rows = c["table1"]["rows"]
    good = [x["label"] for x in rows if "swept_cosine" in x["reproduced_by"]]
    bad = [x["label"] for x in rows if "swept_cosine" not in x["reproduced_by"]]
    if not bad:
        return "The swept-cosine law reproduces every row of the paper."
    if not good:
        return "The swept-cosine law reproduces none of the paper's rows."
    top = t1["swept_cosine"]["f_hz"][1]
    rate = t1["rates_hz"][t1["labels"].index(bad[0])]
    why = (
        f" (its sweep reaches {top:g} Hz, above that loop's Nyquist frequency, {rate / 2:g} Hz)"
        if top > rate / 2
        else ""
    )
    reproduced = f"reproduces the rows {_join(_hz(x) for x in good)}, but" if good else "reproduces"
    return f"The swept-cosine law {reproduced} not {_join(_hz(x) for x in bad)}{why}."


def _fig2_text(rep, r: dict, c: dict) -> str:
    ins, claims = r["table1"]["fig2_inset"], c["claims"]
    parts = [
        f"the {s} trace {'leads' if ins['lead_ms'][s] >= 0 else 'lags'} the encoder's by {abs(ins['lead_ms'][s]):.1f} "
        f"ms, {said(rep, claims[f'fig2.{s}'])} (the lead), with {ins['amplitude_ratio'][s]:.3f} of its amplitude"
        for s in cmp.SIDES
    ]
    text = (
        f"Fig. 2's inset ({ins['window_s'][0]:g}-{ins['window_s'][1]:g} s, the sweep near {ins['f_hz']:.1f} Hz): the "
        f"paper calls the three traces indistinguishable. In the model {'; '.join(parts)}. "
        f"{_cap(_fig2_cause(rep, r, c))}"
    )
    if "fig2.chain.analog" in claims:
        text += ": " + "; ".join(f"{s} {said(rep, claims[f'fig2.chain.{s}'])}" for s in cmp.SIDES)
    return text + "."


def table1_section(rep, r: dict, c: dict) -> None:
    """Table I, its levels and rates, the rows each column reproduces, and Fig. 2's inset.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``table1`` and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``table1``'s verdicts, the claims and the
        causes.
    """
    t1, _ = _open(rep, r, c, "table1", "Table I: accuracy of analog and digital integration against the encoder")
    rep.p(_table1_method(r))
    _table1_table(rep, t1)
    rep.p(_levels_text(rep, r, c))
    rep.table(
        [
            "sensitivity at the first rate",
            "analog (%)",
            "digital (%)",
            "high-pass corner (Hz)",
            "integrator corner (Hz)",
        ],
        [
            [s["label"], s["analog_pct"], s["digital_pct"]]
            + ([s["corners_hz"]["high_pass"], s["corners_hz"]["integrator"]] if "corners_hz" in s else ["", ""])
            for s in t1["sensitivity"]
        ],
    )
    rep.p(_rates_text(rep, r, c))
    rep.p(_rows_text(r, c))
    rep.p(_cosine_text(t1, c))
    figures = [("table1", "Table I: simulated columns and the paper's against the loop rate.")]
    if "fig2_inset" in t1:
        rep.p(_fig2_text(rep, r, c))
        w = t1["fig2_inset"]["window_s"]
        rate = _hz(t1["rates_hz"][0])
        caption = f"Fig. 2: encoder, analog and digital displacement at {rate}, with the {w[0]:g}-{w[1]:g} s inset."
        figures.append(("fig2", caption))
    for key, caption in figures:
        rep.img(NAMES[key], caption)


# -- the filter study, Table II, Eq. (4), Fig. 5 --


def filters_section(rep, r: dict, c: dict) -> None:
    """The filter choices of section II-D, without and with accelerometer noise.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``filters`` and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``filters``'s verdicts, the claims and the
        causes.
    """
    fs, v = _open(rep, r, c, "filters", "Filter study of section II-D")
    rep.table(
        ["order n", "fc (Hz)", "tested by the paper", "error, noise-free (%)", "error, with accelerometer noise (%)"],
        [
            [a["order"], a["fc_hz"], "yes" if a["paper_tested"] else "no", a["pct"], b["pct"]]
            for a, b in zip(fs["choices"], fs["noisy"]["choices"], strict=True)
        ],
    )
    n, o, claims = v["noise_free"], v["noisy"], c["claims"]
    first, noisy_first = fs["choices"][0], fs["noisy"]["choices"][0]
    order, fc = paper.PAPER_FILTER
    text = (
        f"Is n = {order} at {fc:g} Hz the most accurate choice, as the paper found? Without sensor noise the best is "
        f"n = {n['best']['order']} at {n['best']['fc_hz']:g} Hz, and the paper's pick gives "
        f"{said(rep, claims['filters.noise_free'])}. With white accelerometer noise of "
        f"{fs['noisy']['noise_mps2_per_rtHz']:g} m/s^2/sqrt(Hz) on both sensors "
        f"{_register_ref(r, 'filter-study noise')} "
        f"the best is n = {o['best']['order']} at {o['best']['fc_hz']:g} Hz, and the paper's pick gives "
        f"{said(rep, claims['filters.noisy'])}; n = {first['order']} at {first['fc_hz']:g} Hz goes from "
        f"{first['pct']:.1f} to {noisy_first['pct']:.1f} %. "
    )
    held = [claims[f"filters.{k}"]["holds"] for k in ("noise_free", "noisy")]
    text += (
        "The paper's choice is reproduced in both." if all(held) else
        "The paper's choice is reproduced with noise only." if held[1] else
        "The paper's choice is not reproduced, with or without this noise."
    )  # fmt: skip
    _close(rep, f"{text} {_cap(_drift(rep, c))}.", ("filters", "Percent error for each Butterworth choice."))


def _param_cells(row: dict, ref: dict | None = None) -> list:
    out = []
    for k in cmp.PARAMS:
        out += [row[k]] + ([ref[k]] if ref is not None else [])
    return out


def _table2_tables(rep, t2: dict) -> None:
    rows = [["encoder, pipeline (calibrated)", *_param_cells(t2["pipeline"]["encoder"], paper.TABLE2["encoder"])]]
    for band, band_rows in t2["paper_method"].items():
        for name, row in band_rows.items():
            rows.append([f"{name}, paper's method, {band}", *_param_cells(row, paper.TABLE2[name])])
    for name in cmp.SIDES:
        rows.append(
            [f"{name} through its chain, pipeline", *_param_cells(t2["pipeline"][name], paper.TABLE2["encoder"])]
        )
    rep.table(["from", "K (mm/V)", "paper", "zeta", "paper", "wn (rad/s)", "paper"], rows)
    ratio_rows = []
    for band in t2["paper_method"]:
        for name in cmp.SIDES:
            ratio_rows.append([f"{name}, {band}", *_param_cells(t2["ratios"][band][name], t2["ratios"]["paper"][name])])
    rep.table(["integrated / encoder", "K", "paper", "zeta", "paper", "wn", "paper"], ratio_rows)


def _band_sentence(rep, c: dict, band: str) -> str:
    claims = [c["claims"][f"table2.{band}.{n}.{k}"] for n in cmp.SIDES for k in cmp.PARAMS]
    parts = [_worst_said(rep, c, f"table2.{band}.{n}", n) for n in cmp.SIDES]
    within = "every integrated parameter" if all(x["holds"] for x in claims) else "not every integrated parameter"
    return (
        f"By the paper's method over {band}, the integrated rows' largest differences from Table II: "
        f"{'; '.join(parts)}: {within} within {100 * cmp.PARAM_TOL:g} %."
    )


def _direction_sentence(rep, c: dict, bands: list[str]) -> str:
    claims = [c["claims"][f"table2.direction.{b}.{n}.{k}"] for b in bands for n in cmp.SIDES for k in cmp.PARAMS]
    opposite = [x for x in claims if not x["holds"]]
    same = len(claims) - len(opposite)
    text = (
        f"Integration changes the fitted parameters in the paper's direction in {same} of {len(claims)} ratios (above)"
    )
    return text + (
        "." if not opposite else ": not " + "; ".join(f"{x['label']}, {said(rep, x)}" for x in opposite) + "."
    )


def _bands_sentence(rep, r: dict, c: dict, bands: list[str]) -> str:
    claims = {(n, k): c["claims"][f"table2.bands.{n}.{k}"] for n in cmp.SIDES for k in cmp.PARAMS}
    parts = [f"{n} {SYMBOL[k]} {said(rep, x)}" for (n, k), x in claims.items()]
    moved = [SYMBOL[k] for k in cmp.PARAMS if not all(claims[n, k]["holds"] for n in cmp.SIDES)]
    kept = [SYMBOL[k] for k in cmp.PARAMS if SYMBOL[k] not in moved]
    wn = [f"{r['table2']['ratios'][b]['analog']['wn_rad_s']:.3f}" for b in bands]
    return (
        f"Fitting {bands[0]} rather than {bands[-1]} changes the ratios to the encoder's: {'; '.join(parts)}. The "
        f"band moves {_join(moved) if moved else 'none of them'}" + (f", not {_join(kept)}" if kept and moved else "")
        + f"; the analog wn is {_join(wn)} times the encoder's in the two bands."
    )  # fmt: skip


def table2_section(rep, r: dict, c: dict) -> None:
    """Table II and Fig. 3: the paper-method rows in both bands, their direction, the chains' share.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``table2`` and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``table2``'s verdicts, the claims and the
        causes.
    """
    t2, v = _open(rep, r, c, "table2", "Table II and Fig. 3: identification with the encoder attached")
    _table2_tables(rep, t2)
    bands = v["bands"]
    text = (
        f"The encoder row is calibrated (the slide's mass and friction): from a {t2['multisine_s']:g}-s multisine "
        f"{_register_ref(r, 'multisine amplitude')} the pipeline gives its "
        f"{_worst_said(rep, c, 'table2.pipeline.encoder')}. "
    )
    text += " ".join(_band_sentence(rep, c, b) for b in bands) + " " + _direction_sentence(rep, c, bands) + " "
    text += f"The fit over {v['closer_band']} is the closer to the paper. {_bands_sentence(rep, r, c, bands)} "
    text += f"{_cap(_band_cause(rep, c))}. "
    lit = t2["paper_method"]
    residuals = [f"{lit[b][n]['residual']:.2f}" for b in lit for n in cmp.SIDES]
    text += (
        "The identification pipeline refuses these fits: Eq. (3) does not describe an integrated channel (normalised "
        f"residuals {_join(residuals)}, analog and digital, in the bands above). "
        f"{_cap(_chain_cause(rep, c, 'table2', detail=True))}"
    )
    _close(
        rep,
        text + ".",
        ("fig3", "Fig. 3: H1 estimates and the fits of both bands by the paper's method; phases from "
         f"{PHASE_REFERENCE_HZ:g} Hz."),
        ("fig3_compensated", "Fig. 3 through the chains: each integrated channel's estimate divided by its chain's "
         "analytic response, beside the encoder's."),
    )  # fmt: skip


def detached_section(rep, r: dict, c: dict) -> None:
    """Fig. 4 and Eq. (4): the paper-method fits, the plant, the bias against Table II's, the resonances.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``detached``.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``detached``'s verdicts, the claims and the
        causes.
    """
    det, v = _open(rep, r, c, "detached", "Fig. 4 and Eq. (4): identification with the encoder detached")
    eq4 = det["paper_eq4"]
    rows = [[f"{n}, paper's method, {b}", *_param_cells(row)] for b, rs in det["paper_method"].items()
            for n, row in rs.items()]  # fmt: skip
    rows += [["true cone, pipeline (calibrated)", *_param_cells(det["pipeline"]["cone"])]]
    rows += [[f"{n} through its chain, pipeline", *_param_cells(det["pipeline"][n])] for n in cmp.SIDES]
    rows += [["paper, Eq. (4)", *_param_cells(eq4)]]
    rep.table(["from", "K (mm/V)", "zeta", "wn (rad/s)"], rows)
    g, bands = det["fitted_G"], v["bands"]
    fits = [f"over {b}, {_worst_said(rep, c, f'eq4.{b}')}" for b in bands]
    text = (
        f"By the paper's method (digital, {bands[0]}): "
        f"G(s) = {g['num']:.0f} / (s^2 + {g['a1']:.2f} s + {g['a0']:.0f}), "
        f"against Eq. (4)'s {eq4['num']:g} / (s^2 + {eq4['a1']:g} s + {eq4['a0']:g}). Its largest differences from "
        f"Eq. (4): {'; '.join(fits)}. The model's plant (the true cone row) is calibrated to Eq. (4): its "
        f"{_worst_said(rep, c, 'eq4.plant')}. {_cap(_chain_cause(rep, c, 'eq4', detail=True))}"
    )
    text += f". {_cap(_bias_text(rep, c))}. {_cap(_mechanism(rep, c, 'eq4.paper_bias'))}. "
    res = [c["claims"][f"resonance.{k}"] for k in ("attached", "detached")]
    text += (
        f"The natural frequency moves from {res[0]['value']:.1f} Hz (encoder) to {res[1]['value']:.1f} Hz (detached): "
        f"attached {said(rep, res[0])}; detached {said(rep, res[1])}."
    )
    _close(rep, text, ("fig4", "Fig. 4: H1 estimates and the paper-method fits without the encoder, with Eq. (4)."))


def feedforward_section(rep, r: dict, c: dict) -> None:
    """Fig. 5: the feedforward runs with each identified model, and Eq. (4)'s own drive.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``feedforward``, ``setup``'s amplifier settings and the
        register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``feedforward``'s verdicts, the claims and the
        causes.
    """
    ff, v = _open(rep, r, c, "feedforward", "Fig. 5: feedforward displacement control")
    rows = []
    for label, run in ff["runs"].items():
        m = run["model"]
        rows.append([label, m["K_m_per_V"] * 1e3, m["zeta"], m["wn_rad_s"], run["true"]["envelope_min_mm"],
                     run["true"]["envelope_max_mm"], run["analog"]["envelope_min_mm"], run["analog"]["envelope_max_mm"],
                     run["max_command_V"]])  # fmt: skip
    rep.table(["model", "K (mm/V)", "zeta", "wn (rad/s)", "true min (mm)", "true max (mm)", "analog min (mm)",
               "analog max (mm)", "peak command (V)"], rows)  # fmt: skip
    f0, f1 = ff["profile_hz"]
    amplitude, ka, claims = paper.FEEDFORWARD["amplitude_mm"], r["setup"]["Ka_A_per_V"], c["claims"]
    labels = v["labels"]
    text = (
        f"The controller scales the drive by 1/|G(j w)| of a model identified from the detached run, over the "
        f"{f0:g} -> {f1:g} Hz profile {_register_ref(r, 'Fig. 5 profile')}: by the paper's method (the digital fit "
        f"over its band, as Eq. (4) was obtained: the {labels[0]} model) and through the digital chain. With Eq. (4)'s "
        f"own gain, {amplitude:g} mm at {f1:g} Hz needs {said(rep, claims['drive'])}; the runs use the amplifier at "
        f"Ka = {ka['feedforward']:g} A/V, {ka['feedforward'] / ka['multisine-detached']:.2f} times the detached "
        f"setting {_register_ref(r, 'Ka, Fig. 5')}, and scale the identified K alike. "
    )
    for label in labels:
        text += (
            f"With the {label} model the true envelope's largest deviation from {amplitude:g} mm is "
            f"{said(rep, claims[f'fig5.{label}'])}; the peak command {said(rep, claims[f'fig5.command.{label}'])}. "
        )
    if len(labels) > 1:
        m0, m1 = (ff["runs"][k]["model"] for k in labels[:2])
        text += (
            f"The {labels[0]} model's K and zeta are {_pct(cmp.relative(m0['K_m_per_V'], m1['K_m_per_V']))} and "
            f"{_pct(cmp.relative(m0['zeta'], m1['zeta']))} from the {labels[1]} model's. "
        )
    text += f"{_cap(_model_cause(rep, r, c))}. "
    first = next(iter(ff["runs"].values()))
    if "ridge_rms_deviation_hz" in first:
        text += f"The spectrogram's ridge deviates from the profile by {first['ridge_rms_deviation_hz']:.2f} Hz RMS."
    _close(
        rep,
        text,
        ("fig5a", "Fig. 5(a): displacement under feedforward control."),
        ("fig5b", "Fig. 5(b): spectrogram of the analog displacement with the desired profile."),
    )


# -- the encoder-mass sweep, small displacements --


def encoder_mass_section(rep, r: dict, c: dict) -> None:
    """The encoder-mass sweep: resonance, damping and bandwidth against mass.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``encoder_mass`` and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``encoder_mass``'s verdicts.
    """
    em, v = _open(rep, r, c, "encoder_mass", "Encoder-mass sweep")
    rep.table(
        ["encoder mass (g)", "resonance (Hz)", "zeta", "-3 dB bandwidth (Hz)"],
        [[x["mass_kg"] * 1e3, x["resonance_hz"], x["zeta"], x["bandwidth_hz"]] for x in em["rows"]],
    )
    rows = [x for x in em["rows"] if not x["error"]]
    text = (
        f"From {rows[0]['mass_kg'] * 1e3:.0f} g (detached) to {rows[-1]['mass_kg'] * 1e3:.0f} g "
        f"{_register_ref(r, 'encoder-mass sweep')} the resonance goes from {rows[0]['resonance_hz']:.1f} to "
        f"{rows[-1]['resonance_hz']:.1f} Hz"
        + (" and falls at every step" if v["resonance_falls"] else ", not monotonically")
        + f"; the -3 dB bandwidth from {rows[0]['bandwidth_hz']:.1f} to {rows[-1]['bandwidth_hz']:.1f} Hz"
        + (" and falls at every step" if v["bandwidth_falls"] else ", not monotonically")
        + f". Damping: zeta {rows[0]['zeta']:.3f} without the slide, {rows[1]['zeta']:.3f} with the lightest encoder, "
        f"{rows[-1]['zeta']:.3f} at the heaviest. The paper measured the two setups only; the sweep's peaks at 0 and "
        f"1x the nominal mass ({v['detached_hz']:.1f} and {v['nominal_hz']:.1f} Hz) come from the calibrated setups."
    )
    if v["failed_points"]:
        text += f" {v['failed_points']} points failed (their errors are in encoder_mass.json)."
    _close(rep, text, ("encoder_mass", "Resonance, damping and bandwidth against encoder mass."))


def small_displacement_section(rep, r: dict, c: dict) -> None:
    """Small displacements: digital against analog, quantization, ADC bits and noise.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``small_displacement`` and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): ``small_displacement``'s verdicts, the claims
        and the causes.
    """
    sd, v = _open(rep, r, c, "small_displacement", "Small displacements: ADC resolution and accelerometer noise")
    rep.table(
        ["ADC bits"] + [str(b) for b in sd["adc_bits"]],
        [["analog (%)", *sd["by_bits"]["analog_pct"]], ["digital (%)", *sd["by_bits"]["digital_pct"]]],
    )
    rep.table(
        ["noise (m/s^2/sqrt(Hz))"] + [f"{n:g}" for n in sd["noise_mps2_per_rtHz"]],
        [["analog (%)", *sd["by_noise"]["analog_pct"]], ["digital (%)", *sd["by_noise"]["digital_pct"]]],
    )
    small = c["claims"]["small"]
    text = (
        f"In the {sd['window_s'][0]:.1f}-{sd['window_s'][1]:.1f} s part of the sweep (near t = "
        f"{paper.SMALL_DISPLACEMENT_T_S:g} s of Fig. 2; {_register_ref(r, 'small-displacement study')[1:-1]}), at "
        f"the system's {sd['nominal_adc_bits']} bits {_register_ref(r, 'ADC')}, digital integration errs by "
        f"{said(rep, small)}. The paper found digital integration the less accurate there: "
        + ("so does the model. " if small["holds"] else "the model does not. ")
        + f"{_cap(_quantization(rep, r, c))}. "
    )
    parts = []
    for side in cmp.SIDES:
        b = sd["by_bits"][f"{side}_pct"]
        parts.append(
            f"the {side} error goes from {b[0]:.1f} to {b[-1]:.1f} %"
            + (" (resolution matters)" if v["bits_matter"][side] else f" (less than {cmp.FLAT_POINTS:g} points)")
        )
    text += f"From {sd['adc_bits'][0]} to {sd['adc_bits'][-1]} bits {_join(parts)}; "
    n = sd["noise_mps2_per_rtHz"][-1]
    text += (
        f"accelerometer noise of {n:g} m/s^2/sqrt(Hz) brings them to {sd['by_noise']['analog_pct'][-1]:.1f} % (analog) "
        f"and {sd['by_noise']['digital_pct'][-1]:.1f} % (digital). "
    )
    if "noise" in c["claims"]:
        observation = paper.STATEMENTS["noise"].partition(": ")[2]
        text += f'The paper\'s observation "{observation}" is {said(rep, c["claims"]["noise"])}.'
    _close(rep, text, ("small_displacement", "Percent error of small displacements against ADC bits and noise."))


# -- amplitude control on a tendon load --


def _fmt_s(value) -> str:
    return "never" if value is None else f"{value:.2f}"


def _control_intro(rep, r: dict) -> None:
    s = r["setup"]["control"]
    freqs, m = s["profile"]["freqs_hz"], s["model"]
    rep.h2("Amplitude control on a tendon load")
    rep.p(
        f"The profile assumed for Fig. 5 (+-{s['amplitude_mm']:g} mm; {freqs[0]:g} Hz, a ramp to {freqs[2]:g} Hz, "
        f"{freqs[3]:g} Hz; {s['duration_s']:g} s; {_register_ref(r, 'Fig. 5 profile')[1:-1]}) on the unloaded "
        "vibrator, on the soft, nominal and stiff tissue loads (Vibrator.TissueLoad, models/README.md; "
        f"{_register_ref(r, 'tissue loads')[1:-1]}), and on a load that steps from soft to stiff at "
        f"{s['step_at_s']:g} s ({s['step_frequency_hz']:.0f} Hz on the profile: the arm moves and presses harder; "
        f"{_register_ref(r, 'load step')[1:-1]}). The encoder is detached. The feedforward (section III-B-3) "
        f"inverts the model identified unloaded (K = {m['K_m_per_V'] * 1e3:.4f} mm/V, zeta = {m['zeta']:.4f}, wn = "
        f"{m['wn_rad_s']:.2f} rad/s); the lock-in amplitude control starts from the same inverse and adapts it from "
        "the accelerometers alone. The true amplitude is the cone's own displacement demodulated at the reference's "
        f"phase over a centred two-cycle window; deviations count from {s['settling_s']:g} s after the start and after "
        f"the step, and the study's band is +-{s['band_pct']:g} % {_register_ref(r, 'criteria')}."
    )


def _control_table(rep, loads: dict, band: float) -> None:
    rows = []
    for load, by in loads.items():
        for controller, x in by.items():
            rows.append([load, controller, x["max_dev_pct"], x["rms_dev_pct"], x["max_command_V"],
                         _fmt_s(x["settling_s"]), x["sensed_vs_true_pct"]])  # fmt: skip
    rep.table(
        ["load", "controller", "max deviation (%)", "RMS deviation (%)", "peak command (V)",
         f"within +-{band:g} % from (s)", "sensed vs true (%)"],
        rows,
    )  # fmt: skip


def _feedforward_paragraph(rep, r: dict, c: dict, named: list[str]) -> str:
    """The feedforward's misses on the tissue; returns the load it misses most on."""
    loads, claims = r["control"], c["claims"]
    worst = max(named, key=lambda k: loads[k]["feedforward"]["max_dev_pct"])
    w = loads[worst]["feedforward"]
    text = (
        "Feedforward. Unloaded, the setup the model was identified on: "
        f"{said(rep, claims['control.unloaded.feedforward'])}. "
        "On the tissue: " + "; ".join(f"{k}, {said(rep, claims[f'control.{k}.feedforward'])}" for k in named)
        + f". The largest miss, {w['worst_dev_pct']:+.0f} % on the {worst} load, is at {w['worst_at_hz']:.0f} Hz. "
    )  # fmt: skip
    if "control.load" in c["causes"]:
        text += _cap(because(rep, c["causes"]["control.load"], "in the model the load is what makes the feedforward "
                             "miss: the same controller unloaded stays within the tolerance",
                             "the load alone does not make the feedforward miss")) + ". "  # fmt: skip
    rep.p(
        text
        + f"The loads are assumed models {_register_ref(r, 'tissue loads')}: the misses follow from their parameters."
    )
    return worst


def _closed_loop_paragraph(rep, r: dict, c: dict, named: list[str], worst_ff: str) -> None:
    loads, claims = r["control"], c["claims"]
    closed = {k: v["amplitude"] for k, v in loads.items()}
    text = "Closed loop. The lock-in amplitude control's largest deviation: " + "; ".join(
        f"{k}, {said(rep, claims[f'control.{k}.amplitude'])}" for k in loads
    )
    text += f". Its peak command is {said(rep, claims['control.command.amplitude'])}. "
    if "control.step" in claims:
        text += f"After the step the amplitude is back in the band in {said(rep, claims['control.step'])}; "
    never = [k for k in named if closed[k]["settling_s"] is None]
    text += (
        "from the start it never settles on the " + _join(never) + " load. " if never else
        f"from the start it takes {max(closed[k]['settling_s'] for k in named):.2f} s at most on the named loads. "
    )  # fmt: skip
    sensed = max(x["sensed_vs_true_pct"] for x in closed.values())
    text += (
        "The accelerometers' amplitude (digital integration corrected by the chain's known response) differs from "
        f"the true one by at most {_num(sensed, '%')}, which the closed loop cannot see. "
        + _cap(because(rep, c["causes"]["control.base"], "that difference is the speaker base's motion, which the "
                       "differential accelerometers subtract", "that difference is not the base's motion alone"))
        + f": on the {worst_ff} load, {said(rep, claims[f'control.{worst_ff}.sensing'])} "
        f"{_register_ref(r, 'm_base, k_mount, d_mount')}."
    )  # fmt: skip
    rep.p(text)


def _displacement_paragraph(rep, r: dict, c: dict, named: list[str]) -> None:
    loads, claims, s = r["control"], c["claims"], r["setup"]["control"]
    ff = {k: loads[k]["feedforward"] for k in loads}
    fb = {k: loads[k]["displacement"] for k in loads}
    better = [k for k in named if fb[k]["max_dev_pct"] < ff[k]["max_dev_pct"]]
    smaller = ("smaller on every named load" if len(better) == len(named) else
               f"smaller on the {_join(better)} load only" if better else "no smaller on any")  # fmt: skip
    text = (
        f"Displacement feedback, for comparison. A PD on the integrated displacement's error at "
        f"{s['displacement_update_hz'] / 1e3:g} kHz, added to the same feedforward, changes the largest deviation on "
        f"the {_join(named)} loads from " + ", ".join(f"{ff[k]['max_dev_pct']:.0f}" for k in named) + " to "
        + ", ".join(f"{fb[k]['max_dev_pct']:.0f} %" for k in named) + f" ({smaller}). Against the band: "
        + "; ".join(f"{k}, {said(rep, claims[f'control.{k}.displacement'])}" for k in loads)
        + f". One gain set was run {_register_ref(r, 'PD gains')}, so this compares that design, not PD feedback in "
        "general."
    )  # fmt: skip
    if not all(claims[f"control.{k}.displacement"]["holds"] for k in loads):
        why = "above the resonance the plant's phase and the sensing's lag keep such a loop's gain too low to hold "
        why += "the band"
        text += f" {_cap(because(rep, c['causes']['control.pd'], why))}."
    rep.p(text)


def control_section(rep, r: dict, c: dict) -> None:
    """The amplitude-control study: the loads, the controllers and their figures.

    Parameters
    ----------
    rep : Report
        The report being written (:class:`~.report.Report`).
    r : dict
        The results (result name -> the data of its JSON file): ``control`` (the study's loads) and ``setup.control``
        (its settings), and the register.
    c : dict
        The computed comparisons (:func:`~.comparisons.all_comparisons`): the claims and the causes.
    """
    from tendonvib.reproduction.control import figure_name

    loads = r["control"]
    _control_intro(rep, r)
    _control_table(rep, loads, r["setup"]["control"]["band_pct"])
    named = [k for k in loads if k not in ("unloaded", "step")]
    worst = _feedforward_paragraph(rep, r, c, named)
    _closed_loop_paragraph(rep, r, c, named, worst)
    _displacement_paragraph(rep, r, c, named)
    if "control.contact" in c["claims"]:
        contact = c["claims"]["control.contact"]
        rep.p(
            f"The smallest contact force between tip and skin over the closed-loop runs is {said(rep, contact)}: "
            + ("the tip never leaves the skin." if contact["holds"] else "the tip leaves the skin.")
        )
    for load in loads:
        rep.img(figure_name(load), f"True amplitude under each controller: {load}.")
