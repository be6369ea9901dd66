"""Impact velocities of the valve: exact, from the FMU's state events, and fitted offline, as the
rig measures them (di Gaeta et al.: "computed offline by fitting linearly the position of the
armature around a small neighbor of each impact time").

Exact
    ``Valve.Actuator`` records each landing (the first impact on a stop after the last landing on
    the other) at its event, located to 1e-13 s inside the FMU's step: the time and the velocity
    just before it (``land_time``, ``land_v``), in the run's events table ``land``
    (:mod:`tendonvib.cosim.events`).
Fitted
    A straight line through the last :data:`FIT_SAMPLES` DAQ samples of the position (the ADC's
    1-V/mm channel, 14 bits over +-10 V: 1.22 um) strictly before the impact time; its slope is
    the velocity. The window is ``FIT_SAMPLES`` periods long (0.25 ms at 20 kHz), one-sided
    because after the impact the position is the stop's. Its error (:func:`fit_error_bound`):
    the slope is the velocity at the window's mean time, up to ``(n + 1) h / 2`` before the
    impact, so it differs from the impact velocity by up to ``a (n + 1) h / 2`` for an
    acceleration ``a`` (0.15 m/s for 1000 m/s^2), plus the quantization's
    ``q / sqrt(12) * sqrt(12 / (n (n^2 - 1))) / h`` (2.2 mm/s for n = 5).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tendonvib.errors import RecordingError

__all__ = [
    "FIT_SAMPLES",
    "BAND",
    "SOFT",
    "fitted_velocities",
    "fit_error_bound",
    "Statistics",
    "statistics",
    "landings",
]

FIT_SAMPLES = 5
#: The ranges the fragment reports against (m/s).
BAND = (0.2, 0.8)
SOFT = 0.1


def fitted_velocities(time_s, position_m, impact_times, samples: int = FIT_SAMPLES) -> np.ndarray:
    """The slope of a least-squares line through the last ``samples`` samples strictly before
    each impact time (see the module).

    Parameters
    ----------
    time_s : array_like
        Sample times, s (increasing).
    position_m : array_like
        The lift at ``time_s``, m; its sign is the direction of the velocity (the caller turns
        it towards the stop).
    impact_times : array_like
        Impact times, s.
    samples : int
        Samples per fit.

    Returns
    -------
    numpy.ndarray
        Velocity at each impact, m/s; NaN where fewer than ``samples`` samples precede it.

    Examples
    --------
    >>> t = np.arange(10) / 20000.0
    >>> fitted_velocities(t, 0.3 * t, [4e-4, 1e-4]).round(9).tolist()
    [0.3, nan]
    """
    t, x = np.asarray(time_s, dtype=float), np.asarray(position_m, dtype=float)
    out = np.full(len(impact_times), np.nan)
    for j, ti in enumerate(np.asarray(impact_times, dtype=float)):
        end = int(np.searchsorted(t, ti, side="left"))  # samples strictly before the impact
        if end < samples:
            continue
        tt, xx = t[end - samples : end], x[end - samples : end]
        out[j] = np.polyfit(tt - tt[-1], xx, 1)[0]
    return out


def fit_error_bound(acceleration_mps2: float, rate_hz: float, lsb_m: float, samples: int = FIT_SAMPLES) -> float:
    """The linear fit's error bound: the slope is the velocity at the window's mean time,
    ``(n - 1) h / 2`` before the last sample, and the impact comes at most one period ``h`` after
    it, so ``|a| (n + 1) h / 2`` for an acceleration ``a``; plus three standard deviations of the
    slope under the quantization (step ``lsb_m``).

    Parameters
    ----------
    acceleration_mps2 : float
        Acceleration over the window, m/s^2.
    rate_hz : float
        Sampling rate, Hz (``h = 1 / rate_hz``).
    lsb_m : float
        Quantization step of the position, m.
    samples : int
        Samples per fit, ``n``.

    Returns
    -------
    float
        Bound on ``|fitted - exact|``, m/s.

    Examples
    --------
    >>> round(float(fit_error_bound(1000.0, 20000.0, 20.0 / 2**14 * 1e-3)), 4)  # the ready systems' DAQ
    0.1567
    """
    h = 1.0 / rate_hz
    sigma = lsb_m / np.sqrt(12.0) * np.sqrt(12.0 / (samples * (samples**2 - 1))) / h
    return abs(acceleration_mps2) * (samples + 1) * h / 2 + 3 * sigma


@dataclass
class Statistics:
    """The fragment's figures of a set of impact velocities (towards the stop).

    Parameters
    ----------
    n : int
        Number of velocities.
    mean_mps : float
        Mean, m/s.
    fraction_in_band : float
        Fraction in :data:`BAND`, [0.2, 0.8] m/s.
    fraction_below_soft : float
        Fraction below :data:`SOFT`, 0.1 m/s.
    max_mps : float
        Largest, m/s.
    """

    n: int
    mean_mps: float
    fraction_in_band: float  # in [0.2, 0.8] m/s
    fraction_below_soft: float  # below 0.1 m/s
    max_mps: float

    def as_dict(self) -> dict:
        """The figures as a dict (field name -> value), for JSON."""
        return asdict(self)


def statistics(velocities) -> Statistics:
    """Mean, fraction in 0.2-0.8 m/s, fraction below 0.1 m/s and maximum of the speeds.

    Parameters
    ----------
    velocities : array_like
        Impact velocities, m/s: their magnitudes count; NaN (no fit) are left out.

    Returns
    -------
    Statistics

    Raises
    ------
    RecordingError
        No finite velocity (no landing in the run).

    Examples
    --------
    >>> s = statistics([0.5, -0.05, 0.3, float("nan")])
    >>> s.n, round(s.mean_mps, 4), round(s.fraction_below_soft, 4), s.max_mps
    (3, 0.2833, 0.3333, 0.5)
    """
    v = np.abs(np.asarray(velocities, dtype=float))
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise RecordingError("no impact velocities to summarise (no landing in the run)")
    return Statistics(
        n=int(v.size),
        mean_mps=float(v.mean()),
        fraction_in_band=float(np.mean((v >= BAND[0]) & (v <= BAND[1]))),
        fraction_below_soft=float(np.mean(v < SOFT)),
        max_mps=float(v.max()),
    )


def landings(run) -> dict[str, np.ndarray]:
    """The landings of a valve run, with their exact and fitted impact velocities.

    Parameters
    ----------
    run : Channels
        A valve run (:class:`~tendonvib.channels.Channels`) with the events table ``land`` and
        the channel ``x_mm``.

    Returns
    -------
    dict of numpy.ndarray
        ``time_s`` (s), ``side`` (-1 seat, +1 opening magnet), ``exact_mps`` and ``fitted_mps``:
        the impact velocity towards the stop, m/s (:func:`fitted_velocities` on ``x_mm``).

    Raises
    ------
    RecordingError
        The run has no ``land`` events table or no ``x_mm`` channel.
    """
    table = run.attrs.get("events", {}).get("land")
    if table is None or "x_mm" not in run:
        raise RecordingError("the run has no 'land' events table or no 'x_mm' channel: not a valve run")
    times, side = np.asarray(table["time_s"]), np.asarray(table["side"])
    fitted = fitted_velocities(run["time_s"], np.asarray(run["x_mm"]) * 1e-3, times) * side
    return {"time_s": times, "side": side, "exact_mps": np.asarray(table["v_mps"]), "fitted_mps": fitted}
