"""How the FMUs of a system are coupled over one physics step ``[t, t + h]``: the two schemes.

``exact`` (default)
    The FMUs are driven through Model Exchange and advanced together by the exponential
    Euler method (Hochbruck & Ostermann, "Exponential integrators", Acta Numerica 19, 2010)
    with the Jacobian ``J`` of the coupled system, assembled from every FMU's partial
    derivatives (``fmi2GetDirectionalDerivative``) and the connections:

        x(t + h) = x(t) + h phi1(h J) f(x(t), w),    h phi1(h J) = int_0^h exp(J s) ds,

    where ``f`` is evaluated by the FMUs themselves at every step, with the connected inputs
    consistent at ``t`` and the DAC commands and noise ``w`` held over the step. For linear
    FMUs this is the exact zero-order-hold solution of the coupled system, whatever its
    stiffness (the 3 kHz rod joint included); a nonlinearity is integrated to first order
    around the linearisation. Outputs (accelerations included) are the FMUs' own, evaluated
    with the inputs actually applied. Connected outputs are read in an order that respects
    each output's direct feedthrough (the model structure's dependencies), so there is no
    delay and no extrapolation at an interface; an algebraic loop is refused.

``explicit``
    Co-Simulation ``fmi2DoStep`` of each FMU in the order listed, inputs held over the step:
    an input fed by an FMU stepped earlier is held at the mean of that output at t and
    t + h (Gauss-Seidel with averaging, second order), and set to its end value before the
    outputs are read; an input fed by an FMU stepped later (a fed-back force) is extrapolated
    to the middle of the step, 1.5 y(t) - 0.5 y(t - h). For FMUs without Model Exchange.
    Its stability is checked before a run: the spectral radius of its one-step map, built
    from the FMUs' linearisations, must not exceed 1; otherwise the error names the largest
    stable step.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg

from tendonvib.errors import ConfigError, SimulationError

__all__ = [
    "DAC",
    "LINK",
    "Stage",
    "Topology",
    "check_explicit_step",
    "check_stable",
    "coupled_jacobian",
    "evaluation_schedule",
    "exponential_propagator",
    "log",
]

LINK, DAC = 0, 1
log = logging.getLogger("tendonvib.cosim")


@dataclass
class Topology:
    """Flat layout shared by the couplings and the engines.

    Each FMU ``i`` has driven inputs ``in_vrs[i]`` (fed by a link or the DAC) and needed
    outputs ``out_vrs[i]`` (feeding a link or sampled as a probe), stored at
    ``in_off[i] + k`` and ``out_off[i] + k`` of flat input and output buffers. Flat input
    ``p`` takes ``outputs[in_src[p]]`` (``in_kind[p] == LINK``) or command ``in_src[p]``
    (``DAC``), plus noise column ``in_noise[p]`` when that is not -1.

    Parameters
    ----------
    in_vrs : list of list of int
        Each FMU's driven input value references, sorted.
    out_vrs : list of list of int
        Each FMU's needed output value references, sorted.
    in_kind : numpy.ndarray
        Per flat input, ``LINK`` or ``DAC``.
    in_src : numpy.ndarray
        Per flat input, its flat output position (``LINK``) or DAC channel index (``DAC``).
    in_noise : numpy.ndarray
        Per flat input, its noise column, or -1.
    probe_pos : numpy.ndarray
        Flat output position of each probe.
    """

    in_vrs: list[list[int]]
    out_vrs: list[list[int]]
    in_kind: np.ndarray
    in_src: np.ndarray
    in_noise: np.ndarray
    probe_pos: np.ndarray
    in_off: np.ndarray = field(init=False)
    out_off: np.ndarray = field(init=False)

    def __post_init__(self):
        self.in_off = np.concatenate([[0], np.cumsum([len(v) for v in self.in_vrs])]).astype(np.int32)
        self.out_off = np.concatenate([[0], np.cumsum([len(v) for v in self.out_vrs])]).astype(np.int32)

    @property
    def n_units(self) -> int:
        return len(self.in_vrs)

    def unit_of_input(self, p: int) -> int:
        """The FMU a flat input belongs to.

        Parameters
        ----------
        p : int
            Flat input position.

        Returns
        -------
        int
            The FMU's index.
        """
        return int(np.searchsorted(self.in_off, p, side="right") - 1)

    def unit_of_output(self, q: int) -> int:
        """The FMU a flat output belongs to.

        Parameters
        ----------
        q : int
            Flat output position.

        Returns
        -------
        int
            The FMU's index.
        """
        return int(np.searchsorted(self.out_off, q, side="right") - 1)

    @classmethod
    def build(cls, n_units: int, links, dac_targets, noise_targets, probes) -> Topology:
        """From links ``(src, src_vr, dst, dst_vr)``, DAC targets ``(comp, vr, channel)``, noise
        targets ``(comp, vr, column)`` and probes ``(comp, vr)``."""
        ins: list[set[int]] = [set() for _ in range(n_units)]
        outs: list[set[int]] = [set() for _ in range(n_units)]
        for src, src_vr, dst, dst_vr in links:
            ins[dst].add(dst_vr)
            outs[src].add(src_vr)
        for comp, vr, _ in dac_targets:
            ins[comp].add(vr)
        for comp, vr in probes:
            outs[comp].add(vr)
        topo = cls(
            [sorted(s) for s in ins], [sorted(s) for s in outs], np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
        )
        n_in = int(topo.in_off[-1])
        kind, src_pos, noise = np.full(n_in, -1, np.int32), np.full(n_in, -1, np.int32), np.full(n_in, -1, np.int32)
        for src, src_vr, dst, dst_vr in links:
            p = topo.input_pos(dst, dst_vr)
            kind[p], src_pos[p] = LINK, topo.output_pos(src, src_vr)
        for comp, vr, channel in dac_targets:
            p = topo.input_pos(comp, vr)
            kind[p], src_pos[p] = DAC, channel
        for comp, vr, column in noise_targets:
            noise[topo.input_pos(comp, vr)] = column
        topo.in_kind, topo.in_src, topo.in_noise = kind, src_pos, noise
        topo.probe_pos = np.array([topo.output_pos(c, vr) for c, vr in probes], dtype=np.int32)
        return topo

    def input_pos(self, unit: int, vr: int) -> int:
        """The flat position of a driven input.

        Parameters
        ----------
        unit : int
            The FMU's index.
        vr : int
            The input's value reference, one of ``in_vrs[unit]``.

        Returns
        -------
        int
            Its position in the flat input buffer.
        """
        return int(self.in_off[unit] + self.in_vrs[unit].index(vr))

    def output_pos(self, unit: int, vr: int) -> int:
        """The flat position of a needed output.

        Parameters
        ----------
        unit : int
            The FMU's index.
        vr : int
            The output's value reference, one of ``out_vrs[unit]``.

        Returns
        -------
        int
            Its position in the flat output buffer.
        """
        return int(self.out_off[unit] + self.out_vrs[unit].index(vr))


@dataclass
class Stage:
    """One step of the exact scheme's evaluation pass: set inputs ``inputs`` (flat positions) of
    FMU ``unit``, read its outputs ``outputs`` (flat positions), then, if ``derivatives``, its
    state derivatives.

    Parameters
    ----------
    unit : int
        The FMU's index.
    inputs : list of int
        Flat input positions to set.
    outputs : list of int
        Flat output positions to read.
    derivatives : bool
        Read the FMU's state derivatives last.
    """

    unit: int
    inputs: list[int]
    outputs: list[int]
    derivatives: bool = False


def evaluation_schedule(
    topo: Topology, dependencies: Sequence[Mapping[int, list[int] | None]], names: list[str]
) -> list[Stage]:
    """Stages that read every output a connection needs after the inputs it depends on, then,
    per FMU, a last stage that sets the remaining inputs, reads the outputs only sampled (probes)
    and the state derivatives: few calls, no output read before its inputs are set.

    Parameters
    ----------
    topo : Topology
        The flat layout.
    dependencies : list of dict
        ``dependencies[i][vr]``: the input VRs output ``vr`` of FMU ``i`` depends on (None: all).
    names : list of str
        The FMUs' component names (for the message).

    Returns
    -------
    list of Stage
        The evaluation pass, in order.

    Raises
    ------
    ConfigError
        If connected outputs form an algebraic loop.
    """
    done_out: set[int] = set()
    set_in: set[int] = set()
    stages: list[Stage] = []
    linked = {int(topo.in_src[p]) for p in range(int(topo.in_off[-1])) if topo.in_kind[p] == LINK}

    def ready(p: int) -> bool:
        return topo.in_kind[p] == DAC or int(topo.in_src[p]) in done_out

    def needs(q: int) -> list[int]:
        i = topo.unit_of_output(q)
        deps = dependencies[i].get(topo.out_vrs[i][q - topo.out_off[i]])
        own = range(int(topo.in_off[i]), int(topo.in_off[i + 1]))
        return list(own) if deps is None else [topo.input_pos(i, d) for d in deps if d in topo.in_vrs[i]]

    pending = set(linked)
    while pending:
        progress = False
        for i in range(topo.n_units):
            own = range(int(topo.out_off[i]), int(topo.out_off[i + 1]))
            outs = [q for q in own if q in pending and all(ready(p) for p in needs(q))]
            if not outs:
                continue
            inputs = sorted({p for q in outs for p in needs(q)} - set_in)
            stages.append(Stage(i, inputs, outs))
            set_in |= set(inputs)
            done_out |= set(outs)
            pending -= set(outs)
            progress = True
        if not progress:
            stuck = sorted({names[topo.unit_of_output(q)] for q in pending})
            raise ConfigError(
                f"the FMUs {', '.join(stuck)} form an algebraic loop (outputs that depend on each other's inputs "
                "without a state in between); the exact coupling cannot order them"
            )
    for i in range(topo.n_units):
        rest = [p for p in range(int(topo.in_off[i]), int(topo.in_off[i + 1])) if p not in set_in]
        probes = [q for q in range(int(topo.out_off[i]), int(topo.out_off[i + 1])) if q not in linked]
        stages.append(Stage(i, rest, probes, derivatives=True))
    return stages


def _stacked(topo: Topology, models: list[tuple]):
    """The FMUs' (A, B, C, D) as block-diagonal matrices over all states, inputs and outputs."""
    x_off = np.concatenate([[0], np.cumsum([m[0].shape[0] for m in models])]).astype(int)
    n_x, n_in, n_out = int(x_off[-1]), int(topo.in_off[-1]), int(topo.out_off[-1])
    A, B = np.zeros((n_x, n_x)), np.zeros((n_x, n_in))
    C, D = np.zeros((n_out, n_x)), np.zeros((n_out, n_in))
    for i, (a, b, c, d) in enumerate(models):
        xs, us, ys = (
            slice(x_off[i], x_off[i + 1]),
            slice(topo.in_off[i], topo.in_off[i + 1]),
            slice(topo.out_off[i], topo.out_off[i + 1]),
        )
        A[xs, xs], B[xs, us], C[ys, xs], D[ys, us] = a, b, c, d
    return A, B, C, D


def coupled_jacobian(topo: Topology, models: list[tuple]) -> np.ndarray:
    """Jacobian of the connected FMUs' state derivatives with respect to all their states.

    With the connections u = L y + e, y = C x + D u:  J = A + B (I - L D)^-1 L C.

    Parameters
    ----------
    topo : Topology
        The flat layout.
    models : list of tuple
        ``models[i] = (A, B, C, D)`` over FMU i's states, driven inputs and needed outputs
        (SI units of the FMUs' variables, time in s).

    Returns
    -------
    numpy.ndarray
        ``J``, 1/s, square over all states.

    Raises
    ------
    ConfigError
        If the interface ``I - L D`` is singular (an algebraic loop with no solution).
    """
    A, B, C, D = _stacked(topo, models)
    n_in, n_out = B.shape[1], C.shape[0]
    L = np.zeros((n_in, n_out))
    for p in range(n_in):
        if topo.in_kind[p] == LINK:
            L[p, topo.in_src[p]] = 1.0
    if not n_in:
        return A
    try:
        return A + B @ np.linalg.solve(np.eye(n_in) - L @ D, L @ C)
    except np.linalg.LinAlgError:
        raise ConfigError("the connections form an algebraic loop with no solution (singular interface)") from None


def exponential_propagator(J: np.ndarray, h: float) -> np.ndarray:
    """``h phi1(h J) = int_0^h exp(J s) ds``: the top-right block of expm([[J, I], [0, 0]] h).

    Parameters
    ----------
    J : numpy.ndarray
        Jacobian of the coupled system, 1/s (:func:`coupled_jacobian`).
    h : float
        Physics step, s.

    Returns
    -------
    numpy.ndarray
        ``h phi1(h J)``, s, of ``J``'s shape.

    Examples
    --------
    >>> import numpy as np
    >>> exponential_propagator(np.zeros((1, 1)), 0.5)
    array([[0.5]])
    """
    n = J.shape[0]
    aug = np.zeros((2 * n, 2 * n))
    aug[:n, :n], aug[:n, n:] = J * h, np.eye(n) * h
    return linalg.expm(aug)[:n, n:]


def check_stable(J: np.ndarray, names: list[str]) -> None:
    """Refuse a coupled linearisation with a growing mode: a passive vibrator has none, so it
    points to a wrong parameter (a negative mass, stiffness or damping).

    Parameters
    ----------
    J : numpy.ndarray
        Jacobian of the coupled FMUs, 1/s (:func:`coupled_jacobian`).
    names : list of str
        The FMUs' component names (for the message).

    Raises
    ------
    SimulationError
        If an eigenvalue of ``J`` has a positive real part (beyond round-off).
    """
    if J.size == 0:
        return
    lam = np.linalg.eigvals(J)
    worst = lam[np.argmax(lam.real)]
    if worst.real > 1e-6 * max(1.0, abs(worst)):
        raise SimulationError(
            f"the coupled FMUs ({', '.join(names)}) are unstable: their linearisation has a mode growing at "
            f"{worst.real:.4g} 1/s ({abs(worst.imag) / (2 * np.pi):.4g} Hz); check the parameters "
            "(masses, stiffnesses and dampings must be positive)"
        )


def explicit_step_map(topo: Topology, models: list[tuple], h: float) -> np.ndarray:
    """The linear one-step map of the explicit scheme on ``z = [x; y(t); y(t - h)]``.

    Each FMU steps by the exact ZOH discretisation of its linearisation over h (its own
    doStep is that, or RK4 with |lambda| h <= 0.2, which is within 3e-6 of it).
    """
    nx = [m[0].shape[0] for m in models]
    x_off = np.concatenate([[0], np.cumsum(nx)]).astype(int)
    n_x, n_out = int(x_off[-1]), int(topo.out_off[-1])
    size = n_x + 2 * n_out
    prev = np.hstack([np.zeros((n_out, n_x)), np.eye(n_out), np.zeros((n_out, n_out))])
    old = np.hstack([np.zeros((n_out, n_x + n_out)), np.eye(n_out)])
    x_rows = np.zeros((n_x, size))
    new = np.zeros((n_out, size))
    for i, (A, B, C, D) in enumerate(models):
        lo, hi = int(topo.in_off[i]), int(topo.in_off[i + 1])
        u_mid, u_end = np.zeros((hi - lo, size)), np.zeros((hi - lo, size))
        for k, p in enumerate(range(lo, hi)):
            if topo.in_kind[p] != LINK:
                continue  # commands and noise are external to the stability of the scheme
            q = int(topo.in_src[p])
            if topo.unit_of_output(q) < i:
                u_mid[k], u_end[k] = 0.5 * (prev[q] + new[q]), new[q]
            else:
                u_mid[k] = u_end[k] = 1.5 * prev[q] - 0.5 * old[q]
        n = A.shape[0]
        aug = np.zeros((n + B.shape[1], n + B.shape[1]))
        aug[:n, :n], aug[:n, n:] = A * h, B * h
        phi = linalg.expm(aug)
        xs = np.zeros((n, size))
        xs[:, x_off[i] : x_off[i + 1]] = np.eye(n)
        x_new = phi[:n, :n] @ xs + phi[:n, n:] @ u_mid
        x_rows[x_off[i] : x_off[i + 1]] = x_new
        o_lo, o_hi = int(topo.out_off[i]), int(topo.out_off[i + 1])
        new[o_lo:o_hi] = C @ x_new + D @ u_end
    return np.vstack([x_rows, new, prev])


def check_explicit_step(topo: Topology, models: list[tuple], h: float, names: list[str]) -> None:
    """Refuse a physics step at which the explicit scheme is unstable, naming the largest stable one.

    Parameters
    ----------
    topo : Topology
        The flat layout.
    models : list of tuple
        Each FMU's linearisation ``(A, B, C, D)``, as for :func:`coupled_jacobian`.
    h : float
        Physics step, s.
    names : list of str
        The FMUs' component names (for the message).

    Raises
    ------
    ConfigError
        If the spectral radius of the scheme's one-step map at ``h`` exceeds 1.
    """

    def radius(step: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(explicit_step_map(topo, models, step)))))

    if radius(h) <= 1.0 + 1e-9:
        return
    lo, hi = 0.0, h
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) <= 1.0 + 1e-9 else (lo, mid)
    raise ConfigError(
        f"physics.step_s = {h:g} s is too large for the explicit coupling of {', '.join(names)}: its step map "
        f"grows (spectral radius {radius(h):.3g} > 1); the largest stable step is {lo:.3g} s. Use "
        'physics.coupling = "exact" (stable at any step), or a smaller physics.step_s'
    )
