"""Physics engine: steps the FMUs on the fixed physics grid between DAQ instants.

Coupling scheme (explicit, one pass per physics step ``[t, t + h]``, no iteration):

* The FMUs are stepped in the order the system lists them (speaker, slide, conditioning,
  integrator).
* An input fed by an FMU *earlier* in that order (already stepped to ``t + h``) is held at
  the mean of that output at ``t`` and ``t + h``: a trapezoidal, second-order coupling
  (Gauss-Seidel with averaging). Chains such as speaker -> conditioning -> integrator have
  no half-step delay.
* An input fed by an FMU *later* in the order (the joint force fed back from the slide to
  the speaker) is held at its value at ``t``: the explicit part of the scheme, whose
  stability bound is checked by :func:`joint_step_bound`.
* DAC inputs are held over the whole DAQ period (zero-order hold).
* Additive noise on an FMU input (accelerometer noise) is a fresh sample per physics step.

Time is the step index times ``h`` (no accumulated sum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonvib.cosim.fmu_component import FMUComponent


@dataclass(frozen=True)
class Link:
    """An FMU output feeding an FMU input, evaluated every physics step."""

    src: int
    src_vr: int
    dst: int
    dst_vr: int

    @property
    def averaged(self) -> bool:
        """True when the source is stepped before the destination (trapezoidal coupling)."""
        return self.src < self.dst


@dataclass(frozen=True)
class Terminal:
    """A variable of one FMU: a DAC target, a noisy input, or a probe (sampled output)."""

    comp: int
    vr: int


class FMPyEngine:
    """The per-step path: fmpy's ``setReal`` / ``doStep`` / ``getReal`` for every FMU and step.

    Parameters
    ----------
    components : list of FMUComponent
        In stepping order.
    links : list of Link
    dac_targets : list of Terminal
        Inputs driven by the DAC channels, in channel order.
    noise_targets : list of Terminal
        Inputs that receive additive noise, in the order of the noise arrays.
    probes : list of Terminal
        Outputs sampled at DAQ instants.
    step_s : float
        Physics communication step, s.
    """

    def __init__(
        self,
        components: list[FMUComponent],
        links: list[Link],
        dac_targets: list[Terminal],
        noise_targets: list[Terminal],
        probes: list[Terminal],
        step_s: float,
    ):
        self.components = components
        self.links = links
        self.dac_targets = dac_targets
        self.noise_targets = noise_targets
        self.probes = probes
        self.h = float(step_s)
        self.step_index = 0
        n = len(components)
        # per component: the input VRs it needs set, and the output VRs other parts read
        self._in_vrs = [
            sorted(
                {lk.dst_vr for lk in links if lk.dst == i}
                | {d.vr for d in dac_targets if d.comp == i}
                | {z.vr for z in noise_targets if z.comp == i}
            )
            for i in range(n)
        ]
        self._out_vrs = [
            sorted({lk.src_vr for lk in links if lk.src == i} | {p.vr for p in probes if p.comp == i}) for i in range(n)
        ]
        self._out_pos = [{vr: k for k, vr in enumerate(vrs)} for vrs in self._out_vrs]
        self._in_pos = [{vr: k for k, vr in enumerate(vrs)} for vrs in self._in_vrs]
        self._prev = [np.zeros(len(v)) for v in self._out_vrs]
        self._new = [np.zeros(len(v)) for v in self._out_vrs]
        self._old = [np.zeros(len(v)) for v in self._out_vrs]  # outputs at t - h
        self._has_averaged = [any(lk.averaged for lk in links if lk.dst == i) for i in range(n)]
        self._fmus = []

    def _set_inputs(self, i: int, values: np.ndarray, command: np.ndarray, noise, step: int, midpoint: bool) -> None:
        """Set the inputs of FMU ``i``: mean over the step (``midpoint``) or end-of-step values."""
        for lk in self.links:
            if lk.dst != i:
                continue
            pos = self._out_pos[lk.src][lk.src_vr]
            if lk.averaged:
                new = self._new[lk.src][pos]
                values[self._in_pos[i][lk.dst_vr]] = 0.5 * (self._prev[lk.src][pos] + new) if midpoint else new
            else:  # linear extrapolation of the fed-back output to the middle of the step
                values[self._in_pos[i][lk.dst_vr]] = 1.5 * self._prev[lk.src][pos] - 0.5 * self._old[lk.src][pos]
        for c, d in enumerate(self.dac_targets):
            if d.comp == i:
                values[self._in_pos[i][d.vr]] = command[c]
        if noise is not None:
            for c, z in enumerate(self.noise_targets):
                if z.comp == i:
                    values[self._in_pos[i][z.vr]] += noise[step, c]
        if self._in_vrs[i]:
            self._fmus[i].setReal(self._in_vrs[i], list(values))

    def start(self) -> None:
        """Instantiate every FMU and read its initial outputs."""
        self._fmus = [c.instantiate(start_time=0.0) for c in self.components]
        for i, fmu in enumerate(self._fmus):
            if self._out_vrs[i]:
                self._prev[i][:] = fmu.getReal(self._out_vrs[i])
                self._old[i][:] = self._prev[i]
        self.step_index = 0

    def get_state(self) -> dict:
        """Everything needed to continue the run later: serialized FMU states and coupling values."""
        fmu_states = []
        for fmu in self._fmus:
            state = fmu.getFMUstate()
            fmu_states.append(bytes(fmu.serializeFMUstate(state)))
            fmu.freeFMUstate(state)
        return {
            "fmus": fmu_states,
            "prev": [a.copy() for a in self._prev],
            "old": [a.copy() for a in self._old],
            "step_index": self.step_index,
        }

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned (after :meth:`start`)."""
        for fmu, blob in zip(self._fmus, state["fmus"], strict=True):
            fmu_state = fmu.deSerializeFMUstate(blob)
            fmu.setFMUstate(fmu_state)
            fmu.freeFMUstate(fmu_state)
        for dst, src in zip(self._prev, state["prev"], strict=True):
            dst[:] = src
        for dst, src in zip(self._old, state["old"], strict=True):
            dst[:] = src
        self.step_index = int(state["step_index"])

    def close(self) -> None:
        """Free every FMU."""
        for c in self.components:
            c.free()
        self._fmus = []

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
            Probe values at the start of each period (the DAQ instant), before it is stepped.
        """
        n_periods = len(steps)
        samples = np.empty((n_periods, len(self.probes)))
        inputs = [np.zeros(len(v)) for v in self._in_vrs]
        step_in_chunk = 0
        for k in range(n_periods):
            for j, p in enumerate(self.probes):
                samples[k, j] = self._prev[p.comp][self._out_pos[p.comp][p.vr]]
            for _ in range(int(steps[k])):
                t = self.step_index * self.h
                for i, fmu in enumerate(self._fmus):
                    self._set_inputs(i, inputs[i], commands[k], noise, step_in_chunk, midpoint=True)
                    fmu.doStep(currentCommunicationPoint=t, communicationStepSize=self.h)
                    if self._has_averaged[i]:
                        # outputs with direct feedthrough (the joint force) must see the inputs at t + h
                        self._set_inputs(i, inputs[i], commands[k], noise, step_in_chunk, midpoint=False)
                    if self._out_vrs[i]:
                        self._new[i][:] = fmu.getReal(self._out_vrs[i])
                self._old, self._prev, self._new = self._prev, self._new, self._old
                self.step_index += 1
                step_in_chunk += 1
        return samples


def joint_frequency(k_joint: float, m_cone: float, m_slide: float) -> float:
    """Natural frequency of the rod joint, rad/s: sqrt(k_joint (1/m_cone + 1/m_slide))."""
    return float(np.sqrt(k_joint * (1.0 / m_cone + 1.0 / m_slide)))
