"""Linearise an FMU through its Model Exchange interface and summarise its dominant mode.

The state-space matrices are central finite differences of ``fmi2GetDerivatives`` and of
the outputs with respect to the states and inputs, so they describe the compiled binary,
not the symbolic model it came from. For the linear vibrator models they are exact up to
rounding (central differences of an affine function have no truncation error).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model


def linearize_fmu(
    fmu_path: Path | str,
    inputs: list[str],
    outputs: list[str],
    start_values: dict[str, float] | None = None,
    delta: float = 1e-6,
) -> control.StateSpace:
    """Linearise an FMU around x = 0, u = 0.

    Parameters
    ----------
    fmu_path : path
        An FMI 2.0 FMU with Model Exchange.
    inputs, outputs : list of str
        Variable names of the inputs and outputs of the returned system, in SI units.
    start_values : dict, optional
        Parameter values (name -> value, SI units) set before initialisation.
    delta : float
        Perturbation of each state and input (in its own unit).

    Returns
    -------
    control.StateSpace
        ``(A, B, C, D)`` with the input and output names given.
    """
    md = read_model_description(str(fmu_path))
    by_name = {v.name: v for v in md.modelVariables}
    for name in [*inputs, *outputs, *(start_values or {})]:
        if name not in by_name:
            raise KeyError(f"FMU {Path(fmu_path).name} has no variable {name!r}")
    unzipdir = extract(str(fmu_path))
    fmu = FMU2Model(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="linearize",
    )
    nx = md.numberOfContinuousStates
    u_vr = [by_name[n].valueReference for n in inputs]
    y_vr = [by_name[n].valueReference for n in outputs]
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name, value in (start_values or {}).items():
            fmu.setReal([by_name[name].valueReference], [float(value)])
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        x_buf = (ctypes.c_double * max(nx, 1))()
        dx_buf = (ctypes.c_double * max(nx, 1))()

        def evaluate(x: np.ndarray, u: np.ndarray):
            x_buf[:nx] = list(x)
            fmu.setContinuousStates(x_buf, nx)
            if u_vr:
                fmu.setReal(u_vr, list(u))
            fmu.getDerivatives(dx_buf, nx)
            return np.array(dx_buf[:nx]), np.array(fmu.getReal(y_vr))

        x0, u0 = np.zeros(nx), np.zeros(len(u_vr))
        A, B = np.zeros((nx, nx)), np.zeros((nx, len(u_vr)))
        C, D = np.zeros((len(y_vr), nx)), np.zeros((len(y_vr), len(u_vr)))
        for j in range(nx):
            e = np.zeros(nx)
            e[j] = delta
            (fp, yp), (fm, ym) = evaluate(x0 + e, u0), evaluate(x0 - e, u0)
            A[:, j], C[:, j] = (fp - fm) / (2 * delta), (yp - ym) / (2 * delta)
        for j in range(len(u_vr)):
            e = np.zeros(len(u_vr))
            e[j] = delta
            (fp, yp), (fm, ym) = evaluate(x0, u0 + e), evaluate(x0, u0 - e)
            B[:, j], D[:, j] = (fp - fm) / (2 * delta), (yp - ym) / (2 * delta)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return control.ss(A, B, C, D, inputs=list(inputs), outputs=list(outputs))


@dataclass
class ModalSummary:
    """Dominant (lowest-frequency oscillatory) mode and static gain of a SISO system."""

    wn_rad_s: float
    zeta: float
    static_gain: float
    peak_hz: float
    peak_gain: float

    @property
    def fn_hz(self) -> float:
        """Undamped natural frequency in Hz."""
        return self.wn_rad_s / (2 * np.pi)


def modal_summary(sys: control.StateSpace, f_min_hz: float = 0.1, f_max_hz: float = 1000.0) -> ModalSummary:
    """Natural frequency (rad/s), damping ratio, static gain and resonance peak of a SISO system."""
    poles = np.asarray(sys.poles())
    oscillatory = poles[np.imag(poles) > 1e-9]
    if oscillatory.size == 0:
        raise ValueError("the system has no oscillatory mode")
    dominant = oscillatory[np.argmin(np.abs(oscillatory))]
    f = np.logspace(np.log10(f_min_hz), np.log10(f_max_hz), 4000)
    mag = np.abs(np.squeeze(sys(2j * np.pi * f)))
    k = int(np.argmax(mag))
    return ModalSummary(
        wn_rad_s=float(abs(dominant)),
        zeta=float(-dominant.real / abs(dominant)),
        static_gain=float(np.real(np.squeeze(control.dcgain(sys)))),
        peak_hz=float(f[k]),
        peak_gain=float(mag[k]),
    )
