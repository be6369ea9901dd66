"""The benchmark runs every route and reports consistent figures (no timing is asserted)."""

import math

from tendonvib.bench import format_table, run_benchmark


def test_benchmark_smoke():
    result = run_benchmark(duration_s=0.2, peer_duration_s=0.05, repeats=1, progress=lambda *_: None)
    routes = {r["route"]: r for r in result["routes"]}
    assert len(routes) == 4
    project = routes["tendonvib (compiled, full experiment)"]
    assert project["ratio_to_tendonvib"] == 1.0
    for r in routes.values():
        if r["wall_s_median"] is not None:
            assert math.isfinite(r["us_per_macro_step"]) and r["us_per_macro_step"] > 0
        else:
            assert "skipped" in r["note"]
    assert "µs per macro step" in format_table(result)
    assert result["machine"]["cores"] >= 1
