"""The comparisons the report's sentences are chosen from, computed from the results alone.

Two kinds of entry, both written to ``conclusions.json``:

claims
    A value of the model against a reference: a value the paper gives (``against = "paper"``),
    another run of the model (``"model"``) or a criterion of a study (``"criterion"``). A claim
    has the measure of the difference (``points``: value - reference; ``relative``: value /
    reference - 1; ``absolute``: value - reference in the value's unit), its test (``within``:
    ``|difference| <= band``; ``at_most``: ``difference <= band``; ``at_least``: ``difference >=
    -band``; ``above``: ``difference > band``; ``same_sign``: value and reference of one sign),
    the stated tolerance and, where the results hold one, the Monte Carlo spread of the value:
    ``band = tolerance + COVERAGE * spread``. ``holds`` is the test's outcome (False for a value
    that does not exist, such as a settling time never reached); ``value_from`` and
    ``reference_from`` are where the numbers are in the JSON files, when they are stored there.
    ``group`` is the paper's statement the claim tests (a key of :data:`STATEMENT_GROUPS`) or,
    for the model's own findings, a group of its own. A statement of the paper that no run here
    tests is a claim with ``tested = False`` and no number.
causes
    A statement of what makes a difference in the model, with the runs that show it
    (``evidence``, paths in the JSON files) and the claims it rests on (``support``): ``shown``
    when every run is there and every claim holds, ``contradicted`` when one does not,
    ``hypothesis`` when no run tests it (``evidence`` empty) or a run is missing.

A path is ``<result>.<key>.<key>[<index>]``; ``<result>`` is a key of the results, whose JSON
file is ``<result>.json``. The Monte Carlo spread of a value, a standard deviation, is read at
the same path under its result's ``spread`` key, when the result has one (a run on a rig with
component tolerances and sensor noise writes it). The report (:mod:`.sections`) words every
claim and cause; it never asserts one.
"""

from __future__ import annotations

import re
from collections.abc import Callable

from tendonvib.reproduction import paper

#: A value agrees within its tolerance plus this many standard deviations of its Monte Carlo spread.
COVERAGE = 2.0
#: Table I (Eq. (1), percentage points): a value agrees with the paper's, and a column is flat,
#: within this. The paper gives the analog corners only as "close to" 0.5 and 1.5 Hz, and
#: +-10 % on them moves the model's analog level by up to 3.8 points (the sensitivity rows).
FLAT_POINTS = 5.0
#: An identified parameter agrees with the paper's within this fraction: the paper's own two
#: integrated rows of Table II, one plant measured twice, differ by up to 3.4 % (zeta).
PARAM_TOL = 0.05
#: A fit through the chains recovers the plant within this fraction (the H1 estimate's random
#: error over 60 s; the chains come from the simulated circuits' own values).
EXACT_TOL = 0.005
#: The co-simulation agrees with its chain's analytic prediction of Eq. (1) within this, points
#: (the prediction is quasi-static along the sweep).
PREDICTION_POINTS = 1.0
#: "Around 13" and "around 38" Hz: agreement within this, Hz.
RESONANCE_TOL_HZ = 1.0
#: "Sustained +-1 mm" (Fig. 5): the true envelope within this fraction of 1 mm (the paper gives no number).
ENVELOPE_TOL = 0.10
#: "Indistinguishable" traces (Fig. 2): a phase difference within this, degrees (the paper gives no number).
LEAD_TOL_DEG = 5.0
#: A measured lead agrees with its chain's analytic phase within this, degrees.
LEAD_MATCH_DEG = 1.0
#: The sensed amplitude's error is the speaker base's motion within this, points.
BASE_POINTS = 0.1
#: Table I's columns and their names in the report.
MODELS = {
    "held": "drive held at the loop rate",
    "decimated": "first row's record decimated offline",
    "swept_cosine": "drive held at the loop rate, swept-cosine law",
}
SIDES = ("analog", "digital")
PARAMS = ("K_mm_per_V", "zeta", "wn_rad_s")
SYMBOL = {"K_mm_per_V": "K", "zeta": "zeta", "wn_rad_s": "wn"}
#: The paper's statements the claims test: claim group -> (key of paper.STATEMENTS, part).
STATEMENT_GROUPS = {
    "table1.analog": ("table1", "analog column, drive held at the loop rate"),
    "table1.digital": ("table1", "digital column, drive held at the loop rate"),
    "fig2": ("fig2", ""),
    "filters": ("filters", ""),
    "noise": ("noise", ""),
    "small": ("small", ""),
    "table2": ("table2", "the paper's method over its band"),
    "eq4": ("eq4", "the paper's method over its band"),
    "resonance": ("resonance", ""),
    "fig5": ("fig5", "the model identified by the paper's method"),
    "drive": ("drive", ""),
}

__all__ = [
    "COVERAGE",
    "FLAT_POINTS",
    "PARAM_TOL",
    "EXACT_TOL",
    "PREDICTION_POINTS",
    "RESONANCE_TOL_HZ",
    "ENVELOPE_TOL",
    "LEAD_TOL_DEG",
    "LEAD_MATCH_DEG",
    "BASE_POINTS",
    "MODELS",
    "SIDES",
    "PARAMS",
    "SYMBOL",
    "STATEMENT_GROUPS",
    "SECTIONS",
    "TOLERANCES",
    "relative",
    "lookup",
    "has",
    "spread_of",
    "difference",
    "passes",
    "Ledger",
    "flat_run",
    "table1",
    "fig2",
    "filters",
    "table2",
    "detached",
    "feedforward",
    "small_displacement",
    "encoder_mass",
    "control",
    "all_comparisons",
]

_STEP = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def relative(value: float, reference: float) -> float:
    """``value / reference - 1``.

    Parameters
    ----------
    value, reference : float
        The two numbers, one unit.

    Returns
    -------
    float

    Examples
    --------
    >>> round(relative(1.05, 1.0), 12)
    0.05
    """
    return value / reference - 1.0


def lookup(results: dict, path: str):
    """The value at a path of the results.

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file.
    path : str
        ``<result>.<key>.<key>[<index>]`` (see the module's docstring).

    Returns
    -------
    object
        The value there.

    Raises
    ------
    KeyError
        There is none.

    Examples
    --------
    >>> lookup({"table1": {"held": {"analog_pct": [33.1, 33.4]}}}, "table1.held.analog_pct[1]")
    33.4
    """
    node = results
    for key, index in _STEP.findall(path):
        try:
            node = node[int(index)] if index else node[key]
        except (IndexError, TypeError) as exc:
            raise KeyError(path) from exc
    return node


def has(results: dict, path: str) -> bool:
    """Does ``path`` exist in ``results``?

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file.
    path : str
        A path (see :func:`lookup`).

    Returns
    -------
    bool

    Examples
    --------
    >>> has({"valve": {"seed": 2010}}, "valve.seed"), has({"valve": {}}, "valve.seed")
    (True, False)
    """
    try:
        lookup(results, path)
    except KeyError:
        return False
    return True


def spread_of(results: dict, path: str) -> float | None:
    """The Monte Carlo spread (standard deviation) of the value at ``path``, read at the same path
    under its result's ``spread`` key.

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file.
    path : str
        A path (see :func:`lookup`).

    Returns
    -------
    float or None
        The spread, in the value's unit; None without one.
    """
    name, _, rest = path.partition(".")
    spread = f"{name}.spread.{rest}"
    return float(lookup(results, spread)) if rest and has(results, spread) else None


def difference(value: float, reference: float, measure: str) -> float:
    """The difference of a claim (see the module's docstring).

    Parameters
    ----------
    value, reference : float
        The claim's value and reference.
    measure : str
        ``"relative"`` (``value / reference - 1``), or ``"points"`` and ``"absolute"``
        (``value - reference``).

    Returns
    -------
    float

    Examples
    --------
    >>> round(difference(29.7, 33.8, "points"), 12), round(difference(2.0, 1.6, "relative"), 12)
    (-4.1, 0.25)
    """
    return relative(value, reference) if measure == "relative" else value - reference


def passes(test: str, value: float | None, reference: float | None, d: float | None, band: float) -> bool:
    """The outcome of a claim's test (see the module's docstring).

    Parameters
    ----------
    test : str
        ``"within"``, ``"at_most"``, ``"at_least"``, ``"above"`` or ``"same_sign"``.
    value : float or None
        The claim's value (None: it does not exist, and the test fails).
    reference : float
        The claim's reference.
    d : float or None
        The difference (:func:`difference`).
    band : float
        The tolerance widened by the spread, in the difference's unit.

    Returns
    -------
    bool

    Examples
    --------
    >>> passes("within", 29.7, 33.8, -4.1, 5.0), passes("at_most", 0.3, 0.1, 0.2, 0.0)
    (True, False)
    """
    if value is None:
        return False
    assert reference is not None and d is not None  # a value has both
    if test == "same_sign":
        return value * reference > 0
    return {"within": abs(d) <= band, "at_most": d <= band, "at_least": d >= -band, "above": d > band}[test]


class Ledger:
    """The claims and causes made from one reproduction's results, in the order they were made.

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file.
    """

    def __init__(self, results: dict):
        self.results = results
        self.claims: dict[str, dict] = {}
        self.causes: dict[str, dict] = {}

    def _read(self, x) -> tuple[float | None, str | None]:
        if isinstance(x, str):
            v = lookup(self.results, x)
            return (None if v is None else float(v)), x
        return (None if x is None else float(x)), None

    def claim(self, cid: str, group: str, label: str, value, reference, tolerance: float = 0.0, **how) -> dict:
        """Add a claim (see the module's docstring).

        Parameters
        ----------
        cid, group, label : str
            Its id, its group, and its name in the report's tables.
        value, reference : str or float
            Paths in the results, or numbers.
        tolerance : float
            In the unit of the difference (points, a fraction, or the value's unit).
        **how
            ``measure`` ("points"), ``test`` ("within"), ``unit`` ("%"), ``against`` ("paper"),
            ``reference_label`` (the reference in words, ``{r}`` where its number goes; "the
            paper's {r}"; ``{tol}`` where the tolerance goes, if it is part of the words),
            ``by_construction`` (False), ``spread_at`` (where the spread of a computed value
            would be), ``short`` (a short label among the claims of one statement).
        """
        v, v_from = self._read(value)
        r, r_from = self._read(reference)
        measure, test = how.get("measure", "points"), how.get("test", "within")
        where = v_from or how.get("spread_at")
        spread = spread_of(self.results, where) if where else None
        band = tolerance + (COVERAGE * spread if spread else 0.0)
        d = None
        if v is not None:
            assert r is not None  # a claim has its reference
            d = difference(v, r, measure)
        self.claims[cid] = {
            "id": cid,
            "group": group,
            "label": label,
            "short": how.get("short", label),
            "tested": True,
            "against": how.get("against", "paper"),
            "reference_label": how.get("reference_label", "the paper's {r}"),
            "value": v,
            "reference": r,
            "unit": how.get("unit", "%"),
            "measure": measure,
            "difference": d,
            "test": test,
            "tolerance": tolerance,
            "spread": spread,
            "band": band,
            "holds": passes(test, v, r, d, band),
            "value_from": v_from,
            "reference_from": r_from,
            "by_construction": how.get("by_construction", False),
        }
        return self.claims[cid]

    def untested(self, cid: str, group: str, label: str, needs: str) -> dict:
        """Add a statement of the paper that no run here tests.

        Parameters
        ----------
        cid, group, label : str
            Its id, its group, and its name in the report's tables.
        needs : str
            What would test it.

        Returns
        -------
        dict
            The claim (``tested`` False, ``holds`` False).
        """
        self.claims[cid] = {
            "id": cid,
            "group": group,
            "label": label,
            "tested": False,
            "against": "paper",
            "needs": needs,
            "holds": False,
        }
        return self.claims[cid]

    def cause(self, cid: str, group: str, evidence: list[str], support: Callable[[], list[dict]] | None = None) -> dict:
        """Add a cause: shown, contradicted or a hypothesis (see the module's docstring).

        Parameters
        ----------
        cid, group : str
            Its id and its group.
        evidence : list of str
            Paths in the results of the runs that show it (empty: no run tests it).
        support : callable or None
            Makes the claims it rests on; it is called only when every run of ``evidence`` is there.

        Returns
        -------
        dict
            The cause: ``status``, ``evidence``, ``missing`` (the paths not in the results) and
            ``support`` (the claims' ids).
        """
        missing = [p for p in evidence if not has(self.results, p)]
        claims = support() if support is not None and evidence and not missing else []
        if not claims:
            status = "hypothesis"
        else:
            status = "shown" if all(c["holds"] for c in claims) else "contradicted"
        self.causes[cid] = {
            "id": cid,
            "group": group,
            "status": status,
            "evidence": list(evidence),
            "missing": missing,
            "support": [c["id"] for c in claims],
        }
        return self.causes[cid]

    def params(self, prefix: str, group: str, label: str, row: str, ref: str, tol: float, **how) -> list[dict]:
        """A claim per parameter of Eq. (3) (:data:`PARAMS`), relative, between two rows.

        Parameters
        ----------
        prefix : str
            The claims' ids are ``<prefix>.<parameter>``.
        group, label : str
            Their group, and their name in the report's tables (the parameter's symbol appended).
        row, ref : str
            Paths of the row and of its reference row in the results.
        tol : float
            Tolerance, a fraction.
        **how
            As :meth:`claim`'s; ``short`` names the row in the claims' short labels.

        Returns
        -------
        list of dict
            The claims, in the order of :data:`PARAMS`.
        """
        short = how.pop("short", "")
        return [
            self.claim(f"{prefix}.{k}", group, f"{label}, {SYMBOL[k]}", f"{row}.{k}", f"{ref}.{k}", tol,
                       measure="relative", unit="", short=f"{short} {SYMBOL[k]}".strip(), **how)
            for k in PARAMS
        ]  # fmt: skip


def flat_run(values: list[float], labels: list, points: float = FLAT_POINTS) -> dict:
    """How far down a column stays within ``points`` of its first value.

    Parameters
    ----------
    values : list of float
        The column, percent.
    labels : list
        Its rows' labels.
    points : float
        Percentage points.

    Returns
    -------
    dict
        ``down_to`` (the last label of that run), ``max_change`` (the largest change inside it),
        ``first_outside`` (the first label outside it, None if none) and ``change`` (its change).

    Examples
    --------
    >>> flat_run([29.7, 29.4, 31.5, 75.9], [20000, 1000, 100, 66.7])["first_outside"]
    66.7
    """
    inside = 0
    while inside + 1 < len(values) and abs(values[inside + 1] - values[0]) <= points:
        inside += 1
    changes = [v - values[0] for v in values[: inside + 1]]
    out = {"down_to": labels[inside], "max_change": max(changes, key=abs), "first_outside": None, "change": None}
    if inside + 1 < len(values):
        out["first_outside"] = labels[inside + 1]
        out["change"] = values[inside + 1] - values[0]
    return out


def _table1_rows(L: Ledger, t1: dict) -> list[dict]:
    """Each row of each column against the paper's: both values within :data:`FLAT_POINTS`."""
    rows = []
    for i, label in enumerate(t1["labels"]):
        reproduced = []
        for m, name in MODELS.items():
            claims = [
                L.claim(f"table1.{m}.{s}.{label:g}", f"table1.{s}" if m == "held" else "table1.variants",
                        f"Table I, {label:g} Hz, {s}, {name}", f"table1.{m}.{s}_pct[{i}]", f"table1.paper.{s}_pct[{i}]",
                        FLAT_POINTS)
                for s in SIDES
            ]  # fmt: skip
            if all(c["holds"] for c in claims):
                reproduced.append(m)
        rows.append({"label": label, "reproduced_by": reproduced})
    return rows


def _chain_claims(L: Ledger) -> list[dict]:
    """The co-simulation's first row and the phase-only prediction against the chains' prediction."""
    out = []
    for s in SIDES:
        for part, value in (("total", f"table1.held.{s}_pct[0]"), ("phase", f"table1.predicted.{s}.phase_only_pct")):
            label = f"Table I, first rate, {s}: {'co-simulation' if part == 'total' else 'phase alone'}"
            out.append(L.claim(f"table1.chain.{s}.{part}", "table1.chain", label, value,
                               f"table1.predicted.{s}.total_pct", PREDICTION_POINTS, against="model",
                               reference_label="the chain's prediction, {r}"))  # fmt: skip
    return out


def _table1_causes(L: Ledger, t1: dict, flat: dict) -> None:
    L.cause(
        "table1.level_is_chain", "table1", [f"table1.predicted.{s}.total_pct" for s in SIDES], lambda: _chain_claims(L)
    )
    corners = [j for j, r in enumerate(t1["sensitivity"]) if j > 0 and "corners_hz" in r]
    j = min(corners, key=lambda k: abs(t1["sensitivity"][k]["analog_pct"] - t1["paper"]["analog_pct"][0]), default=0)
    path = f"table1.sensitivity[{j}].analog_pct"
    L.cause("table1.corners", "table1", [path] if corners else [], lambda: [
        L.claim("table1.corners", "table1.variants", "Table I, first rate, analog, the closest corner variant", path,
                "table1.paper.analog_pct[0]", FLAT_POINTS)])  # fmt: skip
    first = f"{t1['labels'][0]:g}"
    L.cause("table1.sweep_law", "table1", [f"table1.swept_cosine.{s}_pct[0]" for s in SIDES],
            lambda: [L.claims[f"table1.swept_cosine.{s}.{first}"] for s in SIDES])  # fmt: skip
    rise = flat["held"]["digital"]["first_outside"]
    if rise is not None:
        i = t1["labels"].index(rise)
        L.cause("table1.hold", "table1", [f"table1.decimated.digital_pct[{i}]"], lambda: [
            L.claim("table1.hold", "table1.hold", f"Table I, {rise:g} Hz, digital, decimated record: its change",
                    f"table1.decimated.digital_pct[{i}]", "table1.decimated.digital_pct[0]", FLAT_POINTS,
                    against="model", reference_label="its first row's {r}")])  # fmt: skip
        L.cause("table1.images", "table1", [])


def table1(L: Ledger) -> dict:
    """Table I: every row of every column against the paper's, the flatness of each column, the
    causes of the level and of the digital rise, and which columns reproduce each row.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``flat`` (:func:`flat_run` of each column and the paper's), ``rows`` (the columns that
        reproduce each row), ``one_model_for_all_rows``, ``rows_no_model_reproduces``.
    """
    t1 = L.results["table1"]
    labels = t1["labels"]
    rows = _table1_rows(L, t1)
    flat = {m: {s: flat_run(t1[m][f"{s}_pct"], labels) for s in SIDES} for m in (*MODELS, "paper")}
    _table1_causes(L, t1, flat)
    return {
        "flat": flat,
        "rows": rows,
        "one_model_for_all_rows": [m for m in MODELS if all(m in r["reproduced_by"] for r in rows)],
        "rows_no_model_reproduces": [r["label"] for r in rows if not r["reproduced_by"]],
    }


def fig2(L: Ledger) -> dict:
    """Fig. 2's inset: each integrated trace's lead over the encoder against indistinguishable
    traces, and against its chain's analytic phase there.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        Empty: the claims and the cause are in ``L``.
    """
    if not has(L.results, "table1.fig2_inset"):
        return {}
    for s in SIDES:
        L.claim(
            f"fig2.{s}",
            "fig2",
            f"Fig. 2 inset, {s} lead over the encoder",
            f"table1.fig2_inset.lead_deg.{s}",
            0.0,
            LEAD_TOL_DEG,
            measure="absolute",
            unit="deg",
            short=f"{s} lead",
            reference_label="indistinguishable traces",
        )

    def chain():
        return [
            L.claim(f"fig2.chain.{s}", "fig2.chain", f"Fig. 2 inset, {s} lead against its chain's phase",
                    f"table1.fig2_inset.lead_deg.{s}", f"table1.fig2_inset.chain_lead_deg.{s}", LEAD_MATCH_DEG,
                    measure="absolute", unit="deg", against="model", reference_label="the chain's {r}")
            for s in SIDES
        ]  # fmt: skip

    L.cause("fig2.chain", "fig2", [f"table1.fig2_inset.chain_lead_deg.{s}" for s in SIDES], chain)
    return {}


def filters(L: Ledger) -> dict:
    """Section II-D: is the paper's pick within :data:`FLAT_POINTS` of the best choice, without
    and with sensor noise; section III-A's noise observation (not tested).

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``noise_free`` and ``noisy``: ``paper_pick_is_best``, ``best``, ``paper_pick_pct``.
    """
    fs = L.results["filters"]
    for part, prefix in (("noise_free", "filters"), ("noisy", "filters.noisy")):
        L.claim(f"filters.{part}", "filters", f"the paper's filter against the best, {part.replace('_', '-')}",
                f"{prefix}.paper_pick_pct", f"{prefix}.best.pct", FLAT_POINTS, test="at_most", against="model",
                reference_label="the best choice's {r}", short=part.replace("_", "-"))  # fmt: skip
    L.cause("filters.drift", "filters", [])
    L.untested("noise", "noise", "digital integration less noisy than analog",
               "a rig with the electrical noise the paper's low-pass removes (the amplifier's PWM ripple) and op-amp "
               "noise; the model's circuits are noise-free")  # fmt: skip

    def best(part):
        pick = (part["best"]["order"], part["best"]["fc_hz"]) == paper.PAPER_FILTER
        return {"paper_pick_is_best": pick, "best": part["best"], "paper_pick_pct": part["paper_pick_pct"]}

    return {"noise_free": best(fs), "noisy": best(fs["noisy"])}


def _table2_rows(L: Ledger, t2: dict, bands: list[str]) -> None:
    for b in bands:
        group = "table2" if b == bands[0] else "table2.band"
        for n in ("encoder", *SIDES):
            L.params(f"table2.{b}.{n}", group, f"Table II, {n}, paper's method, {b}", f"table2.paper_method.{b}.{n}",
                     f"table2.paper.{n}", PARAM_TOL, by_construction=n == "encoder", short=n)  # fmt: skip
        for n in SIDES:
            for k in PARAMS:
                L.claim(f"table2.direction.{b}.{n}.{k}", group, f"Table II, {b}, {n} {SYMBOL[k]} over the encoder's",
                        100 * (t2["ratios"][b][n][k] - 1), 100 * (t2["ratios"]["paper"][n][k] - 1), test="same_sign",
                        reference_label="the paper's {r}")  # fmt: skip


def table2(L: Ledger) -> dict:
    """Table II: the paper-method rows against the paper's in each fit band (the first is the
    paper's), the direction of integration's change, the bands against each other, the
    pipeline's rows and the chains' share of the bias.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``bands``, ``closer_band`` and ``worst_integrated_relative`` (per band, the largest relative
        difference of an integrated row's parameter).
    """
    t2 = L.results["table2"]
    bands = list(t2["paper_method"])
    _table2_rows(L, t2, bands)
    for n in SIDES:
        L.params(f"table2.bands.{n}", "table2.bands", f"Table II, {n} over encoder, {bands[0]} against {bands[-1]}",
                 f"table2.ratios.{bands[0]}.{n}", f"table2.ratios.{bands[-1]}.{n}", PARAM_TOL, against="model",
                 reference_label=f"the {bands[-1]} fit's {{r}}")  # fmt: skip
    L.params("table2.pipeline.encoder", "table2.plant", "Table II, encoder, pipeline", "table2.pipeline.encoder",
             "table2.paper.encoder", EXACT_TOL, by_construction=True)  # fmt: skip
    L.cause("table2.band", "table2", [f"table2.paper_method.{bands[-1]}.{n}" for n in SIDES],
            lambda: [L.claims[f"table2.{bands[-1]}.{n}.{k}"] for n in SIDES for k in PARAMS])  # fmt: skip
    L.cause("table2.chain", "table2", [f"table2.pipeline.{n}" for n in SIDES], lambda: [
        c for n in SIDES for c in L.params(f"table2.chain.{n}", "table2.chain", f"Table II, {n} through its chain",
                                           f"table2.pipeline.{n}", "table2.pipeline.encoder", EXACT_TOL,
                                           against="model", reference_label="the encoder's {r}", by_construction=True)
    ])  # fmt: skip
    worst = {b: max(abs(L.claims[f"table2.{b}.{n}.{k}"]["difference"]) for n in SIDES for k in PARAMS) for b in bands}
    return {"bands": bands, "closer_band": min(worst, key=worst.__getitem__), "worst_integrated_relative": worst}


def detached(L: Ledger) -> dict:
    """Eq. (4): the paper-method digital rows and the pipeline's rows against it; the paper's
    method's bias here against Table II's; the resonances.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``bands``: the fit bands.
    """
    det, t2 = L.results["detached"], L.results["table2"]
    bands = list(det["paper_method"])
    for b in bands:
        L.params(f"eq4.{b}", "eq4" if b == bands[0] else "eq4.band", f"Eq. (4), digital, paper's method, {b}",
                 f"detached.paper_method.{b}.digital", "detached.paper_eq4", PARAM_TOL, short="digital")  # fmt: skip
    L.params("eq4.plant", "eq4.plant", "Eq. (4), the model's plant", "detached.pipeline.cone", "detached.paper_eq4",
             EXACT_TOL, by_construction=True)  # fmt: skip
    L.cause("eq4.chain", "eq4", [f"detached.pipeline.{n}" for n in SIDES], lambda: [
        c for n in SIDES for c in L.params(f"eq4.chain.{n}", "eq4.chain", f"Eq. (4), {n} through its chain",
                                           f"detached.pipeline.{n}", "detached.pipeline.cone", EXACT_TOL,
                                           against="model", reference_label="the plant's {r}", by_construction=True)
    ])  # fmt: skip
    for k in PARAMS:
        here = relative(det["paper_method"][bands[0]]["digital"][k], det["pipeline"]["cone"][k])
        there = relative(t2["paper_method"][bands[0]]["digital"][k], t2["pipeline"]["encoder"][k])
        L.claim(
            f"eq4.bias.{k}",
            "eq4.bias",
            f"the paper's method's bias, digital, {SYMBOL[k]}: detached and attached",
            100 * here,
            100 * there,
            100 * PARAM_TOL,
            against="model",
            reference_label="Table II's {r}",
        )
    L.cause("eq4.paper_bias", "eq4", [])
    for k in ("attached", "detached"):
        L.claim(f"resonance.{k}", "resonance", f"natural frequency, encoder {k}", f"detached.natural_frequency_hz.{k}",
                f"detached.natural_frequency_hz.paper.{k}", RESONANCE_TOL_HZ, measure="absolute", unit="Hz",
                reference_label="the paper's around {r}", by_construction=True)  # fmt: skip
    return {"bands": bands}


def feedforward(L: Ledger) -> dict:
    """Fig. 5: each model's true envelope against a sustained amplitude, within
    :data:`ENVELOPE_TOL`; the command against the DAC; Eq. (4)'s own drive at the top of the
    profile; what separates the runs. The first run is the paper-method model's; the others'
    models come through the simulated circuits' own chains, so their runs hold by construction.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``labels`` (the runs' models) and ``eq4_drive_V`` (Eq. (4)'s drive at the top of the profile, V).
    """
    ff = L.results["feedforward"]
    amplitude = paper.FEEDFORWARD["amplitude_mm"]
    labels = list(ff["runs"])
    for i, (label, r) in enumerate(ff["runs"].items()):
        worst = max(abs(r["true"]["envelope_min_mm"] - amplitude), abs(r["true"]["envelope_max_mm"] - amplitude))
        L.claim(
            f"fig5.{label}",
            "fig5" if i == 0 else "fig5.model",
            f"Fig. 5, {label} model, the true envelope's largest deviation",
            100 * worst / amplitude,
            0.0,
            100 * ENVELOPE_TOL,
            measure="absolute",
            reference_label=f"a sustained +-{amplitude:g} mm",
            spread_at=f"feedforward.runs.{label}.worst_dev_pct",
            by_construction=i > 0,  # its model is the plant through the simulated circuits' own chain
        )
        _within_the_dac(L, f"fig5.command.{label}", "fig5.command", f"Fig. 5, {label} model, the peak command",
                        f"feedforward.runs.{label}.max_command_V")  # fmt: skip
    f1 = ff["profile_hz"][1]
    need = amplitude / abs(paper.EQ4_MODEL.response(f1)[0])
    _within_the_dac(L, "drive", "drive", f"Eq. (4)'s drive for {amplitude:g} mm at {f1:g} Hz", need)
    if len(labels) > 1 and not L.claims[f"fig5.{labels[0]}"]["holds"]:
        L.cause("fig5.model", "fig5", [f"feedforward.runs.{labels[1]}.true"], lambda: [L.claims[f"fig5.{labels[1]}"]])
    return {"labels": labels, "eq4_drive_V": need}  # fmt: skip


def _within_the_dac(L: Ledger, key: str, cause: str, text: str, volts, dac="feedforward.dac_range_V") -> None:
    """Claim that a command (V, a value or the path of one) stays within the DAC's range ``dac``
    (V, a value or the path of one)."""
    L.claim(key, cause, text, volts, dac, test="at_most", measure="absolute", unit="V",
            against="criterion", reference_label="the DAC's {r} range")  # fmt: skip


def small_displacement(L: Ledger) -> dict:
    """Small displacements: digital against analog at the system's ADC (the paper: digital the
    less accurate); quantization's share, the paper's cause; the effect of bits and noise.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``nominal`` (each side's error at the system's ADC, %), ``bits_matter`` and ``noise_matters``
        (each side's change beyond :data:`FLAT_POINTS`).
    """
    sd = L.results["small_displacement"]
    i, last = sd["adc_bits"].index(sd["nominal_adc_bits"]), len(sd["adc_bits"]) - 1
    digital = f"small_displacement.by_bits.digital_pct[{i}]"
    L.claim("small", "small", "small displacements, digital error against analog", digital,
            f"small_displacement.by_bits.analog_pct[{i}]", test="above", against="model",
            reference_label="the analog's {r}")  # fmt: skip
    finest = f"small_displacement.by_bits.digital_pct[{last}]"
    L.cause("small.quantization", "small", [finest], lambda: [
        L.claim("small.quantization", "small.cause", "small displacements, the digital error against the finest ADC's",
                digital, finest, FLAT_POINTS, test="above", against="model", reference_label="the finest ADC's {r}")
    ])  # fmt: skip
    b, n = sd["by_bits"], sd["by_noise"]
    return {
        "nominal": {s: b[f"{s}_pct"][i] for s in SIDES},
        "bits_matter": {s: abs(b[f"{s}_pct"][0] - b[f"{s}_pct"][-1]) > FLAT_POINTS for s in SIDES},
        "noise_matters": {s: n[f"{s}_pct"][-1] - n[f"{s}_pct"][0] > FLAT_POINTS for s in SIDES},
    }


def encoder_mass(L: Ledger) -> dict:
    """Encoder-mass sweep: do resonance and bandwidth fall monotonically with mass; the two setups.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``resonance_falls``, ``bandwidth_falls``, ``failed_points``, ``detached_hz`` and ``nominal_hz``
        (the resonances of the two setups, Hz).
    """
    em = L.results["encoder_mass"]
    rows = [r for r in em["rows"] if not r["error"]]
    res = [r["resonance_hz"] for r in rows]
    bw = [r["bandwidth_hz"] for r in rows]
    nominal = min(rows, key=lambda r: abs(r["mass_rel"] - 1.0))
    return {
        "resonance_falls": all(b < a for a, b in zip(res, res[1:], strict=False)),
        "bandwidth_falls": all(b < a for a, b in zip(bw, bw[1:], strict=False)),
        "failed_points": len(em["rows"]) - len(rows),
        "detached_hz": rows[0]["resonance_hz"],
        "nominal_hz": nominal["resonance_hz"],
    }


def _extreme(loads: dict, controllers, key: str, pick=max) -> str:
    """The path of the largest (``pick``) ``key`` over the loads and ``controllers``."""
    where = [(load, c) for load in loads for c in controllers if loads[load][c].get(key) is not None]
    load, c = pick(where, key=lambda lc: loads[lc[0]][lc[1]][key])
    return f"control.{load}.{c}.{key}"


def _control_claims(L: Ledger, s: dict, loads: dict, controllers: list[str]) -> None:
    for load in loads:
        for c in controllers:
            ff = c == "feedforward"
            L.claim(
                f"control.{load}.{c}",
                "control",
                f"{c} on the {load} load, the largest deviation",
                f"control.{load}.{c}.max_dev_pct",
                0.0,
                100 * ENVELOPE_TOL if ff else s["band_pct"],
                measure="absolute",
                against="criterion",
                reference_label=f"a sustained +-{s['amplitude_mm']:g} mm" if ff else "the study's +-{tol} band",
            )
        L.claim(
            f"control.{load}.sensing",
            "control",
            f"amplitude control on the {load} load, sensed against true",
            f"control.{load}.amplitude.sensed_vs_true_pct",
            f"control.{load}.amplitude.base_motion_pct",
            BASE_POINTS,
            against="model",
            reference_label="the base's motion, {r}",
        )
    for c in controllers:
        _within_the_dac(L, f"control.command.{c}", "control", f"{c}, the peak command",
                        _extreme(loads, (c,), "max_command_V"), s["dac_range_V"])  # fmt: skip
    if "step" in loads:
        L.claim(
            "control.step",
            "control",
            "amplitude control, back in the band after the step",
            "control.step.amplitude.settling_s",
            s["settling_s"],
            test="at_most",
            measure="absolute",
            unit="s",
            against="criterion",
            reference_label="the study's {r} settling time",
        )
    contact = {k: v for k, v in loads.items() if "min_contact_N" in v["amplitude"]}
    if contact:
        L.claim("control.contact", "control", "amplitude control, the smallest contact force",
                _extreme(contact, ("amplitude",), "min_contact_N", min), 0.0, test="above", measure="absolute",
                unit="N", against="criterion", reference_label="zero")  # fmt: skip


def control(L: Ledger) -> dict:
    """The amplitude-control study (``control``: its loads; ``setup.control``: its settings)
    against its criteria (the band, the DAC, the settling time),
    the feedforward against Fig. 5's sustained amplitude, and the causes of the misses and of
    the sensing's error.

    Parameters
    ----------
    L : Ledger
        The ledger of the reproduction's results; the claims and causes are added to it.

    Returns
    -------
    dict
        ``controllers``: the study's controllers.
    """
    s, loads = L.results["setup"]["control"], L.results["control"]
    controllers = list(next(iter(loads.values())))
    _control_claims(L, s, loads, controllers)
    if "unloaded" in loads and any(not L.claims[f"control.{k}.feedforward"]["holds"] for k in loads):
        L.cause("control.load", "control", ["control.unloaded.feedforward.max_dev_pct"],
                lambda: [L.claims["control.unloaded.feedforward"]])  # fmt: skip
    L.cause("control.base", "control", [f"control.{k}.amplitude.base_motion_pct" for k in loads],
            lambda: [L.claims[f"control.{k}.sensing"] for k in loads])  # fmt: skip
    L.cause("control.pd", "control", [])
    return {"controllers": controllers}


#: The comparisons, in the report's order: name -> (the result they need, the function).
SECTIONS = {
    "table1": ("table1", table1),
    "fig2": ("table1", fig2),
    "filters": ("filters", filters),
    "table2": ("table2", table2),
    "detached": ("detached", detached),
    "feedforward": ("feedforward", feedforward),
    "encoder_mass": ("encoder_mass", encoder_mass),
    "small_displacement": ("small_displacement", small_displacement),
    "control": ("control", control),
}
#: The tolerances, for conclusions.json and the report.
TOLERANCES = {
    "coverage": COVERAGE,
    "flat_points": FLAT_POINTS,
    "param_tol": PARAM_TOL,
    "exact_tol": EXACT_TOL,
    "prediction_points": PREDICTION_POINTS,
    "resonance_tol_hz": RESONANCE_TOL_HZ,
    "envelope_tol": ENVELOPE_TOL,
    "lead_tol_deg": LEAD_TOL_DEG,
    "lead_match_deg": LEAD_MATCH_DEG,
    "base_points": BASE_POINTS,
}


def all_comparisons(results: dict) -> dict:
    """Every comparison of a reproduction's results (the content of ``conclusions.json``).

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file; a section whose result is missing is left out.

    Returns
    -------
    dict
        Each section's verdicts (by the names of :data:`SECTIONS`), ``claims`` and ``causes`` (by
        id) and ``tolerances`` (:data:`TOLERANCES`).
    """
    L = Ledger(results)
    out = {name: f(L) for name, (needs, f) in SECTIONS.items() if needs in results}
    return out | {"claims": L.claims, "causes": L.causes, "tolerances": TOLERANCES}
