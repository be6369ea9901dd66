"""A chain calibration a lab can run: the sensing chain's gains and corners fitted to an
encoder-attached record (section II-E: the encoder is attached during identification).

For each sensing channel the ratio of its response to the encoder's, ``H(f) = H_cy / H_ce``
(both from the command, by the identification's estimator
:func:`~tendonvib.analysis.frf.estimate_frf`: period-synchronous on a multisine's lines, no
leakage; Welch's H1 otherwise), is fitted with the chain's documented structure (Fig. 1(c);
:mod:`tendonvib.cosim.rig`)

    H(s) = g s^2 prod_i s / (s + w_hi) prod_j w_lj / (s + w_lj) D(z)

``acceleration`` (the ADC's acceleration, ``digital.acc``)
    one high-pass (the board's 0.488 Hz) and one low-pass (the 250 Hz anti-alias filter);
``digital`` (the section II-D integrator's output)
    the same, times the integrator's cascade ``D(z)``: known, it is software (the run's order and
    cut-off, else the paper's);
``analog`` (the analog double integrator)
    the board's high-pass, three equal 0.5 Hz high-passes and two equal 1.5 Hz lossy integrators.

by nonlinear least squares on ``log(H_model / H)`` (real and imaginary parts, each weighted by
the inverse of the ratio's random error, the two estimates' normalised random errors in
quadrature), with standard errors from the Jacobian at the optimum
(``s^2 (J^T J)^-1``, ``s^2`` the residual variance). The gain ``g`` is per metre of encoder
displacement. A chain file (JSON) holds every channel's fit; :func:`calibrated_chain` makes a
:class:`~tendonvib.cosim.rig.MeasurementChain` from it for ``identify --chain FILE``, and
:func:`sensing_overrides` gives a controller's sensing the calibrated acceleration chain.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize

from tendonvib.cosim.rig import MeasurementChain, Rig
from tendonvib.errors import ConfigError, RecordingError

__all__ = [
    "STRUCTURES",
    "calibrate_chain",
    "calibrated_chain",
    "chain_parts",
    "fit_chain",
    "load_calibration",
    "sensing_blocks",
    "sensing_calibration",
    "sensing_overrides",
]

#: Each path's structure: (high-pass corners, low-pass corners), as indices of the fitted corners
#: (equal stages share one), and the starting values of those corners, Hz.
STRUCTURES = {
    "acceleration": ((0,), (1,), (0.488, 250.0)),
    "digital": ((0,), (1,), (0.488, 250.0)),
    "analog": ((0, 1, 1, 1), (2, 2), (0.488, 0.5, 1.5)),
}
#: Recorded channels the calibration recognises, by the path they come from.
PATHS = {"adc_acceleration": "acceleration", "digital": "digital", "analog": "analog"}


def _model(params: np.ndarray, path: str, f_hz: np.ndarray, discrete: np.ndarray) -> np.ndarray:
    hp, lp, _ = STRUCTURES[path]
    s = 2j * np.pi * f_hz
    corners = 2 * np.pi * np.exp(params[1:])
    h = params[0] * s**2 * discrete
    for i in hp:
        h = h * s / (s + corners[i])
    for j in lp:
        h = h * corners[j] / (s + corners[j])
    return h


def fit_chain(path: str, f_hz, ratio, random_error, discrete=None) -> dict:
    """Fit a path's structure (:data:`STRUCTURES`) to a measured ratio ``H(f)``.

    Parameters
    ----------
    path : str
        ``"acceleration"``, ``"digital"`` or ``"analog"``.
    f_hz, ratio : array
        Frequencies (Hz) and the channel-to-encoder ratio (channel unit per m).
    random_error : array
        The ratio's normalised random error at each frequency (the standard deviation of
        ``log H``'s real and imaginary parts), which weights the fit.
    discrete : array, optional
        The known discrete part ``D`` at ``f_hz`` (the digital path's cascade).

    Returns
    -------
    dict
        ``gain`` (channel unit per m/s^2 of encoder acceleration), ``high_pass_hz`` and
        ``low_pass_hz`` (one per stage), ``standard_errors`` (of the gain and of each fitted
        corner, same units), ``rms_residual`` (of log H).
    """
    hp, lp, start = STRUCTURES[path]
    f, h = np.asarray(f_hz, dtype=float), np.asarray(ratio, dtype=complex)
    d = np.ones_like(h) if discrete is None else np.asarray(discrete, dtype=complex)
    w = 1.0 / np.maximum(np.asarray(random_error, dtype=float), 1e-9)
    g0 = np.median(np.abs(h / _model(np.r_[1.0, np.log(start)], path, f, d)))

    def residual(x):
        r = w * np.log(_model(x, path, f, d) / h)
        return np.concatenate([r.real, r.imag])

    x0 = np.r_[g0, np.log(start)]
    sol = optimize.least_squares(residual, x0, x_scale=np.r_[g0, np.ones(len(start))], method="lm")
    dof = max(1, 2 * len(f) - len(x0))
    s2 = float(sol.fun @ sol.fun) / dof
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * s2
    se = np.sqrt(np.diag(cov))
    corners = np.exp(sol.x[1:])
    return {
        "path": path,
        "gain": float(sol.x[0]),
        "high_pass_hz": [float(corners[i]) for i in hp],
        "low_pass_hz": [float(corners[j]) for j in lp],
        "corners_hz": [float(c) for c in corners],
        "standard_errors": {
            "gain": float(se[0]),
            "corners_hz": [float(c * e) for c, e in zip(corners, se[1:], strict=True)],
        },
        "rms_residual": float(np.sqrt(np.mean(np.abs(np.log(_model(sol.x, path, f, d) / h)) ** 2))),
    }


def _ratio(command: np.ndarray, encoder_m: np.ndarray, y: np.ndarray, fs_hz: float, band_hz):
    """The channel's response over the encoder's, from the command, in ``band_hz``: frequencies
    (Hz), the ratio and its normalised random error. On a periodic command only the excited
    lines are kept (those whose command amplitude is within 40 dB of the largest)."""
    from tendonvib.analysis.frf import estimate_frf

    to_encoder, to_channel = estimate_frf(command, encoder_m, fs_hz), estimate_frf(command, y, fs_hz)
    sel = (to_encoder.f_hz >= band_hz[0]) & (to_encoder.f_hz <= band_hz[1])
    if to_encoder.method == "periodic":
        sel &= to_encoder.Puu >= 1e-4 * to_encoder.Puu[sel].max()
    ratio = to_channel.H[sel] / to_encoder.H[sel]
    error = np.hypot(to_channel.random_error[sel], to_encoder.random_error[sel])
    return to_encoder.f_hz[sel], ratio, error


def calibrate_chain(
    file: str | Path, encoder: str = "encoder_mm", band_hz=(1.0, 100.0), command: str = "command_V", discard_s=3.0
) -> dict:
    """Calibrate the sensing chain of a recording: every sensing channel against the encoder.

    Parameters
    ----------
    file : path or Channels
        An encoder-attached run file (its stored configuration names each channel's path), or a
        recording made elsewhere with the same columns (``accel_diff_mps2``, ``digital_mm``,
        ``analog_mm``); or a run's channels (:func:`tendonvib.cosim.master.simulate`).
    encoder : str
        The encoder's displacement channel (a length unit).
    band_hz : (float, float)
        The band fitted, Hz (the excitation's: 1-100 Hz for the multisine).
    command : str
        The command channel (the excitation both responses are estimated from).
    discard_s : float
        Seconds dropped at the start (the filters' start-up), s.

    Returns
    -------
    dict
        ``file``, ``encoder``, ``band_hz`` and ``channels``: name -> :func:`fit_chain`'s result
        with its ``unit`` and, for the digital path, the cascade's ``order`` and ``fc_hz``.
    """
    from tendonvib.analysis.recordings import read_recording
    from tendonvib.channels import Channels
    from tendonvib.units import parse_unit

    rec = file if isinstance(file, Channels) else read_recording(file)
    file = "the run" if isinstance(file, Channels) else file
    t = np.asarray(rec["time_s"], dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    keep = t >= t[0] + discard_s
    for name in (encoder, command):
        if name not in rec.units:
            raise RecordingError(f"{file} has no column {name!r} ({'encoder' if name == encoder else 'command'})")
    x = np.asarray(rec[encoder], dtype=float)[keep] * parse_unit(rec.units[encoder]).to_si
    u = np.asarray(rec[command], dtype=float)[keep]
    config = rec.attrs.get("config")
    rig = Rig.from_config(config, str(file), fs) if config else None
    channels = _paths(rec, rig, encoder)
    if not channels:
        raise RecordingError(f"{file}: no sensing channel to calibrate (accel_diff_mps2, digital_mm, analog_mm)")
    out: dict[str, Any] = {"file": str(file), "encoder": encoder, "command": command, "band_hz": list(band_hz)}
    out["channels"] = {}
    for name, path in channels.items():
        f, h, error = _ratio(u, x, np.asarray(rec[name], dtype=float)[keep], fs, band_hz)
        v = (rig or Rig.nominal(fs)).values
        d = None
        if path == "digital":
            d = Rig.nominal(fs, order=v["digital.order"], fc_hz=v["digital.fc_hz"]).path("digital").discrete(f)
        fit = fit_chain(path, f, h, error, d)
        fit |= {"unit": rec.units.get(name, ""), "fs_hz": fs}
        if path == "digital":
            fit |= {"order": int(v["digital.order"]), "fc_hz": float(v["digital.fc_hz"])}
        out["channels"][name] = fit
    return out


def _paths(rec, rig: Rig | None, encoder: str) -> dict[str, str]:
    """Sensing channel -> path: from the run's configuration, else by the usual column names."""
    if rig is not None:
        return {n: PATHS[r.path] for n, r in rig.records.items() if r.path in PATHS and n != encoder}
    named = {"accel_diff_mps2": "acceleration", "digital_mm": "digital", "analog_mm": "analog"}
    return {n: p for n, p in named.items() if n in rec.units}


def chain_parts(fit: dict) -> tuple[np.ndarray, np.ndarray]:
    """``g s^2 prod s/(s + w_h) prod w_l/(s + w_l)`` as polynomials in s (rad/s), per m.

    Parameters
    ----------
    fit : dict
        A channel's calibration: ``gain`` (g), ``high_pass_hz`` and ``low_pass_hz`` (the
        corners, Hz).

    Returns
    -------
    num, den : numpy.ndarray
        Numerator and denominator, descending powers of s.

    Examples
    --------
    >>> chain_parts({"gain": 1.0, "high_pass_hz": [], "low_pass_hz": []})
    (array([1., 0., 0.]), array([1.]))
    """
    num, den = np.array([fit["gain"], 0.0, 0.0]), np.array([1.0])
    for fc in fit["high_pass_hz"]:
        num, den = np.polymul(num, [1.0, 0.0]), np.polymul(den, [1.0, 2 * np.pi * fc])
    for fc in fit["low_pass_hz"]:
        num, den = num * 2 * np.pi * fc, np.polymul(den, [1.0, 2 * np.pi * fc])
    return num, den


def load_calibration(file: str | Path | dict) -> dict:
    """A chain file written by ``tendonvib calibrate-chain`` (or its content, as
    :func:`calibrate_chain` returns it, checked the same way).

    Parameters
    ----------
    file : str, pathlib.Path or dict
        The chain file, or its content.

    Returns
    -------
    dict
        The calibration, with its ``channels``.

    Raises
    ------
    ConfigError
        If the file cannot be read or holds no ``channels``.
    """
    if isinstance(file, dict):
        if not isinstance(file.get("channels"), dict):
            raise ConfigError("a chain calibration holds 'channels' (calibrate_chain's result)")
        return file
    try:
        data = json.loads(Path(file).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"chain file {file} cannot be read: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("channels"), dict):
        raise ConfigError(f"chain file {file} is no chain calibration (no 'channels'): write it with calibrate-chain")
    return data


def calibrated_chain(file: str | Path | dict, channel: str, unit: str = "mm") -> MeasurementChain:
    """The calibrated chain of ``channel`` from a chain file (or :func:`calibrate_chain`'s
    result), from the plant's displacement in ``unit`` (a length) to the channel, as
    ``identify`` divides it out.

    Parameters
    ----------
    file : str, pathlib.Path or dict
        The chain file, or its content (:func:`load_calibration`).
    channel : str
        The recorded channel.
    unit : str
        The displacement's unit (a length; mm by default).

    Returns
    -------
    MeasurementChain
        The channel's calibrated chain.

    Raises
    ------
    ConfigError
        For a channel the file does not calibrate.
    """
    from tendonvib.analysis.chain import _length_factor

    data = load_calibration(file)
    fits, file = data["channels"], data.get("file", "") if isinstance(file, dict) else file
    if channel not in fits:
        raise ConfigError(f"chain file {file} calibrates {', '.join(fits) or 'no channel'}, not {channel!r}")
    fit = fits[channel]
    num, den = chain_parts(fit)
    sos = None
    if fit["path"] == "digital":
        sos = Rig.nominal(fit["fs_hz"], order=fit["order"], fc_hz=fit["fc_hz"]).integrator_sos()
    names = ["gain", *(f"corner_{i}_hz" for i in range(len(fit["corners_hz"])))]
    values = [fit["gain"], *fit["corners_hz"]]
    where = f"chain calibration ({file})"
    chain = MeasurementChain(fit["path"], tuple(num), tuple(den), sos, fit["fs_hz"] if sos is not None else None,
                             dict(zip(names, values, strict=True)), dict.fromkeys(names, where))  # fmt: skip
    return chain.scaled(_length_factor(unit), "m_per_unit", f"the displacement in {unit or 'mm'}")


def sensing_calibration(calibration: str | Path | dict) -> dict:
    """A controller's ``options.sensing.calibration`` table from a chain calibration: its
    acceleration channel's ``gain``, ``high_pass_hz`` and ``low_pass_hz``, and the ``file`` it
    came from (:class:`tendonvib.control.sensing.Sensing` reads it).

    Parameters
    ----------
    calibration : path or dict
        A chain file, or :func:`calibrate_chain`'s result.

    Raises
    ------
    ConfigError
        For a calibration without an acceleration channel, which the controllers sense.
    """
    data = load_calibration(calibration)
    fit = next((f for f in data["channels"].values() if f["path"] == "acceleration"), None)
    where = data.get("file", "") if isinstance(calibration, dict) else str(calibration)
    if fit is None:
        raise ConfigError(f"chain file {where} has no calibrated acceleration channel, which the controllers sense")
    return {"gain": fit["gain"], "high_pass_hz": list(fit["high_pass_hz"]), "low_pass_hz": list(fit["low_pass_hz"]),
            "file": where}  # fmt: skip


def sensing_blocks(config: dict) -> list[str]:
    """The components of a system that sense the acceleration through a ``sensing`` table (the
    controllers of :data:`tendonvib.cosim.rig.INTEGRATING_BLOCKS`).

    Parameters
    ----------
    config : dict
        A system's configuration.

    Raises
    ------
    ConfigError
        For a system with no such controller.
    """
    from tendonvib.cosim.rig import INTEGRATING_BLOCKS

    blocks = [n for n, c in config.get("components", {}).items()
              if c.get("block") in INTEGRATING_BLOCKS and c.get("block") != "double_integrator"]  # fmt: skip
    if not blocks:
        raise ConfigError(
            "a chain calibration for the controllers: the system has no controller that senses the acceleration "
            "(lockin_amplitude, ...)"
        )
    return blocks


def sensing_overrides(file: str | Path, config: dict) -> list[str]:
    """``--set`` overrides that give every controller of a system (:func:`sensing_blocks`) the
    calibrated acceleration chain of a chain file, as ``options.sensing.calibration``.

    Parameters
    ----------
    file : path
        A chain file (``tendonvib calibrate-chain``).
    config : dict
        The system's configuration.
    """
    table = sensing_calibration(file)
    text = ", ".join(f"{k} = {json.dumps(v)}" for k, v in table.items())
    return [f"components.{b}.options.sensing.calibration={{ {text} }}" for b in sensing_blocks(config)]
