"""Linearise an FMU through its Model Exchange interface and summarise its dominant mode.

The state-space matrices come from ``fmi2GetDirectionalDerivative``: tendonvib's FMUs compute
it from CasADi's exact Jacobians of the compiled model, so ``A, B, C, D`` are exact (no
finite-difference step) and describe the binary, not the symbolic model it came from. One
call per state and per input gives a column of ``[A; C]`` or ``[B; D]``.
"""

from __future__ import annotations

import ctypes
import tempfile
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model

from tendonvib.errors import FMUError

__all__ = ["ModalSummary", "linearize_fmu", "modal_summary"]


def linearize_fmu(
    fmu_path: Path | str,
    inputs: list[str],
    outputs: list[str],
    start_values: dict[str, float] | None = None,
    operating_point: dict[str, float] | None = None,
) -> control.StateSpace:
    """Linearise an FMU around an operating point (default x = 0, u = 0).

    Parameters
    ----------
    fmu_path : path
        An FMI 2.0 FMU with Model Exchange and ``providesDirectionalDerivative="true"``.
    inputs, outputs : list of str
        Variable names of the inputs and outputs of the returned system, in SI units.
    start_values : dict, optional
        Parameter values (name -> value, SI units) set before initialisation.
    operating_point : dict, optional
        Values of states and inputs (name -> value) to linearise around; the others are 0.

    Returns
    -------
    control.StateSpace
        ``(A, B, C, D)`` with the input and output names given; the states are the FMU's
        continuous states in their ``<Derivatives>`` order.

    Raises
    ------
    KeyError
        If a name is not a variable of the FMU.
    FMUError
        If the FMU does not provide directional derivatives.
    """
    md = read_model_description(str(fmu_path))
    if md.modelExchange is None or not md.modelExchange.providesDirectionalDerivative:
        raise FMUError(f"FMU {Path(fmu_path).name} has no Model Exchange interface with directional derivatives")
    by_name = {v.name: v for v in md.modelVariables}
    for name in [*inputs, *outputs, *(start_values or {}), *(operating_point or {})]:
        if name not in by_name:
            raise KeyError(f"FMU {Path(fmu_path).name} has no variable {name!r}")
    states = [d.variable.derivative for d in md.derivatives]
    nx = len(states)
    unknowns = [d.variable.valueReference for d in md.derivatives] + [by_name[n].valueReference for n in outputs]
    point = dict(operating_point or {})
    x0 = np.array([point.pop(s.name, 0.0) for s in states], dtype=float)
    with tempfile.TemporaryDirectory(prefix="tendonvib-linearize-") as tmp:
        unzipdir = extract(str(fmu_path), unzipdir=tmp)
        fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName="linearize",
        )
        try:
            _enter_operating_point(fmu, by_name, start_values or {}, x0, point)
            AC = _derivative_columns(fmu, unknowns, [s.valueReference for s in states])
            BD = _derivative_columns(fmu, unknowns, [by_name[n].valueReference for n in inputs])
            fmu.terminate()
        finally:
            fmu.freeInstance()
    A, C = AC[:nx], AC[nx:]
    B, D = BD[:nx], BD[nx:]
    return control.ss(A, B, C, D, inputs=list(inputs), outputs=list(outputs))


def _enter_operating_point(fmu: FMU2Model, by_name: dict, start_values: dict, x0: np.ndarray, inputs: dict) -> None:
    """Instantiate and initialise with the parameter values ``start_values``, then, in
    continuous-time mode, set the states to ``x0`` and the inputs to ``inputs`` (name -> value)."""
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in start_values.items():
        fmu.setReal([by_name[name].valueReference], [float(value)])
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    if x0.size:
        fmu.setContinuousStates((ctypes.c_double * x0.size)(*x0), x0.size)
    for name, value in inputs.items():
        fmu.setReal([by_name[name].valueReference], [float(value)])


def _derivative_columns(fmu: FMU2Model, unknowns: list[int], knowns: list[int]) -> np.ndarray:
    """The derivatives of the ``unknowns`` with respect to each known (value references), one
    column per known, from ``fmi2GetDirectionalDerivative`` with a unit seed."""
    if not knowns:
        return np.zeros((len(unknowns), 0))
    return np.column_stack([np.array(fmu.getDirectionalDerivative(unknowns, [known], [1.0])) for known in knowns])


@dataclass
class ModalSummary:
    """Dominant (lowest-frequency oscillatory) mode and static gain of a SISO system.

    Parameters
    ----------
    wn_rad_s : float
        Natural frequency of the dominant mode, rad/s.
    zeta : float
        Its damping ratio, -.
    static_gain : float
        DC gain, output unit per input unit.
    peak_hz : float
        Frequency of the largest gain on the grid searched, Hz.
    peak_gain : float
        That gain, output unit per input unit.
    """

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
    """Natural frequency (rad/s), damping ratio, static gain and resonance peak of a SISO system.

    Parameters
    ----------
    sys : control.StateSpace
        The system (e.g. :func:`linearize_fmu`'s).
    f_min_hz, f_max_hz : float
        The band searched for the peak, Hz (4000 log-spaced points).

    Returns
    -------
    ModalSummary
        The lowest-frequency oscillatory pole's mode, the DC gain and the peak.

    Raises
    ------
    ValueError
        If the system has no oscillatory mode.

    Examples
    --------
    >>> import control
    >>> s = modal_summary(control.ss(control.tf([4e4], [1, 40, 4e4])))
    >>> round(s.wn_rad_s, 6), round(s.zeta, 6), round(s.static_gain, 6)
    (200.0, 0.1, 1.0)
    """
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
