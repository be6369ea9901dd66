"""Table II and Fig. 3 (encoder attached), Fig. 4 and Eq. (4) (encoder detached).

Two ways to identify Eq. (3) from a run, each written once:

:func:`paper_method`
    The paper's own procedure, literally (section II-E): H1 with a Hann window of 2**15
    samples and 75 % overlap, Eq. (3) fitted to the channel as recorded, weighted 6 : 1 in
    10-100 Hz, continuous (the command's hold is not modelled), not checked. It gives the rows
    the paper reports for integrated displacements, which Eq. (3) does not describe (the
    integrators' high-passes are in them): the identification pipeline refuses those fits.
    Two fit bands: the paper's 1-100 Hz, and 10-100 Hz, where Fig. 3 shows the channels agreeing.
:func:`pipeline`
    tendonvib's identification (:func:`tendonvib.analysis.identify.identify`), which checks its
    fits; with ``chain="analog"`` or ``"digital"`` it divides the integrators' analytic
    responses out, so that the accelerometers alone give the plant.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from tendonvib.reproduction import paper
from tendonvib.reproduction.experiments import rate_of, run, system_config
from tendonvib.signals.second_order import SecondOrder

__all__ = ["FIT_BANDS", "table2", "detached", "ratios"]

ATTACHED, DETACHED = "multisine-encoder", "multisine-detached"
INTEGRATED = {"analog": "analog_mm", "digital": "digital_mm"}
#: The fit bands of the paper-method rows: the paper's, and the band where Fig. 3 shows agreement.
FIT_BANDS = {"1-100 Hz": paper.FIT["band_hz"], "10-100 Hz": paper.FIT["weight_band_hz"]}
PARAMS = ("K_mm_per_V", "zeta", "wn_rad_s")


def _row(fit) -> dict:
    p, se = fit.params, fit.stderr
    return {
        "K_mm_per_V": p["K"],
        "zeta": p["zeta"],
        "wn_rad_s": p["wn_rad_s"],
        "fn_hz": SecondOrder(p["K"], p["zeta"], p["wn_rad_s"]).fn_hz,
        "peak_hz": fit.peak_and_bandwidth_hz()[0],
        "stderr": {"K_mm_per_V": se.get("K"), "zeta": se.get("zeta"), "wn_rad_s": se.get("wn_rad_s")},
        "residual": fit.residual,
        "problems": list(fit.problems),
    }


def paper_method(run_, channel: str) -> tuple:
    """The paper's procedure on ``channel`` (see the module's docstring): (its H1 estimate,
    {fit band name: (fit, row)}) for each of :data:`FIT_BANDS`.

    Parameters
    ----------
    run_ : Channels
        A run (:func:`~.experiments.run`), with its ``command_V`` (V).
    channel : str
        The output channel, e.g. ``"encoder_mm"`` (mm).

    Returns
    -------
    frf : FRF
        The H1 estimate (section II-E's Hann window of 2**15 samples, 75 % overlap), mm/V.
    fits : dict
        Fit band name -> (the :class:`~tendonvib.analysis.fit.FitResult`, its row: ``K_mm_per_V``
        (mm/V), ``zeta``, ``wn_rad_s`` (rad/s), ``fn_hz`` and ``peak_hz`` (Hz), ``stderr``,
        ``residual``, ``problems``).
    """
    from tendonvib.analysis.fit import fit_second_order
    from tendonvib.analysis.frf import h1

    frf = h1(run_["command_V"], run_[channel], rate_of(run_), **paper.H1)
    fits = {}
    for name, band in FIT_BANDS.items():
        fit = fit_second_order(frf, band, paper.FIT["weight_band_hz"], paper.FIT["weight"])
        fits[name] = (fit, _row(fit))
    return frf, fits


def pipeline(run_, channel: str, chain: str = "none"):
    """(identification, row) of tendonvib's pipeline on ``channel``, through ``chain``.

    Parameters
    ----------
    run_ : Channels
        A run (:func:`~.experiments.run`), with its ``command_V`` (V).
    channel : str
        The output channel, e.g. ``"analog_mm"`` (mm).
    chain : str
        ``"none"``, ``"analog"`` or ``"digital"``: the integrator chain divided out
        (:func:`tendonvib.analysis.identify.identify`'s ``chain``).

    Returns
    -------
    result : Identification
        The pipeline's identification.
    row : dict
        Its row, as :func:`paper_method`'s, with ``chain``.

    Raises
    ------
    IdentificationError
        The data cannot support Eq. (3), or the fit is not credible.
    """
    from tendonvib.analysis.identify import identify

    result = identify(run_, "command_V", channel, chain=chain)
    return result, _row(result.fit) | {"chain": chain}


def compensated_frf(result):
    """The pipeline's FRF estimate with its chain's analytic response divided out: the plant as
    the integrated channel sees it.

    Parameters
    ----------
    result : Identification
        :func:`pipeline`'s identification through an integrator chain.

    Returns
    -------
    FRF
        The estimate over the chain's response (NaN at 0 Hz, where the chain is 0), mm/V.
    """
    f = result.frf.f_hz
    H = np.full(f.shape, np.nan, dtype=complex)
    H[f > 0] = result.frf.H[f > 0] / result.fit.chain.response(f[f > 0])  # the chain is 0 at DC
    return dataclasses.replace(result.frf, H=H)


def _paper_rows(run_, channels: dict[str, str]) -> tuple[dict, dict]:
    rows: dict[str, dict] = {band: {} for band in FIT_BANDS}
    arrays: dict[str, dict[str, Any]] = {"frfs": {}, "fits": {band: {} for band in FIT_BANDS}}
    for name, channel in channels.items():
        arrays["frfs"][name], fits = paper_method(run_, channel)
        for band, (fit, row) in fits.items():
            rows[band][name] = row
            arrays["fits"][band][name] = fit
    return rows, arrays


def ratios(rows: dict) -> dict:
    """Integrated over encoder, per fit band and parameter, beside the paper's.

    Parameters
    ----------
    rows : dict
        Fit band name -> row name (``encoder``, ``analog``, ``digital``) -> ``K_mm_per_V``
        (mm/V), ``zeta`` and ``wn_rad_s`` (rad/s): the paper-method rows of :func:`table2`.

    Returns
    -------
    dict
        Fit band name, and ``paper`` (Table II's own rows), -> ``analog`` and ``digital`` ->
        parameter -> the row's value over the encoder's (dimensionless).

    Examples
    --------
    >>> from tendonvib.reproduction.identification import ratios
    >>> row = lambda K, zeta, wn: {"K_mm_per_V": K, "zeta": zeta, "wn_rad_s": wn}
    >>> rows = {"1-100 Hz": {"encoder": row(-0.68, 0.25, 80.0), "analog": row(-0.34, 0.25, 88.0),
    ...                      "digital": row(-0.68, 0.2, 80.0)}}
    >>> out = ratios(rows)
    >>> out["1-100 Hz"]["analog"]
    {'K_mm_per_V': 0.5, 'zeta': 1.0, 'wn_rad_s': 1.1}
    >>> {k: round(v, 3) for k, v in out["paper"]["analog"].items()}
    {'K_mm_per_V': 0.857, 'zeta': 0.915, 'wn_rad_s': 1.08}
    """

    def ratio(a, b):
        return {k: a[k] / b[k] for k in PARAMS}

    out = {band: {n: ratio(r[n], r["encoder"]) for n in INTEGRATED} for band, r in rows.items()}
    out["paper"] = {n: ratio(paper.TABLE2[n], paper.TABLE2["encoder"]) for n in INTEGRATED}
    return out


def _pipeline_rows(run_, channels: dict[str, tuple[str, str]]) -> tuple[dict, dict]:
    rows: dict[str, dict] = {}
    arrays: dict[str, dict[str, Any]] = {"frfs": {}, "fits": {}}
    for name, (channel, chain) in channels.items():
        result, rows[name] = pipeline(run_, channel, chain)
        arrays["frfs"][name] = compensated_frf(result) if chain != "none" else result.frf
        arrays["fits"][name] = result.fit
    return rows, arrays


def table2(quick: bool = False) -> tuple[dict, dict]:
    """Table II (encoder attached): the paper-method rows in both fit bands, their ratios to the
    encoder's, and the pipeline's rows (the encoder's; the accelerometers' through their chains).

    Parameters
    ----------
    quick : bool
        A 12-s run of the ready system (``multisine-encoder``) instead of its own duration.

    Returns
    -------
    data : dict
        table2.json's content: ``paper_method`` (fit band of :data:`FIT_BANDS` -> ``encoder``,
        ``analog``, ``digital`` rows: ``K_mm_per_V`` (mm/V), ``zeta``, ``wn_rad_s`` (rad/s),
        ``fn_hz`` and ``peak_hz`` (Hz), ``stderr``, ``residual``, ``problems``), ``ratios``
        (:func:`ratios`), ``pipeline`` (the same rows and their ``chain``), ``paper``
        (:data:`.paper.TABLE2`), ``multisine_s`` (the record's length, s) and ``fit_bands_hz``
        (Hz).
    arrays : dict
        ``paper_method`` and ``pipeline``: the ``frfs`` (the pipeline's through a chain with it
        divided out) and the ``fits`` of Fig. 3.

    Raises
    ------
    IdentificationError
        The pipeline finds a fit not credible.
    """
    att = run(system_config(ATTACHED, 12.0 if quick else None))
    literal, literal_arrays = _paper_rows(att, {"encoder": "encoder_mm", **INTEGRATED})
    exact, exact_arrays = _pipeline_rows(
        att,
        {"encoder": ("encoder_mm", "none"), "analog": ("analog_mm", "analog"), "digital": ("digital_mm", "digital")},
    )
    data = {
        "paper_method": literal,
        "ratios": ratios(literal),
        "pipeline": exact,
        "paper": paper.TABLE2,
        "multisine_s": float(att["time_s"][-1] + 1 / rate_of(att)),
        "fit_bands_hz": {k: list(v) for k, v in FIT_BANDS.items()},
    }
    return data, {"paper_method": literal_arrays, "pipeline": exact_arrays}


def detached(table2_data: dict, quick: bool = False) -> tuple[dict, dict]:
    """Fig. 4 and Eq. (4) (encoder detached): the paper-method rows of the integrated channels,
    the pipeline's rows (the true cone displacement; the accelerometers through their chains),
    Eq. (4) fitted as the paper wrote it, and the natural frequencies with and without the encoder.

    Parameters
    ----------
    table2_data : dict
        :func:`table2`'s data (its pipeline's encoder row gives the attached natural frequency).
    quick : bool
        A 12-s run of the ready system (``multisine-detached``) instead of its own duration.

    Returns
    -------
    data : dict
        detached.json's content: ``paper_method`` (fit band -> ``analog``, ``digital`` rows, as
        :func:`table2`'s), ``pipeline`` (``cone``, ``analog``, ``digital`` rows), ``fitted_G``
        (the 1-100 Hz digital row as Eq. (4)'s ``num / (s^2 + a1 s + a0)``: ``num`` in
        mm/V/s^2, ``a1`` in 1/s, ``a0`` in 1/s^2), ``paper_eq4`` (:data:`.paper.EQ4` with its
        model's ``K_mm_per_V``, ``zeta``, ``wn_rad_s``, ``fn_hz``), ``natural_frequency_hz``
        (``attached``, ``detached``, ``paper``; Hz) and ``multisine_s`` (the record's length, s).
    arrays : dict
        ``paper_method`` and ``pipeline``: the ``frfs`` and the ``fits`` of Fig. 4.

    Raises
    ------
    IdentificationError
        The pipeline finds a fit not credible.
    """
    det = run(system_config(DETACHED, 12.0 if quick else None))
    literal, literal_arrays = _paper_rows(det, INTEGRATED)
    exact, exact_arrays = _pipeline_rows(
        det, {"cone": ("cone_mm", "none"), "analog": ("analog_mm", "analog"), "digital": ("digital_mm", "digital")}
    )
    d = literal["1-100 Hz"]["digital"]
    num, a1, a0 = SecondOrder(d["K_mm_per_V"], d["zeta"], d["wn_rad_s"]).polynomial
    eq4 = paper.EQ4_MODEL
    data = {
        "paper_method": literal,
        "pipeline": exact,
        "fitted_G": {"num": num, "a1": a1, "a0": a0},
        "paper_eq4": paper.EQ4 | {"K_mm_per_V": eq4.K, "zeta": eq4.zeta, "wn_rad_s": eq4.wn_rad_s, "fn_hz": eq4.fn_hz},
        "natural_frequency_hz": {
            "attached": table2_data["pipeline"]["encoder"]["fn_hz"],
            "detached": exact["digital"]["fn_hz"],
            "paper": paper.RESONANCE_HZ,
        },
        "multisine_s": float(det["time_s"][-1] + 1 / rate_of(det)),
    }
    return data, {"paper_method": literal_arrays, "pipeline": exact_arrays}
