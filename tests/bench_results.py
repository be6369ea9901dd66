"""Benchmark results made up for the tests of the report and of ``--check`` (no timing is real)."""

from benchmarks import report


def fake_result(**costs) -> dict:
    """A result with the given costs per macro step (µs) by route id, and everything a report needs."""
    base = {"tendonvib": 1.5, "tendonvib-drawn-rig": 1.8, "tendonvib-337hz": 1.5, "c-floor": 1.0, "fmpy-loop": 50.0,
            "libcosim": 45.0}  # fmt: skip
    base.update(costs)
    runs = {"fmus": "4", "coupling": "exact", "daq": "DAQ", "chain": "digital", "recording": "HDF5"}
    rows = []
    for rid, cost in base.items():
        rows.append({
            "id": rid, "route": rid, "runs": runs, "simulated_s": 60.0, "stiff_rod": "runs", "note": "",
            "diagnostic": False, "wall_s_all": [], "steps_all": [], "wall_s_median": None if cost is None else 1.0,
            "us_per_macro_step": cost, "ratio_to_tendonvib": None if cost is None else cost / base["tendonvib"],
        })  # fmt: skip
    return {
        "schema": report.SCHEMA,
        "when_utc": "2026-01-01T00:00:00Z",
        "command": "python -m benchmarks",
        "machine": {"cpu": "test CPU", "cores": 2, "python": "3.11", "platform": "test"},
        "method": {"repeats": 3},
        "routes": rows,
        "memory": {"runs": [{"simulated_s": 60.0, "peak_rss_mb": 200.0}, {"simulated_s": 600.0,
                                                                          "peak_rss_mb": 210.0}], "spread_mb": 10.0},
        "sweep": {"sweep": "monte-carlo-tolerances", "points": 4, "points_in_sweep": 256, "simulated_s_per_point": 5.0,
                  "runs": {"serial": {"warm_up_s": 0.1, "wall_s": 2.0, "points_per_s": 2.0, "failed": 0},
                           "1 worker": {"start_up_s": 1.0, "warm_up_s": 2.0, "wall_s": 2.0, "points_per_s": 2.0,
                                        "failed": 0},
                           "2 workers": {"start_up_s": 1.0, "warm_up_s": 2.0, "wall_s": 1.0, "points_per_s": 4.0,
                                         "failed": 0}},
                  "speedup_1_over_serial": 1.0, "speedup_2_over_serial": 2.0, "speedup_2_over_1": 2.0,
                  "metric_summary": {}},
    }  # fmt: skip
