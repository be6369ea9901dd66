"""Analysis: linearisation of FMUs, modal summaries (later: FRF estimation, fitting, metrics)."""
