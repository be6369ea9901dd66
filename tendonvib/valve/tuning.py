"""The open-loop current levels, tuned as a bench engineer tunes them: by trial and error.

The procedure (di Gaeta et al. only say "a sequence of proper levels of currents designed via a
trial and error approach"; this is one such, stated so it can be repeated):

1. Fix the parts nobody tunes cycle by cycle: the holding current (4 A, enough to hold against
   the springs' 400 N with a margin, :data:`HOLD_A`) and the length of the catch pulse (6 ms,
   longer than any transition).
2. Try every catch delay of :data:`DELAYS_S` (0 to 2 ms after the release, in 0.5-ms steps) with
   every catch current of :data:`CURRENTS_A` (6 to 12 A in 1-A steps), the same for both
   transitions, each over :data:`TRIAL_CYCLES` cycles of a plant varying as in the experiment but
   drawn from another seed (:data:`TUNING_SEED`), through the same co-simulation.
3. For each transition (opening, closing) keep the trials in which every transition landed, and
   of those the one with the lowest mean landing velocity (the first in grid order on a tie).

:func:`tune` runs it (about a minute); ``python -m tendonvib.valve.tuning`` prints the result, which
:data:`tendonvib.valve.cycles.OPEN_LOOP` holds.

The decoupling controller's gains (:func:`tune_decoupling`, ``python -m tendonvib.valve.tuning
decoupling``; the result is :data:`tendonvib.valve.cycles.DECOUPLING`), on the same tuning seed:

1. Fix what the physics fixes: the plan's share of the supply (0.9: a tenth of the 42 V kept for
   the feedback), the holding margin of the plan's end flux (10 N), the velocity gain
   (1000 1/s: a 1-ms velocity loop, slower than the flux can follow at 42 V over the last
   millimetre, where a faster one drops the flux and cannot rebuild it), the landing zone (1 mm)
   and the flux loop (0.1 ms, two DAQ periods).
2. Try every observer bandwidth of :data:`OBSERVER_RAD_S` with every final approach time of
   :data:`APPROACH_S` and every touch speed of :data:`TOUCH_MPS`, over :data:`DECOUPLING_CYCLES`
   cycles of the varied plant drawn from :data:`TUNING_SEED`.
3. Keep the trials in which every transition landed, and of those the one with the lowest mean
   landing velocity over both transitions (the first in grid order on a tie).
"""

from __future__ import annotations

import itertools
import json
import sys

import numpy as np

from tendonvib.errors import ConfigError

__all__ = [
    "HOLD_A",
    "CATCH_S",
    "DELAYS_S",
    "CURRENTS_A",
    "TRIAL_CYCLES",
    "TUNING_SEED",
    "OBSERVER_RAD_S",
    "APPROACH_S",
    "TOUCH_MPS",
    "DECOUPLING_CYCLES",
    "DECOUPLING_FIXED",
    "levels",
    "trial",
    "choose",
    "tune",
    "decoupling_trial",
    "choose_decoupling",
    "tune_decoupling",
]

HOLD_A = 4.0
CATCH_S = 6e-3
DELAYS_S = (0.0, 5e-4, 1e-3, 1.5e-3, 2e-3)
CURRENTS_A = (6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0)
TRIAL_CYCLES = 20
TUNING_SEED = 7
OBSERVER_RAD_S = (8000.0, 12000.0, 16000.0)
APPROACH_S = (5e-4, 1e-3, 2e-3)
TOUCH_MPS = (0.02, 0.05, 0.1)
DECOUPLING_CYCLES = 10
#: Step 1 of the decoupling procedure: the options it does not vary.
DECOUPLING_FIXED = {
    "plan_share": 0.9,
    "margin_N": 10.0,
    "velocity_gain_1_s": 1000.0,
    "land_m": 1e-3,
    "flux_time_s": 1e-4,
}


def levels(delay_s: float, catch_A: float) -> dict:
    """One transition's levels with the fixed hold current and catch length.

    Parameters
    ----------
    delay_s : float
        Delay of the catch current after the release, s.
    catch_A : float
        Catch current, A.

    Returns
    -------
    dict
        The options of :class:`~tendonvib.valve.controllers.Levels` (:data:`CATCH_S`, :data:`HOLD_A`).

    Examples
    --------
    >>> levels(1e-3, 8.0)
    {'delay_s': 0.001, 'catch_A': 8.0, 'catch_s': 0.006, 'hold_A': 4.0}
    """
    return {"delay_s": delay_s, "catch_A": catch_A, "catch_s": CATCH_S, "hold_A": HOLD_A}


def trial(delay_s: float, catch_A: float, cycles: int = TRIAL_CYCLES, seed: int = TUNING_SEED) -> dict:
    """One trial of the grid: the open-loop system with the same levels for both transitions,
    run in memory on the varied plant.

    Parameters
    ----------
    delay_s : float
        Catch delay after the release, s.
    catch_A : float
        Catch current, A.
    cycles : int
        Cycles to run.
    seed : int
        Seed of the plant's variation.

    Returns
    -------
    dict
        ``opening`` (lands on the opening magnet) and ``closing`` (on the seat), each with
        ``v_mps`` (the landing velocities, m/s) and ``all_landed`` (every transition landed).
    """
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import load_system
    from tendonvib.valve.cycles import system

    sysd = system("open-loop", cycles, seed)
    sysd["components"]["control"]["options"] |= {
        "opening": levels(delay_s, catch_A),
        "closing": levels(delay_s, catch_A),
    }
    table = simulate(load_system(sysd)).attrs["events"].get("land", {"side": np.zeros(0), "v_mps": np.zeros(0)})
    result = {}
    for name, side in (("opening", 1.0), ("closing", -1.0)):
        v = table["v_mps"][table["side"] == side]
        result[name] = {"v_mps": [float(x) for x in v], "all_landed": len(v) == cycles}
    return result


def choose(trials: dict[tuple[float, float], dict]) -> dict:
    """Step 3 of the procedure: per transition, the levels of the landed trial with the lowest
    mean landing velocity (the first in the trials' order on a tie).

    Parameters
    ----------
    trials : dict
        ``(delay_s, catch_A) -> trial(...)`` (s, A; :func:`trial`).

    Returns
    -------
    dict
        ``opening`` and ``closing``: :func:`levels` each.

    Raises
    ------
    ConfigError
        No trial landed every transition of one side.

    Examples
    --------
    >>> ok = {"v_mps": [0.4], "all_landed": True}
    >>> trials = {(0.0, 6.0): {"opening": ok, "closing": {"v_mps": [], "all_landed": False}},
    ...           (1e-3, 7.0): {"opening": {"v_mps": [0.6], "all_landed": True}, "closing": ok}}
    >>> chosen = choose(trials)
    >>> chosen["opening"]["delay_s"], chosen["closing"]["catch_A"]
    (0.0, 7.0)
    """
    chosen = {}
    for name in ("opening", "closing"):
        landed = [(np.mean(r[name]["v_mps"]), key) for key, r in trials.items() if r[name]["all_landed"]]
        if not landed:
            raise ConfigError(f"open-loop tuning: no trial of the grid landed every {name} transition")
        _, (delay_s, catch_A) = min(landed, key=lambda item: item[0])
        chosen[name] = levels(delay_s, catch_A)
    return chosen


def tune(delays=DELAYS_S, currents=CURRENTS_A, cycles: int = TRIAL_CYCLES) -> dict:
    """The whole procedure (see the module; about a minute): the levels chosen for the opening
    and the closing transition.

    Parameters
    ----------
    delays : sequence of float
        Catch delays to try, s.
    currents : sequence of float
        Catch currents to try, A.
    cycles : int
        Cycles per trial.

    Returns
    -------
    dict
        :func:`choose`'s levels.

    Raises
    ------
    ConfigError
        No trial landed every transition of one side.
    """
    trials = {(d, i): trial(d, i, cycles) for d, i in itertools.product(delays, currents)}
    return choose(trials)


def decoupling_trial(options: dict, cycles: int = DECOUPLING_CYCLES, seed: int = TUNING_SEED) -> dict:
    """One trial of the decoupling grid: the decoupling system with ``options``, run in memory
    on the varied plant.

    Parameters
    ----------
    options : dict
        Options of :class:`~tendonvib.valve.controllers.DecouplingController`, over the ready
        system's.
    cycles : int
        Cycles to run.
    seed : int
        Seed of the plant's variation.

    Returns
    -------
    dict
        ``v_mps`` (the landing velocities on both stops, m/s) and ``all_landed`` (every
        transition landed).
    """
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import load_system
    from tendonvib.valve.cycles import system

    sysd = system("decoupling", cycles, seed)
    sysd["components"]["control"]["options"] |= options
    table = simulate(load_system(sysd)).attrs["events"].get("land", {"v_mps": np.zeros(0)})
    v = [float(x) for x in table["v_mps"]]
    return {"v_mps": v, "all_landed": len(v) == 2 * cycles}


def choose_decoupling(trials: dict[tuple, dict]) -> tuple:
    """Step 3 of the decoupling procedure: the key of the landed trial with the lowest mean
    landing velocity (the first in the trials' order on a tie).

    Parameters
    ----------
    trials : dict
        Key -> :func:`decoupling_trial`.

    Returns
    -------
    tuple
        The chosen key.

    Raises
    ------
    ConfigError
        No trial landed every transition.

    Examples
    --------
    >>> choose_decoupling({(8000.0, 5e-4, 0.02): {"v_mps": [0.1], "all_landed": False},
    ...                    (12000.0, 2e-3, 0.05): {"v_mps": [0.3], "all_landed": True}})
    (12000.0, 0.002, 0.05)
    """
    landed = [(np.mean(r["v_mps"]), key) for key, r in trials.items() if r["all_landed"]]
    if not landed:
        raise ConfigError("decoupling tuning: no trial of the grid landed every transition")
    return min(landed, key=lambda item: item[0])[1]


def tune_decoupling(cycles: int = DECOUPLING_CYCLES) -> dict:
    """The whole decoupling procedure (see the module), each trial's mean printed to stderr.

    Parameters
    ----------
    cycles : int
        Cycles per trial.

    Returns
    -------
    dict
        The controller's options: :data:`DECOUPLING_FIXED` and the chosen ``observer_rad_s``
        (rad/s), ``approach_s`` (s) and ``touch_mps`` (m/s).

    Raises
    ------
    ConfigError
        No trial landed every transition.
    """
    trials = {}
    for w, a, v in itertools.product(OBSERVER_RAD_S, APPROACH_S, TOUCH_MPS):
        options = DECOUPLING_FIXED | {"observer_rad_s": w, "approach_s": a, "touch_mps": v}
        trials[(w, a, v)] = decoupling_trial(options, cycles)
        print(
            f"observer {w:g} rad/s, approach {a:g} s, touch {v:g} m/s: mean "
            f"{np.mean(trials[(w, a, v)]['v_mps']):.3f} m/s, all landed {trials[(w, a, v)]['all_landed']}",
            file=sys.stderr,
        )
    w, a, v = choose_decoupling(trials)
    return DECOUPLING_FIXED | {"observer_rad_s": w, "approach_s": a, "touch_mps": v}


if __name__ == "__main__":  # pragma: no cover - the tuning runs behind cycles.OPEN_LOOP and cycles.DECOUPLING
    json.dump(tune_decoupling() if sys.argv[1:] == ["decoupling"] else tune(), sys.stdout, indent=2)
    print()
