"""Wiring a system and checking it completely, before anything runs or is written.

:func:`plan` resolves every component (FMUs built from the Modelica library or given as
files, Python blocks), every connection (``fmu -> adc/encoder -> block -> dac -> fmu``, units
checked), the block order and loop structure, the probes and recorded channels, the noise, and
the coupling of the FMUs (:mod:`tendonvib.cosim.coupling`), whose checks use only what the FMUs
expose: their partial derivatives and model structure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tendonvib.cosim import coupling
from tendonvib.cosim.blocks import Block, Controller, make_block
from tendonvib.cosim.fmpy_engine import Coupled
from tendonvib.cosim.fmu_component import FMUComponent
from tendonvib.cosim.system import DAQ_PARTS, Endpoint, System
from tendonvib.errors import ConfigError

__all__ = ["Plan", "Wiring", "plan"]


@dataclass
class Wiring:
    """The connections sorted by what they join.

    Parameters
    ----------
    links : list of tuple
        FMU-to-FMU connections ``(source FMU index, output VR, target FMU index, input VR)``.
    dac_driver : dict of str to Endpoint
        DAC channel -> the block output driving it.
    dac_targets : list of tuple
        ``(FMU index, input VR, DAC channel)`` for each FMU input a DAC channel drives.
    adc_channels : dict of str to Endpoint
        ADC channel -> the FMU output it samples.
    encoder_channels : dict of str to Endpoint
        Encoder channel -> the FMU output (a position, m) it counts.
    block_inputs : dict
        Block name -> its input port -> the endpoint feeding it (``adc``, ``encoder`` or a block).
    """

    links: list[tuple[int, int, int, int]] = field(default_factory=list)  # (src fmu, vr, dst fmu, vr)
    dac_driver: dict[str, Endpoint] = field(default_factory=dict)  # DAC channel -> block output
    dac_targets: list[tuple[int, int, str]] = field(default_factory=list)  # (fmu, input vr, DAC channel)
    adc_channels: dict[str, Endpoint] = field(default_factory=dict)  # ADC channel -> FMU output
    encoder_channels: dict[str, Endpoint] = field(default_factory=dict)
    block_inputs: dict[str, dict[str, Endpoint]] = field(default_factory=dict)


@dataclass
class Plan:
    """A checked, ready-to-run system.

    Parameters
    ----------
    system : System
        The system described.
    fmus : list of FMUComponent
        Its FMUs, in stepping order.
    blocks : dict of str to Block
        Its blocks by name.
    wiring : Wiring
        Its connections.
    block_order : list of str
        The blocks in order of dependence.
    sources : list of str
        Blocks fed by no measurement, run before the physics of each chunk.
    controllers : list of str
        Blocks closing a loop through the DAC (:class:`~tendonvib.cosim.blocks.Controller`).
    latency : int
        DAQ periods per chunk of a closed loop (the smallest controller latency; 1 without one).
    dac_channels : list of str
        The DAC channels, sorted.
    probes : list of Endpoint
        The FMU outputs sampled at the DAQ instants.
    noise_sigma : numpy.ndarray
        Standard deviation of each noisy input per physics step, in the input's unit.
    record_units : dict of str to str
        Recorded channel -> unit, ``time_s`` first.
    coupled : Coupled
        The FMUs' coupling, for the engines.
    changes : list of tuple
        Parameter changes: ``(first DAQ instant, [(FMU index, value reference, value)])``.
    """

    system: System
    fmus: list[FMUComponent]
    blocks: dict[str, Block]
    wiring: Wiring
    block_order: list[str]
    sources: list[str]
    controllers: list[str]
    latency: int
    dac_channels: list[str]
    probes: list[Endpoint]
    noise_sigma: np.ndarray
    record_units: dict[str, str]
    coupled: Coupled
    changes: list[tuple[int, list[tuple[int, int, float]]]] = field(default_factory=list)

    @property
    def closed_loop(self) -> bool:
        return bool(self.controllers)

    def make_engine(self, engine: str = "compiled"):
        """The physics engine: ``"compiled"`` (the C core) or ``"fmpy"`` (per step, in Python).

        Parameters
        ----------
        engine : str
            ``"compiled"`` or ``"fmpy"``.

        Returns
        -------
        CEngine or FMPyEngine
            Not started: use it as a context manager.

        Raises
        ------
        ConfigError
            For an unknown engine.
        """
        from tendonvib.cosim.compiled_engine import CEngine
        from tendonvib.cosim.fmpy_engine import FMPyEngine

        engines = {"compiled": CEngine, "fmpy": FMPyEngine}
        if engine not in engines:
            raise ConfigError(f"unknown engine {engine!r} (known: {', '.join(engines)})")
        return engines[engine](self.coupled)


class _Index:
    """Component lookup for endpoints: kind, FMU index, units."""

    def __init__(self, fmus: list[FMUComponent], blocks: dict[str, Block]):
        self.fmus, self.blocks = fmus, blocks
        self.fmu_index = {c.name: i for i, c in enumerate(fmus)}

    def kind(self, ep: Endpoint) -> str:
        if ep.component in self.fmu_index:
            return "fmu"
        if ep.component in self.blocks:
            return "block"
        if ep.component in DAQ_PARTS:
            return ep.component
        known = [*self.fmu_index, *self.blocks, *DAQ_PARTS]
        raise ConfigError(f"unknown component {ep.component!r} in {ep} (known: {', '.join(known)})")

    def fmu(self, ep: Endpoint) -> FMUComponent:
        return self.fmus[self.fmu_index[ep.component]]

    def unit(self, ep: Endpoint, causality: str) -> str:
        """Unit of an endpoint used as an 'input' or an 'output'; unknown ports are errors."""
        k = self.kind(ep)
        if k == "fmu":
            return self.fmu(ep).port(ep.port, causality).unit
        if k == "block":
            block = self.blocks[ep.component]
            ports = block.inputs if causality == "input" else block.outputs
            if ep.port not in ports:
                listed = ", ".join(ports) or "none"
                raise ConfigError(f"block {ep.component!r} has no {causality} {ep.port!r} ({causality}s: {listed})")
            return ports[ep.port]
        return "m" if k == "encoder" else "V"


def _components(system: System) -> tuple[list[FMUComponent], dict[str, Block]]:
    from tendonvib.fmus import build_fmu

    fmus = []
    for name, spec in system.components.items():
        if spec.is_fmu:
            if spec.fmu_file:
                path = Path(spec.fmu_file)
            else:
                assert spec.fmu is not None  # parse_system: an FMU has fmu or fmu_file
                path = build_fmu(spec.fmu)
            fmus.append(FMUComponent(name, path, spec.parameters))
    blocks = {
        name: make_block(name, spec.block, system.daq_rate_hz, _resolved(name, spec.options, fmus))
        for name, spec in system.components.items()
        if spec.block is not None  # not is_fmu
    }
    return fmus, blocks


def _resolved(block: str, options: dict, fmus: list[FMUComponent]) -> dict:
    """Block options given as ``{ from = "fmu.output" }`` take that FMU output's value at the start
    (a constant the model declares, such as the conditioning's sensitivity to the ADC)."""
    out = dict(options)
    for key, value in options.items():
        if not (isinstance(value, dict) and set(value) == {"from"}):
            continue
        ep = Endpoint.parse(value["from"])
        fmu = next((c for c in fmus if c.name == ep.component), None)
        if fmu is None:
            raise ConfigError(f"components.{block}.options.{key}: {ep.component!r} is not an FMU of the system")
        port = fmu.port(ep.port, "output")
        unknown = next(u for u in fmu.model_description.outputs if u.variable.valueReference == port.value_reference)
        if unknown.dependencies != []:  # declared to depend on no state and no input
            raise ConfigError(f"components.{block}.options.{key}: {ep} is not a constant of the model")
        inst = fmu.instantiate("me" if fmu.model_exchange is not None else "cs")
        try:
            out[key] = float(inst.call("getReal", [port.value_reference])[0])
        finally:
            inst.free()
    return out


def _wire(system: System, idx: _Index) -> Wiring:
    w = Wiring(block_inputs={b: {} for b in idx.blocks})
    driven: set[Endpoint] = set()
    for src, dst in system.connections:
        su, du = idx.unit(src, "output"), idx.unit(dst, "input")
        if su != du:
            raise ConfigError(f"unit mismatch on connection {src} -> {dst}: {su or 'no unit'} into {du or 'no unit'}")
        if dst in driven:
            raise ConfigError(f"{dst} is driven by more than one connection")
        driven.add(dst)
        pair = (idx.kind(src), idx.kind(dst))
        if pair == ("fmu", "fmu"):
            w.links.append(
                (
                    idx.fmu_index[src.component],
                    idx.fmu(src).port(src.port, "output").value_reference,
                    idx.fmu_index[dst.component],
                    idx.fmu(dst).port(dst.port, "input").value_reference,
                )
            )
        elif pair == ("fmu", "adc"):
            w.adc_channels[dst.port] = src
        elif pair == ("fmu", "encoder"):
            w.encoder_channels[dst.port] = src
        elif pair == ("block", "dac"):
            w.dac_driver[dst.port] = src
        elif pair == ("dac", "fmu"):
            w.dac_targets.append(
                (idx.fmu_index[dst.component], idx.fmu(dst).port(dst.port, "input").value_reference, src.port)
            )
        elif pair in (("adc", "block"), ("encoder", "block"), ("block", "block")):
            w.block_inputs[dst.component][dst.port] = src
        else:
            raise ConfigError(
                f"connection {src} -> {dst} is not allowed: FMUs and blocks meet only through the "
                "DAQ (fmu -> adc/encoder -> block -> dac -> fmu)"
            )
    for _, _, ch in w.dac_targets:
        if ch not in w.dac_driver:
            raise ConfigError(f"DAC channel dac.{ch} drives an FMU but no block drives it")
    for b, blk in idx.blocks.items():
        missing = set(blk.inputs) - set(w.block_inputs[b])
        if missing:
            raise ConfigError(f"block {b!r}: input(s) {', '.join(sorted(missing))} not connected")
        for ep in w.block_inputs[b].values():
            channels = {"adc": w.adc_channels, "encoder": w.encoder_channels}.get(ep.component)
            if channels is not None and ep.port not in channels:
                raise ConfigError(f"{ep} feeds block {b!r} but no FMU output is connected to it")
    return w


def _block_structure(blocks: dict[str, Block], w: Wiring) -> tuple[list[str], list[str], list[str], int]:
    """Topological block order, the command blocks (sources, not fed by measurements), the
    controllers (closing a loop through the DAC), and the loop's chunk length in DAQ periods
    (the smallest controller latency; 1 without a loop)."""
    order: list[str] = []
    state: dict[str, int] = {}  # 1 while visited, 2 when placed

    def visit(b: str) -> None:
        if state.get(b) == 1:
            raise ConfigError(f"blocks form an algebraic loop through {b!r}")
        if state.get(b) == 2:
            return
        state[b] = 1
        for ep in w.block_inputs[b].values():
            if ep.component in blocks:
                visit(ep.component)
        state[b] = 2
        order.append(b)

    for b in blocks:
        visit(b)
    measured: set[str] = set()
    for b in order:
        if any(ep.component in ("adc", "encoder") or ep.component in measured for ep in w.block_inputs[b].values()):
            measured.add(b)
    drivers = {ep.component for ep in w.dac_driver.values()}
    controllers = [b for b in order if isinstance(blocks[b], Controller)]
    for b in order:
        if b in measured and b in drivers and b not in controllers:
            raise ConfigError(
                f"block {b!r} is fed by measurements and drives the DAC, so it closes a loop, but it is not a "
                "controller (a tendonvib.cosim.blocks.Controller decides its commands before it sees the measurements)"
            )
        for ep in w.block_inputs[b].values():
            if ep.component in controllers:
                raise ConfigError(
                    f"controller {ep.component!r} feeds block {b!r}; controller outputs drive the DAC only"
                )
    latency = min((int(blocks[b].latency) for b in controllers), default=1)
    sources = [b for b in order if b not in measured and b not in controllers]
    return order, sources, controllers, max(latency, 1)


def _probes_and_record(system: System, idx: _Index, w: Wiring, dac_channels) -> tuple[list[Endpoint], dict[str, str]]:
    """The FMU outputs to probe and each record's unit: the one that follows from its source's
    unit (the FMU variable's, the block port's, the DAQ channel's) and its scale, checked by
    :meth:`RecordSpec.unit_from`, so that a record whose unit and scale do not fit (a source in m
    recorded with ``scale = 1.0, unit = "mm"``, an unknown unit) is refused, naming it, before
    the run."""
    probes: list[Endpoint] = []
    for ep in [*w.adc_channels.values(), *w.encoder_channels.values()]:
        if ep not in probes:
            probes.append(ep)
    units = {"time_s": "s"}
    for name, spec in system.record.items():
        k = idx.kind(spec.source)
        channels = {"dac": dac_channels, "adc": w.adc_channels, "encoder": w.encoder_channels}.get(k)
        if channels is not None and spec.source.port not in channels:
            raise ConfigError(f"record.{name}: there is no {k} channel {spec.source.port!r}")
        if k == "fmu" and spec.source not in probes:
            probes.append(spec.source)
        units[name] = spec.unit_from(idx.unit(spec.source, "output"))  # refused unless unit and scale fit
    return probes, units


def _noise(system: System, idx: _Index, w: Wiring) -> tuple[list[tuple[int, int, int]], np.ndarray]:
    targets: list[tuple[int, int, int]] = []
    sigma: list[float] = []
    link_dsts = {(dst, dst_vr) for _, _, dst, dst_vr in w.links}
    for ep, density in system.noise.items():
        if idx.kind(ep) != "fmu":
            raise ConfigError(f"noise on {ep}: noise is added to FMU inputs only")
        comp, vr = idx.fmu_index[ep.component], idx.fmu(ep).port(ep.port, "input").value_reference
        if (comp, vr) not in link_dsts:
            raise ConfigError(f"noise on {ep}: the input must be fed by an FMU output")
        targets.append((comp, vr, len(targets)))
        sigma.append(density * math.sqrt((1.0 / system.physics_step_s) / 2.0))  # white: density sqrt(f_phys / 2)
    return targets, np.array(sigma)


def _linear_models(fmus: list[FMUComponent], topo: coupling.Topology) -> list[tuple] | None:
    """Each FMU's (A, B, C, D) at its start point over the topology's inputs and outputs, or
    None if one of them has no Model Exchange interface."""
    if any(c.model_exchange is None for c in fmus):
        return None
    models = []
    for i, comp in enumerate(fmus):
        inst = comp.instantiate("me")
        try:
            models.append(inst.jacobian(topo.in_vrs[i], topo.out_vrs[i]))
        finally:
            inst.free()
    return models


def _feedthrough(comp: FMUComponent, topo: coupling.Topology, i: int, D: np.ndarray) -> dict[int, list[int]]:
    """Input VRs each needed output of FMU ``i`` depends on directly: from its model structure, or,
    where that does not say, from the nonzero entries of its feedthrough matrix D."""
    deps = {}
    for k, vr in enumerate(topo.out_vrs[i]):
        declared = comp.output_dependencies(vr)
        deps[vr] = declared if declared is not None else [topo.in_vrs[i][j] for j in np.flatnonzero(D[k])]
    return deps


def _couple(system: System, fmus: list[FMUComponent], w: Wiring, probes, noise_targets, dac_channels) -> Coupled:
    idx = {c.name: i for i, c in enumerate(fmus)}
    topo = coupling.Topology.build(
        len(fmus),
        w.links,
        [(comp, vr, dac_channels.index(ch)) for comp, vr, ch in w.dac_targets],
        noise_targets,
        [(idx[ep.component], fmus[idx[ep.component]].port(ep.port, "output").value_reference) for ep in probes],
    )
    names = [c.name for c in fmus]
    h = system.physics_step_s
    models = _linear_models(fmus, topo)
    if system.coupling == "explicit":
        if models is not None:
            coupling.check_stable(coupling.coupled_jacobian(topo, models), names)
            coupling.check_explicit_step(topo, models, h, names)
        else:
            coupling.log.warning("the explicit coupling's stability cannot be checked: an FMU has no Model Exchange")
        if system.start != "rest":
            raise ConfigError('physics.start = "equilibrium" needs physics.coupling = "exact"')
        return Coupled(fmus, topo, "explicit", h)
    if models is None:
        bad = next(c for c in fmus if c.model_exchange is None)
        raise ConfigError(
            f"component {bad.name!r} ({bad.path.name}) has no Model Exchange interface, which the exact coupling "
            'needs; set physics.coupling = "explicit"'
        )
    J = coupling.coupled_jacobian(topo, models)
    coupling.check_stable(J, names)
    deps = [_feedthrough(comp, topo, i, models[i][3]) for i, comp in enumerate(fmus)]
    stages = coupling.evaluation_schedule(topo, deps, names)
    return Coupled(fmus, topo, "exact", h, stages, coupling.exponential_propagator(J, h), J, system.start)


def _changes(system: System, fmus: list[FMUComponent]) -> list[tuple[int, list[tuple[int, int, float]]]]:
    """Each parameter change as (first DAQ instant, [(FMU index, value reference, value)]), checked
    against the FMU: a tunable parameter, within its declared range."""
    index = {c.name: i for i, c in enumerate(fmus)}
    out = []
    for change in system.changes:
        values = []
        for (comp, name), value in change.parameters.items():
            if comp not in index:
                raise ConfigError(f"changes: {comp!r} is not an FMU component of the system (FMUs: {', '.join(index)})")
            fmu = fmus[index[comp]]
            checked = FMUComponent(comp, fmu.path, {name: value}).parameters[name]  # name, range
            variable = fmu.variables[name]
            if variable.variability not in ("tunable", None):
                raise ConfigError(f"changes: parameter {comp}.{name} is not tunable during a run")
            values.append((index[comp], variable.valueReference, checked))
        out.append((int(math.ceil(change.at_s * system.daq_rate_hz - 1e-9)), values))
    return out


def plan(system: System) -> Plan:
    """Check a system completely, before anything runs or is written.

    Parameters
    ----------
    system : System
        From :func:`tendonvib.cosim.system.load_system` or :func:`~tendonvib.cosim.system.parse_system`.

    Returns
    -------
    Plan
        The wired, checked system, with its FMUs built or read.

    Raises
    ------
    ConfigError, FMUError, ModelicaExportError, SimulationError
        For an unknown component or port (with the nearest name), a unit mismatch, an FMU
        that is missing, unsafe or corrupt, a parameter outside the range its FMU declares,
        an unstable coupling or plant, an algebraic loop, ...
    """
    fmus, blocks = _components(system)
    idx = _Index(fmus, blocks)
    w = _wire(system, idx)
    order, sources, controllers, latency = _block_structure(blocks, w)
    dac_channels = sorted(set(w.dac_driver) | {ch for _, _, ch in w.dac_targets})
    probes, record_units = _probes_and_record(system, idx, w, dac_channels)
    noise_targets, sigma = _noise(system, idx, w)
    coupled = _couple(system, fmus, w, probes, noise_targets, dac_channels)
    changes = _changes(system, fmus)
    return Plan(
        system, fmus, blocks, w, order, sources, controllers, latency, dac_channels, probes, sigma, record_units,
        coupled, changes,
    )  # fmt: skip
