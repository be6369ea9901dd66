"""Section III-A's two observations on noise and small displacements, on the ideal rig and a
drawn one (:mod:`.rig_signals`): "displacement measurements via digital integration were always
less noisy than those obtained via analog integration", and "digital integration methods were
less accurate in sensing very small displacements as can be observed in Fig. 2 near t = 24 s".

Noise: each path's displacement error (the estimate minus the true displacement, after the
paper's first 3 s; driven, the least-squares sine at the drive frequency removed too: its
amplitude and phase error is not noise) as a Welch PSD (Hann, 2^16 samples, half overlap), and
its RMS from the PSD over 0.5 Hz to fs/2 (the drift below 0.5 Hz is the filter study's), over
20-100 Hz and over 0.5-5 Hz. The analog path's noise is every AD620, LF412 and resistor source of the board and
of the analog integrator's own five stages with their data-sheet densities and 1/f corners
(:func:`tendonvib.cosim.imperfections.output_psd`), then the ADC; the digital path's is the
board's to the ADC, then the ADC, through the section II-D cascade (n = 2, 1 Hz). ``predicted``
is the closed form: those densities through the continuous responses, the ADC's quantisation
(LSB^2 / 12 over fs/2) added, and for the digital path the cascade's exact response.

Small displacements: Eq. (1) of each path in Fig. 2's 22-26 s of the 30-s sweep (scaled with
the record), and on a 40-Hz sine of 3 um to 0.3 mm (the 10-V DAC's limit there).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import signal

from tendonvib.cosim.imperfections import draw, output_psd
from tendonvib.cosim.rig import ANALOG_DESIGN_V_PER_M, Rig, sos_response
from tendonvib.reproduction import paper
from tendonvib.reproduction.filter_study import _Window
from tendonvib.reproduction.rig_signals import SYSTEM, RigPaths, daq_settings, drive, plant_gain, record
from tendonvib.signals.integration import double_integrator_sos, integrate_acceleration
from tendonvib.signals.metrics import percent_error

__all__ = [
    "DRIVE_HZ",
    "AMPLITUDES_MM",
    "WINDOW",
    "NPERSEG",
    "BANDS_HZ",
    "PATHS",
    "estimates",
    "floor",
    "predicted",
    "noise_study",
    "small_study",
]

#: The drive of the driven noise floor and of the small-displacement sines, Hz (Fig. 2 near 24 s: 40 Hz).
DRIVE_HZ = 40.0
#: Displacement amplitudes of the small-displacement sines, mm.
AMPLITUDES_MM = (0.003, 0.01, 0.03, 0.1, 0.3)
#: Fig. 2's small-displacement window, as fractions of the sweep (22-26 s of 30 s).
WINDOW = (22.0 / 30.0, 26.0 / 30.0)
#: Welch segment, samples; the RMS bands, Hz.
NPERSEG = 2**16
BANDS_HZ = {"rms_um": (0.5, None), "band_rms_um": (20.0, 100.0), "low_rms_um": (0.5, 5.0)}
PATHS = ("analog", "digital")


def estimates(paths: RigPaths, u: np.ndarray, added: dict) -> dict[str, np.ndarray]:
    """Both paths' displacement for a held command: the analog integrator's output, the digital
    cascade (n = 2, 1 Hz).

    Parameters
    ----------
    paths : RigPaths
        The rig (:class:`~.rig_signals.RigPaths`).
    u : numpy.ndarray
        The command as the DAC holds it, V (:func:`~.rig_signals.drive`).
    added : dict
        The voltages the rig adds at the ADC's channels, V.

    Returns
    -------
    dict of numpy.ndarray
        ``analog`` and ``digital``, m.
    """
    rec = record(paths, u, added)
    return {"analog": rec["analog_m"], "digital": integrate_acceleration(rec["accel_mps2"], paths.fs_hz)}


def _band_rms(f: np.ndarray, psd: np.ndarray, lo: float, hi: float | None) -> float:
    m = (f >= lo) & (f <= (hi if hi is not None else f[-1]))
    return float(np.sqrt(np.trapezoid(psd[m], f[m])))


def floor(paths: RigPaths, x: np.ndarray, u: np.ndarray, added: dict, f_drive: float | None) -> dict:
    """Each path's displacement-noise PSD and its RMS in :data:`BANDS_HZ` (see the module).

    Parameters
    ----------
    paths : RigPaths
        The rig.
    x : numpy.ndarray
        The true displacement, m.
    u : numpy.ndarray
        The held command, V.
    added : dict
        The voltages the rig adds at the ADC's channels, V.
    f_drive : float or None
        The drive's frequency, Hz, whose least-squares sine is removed from the error (None: at rest).

    Returns
    -------
    dict
        Per path: ``f_hz`` (Hz), ``psd_m2_per_hz`` (m^2/Hz) and the RMS of each band of
        :data:`BANDS_HZ` (um).
    """
    fs, out = paths.fs_hz, {}
    w = _Window(x, f_drive, fs)
    for name, est in estimates(paths, u, added).items():
        e = est[w.k :] - w.r
        if f_drive is not None:
            e = w.ratio(e)[1]  # the error's own sine at the drive: its amplitude and phase error
        f, psd = signal.welch(e, fs, nperseg=min(NPERSEG, len(e)))
        out[name] = {"f_hz": f, "psd_m2_per_hz": psd}
        out[name] |= {key: 1e6 * _band_rms(f, psd, *band) for key, band in BANDS_HZ.items()}
    return out


def predicted(paths: RigPaths, f_hz: np.ndarray) -> dict[str, np.ndarray]:
    """The closed-form displacement-noise PSD of each path on a drawn rig at rest (see the module).

    Parameters
    ----------
    paths : RigPaths
        A drawn rig (its ``seed`` not None).
    f_hz : numpy.ndarray
        Frequencies, Hz (above 0).

    Returns
    -------
    dict of numpy.ndarray
        ``analog`` and ``digital``, m^2/Hz.
    """
    assert paths.seed is not None  # a drawn rig
    fs, s = paths.fs_hz, daq_settings()["adc"]
    q = (2 * float(s["range_V"]) / 2 ** int(s["bits"])) ** 2 / 12 / (fs / 2)
    rig = Rig.drawn(paths.seed, SYSTEM, fs)
    cond, integ = rig.part("conditioning"), rig.part("integrator")
    spec = draw(paths.seed)
    analog = (output_psd(spec, "v_out", cond, integ, fs, f_hz) + q) / ANALOG_DESIGN_V_PER_M**2
    d = np.abs(sos_response(double_integrator_sos(fs), f_hz, fs)) ** 2 / paths.sensitivity**2
    return {"analog": analog, "digital": d * (output_psd(spec, "v_adc", cond, None, fs, f_hz) + q)}


def noise_study(paths: RigPaths, n: int, added: dict) -> dict:
    """At rest and driven at :data:`DRIVE_HZ` (the sweep's 1-V amplitude): each path's floor.

    Parameters
    ----------
    paths : RigPaths
        The rig.
    n : int
        Samples of each record.
    added : dict
        The voltages the rig adds at the ADC's channels over ``n`` samples, V.

    Returns
    -------
    dict
        ``rest`` and ``driven`` (:func:`floor`; ``driven`` with ``amplitude_mm``, mm) and, on a
        drawn rig, ``predicted`` (:func:`predicted` with the band RMS, um).
    """
    fs = paths.fs_hz
    t = np.arange(n) / fs
    amplitude = float(daq_settings()["drive"]["amplitude"])
    zeros = np.zeros(n)
    x, u = drive(amplitude * np.sin(2 * np.pi * DRIVE_HZ * t), fs)
    out = {"rest": floor(paths, zeros, zeros, added, None), "driven": floor(paths, x, u, added, DRIVE_HZ)}
    out["driven"]["amplitude_mm"] = 1e3 * amplitude * plant_gain(DRIVE_HZ)
    if paths.seed is not None:
        f = out["rest"]["digital"]["f_hz"]
        pred = predicted(paths, np.maximum(f, f[1]))
        out["predicted"] = {k: {"f_hz": f, "psd_m2_per_hz": v} | {key: 1e6 * _band_rms(f, v, *band)
                            for key, band in BANDS_HZ.items()} for k, v in pred.items()}  # fmt: skip
    return out


def small_study(paths: RigPaths, sweep: dict, n: int, added: dict) -> dict:
    """Eq. (1) of each path in Fig. 2's window of the sweep, and on the 40-Hz sines of :data:`AMPLITUDES_MM`.

    Parameters
    ----------
    paths : RigPaths
        The rig.
    sweep : dict
        The sweep signal (:func:`~.filter_study.signals`' first): ``x`` (m) and ``u`` (V).
    n : int
        Samples of each record.
    added : dict
        The voltages the rig adds at the ADC's channels over ``n`` samples, V.

    Returns
    -------
    dict
        ``window_s`` (s), ``window`` (each path's Eq. (1), % and the window's ``rms_mm``, mm) and
        ``sines`` (``f_hz``, ``amplitude_mm`` and each path's Eq. (1), %).
    """
    fs = paths.fs_hz
    t = np.arange(n) / fs
    lo, hi = (int(round(f * n)) for f in WINDOW)
    est = estimates(paths, sweep["u"], added)
    window = {p: percent_error(est[p][lo:hi], sweep["x"][lo:hi]) for p in PATHS}
    out: dict[str, Any] = {"window_s": [lo / fs, hi / fs], "window": window}
    out["window"]["rms_mm"] = 1e3 * float(np.sqrt(np.mean(sweep["x"][lo:hi] ** 2)))
    rows: dict[str, list] = {p: [] for p in PATHS}
    k = int(round(paper.TABLE1_SWEEP["discard_s"] * fs))
    for amplitude in AMPLITUDES_MM:
        x, u = drive(amplitude * 1e-3 / plant_gain(DRIVE_HZ) * np.sin(2 * np.pi * DRIVE_HZ * t), fs)
        for p, e in estimates(paths, u, added).items():
            rows[p].append(percent_error(e[k:], x[k:]))
    out["sines"] = {"f_hz": DRIVE_HZ, "amplitude_mm": list(AMPLITUDES_MM)} | {f"{p}_pct": rows[p] for p in PATHS}
    return out
