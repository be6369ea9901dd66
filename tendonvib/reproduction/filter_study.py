"""Section II-D's filter study as the paper ran it: the digital double integrator with each
Butterworth high-pass it tested (n = 1 at 0.25 and 0.5 Hz, n = 2 at 0.25, 0.5, 1 and 1.5 Hz)
and n = 3 at 1 Hz, on the swept sine of Table I and on constant-frequency sines in 20-100 Hz and
below, on the ideal rig and on a drawn one (its offsets, 1/f noise and thermal drift at the ADC:
:mod:`.rig_signals`). The acceleration records are made once per rig and integrated offline by
:func:`tendonvib.signals.integration.integrate_acceleration` for each filter.

For each filter and signal, against the true displacement, after the paper's first 3 s
(Table I): Eq. (1); for a sine, the amplitude error (%) and the phase error (degrees) of the
least-squares sine at its frequency; the drift, the RMS of the estimate's content below 0.5 Hz
(section II-D: "low-frequency (< 0.5 Hz) drifts"), the fitted sine removed, in um. A filter's
score is the mean Eq. (1) over the sweep and the sines in 20-100 Hz (the paper's band of
interest; assumed: the paper gives no figure of merit beyond "amplitude and phase"); the best is
the lowest score. ``what_if`` repeats the drawn rig's study with its DC offset and the rest of what it adds at the
ADC scaled.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonvib.reproduction import paper
from tendonvib.reproduction.rig_signals import RigPaths, daq_settings, drive, record
from tendonvib.signals.integration import integrate_acceleration

__all__ = [
    "FILTERS",
    "BAND_HZ",
    "BELOW_HZ",
    "DRIFT_HZ",
    "WHAT_IF",
    "WHAT_IF_QUICK",
    "label",
    "duration",
    "signals",
    "sine_ratio",
    "low_content_rms",
    "metrics",
    "study_rig",
    "what_if",
]

#: The filters: the paper's (section II-D) and n = 3 at 1 Hz, (order, cut-off Hz).
FILTERS = (*paper.FILTER_CHOICES, (3, 1.0))
#: Constant-frequency sines in the band of interest and below, Hz.
BAND_HZ = (20.0, 50.0, 100.0)
BELOW_HZ = (2.0, 5.0, 10.0)
#: Drift: the estimate's content below this, Hz (section II-D).
DRIFT_HZ = 0.5
#: The what-if (:func:`what_if`): (name, scale of the drawn rig's DC offset at the ADC's
#: acceleration channel, scale of the rest it adds there: drift, 1/f and white noise).
WHAT_IF = (("no DC offset", 0.0, 1.0), ("offset x0.1", 0.1, 1.0), ("offset x3", 3.0, 1.0),
           ("all x0.01", 0.01, 0.01), ("all x0.1", 0.1, 0.1), ("all x0.3", 0.3, 0.3))  # fmt: skip
#: The what-if of a quick run.
WHAT_IF_QUICK = (("no DC offset", 0.0, 1.0),)


def label(order: int, fc_hz: float) -> str:
    """A filter's key: ``n2_1Hz``, ``n1_0p25Hz`` (no dot: a key of a JSON path).

    Parameters
    ----------
    order : int
        The Butterworth high-pass's order.
    fc_hz : float
        Its cut-off, Hz.

    Returns
    -------
    str

    Examples
    --------
    >>> label(2, 1.0), label(1, 0.25)
    ('n2_1Hz', 'n1_0p25Hz')
    """
    return f"n{order}_{fc_hz:g}Hz".replace(".", "p")


def duration(quick: bool) -> float:
    """Each record's length: Table I's 30-s sweep (10 s with ``quick``).

    Parameters
    ----------
    quick : bool
        The quick reproduction's shorter records.

    Returns
    -------
    float
        Duration, s.
    """
    return 10.0 if quick else paper.TABLE1_SWEEP["duration_s"]


def signals(quick: bool) -> list[dict]:
    """The test signals: the 1-50 Hz sweep (the ready system's drive) and the sines, each a
    command of the sweep's amplitude (V) held by the DAC: ``name``, ``f_hz`` (None: the sweep),
    the cone's ``x`` (m) and the held command ``u`` (V).

    Parameters
    ----------
    quick : bool
        Records of :func:`duration`.

    Returns
    -------
    list of dict
        The sweep first, then the sines of :data:`BELOW_HZ` and :data:`BAND_HZ`.
    """
    from tendonvib.signals.sources import SweptSine

    d = daq_settings()
    fs, T = d["fs_hz"], duration(quick)
    t = np.arange(int(round(T * fs))) / fs
    sweep = SweptSine(**(d["drive"] | {"duration_s": T}))
    out: list[dict[str, Any]] = [{"name": "sweep", "f_hz": None, "command": sweep(t)}]
    out += [{"name": f"{f:g} Hz", "f_hz": f, "command": sweep.amplitude * np.sin(2 * np.pi * f * t)}
            for f in (*BELOW_HZ, *BAND_HZ)]  # fmt: skip
    for s in out:
        s["x"], s["u"] = drive(s.pop("command"), fs)
    return out


class _Window:
    """A signal after the paper's first 3 s: its reference ``r`` (m), its RMS and, for a sine,
    the least-squares projector onto sin, cos and a constant at its frequency."""

    def __init__(self, x: np.ndarray, f_hz: float | None, fs_hz: float):
        self.k = int(round(paper.TABLE1_SWEEP["discard_s"] * fs_hz))
        self.r, self.f_hz, self.fs_hz = x[self.k :], f_hz, fs_hz
        self.r_rms = float(np.sqrt(np.mean(self.r**2)))
        self.r_norm = float(np.sqrt(np.sum(self.r * self.r)))
        if f_hz is not None:
            t = np.arange(len(self.r)) / fs_hz
            self.basis = np.column_stack([np.sin(2 * np.pi * f_hz * t), np.cos(2 * np.pi * f_hz * t), np.ones_like(t)])
            self.projector = np.linalg.pinv(self.basis)
            self.r_coef = self.projector @ self.r

    def ratio(self, e: np.ndarray) -> tuple[complex, np.ndarray]:
        """The estimate's sine over the reference's (complex), and the estimate without its sine."""
        c = self.projector @ e
        return complex(c[0], c[1]) / complex(self.r_coef[0], self.r_coef[1]), e - self.basis[:, :2] @ c[:2]


def sine_ratio(x: np.ndarray, reference: np.ndarray, f_hz: float, fs_hz: float) -> complex:
    """The complex ratio of the least-squares sines (with a constant) at ``f_hz`` in ``x`` and ``reference``.

    Parameters
    ----------
    x : numpy.ndarray
        The estimate after the paper's first 3 s (``reference``'s samples from 3 s on).
    reference : numpy.ndarray
        The reference from t = 0 (its first 3 s are dropped).
    f_hz : float
        The sine's frequency, Hz.
    fs_hz : float
        Sampling rate, Hz.

    Returns
    -------
    complex
        The estimate's sine over the reference's.
    """
    return _Window(reference, f_hz, fs_hz).ratio(x)[0]


def low_content_rms(x: np.ndarray, fs_hz: float, below_hz: float = DRIFT_HZ) -> float:
    """RMS of the content of ``x`` below ``below_hz`` (its DC included): its FFT bins there.

    Parameters
    ----------
    x : numpy.ndarray
        The signal, any unit.
    fs_hz : float
        Sampling rate, Hz.
    below_hz : float
        Upper bound of the content, Hz.

    Returns
    -------
    float
        RMS, the unit of ``x``.

    Examples
    --------
    >>> low_content_rms(np.full(1000, 2.0), 1000.0)
    2.0
    """
    spectrum = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), 1.0 / fs_hz)
    low = np.where(f < below_hz, spectrum, 0.0)
    # Parseval: the RMS of the inverse transform of the bins kept
    power = np.abs(low[0]) ** 2 + 2 * np.sum(np.abs(low[1:]) ** 2)
    return float(np.sqrt(power) / len(x))


def metrics(estimate: np.ndarray, w: _Window) -> dict:
    """One filter on one signal (see the module's docstring).

    Parameters
    ----------
    estimate : numpy.ndarray
        The integrated displacement, m, from t = 0.
    w : _Window
        The signal's reference after the paper's first 3 s.

    Returns
    -------
    dict
        ``eq1_pct`` (%), for a sine ``amplitude_error_pct`` (%) and ``phase_error_deg`` (degrees),
        ``drift_um`` (um) and ``drift_pct`` (% of the reference's RMS).
    """
    e = estimate[w.k :]
    d = e - w.r
    # Eq. (1), as signals.metrics.percent_error, with the reference's norm once per signal and no
    # BLAS call (whose threads contend on a shared machine)
    out = {"eq1_pct": 100 * float(np.sqrt(np.sum(d * d))) / w.r_norm}
    rest = e
    if w.f_hz is not None:
        ratio, rest = w.ratio(e)
        out["amplitude_error_pct"] = 100 * (abs(ratio) - 1)
        out["phase_error_deg"] = float(np.degrees(np.angle(ratio)))
    out["drift_um"] = 1e6 * low_content_rms(rest, w.fs_hz)
    out["drift_pct"] = 100 * out["drift_um"] * 1e-6 / w.r_rms
    return out


def _summary(rows: dict, band: list[str]) -> dict:
    s = {"score_pct": float(np.mean([rows[n]["eq1_pct"] for n in ["sweep", *band]]))}
    sines = [n for n in rows if n != "sweep"]
    s["max_amplitude_error_pct"] = max(abs(rows[n]["amplitude_error_pct"]) for n in band)
    s["max_phase_error_deg"] = max(abs(rows[n]["phase_error_deg"]) for n in band)
    s["max_drift_um"] = max(rows[n]["drift_um"] for n in ["sweep", *sines])
    s["sweep_drift_um"] = rows["sweep"]["drift_um"]
    return s


def study_rig(paths: RigPaths, sigs: list[dict], added: dict, filters=FILTERS) -> dict:
    """Every filter on every signal of one rig.

    Parameters
    ----------
    paths : RigPaths
        The rig (:class:`~.rig_signals.RigPaths`).
    sigs : list of dict
        The signals (:func:`signals`); each gets its ``window``, made once for every rig.
    added : dict
        The voltages the rig adds at the ADC's channels, V (:meth:`~.rig_signals.RigPaths.added`).
    filters : sequence of (int, float)
        (order, cut-off in Hz) of each filter.

    Returns
    -------
    dict
        ``filters`` (label -> ``order``, ``fc_hz``, each signal's :func:`metrics` and the
        summary: ``score_pct`` and the largest errors) and ``best`` (the label of the lowest score).
    """
    fs = paths.fs_hz
    recorded = [record(paths, s["u"], added)["accel_mps2"] for s in sigs]
    windows = [s.get("window") or _Window(s["x"], s["f_hz"], fs) for s in sigs]
    for s, w in zip(sigs, windows, strict=True):
        s["window"] = w  # made once per signal, for every rig and filter
    band = [s["name"] for s in sigs if s["f_hz"] in BAND_HZ]
    out = {}
    for order, fc in filters:
        rows = {s["name"]: metrics(integrate_acceleration(acc, fs, order, fc), w)
                for s, acc, w in zip(sigs, recorded, windows, strict=True)}  # fmt: skip
        out[label(order, fc)] = {"order": order, "fc_hz": fc, "signals": rows} | _summary(rows, band)
    best = min(out, key=lambda k: out[k]["score_pct"])
    return {"filters": out, "best": best}


def what_if(paths: RigPaths, sigs: list[dict], added: dict, rows=WHAT_IF) -> dict:
    """The drawn rig's study with what it adds at the ADC's acceleration channel changed: for each
    row (its name, the DC offset's scale, the rest's scale), the DC offset (the median of what the
    rig adds, V) and the rest (drift, 1/f and white noise) scaled; each row's best filter and scores.

    Parameters
    ----------
    paths : RigPaths
        The drawn rig.
    sigs : list of dict
        The signals (:func:`signals`).
    added : dict
        The voltages the rig adds at the ADC's channels, V.
    rows : sequence of (str, float, float)
        (name, scale of the DC offset, scale of the rest), as :data:`WHAT_IF`.

    Returns
    -------
    dict
        ``offset_V`` (the DC offset, V) and ``rows`` (per row: its scales, ``offset_V``, ``best``
        and ``scores_pct``).
    """
    dc = float(np.median(added["accel"]))
    out = []
    for name, dc_scale, rest_scale in rows:
        scaled = {"accel": dc_scale * dc + rest_scale * (added["accel"] - dc), "analog": added["analog"]}
        r = study_rig(paths, sigs, scaled)
        out.append({"name": name, "dc_scale": dc_scale, "rest_scale": rest_scale, "offset_V": dc_scale * dc,
                    "best": r["best"], "scores_pct": {k: v["score_pct"] for k, v in r["filters"].items()}})  # fmt: skip
    return {"offset_V": dc, "rows": out}
