"""Python blocks stepped at the DAQ rate, and their registry.

A block has named input and output ports with units, keeps its own state, and processes a
block of DAQ samples at a time: ``process(t, inputs) -> outputs`` with arrays of equal
length. Sources (no inputs) are evaluated at the DAQ instants. The master calls a block
with one sample at a time when the system is closed loop, and with many otherwise; a
block must give the same result either way.

Block types are looked up by name: the signal sources and the digital integrator are built
in; controllers and any user's own blocks are found through the ``tendonvib.blocks`` entry
point group (``[project.entry-points."tendonvib.blocks"]`` in a package's pyproject), each a
factory ``factory(fs_hz, **options) -> Block``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from functools import cache
from importlib.metadata import EntryPoint, entry_points

import numpy as np

from tendonvib.checks import all_finite, real, reject_unknown, suggestion
from tendonvib.errors import ConfigError
from tendonvib.signals.integration import DigitalDoubleIntegrator
from tendonvib.signals.sources import FrequencyProfile, Multisine, ProfileSine, Sine, SweptSine

__all__ = [
    "Block",
    "Controller",
    "DoubleIntegratorBlock",
    "SourceBlock",
    "block_types",
    "make_block",
    "profile_option",
]


class Block:
    """Base class of the plug-in contract: ``inputs`` and ``outputs`` map port names to units.

    A third-party block subclasses :class:`Block` (or :class:`Controller` to close a loop),
    declares its ports and implements :meth:`process`, and :meth:`state` and :meth:`set_state`
    when it keeps state across calls. Its factory, ``factory(fs_hz, **options) -> Block`` with
    ``fs_hz`` the DAQ rate (Hz) and the options of the system file's ``components.<name>.options``
    table, is registered under the ``tendonvib.blocks`` entry point group.

    Units are strings of :mod:`tendonvib.units` (``"V"``, ``"m"``, ``"m/s2"``); a connection
    joins ports of the same unit only, and values pass unscaled: an ADC channel gives ``"V"``,
    an encoder channel ``"m"``, and a DAC channel takes ``"V"``. ``inputs`` and ``outputs`` may
    be set per instance (in ``__init__``); the plan reads them once the block is built.

    ``latency`` is the number of DAQ periods over which a block's outputs are decided before
    it sees the inputs of those periods: 1 for a controller computed every period, N for one
    that updates its law every N periods. The master runs a closed loop in chunks of the
    smallest latency in the loop.
    """

    inputs: dict[str, str] = {}
    outputs: dict[str, str] = {}
    latency: int = 1

    def process(self, t: np.ndarray, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Process the DAQ samples at instants ``t``; returns every output port's samples.

        The master calls it once per chunk of consecutive DAQ instants, in the blocks' order
        of dependence: a source (a block fed by no measurement) before the physics runs over
        the chunk, a block fed by measurements after the ADC and encoder sampled it. A chunk
        is up to the smallest controller latency (1 DAQ period by default) in a closed loop and
        up to 1 simulated second otherwise (shorter at a parameter change and at the end); the
        block keeps its state from one call to the next and must give the same samples for any
        chunking.

        Parameters
        ----------
        t : numpy.ndarray
            The chunk's DAQ instants, s, float64 of shape ``(n,)``: the physics grid points
            the samples were taken at (:mod:`tendonvib.cosim.master`), increasing.
        inputs : dict of str to numpy.ndarray
            Every input port of :attr:`inputs` -> its samples at ``t``, float of shape
            ``(n,)``, in the port's unit; empty for a block without inputs.

        Returns
        -------
        dict of str to numpy.ndarray
            Every output port of :attr:`outputs` -> its samples at ``t``, shape ``(n,)``, in the
            port's unit, finite (a recorded channel that is not is a
            :class:`~tendonvib.errors.SimulationError`). A port driving the DAC is quantized
            and clipped by it.
        """
        raise NotImplementedError

    def state(self) -> dict[str, np.ndarray]:
        """Internal state as named arrays, stored in checkpoints; stateless blocks: ``{}``.

        The master calls it at the start of a run (the template a resumed run's state is checked
        against) and at every checkpoint, between two chunks. The arrays are written to the
        result file's ``/checkpoint/blocks/<name>`` group as HDF5 datasets (a nested dict
        becomes a group), so the names must be valid HDF5 names and the values numbers.

        A resumed run checks each stored array against the block's state at the start of the run:
        the same names, the same kind (float, integer) and the same shape, except an axis that is
        empty at the start (a queue that fills as the run goes on).

        Returns
        -------
        dict of str to numpy.ndarray
            Everything :meth:`process` carries from one call to the next (filter states, queues,
            counters), so that a run resumed from it gives the uninterrupted run's samples bit
            for bit.
        """
        return {}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state` returned.

        Called only when a run is resumed: on a block freshly built from the same options,
        before its first :meth:`process` (or :meth:`Controller.command`) call.

        Parameters
        ----------
        state : dict of str to numpy.ndarray
            The arrays :meth:`state` returned, as read back from the checkpoint: numpy arrays
            of the stored kinds and shapes (a 0-dimensional one as a numpy scalar).
        """


class Controller(Block):
    """A block that closes a loop: fed by measurements (ADC, encoder or blocks fed by them), it
    drives the DAC.

    The master asks it for its commands over the next DAQ periods (:meth:`command`, decided from
    what it has observed so far, so a command always lags the measurements it uses by at least
    one period, the loop's computation delay), runs the physics over those periods, then shows it
    their measurements (:meth:`process`). A controller that updates its law every N periods
    declares ``latency = N`` and the master advances the loop N periods at a time.
    """

    def command(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Outputs driving the DAC over the periods starting at the DAQ instants ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            The chunk's DAQ instants, s, shape ``(n,)``, ``n`` up to the loop's latency.

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> its values over those periods, shape ``(n,)`` (or one that broadcasts
            to it), in the port's unit; the DAC holds each over its period.
        """
        raise NotImplementedError

    def process(self, t: np.ndarray, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Observe the measurements of the periods at ``t``; returns other outputs (for recording).

        Parameters
        ----------
        t : numpy.ndarray
            The DAQ instants of the periods :meth:`command` was last asked for, s, shape ``(n,)``.
        inputs : dict of str to numpy.ndarray
            Input port -> its samples at ``t``, shape ``(n,)``, in the port's unit.

        Returns
        -------
        dict of str to numpy.ndarray
            The outputs not given by :meth:`command` (they are merged with its), shape ``(n,)``.
        """
        raise NotImplementedError


class SourceBlock(Block):
    """Wraps a source callable ``f(t)`` with one output ``out``.

    Parameters
    ----------
    source : callable
        ``f(t) -> values``: the signal at the DAQ instants ``t`` (s), an array of their shape.
    unit : str
        The unit of ``out``.
    """

    def __init__(self, source: Callable[[np.ndarray], np.ndarray], unit: str = "V"):
        self.source = source
        self.outputs = {"out": unit}

    def process(self, t, inputs):
        """The source at the DAQ instants ``t``.

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants, s, shape ``(n,)``.
        inputs : dict
            Unused (a source has no inputs).

        Returns
        -------
        dict
            ``{"out": source(t)}``, in ``unit``.
        """
        return {"out": self.source(t)}


class DoubleIntegratorBlock(Block):
    """Digital double integration of the ADC's acceleration channel (section II-D).

    Input ``in`` in V (the ADC value); ``sensitivity_V_per_mps2`` converts it to m/s^2 (give it
    as ``{ from = "conditioning.adc_sensitivity" }``: the value the conditioning board declares).
    Outputs ``acc``, the acceleration the ADC measured (m/s^2), and ``out``, its double integral (m).

    Parameters
    ----------
    fs_hz : float
        DAQ sampling rate, Hz.
    sensitivity_V_per_mps2 : float
        The ADC value per acceleration, V/(m/s^2).
    order : int
        Butterworth order of each of the three high-pass stages (paper: 2).
    fc_hz : float
        Their cut-off, Hz (paper: 1).
    """

    inputs = {"in": "V"}
    outputs = {"acc": "m/s2", "out": "m"}

    def __init__(self, fs_hz: float, *, sensitivity_V_per_mps2: float, order: int = 2, fc_hz: float = 1.0):
        self.sensitivity = real(
            "double_integrator sensitivity_V_per_mps2", sensitivity_V_per_mps2, positive=True, unit="V/(m/s^2)"
        )
        self.integrator = DigitalDoubleIntegrator(fs_hz, order, real("double_integrator fc_hz", fc_hz, positive=True))

    def process(self, t, inputs):
        """Integrate the ADC samples of a chunk, keeping the filter state.

        Parameters
        ----------
        t : numpy.ndarray
            DAQ instants, s, shape ``(n,)`` (unused: the filter runs at ``fs_hz``).
        inputs : dict
            ``{"in": ADC values, V, shape (n,)}``.

        Returns
        -------
        dict
            ``acc`` (m/s^2) and ``out`` (m), shape ``(n,)``.
        """
        acc = inputs["in"] / self.sensitivity
        return {"acc": acc, "out": self.integrator.process(acc)}

    def state(self):
        """The integrator's filter state ``zi`` (second-order sections x 2)."""
        return {"zi": self.integrator.zi.copy()}

    def set_state(self, state):
        """Restore the filter state.

        Parameters
        ----------
        state : dict
            ``{"zi": array}`` as :meth:`state` gave it.
        """
        self.integrator.zi = np.array(state["zi"], dtype=float)


def profile_option(profile) -> FrequencyProfile:
    """The ``profile`` table of a block: ``times_s`` and ``freqs_hz`` (Fig. 5: 20 -> 100 Hz).

    Parameters
    ----------
    profile : dict
        ``{"times_s": [...], "freqs_hz": [...]}``: times (s, increasing) and frequencies (Hz).

    Returns
    -------
    FrequencyProfile
        The piecewise-linear profile.

    Raises
    ------
    ConfigError
        If ``profile`` is not a table, has another key, or is not a valid profile.

    Examples
    --------
    >>> float(profile_option({"times_s": [0.0, 10.0], "freqs_hz": [20.0, 100.0]}).frequency(5.0))
    60.0
    """
    if not isinstance(profile, dict):
        raise ConfigError("this block needs a 'profile' table with 'times_s' and 'freqs_hz'")
    reject_unknown("profile", profile, ("times_s", "freqs_hz"))
    return FrequencyProfile(profile.get("times_s", []), profile.get("freqs_hz", []))


def _source(cls, at_daq_rate: bool = False):
    """Factory of a source block around a source dataclass; its options are the dataclass's
    fields (with ``at_daq_rate``, ``fs_hz`` is the DAQ rate, not an option)."""

    def factory(fs_hz: float, **options) -> SourceBlock:
        return SourceBlock(cls(**options, **({"fs_hz": fs_hz} if at_daq_rate else {})))

    factory.__dict__["options"] = [f for f in inspect.signature(cls).parameters if not (at_daq_rate and f == "fs_hz")]
    return factory


def _profile_sine(fs_hz: float, *, profile=None, amplitude: float = 1.0) -> SourceBlock:
    return SourceBlock(ProfileSine(profile_option(profile), amplitude))


BUILTIN: dict[str, Callable[..., Block]] = {
    "multisine": _source(Multisine, at_daq_rate=True),
    "swept_sine": _source(SweptSine),
    "sine": _source(Sine),
    "profile_sine": _profile_sine,
    "double_integrator": DoubleIntegratorBlock,
}


@cache
def block_types() -> dict[str, Callable[..., Block] | EntryPoint]:
    """Every known block type: the built-in ones and those of the ``tendonvib.blocks`` entry points."""
    types: dict[str, Callable[..., Block] | EntryPoint] = dict(BUILTIN)
    for ep in entry_points(group="tendonvib.blocks"):
        types.setdefault(ep.name, ep)
    return types


def _options_of(factory) -> list[str] | None:
    """Keyword options a factory takes (None when it takes any)."""
    if hasattr(factory, "options"):
        return list(factory.options)
    target = factory.__init__ if inspect.isclass(factory) else factory
    params = list(inspect.signature(target).parameters.values())
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    named = (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return [p.name for p in params if p.kind in named and p.name not in ("self", "fs_hz")]


def make_block(name: str, block_type: str, fs_hz: float, options: dict) -> Block:
    """Build a block from its type name and options; every error names the block.

    Parameters
    ----------
    name : str
        The component's name in the system (for the messages).
    block_type : str
        A key of :func:`block_types`: built in, or a ``tendonvib.blocks`` entry point.
    fs_hz : float
        DAQ sampling rate, Hz, passed to the factory.
    options : dict
        Keyword options of the factory (``components.<name>.options``).

    Returns
    -------
    Block
        The block the factory built.

    Raises
    ------
    ConfigError
        For an unknown block type (with the nearest name), options that are not a table, not
        finite or unknown to the factory, or that the factory refuses.
    """
    types = block_types()
    factory = types.get(block_type)
    if factory is None:
        raise ConfigError(
            f"component {name!r}: unknown block type {block_type!r}{suggestion(block_type, types)} "
            f"(known: {', '.join(sorted(types))})"
        )
    if not isinstance(options, dict):
        raise ConfigError(f"component {name!r}: options must be a table, got {options!r}")
    if hasattr(factory, "load"):  # an entry point
        factory = factory.load()
    where = f"component {name!r} ({block_type}) options"
    all_finite(where, options)
    known = _options_of(factory)
    if known is not None:
        reject_unknown(where, options, known)
    try:
        return factory(fs_hz, **options)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except ConfigError as exc:
        raise ConfigError(f"component {name!r} ({block_type}): {exc}") from None
