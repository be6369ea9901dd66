"""The speed targets, as ratios of figures measured in the same run (absolute times are printed
with the machine, never checked). They are computed again from a result's figures, never taken
from flags stored with it, so that ``--check --from FILE`` judges what FILE measured."""

from __future__ import annotations

import operator
from dataclasses import dataclass

from tendonvib.errors import ConfigError


@dataclass(frozen=True)
class Target:
    """A target: the measured value ``op`` ``bound`` (in ``unit``), computed as ``how`` says."""

    id: str
    name: str
    bound: float
    op: str  # "<=" or ">="
    unit: str
    how: str


#: How each target's value is computed from the figures of one run.
HOW = {
    "rigid-rod": "tendonvib's cost per macro step / the same experiment with the 337 Hz rod and the explicit coupling",
    "drawn-rig": "tendonvib's cost per macro step on a drawn rig (seed 3) / on the ideal rig, the same experiment "
    "timed in the same rounds",
    "c-floor": "tendonvib's cost per macro step / the C floor's (same FMUs, CS doStep at 50 µs)",
    "fmpy-loop": "the plain fmpy loop's cost per macro step / tendonvib's",
    "libcosim": "libcosim's cost per macro step as shipped, in its fastest configuration of log level, "
    "simulate_until or step(n), and observer / tendonvib's",
    "memory": "peak resident memory of a 600-s run minus a 60-s run, each streamed to disk by its own process",
    "sweep-1-worker": "points per second of the Monte Carlo sweep on 1 Dask worker / in the serial loop",
    "sweep-2-workers": "points per second of the Monte Carlo sweep on 2 Dask workers / in the serial loop",
}

TARGETS = (
    Target("rigid-rod", "stiff rod within 1.3x of the 337 Hz rod (explicit, 50 µs)", 1.3, "<=", "x", HOW["rigid-rod"]),
    Target("drawn-rig", "drawn rig at most 1.3x the ideal rig", 1.3, "<=", "x", HOW["drawn-rig"]),
    Target("c-floor", "within 2x the C floor", 2.0, "<=", "x", HOW["c-floor"]),
    Target("fmpy-loop", "at least 20x faster than the plain fmpy loop", 20.0, ">=", "x", HOW["fmpy-loop"]),
    Target("libcosim", "at least 20x faster than libcosim as a user runs it", 20.0, ">=", "x", HOW["libcosim"]),
    Target("memory", "memory flat in duration: 600 s and 60 s within 50 MB", 50.0, "<=", "MB", HOW["memory"]),
    Target("sweep-1-worker", "one Dask worker at least 0.95x the serial loop (idle machine)", 0.95, ">=", "x",
           HOW["sweep-1-worker"]),
    Target("sweep-2-workers", "two Dask workers at least 1.8x the serial loop (idle machine)", 1.8, ">=", "x",
           HOW["sweep-2-workers"]),
)  # fmt: skip


def _routes(result: dict) -> dict[str, dict]:
    try:
        return {r["id"]: r for r in result.get("routes", [])}
    except (TypeError, KeyError):
        raise ConfigError("the benchmark result has no readable 'routes' list") from None


def _cost(routes: dict, rid: str) -> float | None:
    value = routes.get(rid, {}).get("us_per_macro_step")
    return float(value) if isinstance(value, int | float) and value > 0 else None


def measured(result: dict) -> dict[str, tuple[float | None, str]]:
    """Each target's measured value from the result's figures, or None with the reason."""
    routes = _routes(result)
    own = _cost(routes, "tendonvib")
    out: dict[str, tuple[float | None, str]] = {}

    def ratio(tid: str, num: float | None, den: float | None, what: str) -> None:
        out[tid] = (num / den, "") if num and den else (None, f"not measured ({what})")

    ratio("rigid-rod", own, _cost(routes, "tendonvib-337hz"), "the 337 Hz route did not run")
    ratio("drawn-rig", _cost(routes, "tendonvib-drawn-rig"), own, "the drawn-rig route did not run")
    ratio("c-floor", own, _cost(routes, "c-floor"), "the C floor did not run")
    ratio("fmpy-loop", _cost(routes, "fmpy-loop"), own, "the plain fmpy loop did not run")
    ratio("libcosim", _cost(routes, "libcosim"), own, "libcosim did not run")
    if out["libcosim"][0] is not None:
        out["libcosim"] = (out["libcosim"][0], routes["libcosim"].get("note", ""))
    memory = result.get("memory") or {}
    spread = memory.get("spread_mb")
    out["memory"] = (float(spread), "") if isinstance(spread, int | float) else (None, "not measured (--memory)")
    sweep = result.get("sweep") or {}
    for tid, key in (("sweep-1-worker", "speedup_1_over_serial"), ("sweep-2-workers", "speedup_2_over_serial")):
        value = sweep.get(key)
        out[tid] = (float(value), "") if isinstance(value, int | float) else (None, "not measured (sweep skipped)")
    return out


def evaluate(result: dict) -> list[dict]:
    """Every target with its measured value and whether it is met (None: not measured)."""
    values = measured(result)
    rows = []
    for t in TARGETS:
        value, detail = values[t.id]
        met = None if value is None else getattr(operator, {"<=": "le", ">=": "ge"}[t.op])(value, t.bound)
        rows.append({"id": t.id, "name": t.name, "bound": t.bound, "op": t.op, "unit": t.unit, "measured": value,
                     "met": met, "detail": detail, "how": t.how})  # fmt: skip
    return rows


def missed(result: dict) -> list[str]:
    """One line per missed target: its name, what was measured and the bound."""
    return [
        f"{r['name']}: measured {r['measured']:.3g} {r['unit']}, target {r['op']} {r['bound']:g} {r['unit']}"
        for r in evaluate(result)
        if r["met"] is False
    ]
