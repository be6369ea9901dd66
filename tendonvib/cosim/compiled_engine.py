"""The compiled engine: :class:`CEngine` hands whole blocks of DAQ periods to a small C core
(``core/stepper.c``) that calls the FMUs' own fmi2 functions, with no Python in the loop.

The core is compiled with the same C compiler as the FMUs on first use and cached by the hash
of its source (``$TENDONVIB_CACHE/core``). It performs :class:`~tendonvib.cosim.fmpy_engine.FMPyEngine`'s
operations in the same order, so the two engines give the same numbers bit for bit.

Each call takes one context (:class:`_Context`, the C ``TvContext``: the FMUs, the scheme's
vectors and the chunk of DAQ periods, its fields' units documented in ``core/stepper.c``) and
returns a :class:`Status`: a failed fmi2 call becomes an :class:`~tendonvib.errors.FMUError`
naming the FMU, the function, the time and the fmi2 status; a NaN or infinite output or state
derivative a :class:`~tendonvib.errors.SimulationError` naming the variable and the time; a
context the core refuses a :class:`~tendonvib.errors.SimulationError` naming the field.
"""

from __future__ import annotations

import ctypes
import enum
import hashlib
import os
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import numpy as np

from tendonvib.cosim.coupling import LINK
from tendonvib.cosim.fmpy_engine import Coupled, FMPyEngine
from tendonvib.errors import FMUError, SimulationError

__all__ = ["CEngine", "Status"]

_SOURCE = Path(__file__).resolve().parent / "core" / "stepper.c"
_CFLAGS = ["-O2", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off", "-fvisibility=default"]
_I, _D, _LL, _P = ctypes.c_int, ctypes.c_double, ctypes.c_longlong, ctypes.c_void_p


class Status(enum.IntEnum):
    """What a call of the core returns (``TvStatus`` of ``core/stepper.c``)."""

    OK = 0  #: every DAQ period of the chunk was stepped
    FMI_FAILED = 1  #: an fmi2 function returned fmi2Discard, fmi2Error or fmi2Fatal
    NOT_FINITE = 2  #: an FMU output or state derivative is NaN or inf
    BAD_CONTEXT = 3  #: the context lacks what the scheme needs (a fault of this module, not of the FMUs)


#: The fmi2 function that failed (``TvFunction``), by its name without the ``fmi2`` prefix.
FUNCTIONS = {
    1: "setTime",
    2: "setContinuousStates",
    3: "setReal",
    4: "getReal",
    5: "getDerivatives",
    6: "doStep",
    7: "completedIntegratorStep",
}
#: What was not finite (``TvValueKind``), as :meth:`Coupled.describe_position` names it.
VALUE_KINDS = {0: "output", 1: "state"}


class _Unit(ctypes.Structure):
    """``TvUnit``: one FMU instance, its fmi2 functions and its place in the flat vectors."""

    _fields_ = [
        ("comp", _P),
        ("set_real", _P),
        ("get_real", _P),
        ("do_step", _P),
        ("set_time", _P),
        ("set_states", _P),
        ("get_derivatives", _P),
        ("completed", _P),
        ("in_vr", _P),
        ("out_vr", _P),
        ("n_in", _I),
        ("n_out", _I),
        ("in_off", _I),
        ("out_off", _I),
        ("nx", _I),
        ("x_off", _I),
    ]


class _Stage(ctypes.Structure):
    """``TvStage``: one stage of the exact scheme's evaluation pass."""

    _fields_ = [
        ("unit", _I),
        ("n_in", _I),
        ("n_out", _I),
        ("derivatives", _I),
        ("in_pos", _P),
        ("in_vr", _P),
        ("out_pos", _P),
        ("out_vr", _P),
    ]


class _Sources(ctypes.Structure):
    """``TvSources``: where each flat input comes from."""

    _fields_ = [("kind", _P), ("src", _P), ("noise", _P), ("averaged", _P)]


class _Error(ctypes.Structure):
    """``TvError``: why the core stopped."""

    _fields_ = [
        ("function", _I),
        ("fmi_status", _I),
        ("unit", _I),
        ("kind", _I),
        ("position", _I),
        ("value", _D),
        ("field", ctypes.c_char_p),
    ]


class _Context(ctypes.Structure):
    """``TvContext``: what one call steps (the fields' units are documented in ``core/stepper.c``)."""

    _fields_ = [
        ("n_units", _I),
        ("units", _P),
        ("sources", _P),
        ("n_stages", _I),
        ("stages", _P),
        ("n_x", _I),
        ("x", _P),
        ("f", _P),
        ("xt", _P),
        ("P_rows", _P),
        ("P_cols", _P),
        ("P_vals", _P),
        ("outputs", _P),
        ("values", _P),
        ("n_outputs", _I),
        ("prev", _P),
        ("old", _P),
        ("newv", _P),
        ("inputs", _P),
        ("n_dac", _I),
        ("commands", _P),
        ("steps", _P),
        ("n_periods", _LL),
        ("n_noise", _I),
        ("noise_values", _P),
        ("n_probes", _I),
        ("probe_pos", _P),
        ("samples", _P),
        ("step_index", _LL),
        ("h", _D),
        ("error", _Error),
    ]


def core_library() -> Path:
    """Path of the compiled core, built on first use."""
    from tendonvib.fmus import cache_dir

    digest = hashlib.sha256(_SOURCE.read_bytes() + " ".join(_CFLAGS).encode()).hexdigest()[:20]
    target = cache_dir().parent / "core" / digest / "libtvstepper.so"
    if target.is_file():
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".libtvstepper.", suffix=".so", dir=target.parent)
        os.close(fd)
    except OSError as exc:
        raise FMUError(f"cannot build the stepping core in {target.parent}: {exc.strerror or exc}") from None
    try:
        cmd = [os.environ.get("CC", "gcc"), *_CFLAGS, str(_SOURCE), "-o", tmp, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FMUError(f"cannot compile the stepping core: {proc.stderr.strip()[:1000]}")
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target


@cache
def _lib():
    lib = ctypes.CDLL(str(core_library()))
    for name in ("tv_advance_exact", "tv_advance_explicit"):
        getattr(lib, name).argtypes = [ctypes.POINTER(_Context)]
        getattr(lib, name).restype = ctypes.c_int
    return lib


def _addr(a: np.ndarray) -> int:
    """Address of an array's data, for a pointer field of a structure."""
    return a.ctypes.data


def _fn(inst, name: str) -> int | None:
    return ctypes.cast(getattr(inst.fmu.dll, name), ctypes.c_void_p).value


class CEngine(FMPyEngine):
    """Same interface and results as :class:`FMPyEngine`, stepping in compiled code.

    Parameters
    ----------
    coupled : Coupled
        The FMUs and their coupling.
    """

    def __init__(self, coupled: Coupled):
        super().__init__(coupled)
        topo = coupled.topology
        averaged = [
            int(topo.in_kind[p] == LINK and topo.unit_of_output(int(topo.in_src[p])) < topo.unit_of_input(p))
            for p in range(int(topo.in_off[-1]))
        ]
        self._arrays: dict[str, np.ndarray] = {
            "kind": np.ascontiguousarray(topo.in_kind, dtype=np.int32),
            "src": np.ascontiguousarray(topo.in_src, dtype=np.int32),
            "noise": np.ascontiguousarray(topo.in_noise, dtype=np.int32),
            "averaged": np.array(averaged, dtype=np.int32),
            "probes": np.ascontiguousarray(topo.probe_pos, dtype=np.int32),
            "in": np.zeros(max(int(topo.in_off[-1]), 1)),
            "f": np.zeros(max(len(self.x), 1)),
            "xt": np.zeros(max(len(self.x), 1)),
            "values": np.zeros(max(int(topo.in_off[-1]), int(topo.out_off[-1]), 1)),
        }
        self._propagator_changed()
        a = self._arrays
        self._sources = _Sources(_addr(a["kind"]), _addr(a["src"]), _addr(a["noise"]), _addr(a["averaged"]))
        self._vr = [
            (np.array(i, dtype=np.uint32), np.array(o, dtype=np.uint32))
            for i, o in zip(topo.in_vrs, topo.out_vrs, strict=True)
        ]
        self._stages: ctypes.Array[_Stage] | None = None
        self._stage_arrays = []
        if coupled.stages is not None:
            stages = []
            for g in coupled.stages:
                in_pos = np.array(g.inputs, dtype=np.int32)
                in_vr = np.array([topo.in_vrs[g.unit][p - topo.in_off[g.unit]] for p in g.inputs], dtype=np.uint32)
                out_pos = np.array(g.outputs, dtype=np.int32)
                out_vr = np.array([topo.out_vrs[g.unit][q - topo.out_off[g.unit]] for q in g.outputs], dtype=np.uint32)
                self._stage_arrays += [in_pos, in_vr, out_pos, out_vr]
                stages.append(
                    _Stage(
                        g.unit,
                        len(g.inputs),
                        len(g.outputs),
                        int(g.derivatives),
                        _addr(in_pos),
                        _addr(in_vr),
                        _addr(out_pos),
                        _addr(out_vr),
                    )
                )
            self._stages = (_Stage * max(len(stages), 1))(*stages)
        self._units: ctypes.Array[_Unit] | None = None  # set by start()

    def _propagator_changed(self) -> None:
        """The propagator's nonzero rows as CSR arrays for the core, in the order the Python engine adds them."""
        self._arrays["P_rows"] = np.cumsum([0] + [len(cols) for cols, _ in self._rows]).astype(np.int32)
        self._arrays["P_cols"] = np.array([j for cols, _ in self._rows for j in cols] or [0], dtype=np.int32)
        self._arrays["P_vals"] = np.array([v for _, vals in self._rows for v in vals] or [0.0], dtype=np.float64)

    def start(self) -> None:
        super().start()
        topo, x_off, exact = self.c.topology, self.c.x_off, self.c.scheme == "exact"
        units = []
        for i, inst in enumerate(self.instances):
            in_vr, out_vr = self._vr[i]
            me = ("fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep")
            units.append(
                _Unit(
                    inst.fmu.component,
                    _fn(inst, "fmi2SetReal"),
                    _fn(inst, "fmi2GetReal"),
                    None if exact else _fn(inst, "fmi2DoStep"),
                    *([_fn(inst, name) for name in me[:3]] if exact else [None] * 3),
                    _fn(inst, me[3]) if exact and inst.needs_completed_step else None,
                    _addr(in_vr),
                    _addr(out_vr),
                    len(in_vr),
                    len(out_vr),
                    int(topo.in_off[i]),
                    int(topo.out_off[i]),
                    int(x_off[i + 1] - x_off[i]),
                    int(x_off[i]),
                )
            )
        self._units = (_Unit * len(units))(*units)

    def advance(self, commands: np.ndarray, steps: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """:meth:`FMPyEngine.advance`, in the core: ``len(steps)`` DAQ periods in one call.

        Parameters
        ----------
        commands : array (n_periods, n_dac)
            DAC values held over each period, V.
        steps : int array (n_periods,)
            Physics steps in each period.
        noise : array (total_steps, n_noise), optional
            Additive noise per physics step and noisy input, in the input's unit.

        Returns
        -------
        array (n_periods, n_probes)
            The probed outputs at the start of each period (the DAQ instant).

        Raises
        ------
        FMUError
            If an fmi2 function fails (naming the FMU, the function, the time and the status).
        SimulationError
            For an output or state derivative that is not finite, or arrays of the wrong size.
        """
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        steps = np.ascontiguousarray(steps, dtype=np.int64)
        if noise is not None:
            noise = np.ascontiguousarray(noise, dtype=np.float64)
            if noise.shape[0] != int(steps.sum()):
                raise SimulationError(f"noise has {noise.shape[0]} rows for {int(steps.sum())} physics steps")
        if commands.shape[0] != len(steps):
            raise SimulationError(f"{commands.shape[0]} commands for {len(steps)} DAQ periods")
        samples = np.empty((len(steps), len(self._arrays["probes"])))
        ctx = self._context(commands, steps, noise, samples)
        advance = _lib().tv_advance_exact if self.c.scheme == "exact" else _lib().tv_advance_explicit
        status = advance(ctypes.byref(ctx))
        self.step_index = int(ctx.step_index)
        if status != Status.OK:
            self._raise(status, ctx.error)
        return samples

    def _context(self, commands: np.ndarray, steps: np.ndarray, noise, samples: np.ndarray) -> _Context:
        """The core's context for one chunk: the FMUs, the scheme's vectors (arrays of this engine,
        which outlive the call) and the chunk's commands, steps, noise and samples."""
        a, topo, probes = self._arrays, self.c.topology, self._arrays["probes"]
        assert self._units is not None  # started
        ctx = _Context(
            n_units=len(self._units), units=ctypes.cast(self._units, _P), sources=ctypes.addressof(self._sources),
            n_dac=commands.shape[1] if commands.ndim == 2 else 0, commands=_addr(commands), steps=_addr(steps),
            n_periods=len(steps), n_noise=0 if noise is None else noise.shape[1],
            noise_values=None if noise is None else _addr(noise), n_probes=len(probes), probe_pos=_addr(probes),
            samples=_addr(samples), step_index=self.step_index, h=self.h,
        )  # fmt: skip
        if self.c.scheme == "exact":
            assert self.c.stages is not None and self._stages is not None  # the exact scheme's
            ctx.n_stages, ctx.stages = len(self.c.stages), ctypes.cast(self._stages, _P)
            ctx.n_x, ctx.x, ctx.f, ctx.xt = len(self.x), _addr(self.x), _addr(a["f"]), _addr(a["xt"])
            ctx.P_rows, ctx.P_cols, ctx.P_vals = _addr(a["P_rows"]), _addr(a["P_cols"]), _addr(a["P_vals"])
            ctx.outputs, ctx.values = _addr(self.outputs), _addr(a["values"])
        else:
            ctx.n_outputs, ctx.prev, ctx.old = int(topo.out_off[-1]), _addr(self.prev), _addr(self.old)
            ctx.newv, ctx.inputs = _addr(self.new), _addr(a["in"])
        return ctx

    def _raise(self, status: int, err: _Error) -> None:
        """The error of a core call that returned ``status`` (a :class:`Status`), from its ``err``."""
        t = self.step_index * self.h
        if status == Status.FMI_FAILED:
            name = self.c.components[err.unit].name
            said = self.instances[err.unit].log.last()
            function = FUNCTIONS.get(err.function, f"fmi2 function {err.function}")
            raise FMUError(
                f"FMU {name!r}: {function} failed at t = {t:.6g} s (status {err.fmi_status})"
                + (f": {said}" if said else "")
            )
        if status == Status.NOT_FINITE:
            what = self.c.describe_position(VALUE_KINDS.get(err.kind, "output"), err.position)
            raise SimulationError(f"{what} is {err.value} at t = {t:.6g} s")
        if status == Status.BAD_CONTEXT:
            field = (err.field or b"?").decode()
            raise SimulationError(
                f"the compiled stepping core refused its context at t = {t:.6g} s: {field} is missing or out of "
                "range (a fault of tendonvib/cosim/compiled_engine.py; --engine fmpy runs without the core)"
            )
        raise SimulationError(f"the compiled stepping core returned the unknown status {status} at t = {t:.6g} s")
