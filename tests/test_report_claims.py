"""Every claim and cause of a reproduction against its numbers, on the committed report
(docs/reproduction; test_reproduce.py runs the same checks on a fresh quick reproduction).

A claim's verdict is recomputed from its value, its reference, its measure, its test and its
band (the tolerance plus the Monte Carlo spread's share); its numbers are read again where
``value_from`` and ``reference_from`` say, in the JSON files; the words the report stated it in
are in report.md, give its value and say what its verdict is. A cause that is shown or
contradicted names runs that are in the JSON files and rests on claims whose verdicts agree with
it; one without runs is worded as a hypothesis. Outside those words, report.md says no
"within the ... tolerance" and no "(shown by", and its sentences with "reproduce" or "agree"
are the ones that state a computed list or the rules.
"""

import json
import math
import re
from pathlib import Path

import pytest

from tendonvib.reproduction import comparisons as cmp
from tendonvib.reproduction import paper, sections
from tendonvib.reproduction.register import SOURCES
from tendonvib.reproduction.run import JSON_FILES

DOCS = Path(__file__).resolve().parent.parent / "docs" / "reproduction"
#: How a claim's words begin their verdict, by its test: (holds, does not hold).
VERDICT = {
    "within": ("within", "outside"),
    "at_most": ("within", "beyond"),
    "at_least": ("at least", "below"),
    "above": ("above", "not above"),
    "same_sign": ("the same sign", "the opposite sign"),
}
#: The sentences outside the claims' phrases that may say "reproduce" or "agree": the rules, the
#: headings, and the sentences that list computed verdicts.
ALLOWED = (
    r"agree with the paper by construction",
    r"^How claims are decided",
    r"agrees (with the paper's )?within",
    r"^An identified parameter agrees within",
    r"resonances \"around\" .* agree within",
    r"What the paper reports that this does not reproduce",
    r"^Which column reproduces each of the paper's rows",
    r"No one column reproduces every row|One column reproduces every row",
    r"^Rows that no column reproduces",
    r"^The swept-cosine law reproduces",
    r"^The paper's choice is (not )?reproduced",
    r"^Each statement of the paper whose comparison",
)


def present(words: str, report: str) -> bool:
    """Are ``words`` in the report, as they are or opening a sentence?"""
    return words in report or words[:1].upper() + words[1:] in report


def load(folder: Path) -> tuple[dict, dict, str]:
    """(results by name, conclusions, report.md) of a reproduction's folder."""
    results = {name: json.loads((folder / file).read_text()) for name, file in JSON_FILES.items()}
    return results, results["conclusions"], (folder / "report.md").read_text()


def check_claim(results: dict, report: str, c: dict) -> None:
    """One claim against its numbers and its words."""
    if not c["tested"]:
        assert not c["holds"] and c["needs"]
        assert all("not tested" in words and present(words, report) for words in c.get("said", [])), c["id"]
        return
    for key in ("value", "reference"):
        if c[f"{key}_from"]:
            stored = cmp.lookup(results, c[f"{key}_from"])
            assert stored == c[key] or math.isclose(stored, c[key], rel_tol=1e-12), (c["id"], key)
    if c["value"] is None:
        assert c["difference"] is None and not c["holds"], c["id"]
    else:
        d = cmp.difference(c["value"], c["reference"], c["measure"])
        assert math.isclose(d, c["difference"], rel_tol=1e-12, abs_tol=1e-15), c["id"]
        band = c["tolerance"] + (cmp.COVERAGE * c["spread"] if c["spread"] else 0.0)
        assert math.isclose(band, c["band"], rel_tol=1e-12, abs_tol=1e-15), c["id"]
        assert c["holds"] == cmp.passes(c["test"], c["value"], c["reference"], d, band), c["id"]
    for words in c.get("said", []):
        assert present(words, report), c["id"]
        unit = "" if c["measure"] == "relative" else c["unit"]
        assert sections._num(c["value"], unit) in words, (c["id"], words)
        verdict = words.rpartition(": ")[2]
        assert verdict.startswith(VERDICT[c["test"]][0 if c["holds"] else 1]), (c["id"], words)


def check_cause(results: dict, report: str, conclusions: dict, cause: dict) -> None:
    """One cause: its runs exist, its claims' verdicts give its status, its words say which."""
    claims = [conclusions["claims"][cid] for cid in cause["support"]]
    found = [p for p in cause["evidence"] if cmp.has(results, p)]
    if cause["status"] in ("shown", "contradicted"):
        assert cause["evidence"] and found == cause["evidence"] and claims, cause["id"]
        assert all(c["holds"] for c in claims) == (cause["status"] == "shown"), cause["id"]
    else:
        assert not claims
    for words in cause.get("said", []):
        assert present(words, report), cause["id"]
        if cause["status"] == "hypothesis":
            assert words.startswith("hypothesis, not tested"), cause["id"]
        else:
            assert f"{cause['evidence'][0].partition('.')[0]}.json" in words, cause["id"]
            assert ("(shown by " in words) == (cause["status"] == "shown"), cause["id"]


def check_words(conclusions: dict, report: str) -> None:
    """Outside the claims' and causes' words, no verdict; "reproduce" and "agree" only where allowed."""
    entries = [e for kind in ("claims", "causes") for e in conclusions[kind].values()]
    phrases = sorted((w for e in entries for w in e.get("said", [])), key=len, reverse=True)
    rest = report
    for words in phrases:
        rest = rest.replace(words, "<claim>").replace(words[:1].upper() + words[1:], "<claim>")
    # a count of the claims of one statement ("7 of 7 rows outside the ...", "each outside the ...") may stand alone
    verdict = re.search(r"(?<!rows )(?<!each )\b(within|outside|beyond) the \S+ (tolerance|range)", rest)
    assert not verdict, f"a verdict outside a claim: {rest[max(0, verdict.start() - 200) : verdict.end()]}"
    assert "(shown by" not in rest, "a cause outside a cause's words"
    for sentence in re.split(r"(?<=[.!?|])\s+|\n", rest):
        if re.search(r"\b(agree|agrees|reproduce|reproduces|reproduced)\b", sentence):
            assert any(re.search(p, sentence.strip()) for p in ALLOWED), sentence


def check_register(results: dict, conclusions: dict, report: str) -> None:
    """Every entry has a source and the comparisons it affects exist; the report lists every entry."""
    register = results["setup"]["register"]
    groups = {c["group"] for c in conclusions["claims"].values()} | set(cmp.SECTIONS)
    for e in register:
        assert e["source"] in SOURCES, e["id"]
        assert e["affects"] and all(any(g == a or g.startswith(a + ".") for g in groups) for a in e["affects"]), e["id"]
        assert f"| {e['id']}: {e['what']} |" in report, e["id"]


def check_gaps(conclusions: dict, report: str) -> None:
    """The section on what is not reproduced lists every failing statement of the paper, with its number."""
    section = report.split("## What the paper reports that this does not reproduce")[1].split("\n## ")[0]
    for group, (key, _) in cmp.STATEMENT_GROUPS.items():
        failing = [c for c in conclusions["claims"].values() if c["group"] == group and not c["holds"]]
        if failing:
            assert paper.STATEMENTS[key] in section, group
            tested = [c for c in failing if c["tested"]]
            if group.startswith("table1."):  # one line per column: the span of the rows outside, and their count
                values = [c["value"] for c in tested]
                assert f"{sections._span(values, '%')} | " in section and f"{len(tested)} of " in section, group
            else:
                unit = {c["id"]: "" if c["measure"] == "relative" else c["unit"] for c in tested}
                assert all(sections._num(c["value"], unit[c["id"]]) in section for c in tested), group


def check_folder(folder: Path) -> None:
    results, conclusions, report = load(folder)
    for c in conclusions["claims"].values():
        check_claim(results, report, c)
    for cause in conclusions["causes"].values():
        check_cause(results, report, conclusions, cause)
    check_words(conclusions, report)
    check_register(results, conclusions, report)
    check_gaps(conclusions, report)


@pytest.fixture(scope="module")
def committed():
    return load(DOCS)


def test_every_claim_of_the_committed_report_against_its_numbers(committed):
    results, conclusions, report = committed
    assert len(conclusions["claims"]) > 100
    for c in conclusions["claims"].values():
        check_claim(results, report, c)


def test_every_cause_of_the_committed_report_names_its_runs(committed):
    results, conclusions, report = committed
    for cause in conclusions["causes"].values():
        check_cause(results, report, conclusions, cause)


def test_no_verdict_outside_the_claims(committed):
    _, conclusions, report = committed
    check_words(conclusions, report)


def test_the_register_lists_every_value_not_from_the_paper(committed):
    results, conclusions, report = committed
    check_register(results, conclusions, report)
    ids = {e["id"] for e in results["setup"]["register"]}
    for needed in ("analog corners", "Ka, Fig. 5", "gain stage, control", "loop", "Fig. 5 profile", "tissue loads",
                   "filter-study noise", "small-displacement study", "anti-alias order", "ADC", "DAC"):  # fmt: skip
        assert needed in ids


def test_the_statements_not_reproduced_come_first_with_their_numbers(committed):
    _, conclusions, report = committed
    check_gaps(conclusions, report)
    headings = re.findall(r"^## (.*)$", report, flags=re.M)
    assert headings[0] == "What the paper reports that this does not reproduce"
    section = report.split("## What the paper reports that this does not reproduce")[1].split("\n## ")[0]
    for key in ("table1", "fig2", "filters", "noise", "small", "eq4", "fig5", "drive"):
        assert paper.STATEMENTS[key] in section, key
