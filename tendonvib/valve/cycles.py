"""The valve experiment as co-simulation systems: the actuator FMU, a controller, the DAQ, and
the cycle-to-cycle variation of the plant drawn from a seed.

Each cycle (:class:`~tendonvib.valve.controllers.Schedule`: 20 ms, opening release at its start,
closing release 9 ms later) the plant takes new values of four tunable parameters of
``Valve.Actuator`` (``[[changes]]`` of the system, 1 ms before the cycle's opening release):

============  ==============================  =============================================
parameter     draw                            what varies
============  ==============================  =============================================
``F_gas0``    N(5, 2) N, at least 0           gas force on the valve, closing direction
``V_supply``  N(42, 0.5) V                    supply voltage of the H-bridges (42-V net)
``T_coil``    343.15 K + 20 K x U(0, 1)       coil temperature, 70-90 degC: coil resistance
``c``         N(5, 0.25) N s/m, at least 1    viscous friction (oil temperature, wear)
============  ==============================  =============================================

The spreads are typical of a bench (not from the sources): they are the model's input, not its
result. Both ready systems draw the same plant from the same seed, so the two controllers meet the
same cycles. :func:`write_ready_systems` writes ``emva-open-loop.toml`` and
``emva-decoupling.toml`` into ``tendonvib/cosim/configs`` (``python -m tendonvib.valve.cycles``);
a test checks that the shipped files are what it writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from tendonvib.files import atomic_output
from tendonvib.valve.controllers import Schedule

__all__ = [
    "FMU",
    "SCHEDULE",
    "CYCLES",
    "SEED",
    "OPEN_LOOP",
    "DECOUPLING",
    "RECORD",
    "variation",
    "changes",
    "system",
    "toml_text",
    "configs_dir",
    "write_ready_systems",
]

FMU = "Valve.Actuator"
SCHEDULE = Schedule()
CYCLES = 110  # 220 valve events (landings) per controller
SEED = 2010
#: The open-loop levels from :mod:`tendonvib.valve.tuning` (the procedure and its grid are there).
OPEN_LOOP = {
    "opening": {"delay_s": 2.0e-3, "catch_A": 8.0, "catch_s": 6.0e-3, "hold_A": 4.0},
    "closing": {"delay_s": 2.0e-3, "catch_A": 7.0, "catch_s": 6.0e-3, "hold_A": 4.0},
}
#: The decoupling controller's options from :func:`tendonvib.valve.tuning.tune_decoupling` (the
#: procedure and its grid are there), with the mean gas force its model assumes.
DECOUPLING = {
    "plan_share": 0.9,
    "margin_N": 10.0,
    "velocity_gain_1_s": 1000.0,
    "land_m": 0.001,
    "flux_time_s": 0.0001,
    "observer_rad_s": 12000.0,
    "approach_s": 0.002,
    "touch_mps": 0.05,
}
#: Records: the position through the ADC (1 V/mm) and the impact events (tendonvib.cosim.events).
RECORD = {
    "x_mm": {"from": "adc.x", "unit": "mm", "sensitivity": "1 V/mm"},
    "lift_mm": {"from": "valve.x_out", "scale": 1000.0, "unit": "mm"},
    "i_c_A": {"from": "valve.i_c"},
    "i_o_A": {"from": "valve.i_o"},
    "land_count": {"from": "valve.land_count"},
    "land_time_s": {"from": "valve.land_time"},
    "land_v_mps": {"from": "valve.land_v"},
    "land_side": {"from": "valve.land_side"},
    "seat_count": {"from": "valve.seat_count"},
    "seat_time_s": {"from": "valve.seat_time"},
    "seat_v_mps": {"from": "valve.seat_v"},
    "open_count": {"from": "valve.open_count"},
    "open_time_s": {"from": "valve.open_time"},
    "open_v_mps": {"from": "valve.open_v"},
}


def variation(n_cycles: int, seed: int) -> list[dict[str, float]]:
    """The plant's parameters in each cycle, drawn as the module's table says.

    Parameters
    ----------
    n_cycles : int
        Number of cycles.
    seed : int
        Seed of the generator (:func:`numpy.random.default_rng`).

    Returns
    -------
    list of dict
        Per cycle, ``valve.F_gas0`` (N), ``valve.V_supply`` (V), ``valve.T_coil`` (K) and
        ``valve.c`` (N s/m).

    Examples
    --------
    >>> draw = variation(1, 2010)[0]
    >>> sorted(draw), round(draw["valve.V_supply"], 2)
    (['valve.F_gas0', 'valve.T_coil', 'valve.V_supply', 'valve.c'], 41.66)
    """
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_cycles):
        draws.append(
            {
                "valve.F_gas0": max(0.0, float(rng.normal(5.0, 2.0))),
                "valve.V_supply": float(rng.normal(42.0, 0.5)),
                "valve.T_coil": 343.15 + 20.0 * float(rng.uniform()),
                "valve.c": max(1.0, float(rng.normal(5.0, 0.25))),
            }
        )
    return draws


def changes(n_cycles: int, seed: int) -> list[dict]:
    """The ``[[changes]]`` of the variation: each cycle's values 1 ms before its opening release.

    Parameters
    ----------
    n_cycles : int
        Number of cycles.
    seed : int
        Seed of :func:`variation`.

    Returns
    -------
    list of dict
        ``at_s`` (s, on :data:`SCHEDULE`) and ``parameters`` (:func:`variation`'s values).

    Examples
    --------
    >>> [c["at_s"] for c in changes(2, 2010)]
    [0.004, 0.024]
    """
    s = SCHEDULE
    return [
        {"at_s": round(s.first_release_s + k * s.period_s - 1e-3, 9), "parameters": values}
        for k, values in enumerate(variation(n_cycles, seed))
    ]


def system(controller: str, n_cycles: int = CYCLES, seed: int = SEED) -> dict:
    """The ready system of one controller, as a dict (the content of its TOML).

    Parameters
    ----------
    controller : str
        ``"open-loop"`` (:data:`OPEN_LOOP`) or ``"decoupling"`` (:data:`DECOUPLING`).
    n_cycles : int
        Number of cycles: the run's duration and its ``[[changes]]``.
    seed : int
        Seed of the plant's variation (:func:`variation`) and of the run.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        An unknown controller.
    """
    s = SCHEDULE
    schedule = {"period_s": s.period_s, "first_release_s": s.first_release_s, "open_s": s.open_s}
    connections = [
        "control.u_c -> dac.u_c",
        "control.u_o -> dac.u_o",
        "dac.u_c -> valve.u_c",
        "dac.u_o -> valve.u_o",
        "valve.x_sensor -> adc.x",
    ]
    if controller == "open-loop":
        control = {"block": "valve_open_loop", "options": OPEN_LOOP | {"schedule": schedule}}
        record = dict(RECORD)
    elif controller == "decoupling":
        options = DECOUPLING | {"schedule": schedule, "model": {"F_gas0": 5.0}}
        control = {"block": "valve_decoupling", "options": options}
        connections += [
            "adc.x -> control.x",
            "valve.i_c_sensor -> adc.i_c",
            "valve.i_o_sensor -> adc.i_o",
            "adc.i_c -> control.i_c",
            "adc.i_o -> control.i_o",
        ]
        record = RECORD | {"x_est_mm": {"from": "control.x_est_m", "scale": 1000.0, "unit": "mm"}}
    else:
        raise ValueError(f"unknown valve controller {controller!r}: 'open-loop' or 'decoupling'")
    return {
        "name": f"emva-{controller}",
        "description": f"EMVA valve seating, {controller} control, {n_cycles} cycles with seeded variation",
        "duration_s": round(s.first_release_s + n_cycles * s.period_s, 9),
        "seed": seed,
        "connections": connections,
        "physics": {"step_s": 5e-5, "coupling": "explicit"},
        "daq": {"rate_hz": 20000.0, "adc": {"bits": 14, "range_V": 10.0}, "dac": {"bits": 12, "range_V": 10.0}},
        "components": {"valve": {"fmu": FMU}, "control": control},
        "record": record,
        "changes": changes(n_cycles, seed),
    }


def _toml_value(value) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value) if isinstance(value, float) else str(value)


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").isalnum() else f'"{key}"'


def toml_text(sysd: dict) -> str:
    """A system dict as the TOML of a ready system (``changes`` as ``[[changes]]`` tables).

    Parameters
    ----------
    sysd : dict
        A system as :func:`system` gives it.

    Returns
    -------
    str
        The TOML text, with a header naming its generator.
    """
    lines = [
        "# Generated by `python -m tendonvib.valve.cycles` (tendonvib/valve/cycles.py): the EMVA",
        "# experiment, its schedule, controller and seeded cycle-to-cycle variation. Edit the module.",
    ]
    for key in ("name", "description", "duration_s", "seed", "connections"):
        lines.append(f"{key} = {_toml_value(sysd[key])}")
    for section in ("physics", "daq"):
        lines += ["", f"[{section}]"] + [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in sysd[section].items()]
    for name, comp in sysd["components"].items():
        lines += ["", f"[components.{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in comp.items()]
    lines += ["", "[record]"] + [f"{k} = {_toml_value(v)}" for k, v in sysd["record"].items()]
    for change in sysd["changes"]:
        lines += ["", "[[changes]]", f"at_s = {change['at_s']!r}", f"parameters = {_toml_value(change['parameters'])}"]
    return "\n".join(lines) + "\n"


def configs_dir() -> Path:
    """Where the ready systems live (``tendonvib/cosim/configs``)."""
    return Path(__file__).resolve().parent.parent / "cosim" / "configs"


def write_ready_systems(folder: Path | str | None = None, force: bool = True) -> list[Path]:
    """Write ``emva-open-loop.toml`` and ``emva-decoupling.toml`` (atomically).

    Parameters
    ----------
    folder : path-like or None
        Where to write them (None: :func:`configs_dir`).
    force : bool
        Replace existing files.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    OutputError
        A file exists and ``force`` is false, or cannot be written.
    """
    folder = Path(folder) if folder is not None else configs_dir()
    paths = []
    for controller in ("open-loop", "decoupling"):
        path = folder / f"emva-{controller}.toml"
        with atomic_output(path, force) as partial:
            partial.write_text(toml_text(system(controller)), encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":  # pragma: no cover - the generator of the shipped files
    for written in write_ready_systems():
        print(written, file=sys.stdout)
