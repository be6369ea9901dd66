"""Table I: Eq. (1) of analog and digital integration against the encoder at the paper's rates.

Columns, every one from the ready ``sweep-encoder`` system:

``held``
    The main columns: the whole loop at the row's rate, the DAC holding the drive between
    loop samples (as one QuaRC model with one sample time). The paper's "66.7 Hz" is a 15-ms
    loop, 200/3 Hz.
``decimated``
    The 20-kHz record decimated offline to the row's rate with an anti-alias filter, as a lab
    post-processes a fast recording (:data:`DECIMATION`); the acceleration is then integrated
    digitally at the row's rate and Eq. (1) compares it, and the decimated analog channel, with
    the decimated encoder.
``swept_cosine``
    As ``held``, with the "swept cosine" chirp law ``cos(2 pi f(t) t)``, f(t) linear from
    1 to 50 Hz: its instantaneous frequency runs linearly from 1 to 2 x 50 - 1 = 99 Hz. It is
    run as a linear swept sine over that range (the cosine's 90 degree start phase acts only in
    the first seconds, which Eq. (1) drops).

Sensitivity rows at the first rate: the sweep law, and the analog integrator's corners within
+-10 % (the paper gives them as "close to" 0.5 and 1.5 Hz). A high-pass corner is moved by its
capacitor (fc = 1 / (2 pi R C)), a lossy integrator's corner by its feedback resistor, which
keeps its gain 1 / (R_in C_f) above the corner.

``predicted``: Eq. (1) that the rig's responses of the two channels (:class:`tendonvib.cosim.rig.Rig`)
give along the sweep, quasi-statically: at each instant the displacement is a sinusoid at the
sweep's frequency f(t).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonvib.errors import ConfigError
from tendonvib.reproduction import paper
from tendonvib.reproduction.experiments import eq1, nominal, rate_of, run, sweep_config, sweep_duration
from tendonvib.signals.integration import integrate_acceleration
from tendonvib.signals.metrics import percent_error

__all__ = [
    "EXACT_RATE_HZ",
    "DECIMATION",
    "INTEGRATOR",
    "CORNER_STEPS",
    "rates",
    "decimate",
    "decimated_pct",
    "swept_cosine_top_hz",
    "swept_cosine",
    "corners_hz",
    "corner_variants",
    "predicted_pct",
    "predicted",
    "table1",
]

#: The paper's row labels whose loop rate is not the label itself: "66.7" is a 15-ms loop.
EXACT_RATE_HZ = {66.7: 200.0 / 3.0}
#: How the 20-kHz record is brought to a row's rate offline.
DECIMATION = "scipy.signal.resample_poly(x, 1, q): Kaiser-windowed FIR anti-alias filter, delay compensated"
INTEGRATOR = "Vibrator.AnalogDoubleIntegrator"
#: Relative changes of the analog corners in the sensitivity rows.
CORNER_STEPS = (-0.1, 0.1)


def rates() -> list[tuple[float, float]]:
    """(label as the paper prints it, loop rate in Hz) for each row of Table I."""
    return [(float(label), EXACT_RATE_HZ.get(label, float(label))) for label in paper.TABLE1]


def decimate(x: np.ndarray, q: int) -> np.ndarray:
    """``x`` brought to 1/q of its rate through the anti-alias filter of :data:`DECIMATION`.

    Parameters
    ----------
    x : numpy.ndarray
        The record.
    q : int
        Decimation factor (1: ``x`` itself).

    Returns
    -------
    numpy.ndarray
    """
    from scipy import signal

    return x if q == 1 else signal.resample_poly(x, 1, q)


def decimated_pct(run20k, rate_hz: float) -> tuple[float, float]:
    """(analog, digital) Eq. (1) of the 20-kHz record decimated offline to ``rate_hz``.

    Parameters
    ----------
    run20k : Channels
        Table I's first row's run.
    rate_hz : float
        The row's rate, Hz (the run's rate over a whole number).

    Returns
    -------
    (float, float)
        Percent errors, %.

    Raises
    ------
    ConfigError
        The run's rate is not a whole multiple of ``rate_hz``.
    """
    ratio = rate_of(run20k) / rate_hz
    q = int(round(ratio))
    if abs(ratio - q) > 1e-9 * ratio:
        raise ConfigError(f"{rate_of(run20k):g} Hz is not a whole multiple of {rate_hz:g} Hz")
    encoder = decimate(run20k["encoder_mm"], q)
    analog = decimate(run20k["analog_mm"], q)
    digital = integrate_acceleration(decimate(run20k["accel_diff_mps2"], q), rate_hz) * 1e3
    discard = paper.TABLE1_SWEEP["discard_s"]
    return percent_error(analog, encoder, rate_hz, discard), percent_error(digital, encoder, rate_hz, discard)


def swept_cosine_top_hz(f0_hz: float, f1_hz: float) -> float:
    """Where the instantaneous frequency of ``cos(2 pi f(t) t)`` ends, f(t) linear from f0 to f1: 2 f1 - f0.

    Parameters
    ----------
    f0_hz, f1_hz : float
        The law's start and end frequency, Hz.

    Returns
    -------
    float
        Hz.

    Examples
    --------
    >>> swept_cosine_top_hz(1.0, 50.0)
    99.0
    """
    return 2 * f1_hz - f0_hz


def swept_cosine(config: dict) -> dict:
    """A sweep system with the swept-cosine law in place of its linear sweep (see module doc).

    Parameters
    ----------
    config : dict
        A sweep system's configuration (:func:`~.experiments.sweep_config`), changed in place.

    Returns
    -------
    dict
        ``config``.
    """
    options = config["components"]["source"]["options"]
    options["f1_hz"] = swept_cosine_top_hz(options["f0_hz"], options["f1_hz"])
    return config


def corners_hz(parameters: dict) -> dict:
    """The analog integrator's high-pass and integrator corners with ``parameters`` over its start values.

    Parameters
    ----------
    parameters : dict
        ``Vibrator.AnalogDoubleIntegrator`` parameters (``R_hp``, ``C_hp``, ``R_f``, ``C_f``; SI).

    Returns
    -------
    dict
        ``high_pass`` and ``integrator``, Hz.
    """
    p = {k: nominal(INTEGRATOR, k) for k in ("R_hp", "C_hp", "R_f", "C_f")} | parameters
    return {"high_pass": 1 / (2 * np.pi * p["R_hp"] * p["C_hp"]), "integrator": 1 / (2 * np.pi * p["R_f"] * p["C_f"])}


def corner_variants() -> list[tuple[str, dict]]:
    """(label, integrator parameters) of the corner sensitivity rows."""
    c_hp, r_f = nominal(INTEGRATOR, "C_hp"), nominal(INTEGRATOR, "R_f")
    out = []
    for step in CORNER_STEPS:
        hp = {"C_hp": c_hp / (1 + step)}
        lp = {"R_f": r_f / (1 + step)}
        out += [
            (f"high-passes {step:+.0%}", hp),
            (f"integrator corners {step:+.0%}", lp),
            (f"all corners {step:+.0%}", hp | lp),
        ]
    return out


def predicted_pct(run_, chain) -> tuple[float, float]:
    """Eq. (1) predicted from a chain's response along the run's sweep, and with its phase error alone.

    Parameters
    ----------
    run_ : Channels
        A sweep run (its source's options give the sweep; the encoder's envelope weighs it).
    chain : MeasurementChain
        The channel's response per unit of cone displacement (:class:`~tendonvib.cosim.rig.MeasurementChain`).

    Returns
    -------
    (float, float)
        The total and the phase-only percent error, %.
    """
    from scipy import signal

    from tendonvib.signals.sources import SweptSine

    t = run_["time_s"]
    keep = t >= paper.TABLE1_SWEEP["discard_s"]
    f = SweptSine(**run_.config["components"]["source"]["options"]).frequency(t[keep])
    weight = np.abs(signal.hilbert(run_["encoder_mm"]))[keep] ** 2
    H = chain.response(f)
    total = np.sqrt(np.sum(np.abs(H - 1) ** 2 * weight) / np.sum(weight))
    phase = np.sqrt(np.sum((2 * np.sin(np.angle(H) / 2)) ** 2 * weight) / np.sum(weight))
    return 100 * float(total), 100 * float(phase)


def predicted(run_) -> dict:
    """The analog and digital channels' predictions of Eq. (1) for a run (see :func:`predicted_pct`),
    from the rig of its configuration, per mm of cone displacement.

    Parameters
    ----------
    run_ : Channels
        A sweep run.

    Returns
    -------
    dict
        ``analog`` and ``digital``: ``total_pct`` and ``phase_only_pct``, %.
    """
    from tendonvib.cosim.rig import Rig

    rig = Rig.from_config(run_.config, fs_hz=rate_of(run_))
    out = {}
    for name in ("analog", "digital"):
        chain = rig.channel(f"{name}_mm").scaled(1e-3, "m_per_unit", "the cone displacement in mm")
        out[name] = dict(zip(("total_pct", "phase_only_pct"), predicted_pct(run_, chain), strict=True))
    return out


def _sensitivity(duration: float, first_rate: float, held0: tuple[float, float], cosine0: tuple[float, float]):
    rows = [
        {"label": "linear sweep (main columns)", "analog_pct": held0[0], "digital_pct": held0[1]},
        {"label": "swept-cosine law", "analog_pct": cosine0[0], "digital_pct": cosine0[1]},
    ]
    for label, parameters in corner_variants():
        config = sweep_config(duration, first_rate)
        config["components"]["integrator"]["parameters"] = dict(parameters)
        r = run(config)
        rows.append(
            {
                "label": f"analog {label}",
                "analog_pct": eq1(r, "analog_mm"),
                "digital_pct": eq1(r, "digital_mm"),
                "corners_hz": corners_hz(parameters),
                "predicted_analog_pct": predicted(r)["analog"]["total_pct"],
            }
        )
    rows[0]["corners_hz"] = corners_hz({})
    return rows


def table1(quick: bool = False) -> tuple[dict, dict]:
    """Table I with its columns and sensitivity rows (see the module's docstring).

    Parameters
    ----------
    quick : bool
        A 10-s sweep instead of 30 s.

    Returns
    -------
    (data, arrays)
        ``data`` (JSON-ready, the ``table1.json`` file) and ``{"run20k": the first row's run}``.
    """
    duration = sweep_duration(quick)
    rows = rates()
    out: dict[str, Any]
    out = {name: {"analog_pct": [], "digital_pct": []} for name in ("held", "decimated", "swept_cosine")}
    runs = {}
    for _, rate in rows:
        runs[rate] = run(sweep_config(duration, rate))
        for name, r in (("held", runs[rate]), ("swept_cosine", run(swept_cosine(sweep_config(duration, rate))))):
            out[name]["analog_pct"].append(eq1(r, "analog_mm"))
            out[name]["digital_pct"].append(eq1(r, "digital_mm"))
    run20k = runs[rows[0][1]]
    for _, rate in rows:
        analog, digital = decimated_pct(run20k, rate)
        out["decimated"]["analog_pct"].append(analog)
        out["decimated"]["digital_pct"].append(digital)
    source = run20k.config["components"]["source"]["options"]
    out["decimated"]["method"] = DECIMATION
    out["swept_cosine"]["f_hz"] = [source["f0_hz"], swept_cosine_top_hz(source["f0_hz"], source["f1_hz"])]
    first = {name: (out[name]["analog_pct"][0], out[name]["digital_pct"][0]) for name in ("held", "swept_cosine")}
    out |= {
        "labels": [label for label, _ in rows],
        "rates_hz": [rate for _, rate in rows],
        "loop_period_ms": [1e3 / rate for _, rate in rows],
        "paper": {
            "analog_pct": [paper.TABLE1[k][0] for k in paper.TABLE1],
            "digital_pct": [paper.TABLE1[k][1] for k in paper.TABLE1],
        },
        "sensitivity": _sensitivity(duration, rows[0][1], first["held"], first["swept_cosine"]),
        "predicted": predicted(run20k),
        "sweep": {k: source[k] for k in ("f0_hz", "f1_hz", "duration_s", "law")}
        | {"discard_s": paper.TABLE1_SWEEP["discard_s"]},
    }
    return out, {"run20k": run20k}
