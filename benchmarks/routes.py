"""The project's own routes and the C floor.

* the full experiment through :func:`tendonvib.cosim.master.simulate`, as ``tendonvib run``
  runs it (plan, FMU instances, DAQ, digital chain, HDF5 file), with the stiff rod and the
  exact coupling, and with the 337 Hz rod and the explicit coupling;
* the same experiment on a drawn rig (``--rig 3``): the ideal rig's run plus the rig's offsets,
  drifts and noise sources at the ADC (:class:`tendonvib.cosim.imperfections.RigNoise`);
* the same experiment through the project's per-step Python engine (``engine="fmpy"``);
* the compiled engine alone on the same commands, without the DAQ and the file (where the
  time goes);
* the C floor (:class:`~benchmarks.floor.Floor`, ``benchmarks/floor.c``): Co-Simulation
  ``fmi2DoStep`` of the same FMUs at the 50 µs macro step, Gauss-Seidel in the listed order, a
  constant command, nothing sampled.

Plain Co-Simulation exchange at 50 µs is unstable with the stiff rod (it diverges after about
6700 steps at a 1 V command), so the floor on the stiff rod's FMUs runs from rest with a zero
command: the calls and the arithmetic are those of any other input, and there is nothing for
the instability to grow from. The FMUs' cost does depend a little on the trajectory (the
slide's smoothed Coulomb term evaluates tanh, which is free at zero), so the floor is also
timed on the 337 Hz rod at a 1 V command, where the exchange is stable.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from benchmarks.floor import Floor
from benchmarks.systems import old_rod_system, stiff_system
from benchmarks.timing import MACRO_STEP_S, Stopwatch
from tendonvib.cosim.master import simulate
from tendonvib.cosim.plan import plan
from tendonvib.errors import FMUError


def time_experiment(system, engine: str = "compiled") -> float:
    """Wall time of the full experiment streamed to an HDF5 file in a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="tendonvib-bench-") as tmp, Stopwatch() as w:
        simulate(system, out=Path(tmp) / "run.h5", engine=engine)
    return w.s


def multisine_commands(p, n_steps: int) -> np.ndarray:
    """The experiment's source sampled on the physics grid, as DAC commands (n_steps, 1)."""
    t = np.arange(n_steps) * p.system.physics_step_s
    source = p.blocks[p.sources[0]]
    port = next(iter(source.outputs))
    return np.asarray(source.process(t, {})[port], dtype=float)[:, None]


def time_engine_alone(duration_s: float) -> float:
    """The compiled engine (exact coupling) over the experiment's commands in 1-s chunks, with
    no DAQ, no blocks after the source and no file; the plan and the instances are not timed."""
    p = plan(stiff_system(duration_s))
    n = int(round(duration_s / p.system.physics_step_s))
    commands = multisine_commands(p, n)
    chunk = int(round(1.0 / p.system.physics_step_s))
    with p.make_engine("compiled") as engine, Stopwatch() as w:
        for k0 in range(0, n, chunk):
            engine.advance(commands[k0 : k0 + chunk], np.ones(min(chunk, n - k0), dtype=np.int64))
    return w.s


def time_floor(duration_s: float, rod: str = "stiff", command: float = 0.0) -> tuple[float, int]:
    """Wall time of the C floor over ``duration_s`` (instantiation not timed) and the steps run."""
    p = plan(stiff_system(duration_s) if rod == "stiff" else old_rod_system(duration_s))
    n = int(round(duration_s / MACRO_STEP_S))
    with Floor(p) as floor, Stopwatch() as w:
        floor.run(n, command)
    return w.s, n


def floor_divergence(max_steps: int = 20_000, command: float = 1.0) -> int | None:
    """The number of floor steps the stiff rod survives at ``command`` (None: all of them),
    found by bisection on fresh instances (the floor always starts at t = 0)."""
    p = plan(stiff_system(max_steps * MACRO_STEP_S))

    def survives(n: int) -> bool:
        with Floor(p) as floor:
            try:
                floor.run(n, command)
            except FMUError:  # the FMU refuses a non-finite state: diverged
                return False
        return True

    if survives(max_steps):
        return None
    lo, hi = 0, max_steps
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if survives(mid) else (lo, mid)
    return lo
