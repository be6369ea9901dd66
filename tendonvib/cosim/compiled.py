"""The compiled path: :class:`CEngine` hands whole blocks of DAQ periods to a small C core
(``core/stepper.c``) that calls the FMUs' own fmi2 functions, with no Python in the loop.

``tv_floor`` in the same core is the speed benchmark's floor. The core is compiled with the
same gcc as the FMUs on first use and cached by the hash of its source
(``$TENDONVIB_CACHE/core``). It implements :class:`~tendonvib.cosim.engine.FMPyEngine`'s
coupling scheme operation for operation; the two engines give identical numbers (tested to
1e-12).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from tendonvib.cosim.engine import FMPyEngine
from tendonvib.errors import TendonvibError

_SOURCE = Path(__file__).resolve().parent / "core" / "stepper.c"
_CFLAGS = ["-O2", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off", "-fvisibility=default"]


class _Unit(ctypes.Structure):
    _fields_ = [
        ("comp", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("in_vr", ctypes.POINTER(ctypes.c_uint)),
        ("out_vr", ctypes.POINTER(ctypes.c_uint)),
        ("n_in", ctypes.c_int),
        ("n_out", ctypes.c_int),
        ("in_offset", ctypes.c_int),
        ("out_offset", ctypes.c_int),
        ("has_averaged", ctypes.c_int),
    ]


class _Link(ctypes.Structure):
    _fields_ = [("src_pos", ctypes.c_int), ("dst", ctypes.c_int), ("dst_pos", ctypes.c_int), ("averaged", ctypes.c_int)]


class _Term(ctypes.Structure):
    _fields_ = [("unit", ctypes.c_int), ("pos", ctypes.c_int), ("column", ctypes.c_int)]


def core_library() -> Path:
    """Path of the compiled core, built on first use."""
    from tendonvib.fmus.build import cache_dir

    digest = hashlib.sha256(_SOURCE.read_bytes() + " ".join(_CFLAGS).encode()).hexdigest()[:20]
    target = cache_dir().parent / "core" / digest / "libtvstepper.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".libtvstepper.", suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        proc = subprocess.run(
            [os.environ.get("CC", "gcc"), *_CFLAGS, str(_SOURCE), "-o", tmp], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise TendonvibError(f"cannot compile the stepping core: {proc.stderr.strip()[:1000]}")
        os.replace(tmp, target)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return target


_LIB = None


def _lib():
    global _LIB
    if _LIB is None:
        lib = ctypes.CDLL(str(core_library()))
        lib.tv_advance.restype = ctypes.c_int
        _LIB = lib
    return _LIB


def _ptr(a: np.ndarray, ctype):
    return a.ctypes.data_as(ctypes.POINTER(ctype))


class CEngine(FMPyEngine):
    """Same interface and results as :class:`FMPyEngine`, stepping in compiled code."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        sizes = [len(v) for v in self._out_vrs]
        self._out_off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        in_sizes = [len(v) for v in self._in_vrs]
        self._in_off = np.concatenate([[0], np.cumsum(in_sizes)]).astype(int)
        n_out = int(self._out_off[-1])
        self._buffers = [np.zeros(max(n_out, 1)) for _ in range(3)]
        self._inputs = np.zeros(max(int(self._in_off[-1]), 1))
        prev, old, new = self._buffers
        self._prev = [prev[self._out_off[i] : self._out_off[i + 1]] for i in range(len(sizes))]
        self._old = [old[self._out_off[i] : self._out_off[i + 1]] for i in range(len(sizes))]
        self._new = [new[self._out_off[i] : self._out_off[i + 1]] for i in range(len(sizes))]
        self._vr_arrays = [
            (np.array(i, dtype=np.uint32), np.array(o, dtype=np.uint32))
            for i, o in zip(self._in_vrs, self._out_vrs, strict=True)
        ]
        links = [
            (
                int(self._out_off[lk.src] + self._out_pos[lk.src][lk.src_vr]),
                lk.dst,
                int(self._in_off[lk.dst] + self._in_pos[lk.dst][lk.dst_vr]),
                int(lk.averaged),
            )
            for lk in self.links
        ]
        self._links = (_Link * max(len(links), 1))(*[_Link(*v) for v in links])
        self._dac = self._terms(self.dac_targets)
        self._noise = self._terms(self.noise_targets)
        self._probe_pos = np.array(
            [self._out_off[p.comp] + self._out_pos[p.comp][p.vr] for p in self.probes], dtype=np.int32
        )
        self._units = None

    def _terms(self, terms):
        values = [_Term(t.comp, int(self._in_off[t.comp] + self._in_pos[t.comp][t.vr]), c) for c, t in enumerate(terms)]
        return (_Term * max(len(values), 1))(*values)

    def start(self) -> None:
        super().start()
        units = []
        for i, fmu in enumerate(self._fmus):
            in_vr, out_vr = self._vr_arrays[i]
            units.append(
                _Unit(
                    fmu.component,
                    ctypes.cast(fmu.dll.fmi2SetReal, ctypes.c_void_p).value,
                    ctypes.cast(fmu.dll.fmi2GetReal, ctypes.c_void_p).value,
                    ctypes.cast(fmu.dll.fmi2DoStep, ctypes.c_void_p).value,
                    _ptr(in_vr, ctypes.c_uint),
                    _ptr(out_vr, ctypes.c_uint),
                    len(in_vr),
                    len(out_vr),
                    int(self._in_off[i]),
                    int(self._out_off[i]),
                    int(self._has_averaged[i]),
                )
            )
        self._units = (_Unit * len(units))(*units)

    def _topology(self) -> tuple:
        """The leading arguments of both C entry points: the FMUs, the links and the DAC terms."""
        return (
            ctypes.c_int(len(self._units)),
            self._units,
            ctypes.c_int(len(self.links)),
            self._links,
            ctypes.c_int(len(self.dac_targets)),
            self._dac,
        )

    def advance(self, commands: np.ndarray, steps: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        steps = np.ascontiguousarray(steps, dtype=np.int64)
        n_periods = len(steps)
        samples = np.empty((n_periods, len(self.probes)))
        noise_arr = None if noise is None else np.ascontiguousarray(noise, dtype=np.float64)
        step_index = ctypes.c_longlong(self.step_index)
        status = ctypes.c_int(0)
        prev, old, new = self._buffers
        rc = _lib().tv_advance(
            *self._topology(),
            ctypes.c_int(len(self.noise_targets)),
            self._noise,
            ctypes.c_int(len(self.probes)),
            _ptr(self._probe_pos, ctypes.c_int),
            ctypes.c_int(int(self._out_off[-1])),
            _ptr(prev, ctypes.c_double),
            _ptr(old, ctypes.c_double),
            _ptr(new, ctypes.c_double),
            _ptr(self._inputs, ctypes.c_double),
            _ptr(commands, ctypes.c_double),
            _ptr(steps, ctypes.c_longlong),
            ctypes.c_longlong(n_periods),
            None if noise_arr is None else _ptr(noise_arr, ctypes.c_double),
            _ptr(samples, ctypes.c_double),
            ctypes.byref(step_index),
            ctypes.c_double(self.h),
            ctypes.byref(status),
        )
        self.step_index = int(step_index.value)
        if rc:
            name = self.components[rc - 1].name
            raise TendonvibError(
                f"FMU {name!r} failed at t = {self.step_index * self.h:.6g} s (fmi2 status {status.value})"
            )
        return samples

    def floor_loop(self, n_steps: int, command: float = 1.0) -> None:
        """The speed benchmark's floor: a bare C loop over the same FMUs and connections
        (Jacobi copies, constant command, nothing sampled). Advances the FMUs ``n_steps``."""
        prev = self._buffers[0]
        rc = _lib().tv_floor(
            *self._topology(),
            ctypes.c_double(command),
            _ptr(prev, ctypes.c_double),
            _ptr(self._inputs, ctypes.c_double),
            ctypes.c_longlong(n_steps),
            ctypes.c_double(self.h),
        )
        if rc:
            raise TendonvibError(f"FMU {self.components[rc - 1].name!r} failed in the floor loop")
