"""The identification pipeline of section II-E for a recording: read, (double-integrate),
H1, fit Eq. (3), report. Used by ``tendonvib identify`` and from Python alike."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendonvib.analysis.fit import FitResult, fit_rational, fit_second_order
from tendonvib.analysis.frf import FRF, h1
from tendonvib.analysis.integration import integrate_acceleration
from tendonvib.analysis.recordings import RecordingError, read_recording, uniform_signals


@dataclass
class Identification:
    """Result of :func:`identify`."""

    fit: FitResult
    frf: FRF
    fs_hz: float
    input_name: str
    output_name: str
    units: str
    settings: dict

    def summary(self) -> dict:
        """The JSON report: K (output unit per input unit), zeta, wn (rad/s), standard errors, quality."""
        p, se = self.fit.params, self.fit.stderr
        band = self.frf.band(*self.settings["band_hz"])
        out = {k: p[k] for k in p}
        out |= {
            "stderr": dict(se),
            "residual": self.fit.residual,
            "K_unit": self.units,
            "mean_coherence_in_band": float(np.mean(band.coherence)),
            "n_segments": self.frf.n_segments,
            "n_averages": self.frf.n_averages,
            "frequency_resolution_hz": float(self.frf.f_hz[1] - self.frf.f_hz[0]),
            "fs_hz": self.fs_hz,
            "input": self.input_name,
            "output": self.output_name,
            "settings": self.settings,
        }
        if "wn_rad_s" in p:
            out["fn_hz"] = p["wn_rad_s"] / (2 * np.pi)
        return out


def identify(
    path: Path | str,
    input_column: str | int,
    output_column: str | int,
    output_kind: str = "displacement",
    fs_hz: float | None = None,
    resample: bool = False,
    nperseg: int = 2**15,
    overlap: float = 0.75,
    band_hz: tuple[float, float] = (1.0, 100.0),
    weight_band_hz: tuple[float, float] = (10.0, 100.0),
    weight: float = 6.0,
    model_order: tuple[int, int] | None = None,
    delay: bool = False,
    integrator_order: int = 2,
    integrator_fc_hz: float = 1.0,
) -> Identification:
    """Identify the vibrator's model from a recording of command and displacement (or acceleration).

    ``output_kind="acceleration"`` double-integrates the output first with the section II-D
    cascade (``integrator_order``, ``integrator_fc_hz``). ``model_order=(n_num, n_den)`` fits
    a general rational model instead of Eq. (3).
    """
    if output_kind not in ("displacement", "acceleration"):
        raise RecordingError(f"output kind must be 'displacement' or 'acceleration', got {output_kind!r}")
    rec = read_recording(path)
    in_name, _ = rec.column(input_column)
    out_name, _ = rec.column(output_column)
    fs, signals = uniform_signals(rec, [input_column, output_column], fs_hz=fs_hz, resample=resample)
    u, y = signals[in_name], signals[out_name]
    if u.size < nperseg:
        raise RecordingError(f"{path}: {u.size} samples are fewer than one window of {nperseg} samples")
    if not band_hz[1] < fs / 2:
        raise RecordingError(f"band {band_hz} Hz reaches the Nyquist frequency {fs / 2} Hz of {path}")
    y_unit = rec.units.get(out_name, "")
    if output_kind == "acceleration":
        y = integrate_acceleration(y, fs, integrator_order, integrator_fc_hz)
        y_unit = y_unit.replace("/s2", "").replace("/s^2", "") if y_unit else ""
    frf = h1(u, y, fs, nperseg=nperseg, overlap=overlap)
    inband = (frf.f_hz >= band_hz[0]) & (frf.f_hz <= band_hz[1])
    if np.sum(frf.Puu[inband]) <= 1e-8 * np.sum(frf.Puu):
        raise RecordingError(f"{path}: the input {in_name!r} has no energy in the band {band_hz[0]}-{band_hz[1]} Hz")
    if model_order is None:
        fit = fit_second_order(frf, band_hz, weight_band_hz, weight, delay)
    else:
        fit = fit_rational(frf, *model_order, band_hz, weight_band_hz, weight, delay)
    u_unit = rec.units.get(in_name, "")
    units = f"{y_unit or 'output unit'}/{u_unit or 'input unit'}"
    settings = {
        "file": str(path),
        "output_kind": output_kind,
        "nperseg": nperseg,
        "overlap": overlap,
        "band_hz": list(band_hz),
        "weight_band_hz": list(weight_band_hz),
        "weight": weight,
        "model_order": list(model_order) if model_order else [0, 2],
        "delay": delay,
        "integrator": {"order": integrator_order, "fc_hz": integrator_fc_hz},
    }
    return Identification(fit, frf, fs, in_name, out_name, units, settings)


def write_json(data: dict, path: Path | str) -> Path:
    """Write JSON atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)
    return path
