"""Metrics of a sweep point's run: an Eq. (3) fit to the FRF between two recorded channels, and
Eq. (1) between an estimate channel and a reference channel. Which channels is the sweep
file's to say (``frf`` and ``percent_error``), not this module's."""

from __future__ import annotations

from tendonvib.signals.metrics import percent_error

__all__ = ["FRF_METRICS", "compute"]

#: Metrics of the Eq. (3) fit to the FRF from ``frf.input`` to ``frf.output``, with units.
FRF_METRICS = {
    "resonance_hz": "Hz",
    "zeta": "1",
    "bandwidth_hz": "Hz",
    "K": "output unit/input unit",
    "wn_rad_s": "rad/s",
}


def frf_metrics(run, input_channel: str, output_channel: str) -> dict:
    """Resonance (peak of the fitted |G|, Hz), zeta, -3 dB bandwidth (Hz), K and wn of Eq. (3),
    by the identification pipeline (a fit that is not credible fails the point, with the reason)."""
    from tendonvib.analysis.identify import identify

    fit = identify(run, input_channel, output_channel).fit
    resonance, bandwidth = fit.peak_and_bandwidth_hz()
    return {
        "resonance_hz": resonance,
        "zeta": fit.params["zeta"],
        "bandwidth_hz": bandwidth,
        "K": fit.params["K"],
        "wn_rad_s": fit.params["wn_rad_s"],
    }


def compute(run, names: list[str], frf: dict, percent: dict, discard_s: float) -> dict:
    """The requested metrics of one run: FRF metrics from ``frf`` = {input, output}; Eq. (1)
    metrics from ``percent`` = {metric: {estimate, reference}}, the first ``discard_s`` dropped.

    Parameters
    ----------
    run : Channels
        The point's run (its ``attrs["daq_rate_hz"]`` is the sampling rate, Hz).
    names : list of str
        The metrics wanted: names of :data:`FRF_METRICS` and keys of ``percent``.
    frf : dict
        ``{"input": channel, "output": channel}`` of the FRF the Eq. (3) fit is made to.
    percent : dict
        Metric name -> ``{"estimate": channel, "reference": channel}`` of an Eq. (1) error.
    discard_s : float
        Time dropped from the start before an Eq. (1) error, s.

    Returns
    -------
    dict
        Metric name -> value, in the unit of :data:`FRF_METRICS` (Eq. (1) errors in percent).

    Raises
    ------
    IdentificationError
        The Eq. (3) fit is not credible (the point fails, with the reason).
    """
    out: dict[str, float] = {}
    if any(n in FRF_METRICS for n in names):
        out |= frf_metrics(run, frf["input"], frf["output"])
    fs = run.attrs["daq_rate_hz"]
    for name in names:
        if name in percent:
            out[name] = percent_error(run[percent[name]["estimate"]], run[percent[name]["reference"]], fs, discard_s)
    return {n: float(out[n]) for n in names}
