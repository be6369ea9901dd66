"""The co-simulation master: two time bases, the DAQ, Python blocks and the result file.

Time bases
    The physics grid has the fixed step ``h`` (``physics.step_s``, default 50 us). DAQ
    instant ``k`` (nominal time ``k / rate``) is taken at grid index
    ``n_k = floor(k / (rate h) + 1/2)``, the nearest grid point, computed from ``k`` (no
    accumulated error). The sampling-time error is therefore at most ``h / 2`` (25 us), and
    zero when ``1 / rate`` is a multiple of ``h``, as for 20 000, 1000, 500, 200, 100 and 50 Hz
    at 50 us. At 66.7 Hz the period is 299.85 steps: instants fall 299 or 300 steps apart,
    each within 25 us of its nominal time, and ``time_s`` records the true instant ``n_k h``.
    (The paper's "66.7 Hz" is most likely QuaRC's sample time of 15 ms = 300 steps exactly;
    give ``rate_hz = 66.66666666666667`` for that.)

Order at DAQ instant k
    1. the ADC and encoder sample the FMU outputs at ``n_k h``;
    2. the blocks process that sample;
    3. the block outputs reach the DAC and drive the FMU inputs from instant ``k + 1`` on
       (one period of computation delay, as in a real-time loop), held until ``k + 2``.
    ``command_V``-style channels record the DAC value applied over ``[t_k, t_k+1)``.

Block stepping
    When no block fed by the ADC or encoder drives the DAC (open loop), the master evaluates
    the command blocks for a whole chunk of instants, lets the physics engine run the chunk in
    one call, and then runs the measurement blocks on the chunk. Closed-loop systems run chunks
    of one instant. Both give the same numbers; a compiled engine slots in behind the same
    ``advance(commands, steps, noise)`` call.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

import tendonvib
from tendonvib.cosim import daq
from tendonvib.cosim.blocks import Block, make_block
from tendonvib.cosim.compiled import CEngine
from tendonvib.cosim.engine import FMPyEngine, Link, Terminal, joint_frequency
from tendonvib.cosim.fmu_component import FMUComponent, FMUError
from tendonvib.cosim.recorder import Recorder
from tendonvib.cosim.system import ConfigError, Endpoint, System

#: Largest joint frequency times physics step. Measured for this scheme: unstable above
#: w h = 0.40 with an undamped joint (0.53 with the nominal joint damping), at the nominal
#: mass ratio and at a ratio of 2.8; 0.35 leaves a margin.
JOINT_STEP_LIMIT = 0.35
CHUNK_S = 1.0  # simulated seconds per open-loop chunk
ENGINES = {"compiled": CEngine, "fmpy": FMPyEngine}
ENGINES = {"compiled": CEngine, "fmpy": FMPyEngine}


@dataclass
class Plan:
    """A checked, ready-to-run system."""

    system: System
    fmus: list[FMUComponent]
    blocks: dict[str, Block]
    block_order: list[str]
    links: list[Link]
    dac_channels: list[str]
    dac_driver: dict[str, Endpoint]
    dac_targets: list[Terminal]
    dac_target_channel: list[int]
    probes: list[Endpoint]
    adc_channels: dict[str, Endpoint]
    encoder_channels: dict[str, Endpoint]
    block_inputs: dict[str, dict[str, Endpoint]]
    noise_targets: list[Terminal]
    noise_sigma: np.ndarray
    record_units: dict[str, str]
    closed_loop: bool
    command_blocks: list[str] = field(default_factory=list)

    def probe_terminals(self) -> list[Terminal]:
        """The probes as (FMU index, value reference), in probe order."""
        index = {c.name: i for i, c in enumerate(self.fmus)}
        return [
            Terminal(index[ep.component], self.fmus[index[ep.component]].port(ep.port, "output").value_reference)
            for ep in self.probes
        ]

    def make_engine(self, engine: str = "compiled"):
        """The physics engine of this plan: ``"compiled"`` (C core) or ``"fmpy"`` (per step)."""
        if engine not in ENGINES:
            raise ConfigError(f"unknown engine {engine!r} (known: {', '.join(ENGINES)})")
        return ENGINES[engine](
            self.fmus,
            self.links,
            self.dac_targets,
            self.noise_targets,
            self.probe_terminals(),
            self.system.physics_step_s,
        )


def _versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "tendonvib": tendonvib.__version__}
    for pkg in ("fmpy", "numpy", "scipy", "casadi", "pymoca", "control", "h5py"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out


def plan(system: System) -> Plan:
    """Check a system completely, before anything runs or is written.

    Raises
    ------
    ConfigError, FMUError, ModelicaExportError
        For an unknown component or port, a unit mismatch, an FMU that is missing or unsafe,
        a physics step too large for the joint, a DAQ rate above the physics rate, ...
    """
    from tendonvib.fmus import build_fmu

    fmus: list[FMUComponent] = []
    index: dict[str, int] = {}
    blocks: dict[str, Block] = {}
    for name, spec in system.components.items():
        if spec.is_fmu:
            path = Path(spec.fmu_file) if spec.fmu_file else build_fmu(spec.fmu)
            if not path.is_file():
                raise FMUError(f"component {name!r}: FMU file {path} does not exist")
            index[name] = len(fmus)
            fmus.append(FMUComponent(name, path, spec.parameters))
        else:
            blocks[name] = make_block(name, spec.block, system.daq_rate_hz, spec.options)

    def kind(ep: Endpoint) -> str:
        if ep.component in index:
            return "fmu"
        if ep.component in blocks:
            return "block"
        if ep.component in ("dac", "adc", "encoder"):
            return ep.component
        raise ConfigError(
            f"unknown component {ep.component!r} in {ep} (known: "
            f"{', '.join([*index, *blocks, 'dac', 'adc', 'encoder'])})"
        )

    def port_unit(ep: Endpoint, causality: str) -> str:
        """Unit of an endpoint used as an 'input' or an 'output'; unknown ports are errors."""
        k = kind(ep)
        if k == "fmu":
            return fmus[index[ep.component]].port(ep.port, causality).unit
        if k == "block":
            ports = blocks[ep.component].inputs if causality == "input" else blocks[ep.component].outputs
            if ep.port not in ports:
                raise ConfigError(
                    f"block {ep.component!r} has no {causality} {ep.port!r} "
                    f"({causality}s: {', '.join(ports) or 'none'})"
                )
            return ports[ep.port]
        return "m" if k == "encoder" else "V"

    links, dac_driver, dac_targets, dac_target_channel = [], {}, [], []
    adc_channels, encoder_channels = {}, {}
    block_inputs: dict[str, dict[str, Endpoint]] = {b: {} for b in blocks}
    driven: set[Endpoint] = set()
    for src, dst in system.connections:
        su, du = port_unit(src, "output"), port_unit(dst, "input")
        if su != du:
            raise ConfigError(f"unit mismatch on connection {src} -> {dst}: {su or 'no unit'} into {du or 'no unit'}")
        if dst in driven:
            raise ConfigError(f"{dst} is driven by more than one connection")
        driven.add(dst)
        pair = (kind(src), kind(dst))
        if pair == ("fmu", "fmu"):
            s, d = fmus[index[src.component]], fmus[index[dst.component]]
            links.append(
                Link(
                    index[src.component],
                    s.port(src.port, "output").value_reference,
                    index[dst.component],
                    d.port(dst.port, "input").value_reference,
                )
            )
        elif pair == ("fmu", "adc"):
            adc_channels[dst.port] = src
        elif pair == ("fmu", "encoder"):
            encoder_channels[dst.port] = src
        elif pair == ("block", "dac"):
            dac_driver[dst.port] = src
        elif pair == ("dac", "fmu"):
            d = fmus[index[dst.component]]
            dac_targets.append(Terminal(index[dst.component], d.port(dst.port, "input").value_reference))
            dac_target_channel.append(src.port)
        elif pair in (("adc", "block"), ("encoder", "block"), ("block", "block")):
            block_inputs[dst.component][dst.port] = src
        else:
            raise ConfigError(
                f"connection {src} -> {dst} is not allowed: FMUs and blocks meet only through the "
                "DAQ (fmu -> adc/encoder -> block -> dac -> fmu)"
            )
    dac_channels = sorted(set(dac_driver) | set(dac_target_channel))
    for ch in dac_channels:
        if ch not in dac_driver:
            raise ConfigError(f"DAC channel dac.{ch} drives an FMU but no block drives it")
    for b, blk in blocks.items():
        missing = set(blk.inputs) - set(block_inputs[b])
        if missing:
            raise ConfigError(f"block {b!r}: input(s) {', '.join(sorted(missing))} not connected")
        for ep in block_inputs[b].values():
            if ep.component == "adc" and ep.port not in adc_channels:
                raise ConfigError(f"{ep} feeds block {b!r} but no FMU output is connected to it")
            if ep.component == "encoder" and ep.port not in encoder_channels:
                raise ConfigError(f"{ep} feeds block {b!r} but no FMU output is connected to it")

    # block order (topological) and loop structure
    order, state = [], {}

    def visit(b: str) -> None:
        if state.get(b) == 1:
            raise ConfigError(f"blocks form an algebraic loop through {b!r}")
        if state.get(b) == 2:
            return
        state[b] = 1
        for ep in block_inputs[b].values():
            if ep.component in blocks:
                visit(ep.component)
        state[b] = 2
        order.append(b)

    for b in blocks:
        visit(b)

    measured: set[str] = set()
    for b in order:
        if any(ep.component in ("adc", "encoder") or ep.component in measured for ep in block_inputs[b].values()):
            measured.add(b)
    closed_loop = any(dac_driver[ch].component in measured for ch in dac_driver)
    command_blocks = [b for b in order if b not in measured]

    # noise
    noise_targets, sigma = [], []
    fs_phys = 1.0 / system.physics_step_s
    link_dsts = {(lk.dst, lk.dst_vr) for lk in links}
    for ep, density in system.noise.items():
        if kind(ep) != "fmu":
            raise ConfigError(f"noise on {ep}: noise is added to FMU inputs only")
        comp = index[ep.component]
        vr = fmus[comp].port(ep.port, "input").value_reference
        if (comp, vr) not in link_dsts:
            raise ConfigError(f"noise on {ep}: the input must be fed by an FMU output")
        noise_targets.append(Terminal(comp, vr))
        sigma.append(density * math.sqrt(fs_phys / 2.0))

    # probes: FMU outputs sampled at DAQ instants
    probes: list[Endpoint] = []

    def probe(ep: Endpoint) -> None:
        if ep not in probes:
            probes.append(ep)

    for ep in [*adc_channels.values(), *encoder_channels.values()]:
        probe(ep)
    record_units = {"time_s": "s"}
    for name, spec in system.record.items():
        k = kind(spec.source)
        channels = {"dac": dac_channels, "adc": adc_channels, "encoder": encoder_channels}.get(k)
        if channels is not None and spec.source.port not in channels:
            raise ConfigError(f"record.{name}: there is no {k} channel {spec.source.port!r}")
        if k == "fmu":
            probe(spec.source)
        record_units[name] = spec.unit if spec.unit is not None else port_unit(spec.source, "output")

    _check_joints(system, fmus, links)
    return Plan(
        system,
        fmus,
        blocks,
        order,
        links,
        dac_channels,
        dac_driver,
        dac_targets,
        [dac_channels.index(c) for c in dac_target_channel],
        probes,
        adc_channels,
        encoder_channels,
        block_inputs,
        noise_targets,
        np.array(sigma),
        record_units,
        closed_loop,
        command_blocks,
    )


def _check_joints(system: System, fmus: list[FMUComponent], links: list[Link]) -> None:
    """Refuse a physics step too large for a compliant joint between two FMUs (the rod).

    A joint is an FMU with a ``k_joint`` and an ``m_slide`` parameter whose output is fed back
    to an FMU with ``m_cone``; its frequency is sqrt(k_joint (1/m_cone + 1/m_slide)).
    """
    h = system.physics_step_s
    for lk in links:
        slide, cone = fmus[lk.src], fmus[lk.dst]
        if lk.averaged or "k_joint" not in slide.start_values or "m_cone" not in cone.start_values:
            continue
        w = joint_frequency(slide.start_values["k_joint"], cone.start_values["m_cone"], slide.start_values["m_slide"])
        if w * h > JOINT_STEP_LIMIT:
            raise ConfigError(
                f"physics.step_s = {h:g} s is too large for the joint between {cone.name!r} and {slide.name!r}: "
                f"its frequency is {w / (2 * np.pi):.0f} Hz and the coupling is stable only for "
                f"w h <= {JOINT_STEP_LIMIT}, i.e. step_s <= {JOINT_STEP_LIMIT / w:.3g} s"
            )


def daq_grid(rate_hz: float, step_s: float, k: np.ndarray) -> np.ndarray:
    """Physics grid index of DAQ instants ``k``: the nearest grid point to ``k / rate_hz``."""
    return np.floor(np.asarray(k, dtype=np.float64) / (rate_hz * step_s) + 0.5).astype(np.int64)


@dataclass
class RunResult:
    """What :func:`simulate` returns: the channels (if kept), their units and the file."""

    channels: dict[str, np.ndarray]
    units: dict[str, str]
    path: Path | None
    system: System
    wall_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]


def simulate(
    system: System,
    out: Path | str | None = None,
    progress: bool = False,
    keep: bool | None = None,
    engine: str = "compiled",
    resume: bool = False,
    checkpoint_s: float = 10.0,
) -> RunResult:
    """Run a system.

    Parameters
    ----------
    system : System
        From :func:`tendonvib.cosim.system.load_system`.
    out : path, optional
        HDF5 result file, streamed in blocks and renamed into place when complete.
    progress : bool
        Show a progress bar (tqdm; works in notebooks too).
    keep : bool, optional
        Keep the channels in memory (default: when there is no ``out`` file).
    engine : str
        ``"compiled"`` (default): blocks of DAQ periods stepped by the C core
        (:class:`~tendonvib.cosim.compiled.CEngine`); ``"fmpy"``: the per-step path through
        fmpy's public API (:class:`~tendonvib.cosim.engine.FMPyEngine`). Identical results.
    resume : bool
        Continue an interrupted run of the same system from the last checkpoint in
        ``out``'s ``.partial`` file (a fresh start if there is none).
    checkpoint_s : float
        Simulated seconds between checkpoints of a run written to ``out``. An interrupted
        run (Ctrl-C) keeps its ``.partial`` file for ``resume``; a failed one leaves nothing.

    Returns
    -------
    RunResult
    """
    p = plan(system)
    s = system
    keep = out is None if keep is None else keep
    stepper = p.make_engine(engine)
    adc_conv = daq.adc(s.adc_bits, s.adc_range_V)
    dac_conv = daq.dac(s.dac_bits, s.dac_range_V)
    seeds = np.random.SeedSequence(s.seed).spawn(2)
    noise_rng, adc_rng = np.random.default_rng(seeds[0]), np.random.default_rng(seeds[1])

    n_instants = int(math.floor(s.duration_s * s.daq_rate_hz + 1e-9))
    chunk = 1 if p.closed_loop else max(1, int(round(CHUNK_S * s.daq_rate_hz)))
    recorder = None
    if out is not None:
        attrs = {
            "config": s.config,
            "fmu_sha256": {c.name: c.sha256 for c in p.fmus},
            "seed": s.seed,
            "versions": _versions(),
            "daq_rate_hz": s.daq_rate_hz,
            "physics_step_s": s.physics_step_s,
            "closed_loop": p.closed_loop,
        }
        recorder = Recorder(Path(out), p.record_units, attrs, resume=resume)
    kept = {name: [] for name in p.record_units}
    last_command = np.zeros(len(p.dac_channels))
    bar = None
    t_wall = time.perf_counter()
    start_k = 0
    checkpoint_every = max(1, int(round(checkpoint_s * s.daq_rate_hz / chunk)))
    try:
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=round(s.duration_s, 3),
                unit="s",
                desc=s.name,
                leave=False,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]",
            )
        stepper.start()
        if recorder is not None and recorder.checkpoint is not None:
            state = recorder.checkpoint
            stepper.set_state(state["engine"])
            for b, blk_state in state["blocks"].items():
                p.blocks[b].set_state(blk_state)
            noise_rng.bit_generator.state, adc_rng.bit_generator.state = state["rngs"]
            last_command, start_k = state["last_command"], state["next_k"]
            if bar is not None:
                bar.update(round(start_k / s.daq_rate_hz, 6))
        for number, k0 in enumerate(range(start_k, n_instants, chunk)):
            k = np.arange(k0, min(k0 + chunk, n_instants))
            grid = daq_grid(s.daq_rate_hz, s.physics_step_s, np.append(k, k[-1] + 1))
            t = grid[:-1] * s.physics_step_s
            outputs: dict[str, dict[str, np.ndarray]] = {}
            for b in p.command_blocks if not p.closed_loop else []:
                outputs[b] = p.blocks[b].process(t, _inputs(p, b, outputs, {}, {}))
            if p.closed_loop:
                applied = last_command[None, :].repeat(len(k), axis=0)
            else:
                commands = _commands(p, outputs, dac_conv, len(k))
                applied = np.vstack([last_command[None, :], commands[:-1]])
                last_command = commands[-1]
            noise = None
            if len(p.noise_targets):
                noise = noise_rng.standard_normal((int(grid[-1] - grid[0]), len(p.noise_targets))) * p.noise_sigma
            samples = stepper.advance(applied[:, p.dac_target_channel], np.diff(grid), noise)
            probe_values = {ep: samples[:, j] for j, ep in enumerate(p.probes)}
            adc_values = {}
            for ch, ep in p.adc_channels.items():
                v = probe_values[ep]
                if s.adc_noise_V > 0:
                    v = v + adc_rng.standard_normal(len(v)) * s.adc_noise_V
                adc_values[ch] = adc_conv.convert(v)
            enc_values = {
                ch: daq.encoder_counts(probe_values[ep], s.encoder_resolution_m)
                for ch, ep in p.encoder_channels.items()
            }
            for b in p.block_order if p.closed_loop else [b for b in p.block_order if b not in p.command_blocks]:
                outputs[b] = p.blocks[b].process(t, _inputs(p, b, outputs, adc_values, enc_values))
            if p.closed_loop:
                last_command = _commands(p, outputs, dac_conv, len(k))[-1]
            block = {"time_s": t}
            for name, spec in s.record.items():
                src = spec.source
                if src.component == "dac":
                    values = applied[:, p.dac_channels.index(src.port)]
                elif src.component == "adc":
                    values = adc_values[src.port]
                elif src.component == "encoder":
                    values = enc_values[src.port]
                elif src.component in p.blocks:
                    values = outputs[src.component][src.port]
                else:
                    values = probe_values[src]
                block[name] = np.asarray(values, dtype=float) * spec.scale
            if recorder is not None:
                recorder.append(block)
            if keep:
                for name in kept:
                    kept[name].append(block[name])
            if bar is not None:
                bar.update(round(len(k) / s.daq_rate_hz, 6))
            if recorder is not None and (number + 1) % checkpoint_every == 0 and k[-1] + 1 < n_instants:
                recorder.save_checkpoint(
                    {
                        "engine": stepper.get_state(),
                        "blocks": {b: blk.state() for b, blk in p.blocks.items()},
                        "rngs": (noise_rng.bit_generator.state, adc_rng.bit_generator.state),
                        "last_command": last_command.copy(),
                        "next_k": int(k[-1] + 1),
                    }
                )
        path = recorder.close() if recorder is not None else None
    except KeyboardInterrupt:
        if recorder is not None:
            recorder.abort(keep=True)
        raise
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    finally:
        stepper.close()
        if bar is not None:
            bar.close()
    channels = {name: np.concatenate(parts) if parts else np.zeros(0) for name, parts in kept.items()} if keep else {}
    return RunResult(channels, p.record_units, path, s, time.perf_counter() - t_wall)


def _inputs(p: Plan, b: str, outputs, adc_values, enc_values) -> dict[str, np.ndarray]:
    values = {}
    for port, ep in p.block_inputs[b].items():
        if ep.component == "adc":
            values[port] = adc_values[ep.port]
        elif ep.component == "encoder":
            values[port] = enc_values[ep.port]
        else:
            values[port] = outputs[ep.component][ep.port]
    return values


def _commands(p: Plan, outputs, dac_conv: daq.Converter, n: int) -> np.ndarray:
    commands = np.zeros((n, len(p.dac_channels)))
    for c, ch in enumerate(p.dac_channels):
        ep = p.dac_driver[ch]
        commands[:, c] = dac_conv.convert(np.broadcast_to(outputs[ep.component][ep.port], (n,)))
    return commands
