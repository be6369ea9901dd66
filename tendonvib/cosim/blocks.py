"""Python blocks stepped at the DAQ rate, and their registry.

A block has named input and output ports with units, keeps its own state, and processes a
block of DAQ samples at a time: ``process(t, inputs) -> outputs`` with arrays of equal
length. Sources (no inputs) are evaluated at the DAQ instants. The master calls a block
with one sample at a time when the system is closed loop, and with many otherwise; a
block must give the same result either way.
"""

from __future__ import annotations

from collections.abc import Callable

import control
import numpy as np

from tendonvib.cosim.feedforward import Feedforward
from tendonvib.cosim.integrator import DigitalDoubleIntegrator
from tendonvib.cosim.sources import FrequencyProfile, Multisine, ProfileSine, Sine, SweptSine
from tendonvib.errors import TendonvibError


class Block:
    """Base class: ``inputs`` and ``outputs`` map port names to units."""

    inputs: dict[str, str] = {}
    outputs: dict[str, str] = {}

    def process(self, t: np.ndarray, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def state(self) -> object:
        """Picklable internal state (for checkpoints); stateless blocks return None."""
        return None

    def set_state(self, state: object) -> None:
        """Restore what :meth:`state` returned."""


class SourceBlock(Block):
    """Wraps a source callable ``f(t)`` with one output ``out``."""

    def __init__(self, source: Callable[[np.ndarray], np.ndarray], unit: str = "V"):
        self.source = source
        self.outputs = {"out": unit}

    def process(self, t, inputs):
        return {"out": self.source(t)}


class DoubleIntegratorBlock(Block):
    """Digital double integration of the ADC's acceleration channel (section II-D).

    Input ``in`` in V (the ADC value); ``sensitivity_V_per_mps2`` converts it to m/s^2.
    Output ``out`` in m.
    """

    inputs = {"in": "V"}
    outputs = {"out": "m"}

    def __init__(self, fs_hz: float, sensitivity_V_per_mps2: float, order: int = 2, fc_hz: float = 1.0):
        if not sensitivity_V_per_mps2 > 0:
            raise TendonvibError("double_integrator: sensitivity_V_per_mps2 must be positive")
        self.sensitivity = float(sensitivity_V_per_mps2)
        self.integrator = DigitalDoubleIntegrator(fs_hz, order, fc_hz)

    def process(self, t, inputs):
        return {"out": self.integrator.process(inputs["in"] / self.sensitivity)}

    def state(self):
        return self.integrator.zi.copy()

    def set_state(self, state):
        self.integrator.zi = np.array(state)


class ProportionalBlock(Block):
    """Proportional feedback ``out = gain (reference - in)``: the closed-loop example."""

    inputs = {"in": "m"}
    outputs = {"out": "V"}

    def __init__(self, gain_V_per_m: float, reference_m: float = 0.0):
        self.gain = float(gain_V_per_m)
        self.reference = float(reference_m)

    def process(self, t, inputs):
        return {"out": self.gain * (self.reference - inputs["in"])}


def second_order_model(K_m_per_V: float, zeta: float, wn_rad_s: float) -> control.TransferFunction:
    """Eq. (3): G(s) = K wn^2 / (s^2 + 2 zeta wn s + wn^2), m/V."""
    return control.tf([K_m_per_V * wn_rad_s**2], [1.0, 2 * zeta * wn_rad_s, wn_rad_s**2])


def _profile(options: dict) -> FrequencyProfile:
    p = options.pop("profile", None)
    if not isinstance(p, dict):
        raise TendonvibError("this block needs a 'profile' table with 'times_s' and 'freqs_hz'")
    return FrequencyProfile(p.get("times_s", []), p.get("freqs_hz", []))


def _feedforward(fs_hz: float, options: dict) -> Block:
    model = options.pop("model", None)
    if not isinstance(model, dict):
        raise TendonvibError(
            "feedforward needs a 'model' table: K_m_per_V, zeta and wn_rad_s (Eq. 3), "
            "or num and den (a transfer function in m/V, descending powers of s)"
        )
    try:
        if "num" in model:
            G = control.tf([float(c) for c in model["num"]], [float(c) for c in model["den"]])
        else:
            G = second_order_model(float(model["K_m_per_V"]), float(model["zeta"]), float(model["wn_rad_s"]))
    except KeyError as exc:
        raise TendonvibError(f"feedforward model lacks {exc.args[0]!r}") from None
    profile = _profile(options)
    return SourceBlock(Feedforward(G, profile, **options))


#: block type -> factory(fs_hz, options) -> Block
BLOCK_TYPES: dict[str, Callable[[float, dict], Block]] = {
    "multisine": lambda fs, o: SourceBlock(Multisine(fs_hz=fs, **o)),
    "swept_sine": lambda fs, o: SourceBlock(SweptSine(**o)),
    "sine": lambda fs, o: SourceBlock(Sine(**o)),
    "profile_sine": lambda fs, o: SourceBlock(ProfileSine(_profile(o), **o)),
    "feedforward": _feedforward,
    "double_integrator": lambda fs, o: DoubleIntegratorBlock(fs, **o),
    "proportional": lambda fs, o: ProportionalBlock(**o),
}


def make_block(name: str, block_type: str, fs_hz: float, options: dict) -> Block:
    """Build a block from its type name and options; errors name the block."""
    factory = BLOCK_TYPES.get(block_type)
    if factory is None:
        raise TendonvibError(f"component {name!r}: unknown block type {block_type!r} (known: {', '.join(BLOCK_TYPES)})")
    try:
        return factory(fs_hz, dict(options))
    except TypeError as exc:
        raise TendonvibError(f"component {name!r} ({block_type}): bad option: {exc}") from None
    except TendonvibError as exc:
        raise TendonvibError(f"component {name!r} ({block_type}): {exc}") from None
