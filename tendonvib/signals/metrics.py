"""Accuracy measure of section II-D, Eq. (1)."""

from __future__ import annotations

import numpy as np

from tendonvib.errors import ConfigError

__all__ = ["percent_error"]


def percent_error(
    estimate: np.ndarray, reference: np.ndarray, fs_hz: float | None = None, discard_s: float = 0.0
) -> float:
    """Normalised RMS error of Eq. (1): ``100 ||x_int - x_enc|| / ||x_enc||``, in percent.

    Parameters
    ----------
    estimate : array
        Displacement from integration (``x_int``), any unit.
    reference : array
        Displacement from the encoder (``x_enc``), same unit and sampling.
    fs_hz : float, optional
        Sampling rate, Hz; needed with ``discard_s``.
    discard_s : float
        Seconds dropped at the start (the paper drops 3 s for Table I).

    Returns
    -------
    float
        The error, percent.

    Raises
    ------
    ConfigError
        If the shapes differ, ``discard_s`` comes without ``fs_hz`` or leaves no sample, or the
        reference is identically zero.

    Notes
    -----
    Eq. (1) penalises amplitude and phase alike: a pure phase shift phi gives
    ``200 sin(phi / 2)`` percent.

    Examples
    --------
    >>> round(percent_error([1.1, -2.2, 3.3], [1.0, -2.0, 3.0]), 9)  # 10 % too large everywhere
    10.0
    """
    x = np.asarray(estimate, dtype=float)
    r = np.asarray(reference, dtype=float)
    if x.shape != r.shape:
        raise ConfigError(f"percent_error: estimate and reference differ in shape, {x.shape} vs {r.shape}")
    if discard_s:
        if fs_hz is None or not fs_hz > 0:
            raise ConfigError("percent_error: discard_s needs the sampling rate fs_hz")
        n = int(round(discard_s * fs_hz))
        if n >= x.size:
            raise ConfigError(f"percent_error: discarding {discard_s} s leaves no samples")
        x, r = x[n:], r[n:]
    norm = np.linalg.norm(r)
    if norm == 0:
        raise ConfigError("percent_error: the reference is identically zero")
    return float(100.0 * np.linalg.norm(x - r) / norm)
