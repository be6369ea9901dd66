"""The per-step engine: every FMU call of every physics step through fmpy's Python API.

It runs both couplings of :mod:`tendonvib.cosim.coupling` and is the reference of the
compiled engine (:mod:`tendonvib.cosim.compiled_engine`), which performs the same floating-point
operations in the same order in C, so that the two agree bit for bit. Time is the step index
times h, never a running sum.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from tendonvib.cosim import coupling
from tendonvib.cosim.coupling import DAC, Stage, Topology
from tendonvib.cosim.fmu_component import FMUComponent, FMUInstance
from tendonvib.errors import SimulationError

__all__ = ["Coupled", "FMPyEngine"]


@dataclass
class Coupled:
    """What an engine needs to step the FMUs: the components, the flat layout, the scheme.

    Parameters
    ----------
    components : list of FMUComponent
        The FMUs, in stepping order.
    topology : Topology
        The flat layout of their driven inputs and needed outputs.
    scheme : str
        ``"exact"`` or ``"explicit"`` (:mod:`tendonvib.cosim.coupling`).
    step_s : float
        Physics step h, s.
    stages : list of Stage, optional
        Exact scheme: the evaluation pass.
    propagator : numpy.ndarray, optional
        Exact scheme: h phi1(h J), s, n_x x n_x.
    jacobian : numpy.ndarray, optional
        Exact scheme: J of the coupled FMUs, 1/s.
    start : str
        ``"rest"`` (the FMUs' start values) or ``"equilibrium"`` (the static equilibrium with the
        DAC at 0 V, e.g. under a preload).
    """

    components: list[FMUComponent]
    topology: Topology
    scheme: str
    step_s: float
    stages: list[Stage] | None = None
    propagator: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    start: str = "rest"

    @property
    def x_off(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum([c.n_states for c in self.components])]).astype(np.int32)

    def variable_name(self, unit: int, vr: int) -> str:
        """The name of an FMU's variable.

        Parameters
        ----------
        unit : int
            The FMU's index in ``components``.
        vr : int
            The variable's value reference.

        Returns
        -------
        str
            Its name, or ``"value reference <vr>"`` if the FMU has none by that reference.
        """
        for v in self.components[unit].model_description.modelVariables:
            if v.valueReference == vr:
                return v.name
        return f"value reference {vr}"

    def describe_position(self, kind: str, pos: int) -> str:
        """``"FMU 'slide' output F_joint"`` for a flat output (``kind="output"``) or state position.

        Parameters
        ----------
        kind : str
            ``"output"`` for a flat output position, anything else for a state position.
        pos : int
            The position in the flat output buffer or in the states of all FMUs.

        Returns
        -------
        str
            The FMU and the variable (its state derivative, for a state).
        """
        topo = self.topology
        if kind == "output":
            i = topo.unit_of_output(pos)
            name = self.variable_name(i, topo.out_vrs[i][pos - topo.out_off[i]])
            return f"FMU {self.components[i].name!r} output {name}"
        x_off = self.x_off
        i = int(np.searchsorted(x_off, pos, side="right") - 1)
        md = self.components[i].model_description
        return f"FMU {self.components[i].name!r} state derivative {md.derivatives[pos - x_off[i]].variable.name}"


class FMPyEngine:
    """Steps the FMUs of a :class:`Coupled` system through fmpy, one physics step at a time.

    Parameters
    ----------
    coupled : Coupled
        The FMUs and their coupling; a context manager (``with``) starts and closes them.
    """

    def __init__(self, coupled: Coupled):
        self.c = coupled
        self.h = float(coupled.step_s)
        self.step_index = 0
        topo = coupled.topology
        n_out = int(topo.out_off[-1])
        self.instances: list[FMUInstance] = []
        self.prev, self.new, self.old = np.zeros(n_out), np.zeros(n_out), np.zeros(n_out)
        self.outputs = np.zeros(n_out)  # exact scheme: the outputs at the current step
        self.x = np.zeros(int(coupled.x_off[-1]))  # exact scheme: the states of all FMUs
        self._rows = sparse_rows(coupled.propagator) if coupled.propagator is not None else []

    # -- life cycle --

    def start(self) -> None:
        """Instantiate every FMU (ME for the exact scheme, CS for the explicit one) and read the start point."""
        interface = "me" if self.c.scheme == "exact" else "cs"
        try:
            for comp in self.c.components:
                self.instances.append(comp.instantiate(interface))
        except BaseException:
            self.close()
            raise
        topo, x_off = self.c.topology, self.c.x_off
        for i, inst in enumerate(self.instances):
            if topo.out_vrs[i]:
                self.prev[topo.out_off[i] : topo.out_off[i + 1]] = inst.call("getReal", topo.out_vrs[i])
            if self.c.scheme == "exact" and x_off[i + 1] > x_off[i]:
                n = int(x_off[i + 1] - x_off[i])
                buf = (ctypes.c_double * n)()
                inst.call("getContinuousStates", buf, n)
                self.x[x_off[i] : x_off[i + 1]] = buf[:]
        self.old[:] = self.prev
        self.step_index = 0
        if self.c.start == "equilibrium":
            self._settle()

    def close(self) -> None:
        """Free every instance."""
        for inst in self.instances:
            inst.free()
        self.instances = []

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.close()

    def set_parameters(self, values: list[tuple[int, int, float]]) -> None:
        """Set tunable parameters between steps; the exact scheme then linearises the FMUs
        again, so that it stays exact.

        Parameters
        ----------
        values : list of tuple
            ``(FMU index, value reference, value)``, the value in the parameter's unit.

        Raises
        ------
        SimulationError
            If the coupled FMUs are unstable with the new values (exact scheme).
        """
        for unit, vr, value in values:
            inst = self.instances[unit]
            if inst.interface == "me":  # Model Exchange takes tunable parameters in event mode
                inst.call("enterEventMode")
                inst.call("setReal", [vr], [value])
                inst.call("newDiscreteStates")
                inst.call("enterContinuousTimeMode")
            else:
                inst.call("setReal", [vr], [value])
        if self.c.scheme == "exact":
            topo = self.c.topology
            models = [inst.jacobian(topo.in_vrs[i], topo.out_vrs[i]) for i, inst in enumerate(self.instances)]
            J = coupling.coupled_jacobian(topo, models)
            coupling.check_stable(J, [c.name for c in self.c.components])
            self.c.jacobian = J
            self.c.propagator = coupling.exponential_propagator(J, self.h)
            self._rows = sparse_rows(self.c.propagator)
            self._propagator_changed()

    def _propagator_changed(self) -> None:
        """Hook for the compiled engine, which keeps its own copy of the propagator."""

    # -- checkpoints --

    def state(self) -> dict[str, np.ndarray]:
        """Everything needed to continue later, as named arrays (no pickle)."""
        out: dict[str, np.ndarray] = {"step_index": np.array(self.step_index, dtype=np.int64)}
        if self.c.scheme == "exact":
            out["x"] = self.x.copy()
            return out
        for i, inst in enumerate(self.instances):
            fmu_state = inst.call("getFMUstate")
            out[f"fmu_state_{i}"] = np.frombuffer(bytes(inst.call("serializeFMUstate", fmu_state)), dtype=np.uint8)
            inst.call("freeFMUstate", fmu_state)
        out["prev"], out["old"] = self.prev.copy(), self.old.copy()
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state` returned (after :meth:`start`).

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            ``step_index``, and ``x`` (exact scheme) or the serialized FMU states and ``prev``,
            ``old`` (explicit scheme).
        """
        self.step_index = int(state["step_index"])
        if self.c.scheme == "exact":
            self.x[:] = state["x"]
            return
        for i, inst in enumerate(self.instances):
            fmu_state = inst.call("deSerializeFMUstate", bytes(np.asarray(state[f"fmu_state_{i}"], dtype=np.uint8)))
            inst.call("setFMUstate", fmu_state)
            inst.call("freeFMUstate", fmu_state)
        self.prev[:], self.old[:] = state["prev"], state["old"]

    # -- stepping --

    def advance(self, commands: np.ndarray, steps: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Run ``len(steps)`` DAQ periods.

        Parameters
        ----------
        commands : array (n_periods, n_dac)
            DAC values held over each period.
        steps : int array (n_periods,)
            Physics steps in each period.
        noise : array (total_steps, n_noise), optional
            Additive noise per physics step and noisy input.

        Returns
        -------
        array (n_periods, n_probes)
            The probed outputs at the start of each period (the DAQ instant).
        """
        stepper = self._exact_step if self.c.scheme == "exact" else self._explicit_step
        probes = self.c.topology.probe_pos
        samples = np.empty((len(steps), len(probes)))
        step_in_chunk = 0
        for k in range(len(steps)):
            command = [float(v) for v in commands[k]]
            for s in range(int(steps[k])):
                row = None if noise is None else [float(v) for v in noise[step_in_chunk]]
                out = stepper(command, row)
                if s == 0:
                    samples[k] = out[probes]
                self.step_index += 1
                step_in_chunk += 1
        return samples

    def _input(self, p: int, command, noise_row, outputs) -> float:
        topo = self.c.topology
        v = command[topo.in_src[p]] if topo.in_kind[p] == DAC else float(outputs[topo.in_src[p]])
        if noise_row is not None and topo.in_noise[p] >= 0:
            v += noise_row[topo.in_noise[p]]
        return v

    def _set(self, i: int, positions, values) -> None:
        if positions:
            topo = self.c.topology
            vrs = [topo.in_vrs[i][p - topo.in_off[i]] for p in positions]
            self.instances[i].call("setReal", vrs, values)

    def _check(self, kind: str, first_pos: int, values) -> None:
        for k, v in enumerate(values):
            if not math.isfinite(v):
                raise SimulationError(
                    f"{self.c.describe_position(kind, first_pos + k)} is {v} at t = {self.step_index * self.h:.6g} s"
                )

    def _evaluate(self, command, noise_row) -> np.ndarray:
        """The exact scheme's evaluation pass at the current states: every needed output (into
        ``self.outputs``) in feedthrough order, then the state derivatives, which it returns."""
        topo, x_off, t = self.c.topology, self.c.x_off, self.step_index * self.h
        assert self.c.stages is not None  # the exact scheme's
        f = np.zeros_like(self.x)
        outputs = self.outputs
        for i, inst in enumerate(self.instances):
            inst.call("setTime", t)
            n = int(x_off[i + 1] - x_off[i])
            if n:
                inst.call("setContinuousStates", (ctypes.c_double * n)(*self.x[x_off[i] : x_off[i + 1]]), n)
        for stage in self.c.stages:
            i, inst = stage.unit, self.instances[stage.unit]
            self._set(i, stage.inputs, [self._input(p, command, noise_row, outputs) for p in stage.inputs])
            if stage.outputs:
                vrs = [topo.out_vrs[i][q - topo.out_off[i]] for q in stage.outputs]
                values = inst.call("getReal", vrs)
                for q, v in zip(stage.outputs, values, strict=True):
                    self._check("output", q, [v])
                    outputs[q] = v
            if stage.derivatives:
                n = int(x_off[i + 1] - x_off[i])
                if n:
                    buf = (ctypes.c_double * n)()
                    inst.call("getDerivatives", buf, n)
                    self._check("state", int(x_off[i]), buf)
                    f[x_off[i] : x_off[i + 1]] = buf[:]
        return f

    def _exact_step(self, command, noise_row) -> np.ndarray:
        """One step of the exact scheme; returns the outputs at the start of the step."""
        f = self._evaluate(command, noise_row)
        x, f_list = self.x, f.tolist()
        x_next = [float(x[r]) + _dot(cols, vals, f_list) for r, (cols, vals) in enumerate(self._rows)]
        self.x[:] = x_next
        for inst in self.instances:
            if inst.needs_completed_step:
                inst.call("completedIntegratorStep")
        return self.outputs.copy()

    def _settle(self, tolerance: float = 1e-12, iterations: int = 50) -> None:
        """Move the states to the static equilibrium with the DAC at 0 V: Newton's method on
        f(x) = 0 with the coupled Jacobian (the chord method for a nonlinear model)."""
        command = [0.0] * int(max(self.c.topology.in_src[self.c.topology.in_kind == DAC], default=-1) + 1)
        scale = None
        for _ in range(iterations):
            f = self._evaluate(command, None)
            norm = float(np.max(np.abs(f))) if f.size else 0.0
            scale = norm if scale is None else scale
            if norm <= tolerance * max(scale, 1.0):
                return
            assert self.c.jacobian is not None  # equilibrium: the exact scheme's
            self.x -= np.linalg.solve(self.c.jacobian, f)
        raise SimulationError(
            f"the FMUs do not settle to a static equilibrium (|dx/dt| = {norm:.3g} after {iterations} iterations); "
            'use physics.start = "rest"'
        )

    def _explicit_step(self, command, noise_row) -> np.ndarray:
        """One step of the explicit scheme; returns the outputs at the start of the step."""
        topo, t = self.c.topology, self.step_index * self.h
        start = self.prev.copy()
        for i, inst in enumerate(self.instances):
            positions = list(range(int(topo.in_off[i]), int(topo.in_off[i + 1])))
            self._set(i, positions, [self._explicit_input(p, i, command, noise_row, True) for p in positions])
            inst.call("doStep", currentCommunicationPoint=t, communicationStepSize=self.h)
            if any(self._averaged(p, i) for p in positions):
                # outputs with direct feedthrough must see the inputs at t + h
                self._set(i, positions, [self._explicit_input(p, i, command, noise_row, False) for p in positions])
            if topo.out_vrs[i]:
                values = inst.call("getReal", topo.out_vrs[i])
                self._check("output", int(topo.out_off[i]), values)
                self.new[topo.out_off[i] : topo.out_off[i + 1]] = values
        self.old, self.prev, self.new = self.prev, self.new, self.old
        return start

    def _averaged(self, p: int, i: int) -> bool:
        topo = self.c.topology
        return topo.in_kind[p] != DAC and topo.unit_of_output(int(topo.in_src[p])) < i

    def _explicit_input(self, p: int, i: int, command, noise_row, midpoint: bool) -> float:
        topo = self.c.topology
        if topo.in_kind[p] == DAC:
            v = command[topo.in_src[p]]
        else:
            q = int(topo.in_src[p])
            if self._averaged(p, i):
                v = 0.5 * (float(self.prev[q]) + float(self.new[q])) if midpoint else float(self.new[q])
            else:  # linear extrapolation of a fed-back output to the middle of the step
                v = 1.5 * float(self.prev[q]) - 0.5 * float(self.old[q])
        if noise_row is not None and topo.in_noise[p] >= 0:
            v += noise_row[topo.in_noise[p]]
        return v


def _dot(cols: list[int], vals: list[float], f: list[float]) -> float:
    """Sum of vals[k] f[cols[k]] in order: a row of the sparse propagator, as the compiled core adds it."""
    s = 0.0
    for j, a in zip(cols, vals, strict=True):
        s += a * f[j]
    return s


def sparse_rows(P: np.ndarray) -> list[tuple[list[int], list[float]]]:
    """The propagator's rows as (column indices, values) of their nonzero entries: the mechanics
    do not depend on the sensing chain's states, so about a third of the entries are exact zeros."""
    return [(np.flatnonzero(row).tolist(), row[row != 0].tolist()) for row in np.asarray(P, dtype=float)]
