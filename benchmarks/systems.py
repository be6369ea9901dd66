"""The systems the benchmark times: the 60-s multisine experiment with the stiff rod, the same
experiment with the previous 337 Hz rod and the explicit coupling, the same experiment on a drawn
rig, and the variants of the scaling runs (fewer FMUs, other DAQ rates)."""

from __future__ import annotations

import copy

from tendonvib.cosim.system import DAQ_PARTS, Endpoint, System, load_config, load_system

SYSTEM = "multisine-encoder"

#: The drawn rig timed against the ideal one (``tendonvib run multisine-encoder --rig 3``).
DRAWN_RIG_SEED = 3

#: The rod before it was made stiff: a 337 Hz joint, run with the explicit coupling at 50 µs.
OLD_ROD = {"k_joint": 7e4, "d_joint": 3.3057, "m_slide": 0.13538, "d_slide": 4.6619}
OLD_ROD_OVERRIDES = ['physics.coupling="explicit"'] + [
    f"components.slide.parameters.{name}={value!r}" for name, value in OLD_ROD.items()
]

#: FMUs of the full system in the order they are added for the scaling by number of FMUs:
#: the plant alone first.
FMU_ORDER = ("speaker", "slide", "conditioning", "integrator")


def stiff_system(duration_s: float, overrides: list[str] | None = None) -> System:
    """The experiment as shipped: stiff rod (3 kHz joint), exact coupling."""
    return load_system(SYSTEM, overrides or [], duration_s=duration_s)


def old_rod_system(duration_s: float) -> System:
    """The same experiment with the 337 Hz rod and the explicit coupling at 50 µs."""
    return load_system(SYSTEM, OLD_ROD_OVERRIDES, duration_s=duration_s)


def drawn_rig_system(duration_s: float, seed: int = DRAWN_RIG_SEED) -> System:
    """The experiment as shipped on the rig ``seed`` draws (``rig = { seed = N }``): its component
    values within their tolerances, and its offsets, drifts and noise at the ADC
    (:mod:`tendonvib.cosim.imperfections`)."""
    return load_system(SYSTEM, [f"rig={seed}"], duration_s=duration_s)


def subset_config(components: tuple[str, ...]) -> dict:
    """The experiment's system restricted to the FMUs ``components`` (and the blocks that still
    have their inputs): connections, DAQ channels and recorded channels that lose their source
    are dropped. The speaker's inputs that lose their source keep their start values."""
    config = copy.deepcopy(load_config(SYSTEM))
    fmus = {name for name, spec in config["components"].items() if "block" not in spec}
    removed = fmus - set(components)
    for name in removed:
        del config["components"][name]
    while True:
        kept = []
        fed = set()
        for c in config["connections"]:
            src, _, dst = (s.strip() for s in c.partition("->"))
            s, d = Endpoint.parse(src), Endpoint.parse(dst)
            if s.component in removed or d.component in removed:
                continue
            kept.append((c, s, d))
            if d.component in DAQ_PARTS:
                fed.add(str(d))
        # a DAQ channel read by a block must be fed by an FMU; a block without its inputs goes
        lost = {str(s) for _, s, d in kept if s.component in ("adc", "encoder") and str(s) not in fed}
        blocks_lost = {d.component for _, s, d in kept if str(s) in lost}
        connections = [c for c, s, d in kept if str(s) not in lost]
        if not blocks_lost and connections == config["connections"]:
            break
        for name in blocks_lost:
            config["components"].pop(name, None)
        removed |= blocks_lost
        config["connections"] = connections
    fed = {c.partition("->")[2].strip() for c in config["connections"]}
    for key, spec in list(config["record"].items()):
        src = Endpoint.parse(spec["from"])
        if src.component in removed or (src.component in ("adc", "encoder") and str(src) not in fed):
            del config["record"][key]
    return config


def subset_system(components: tuple[str, ...], duration_s: float) -> System:
    """The experiment with the FMUs ``components`` only (:func:`subset_config`)."""
    return load_system(subset_config(components), duration_s=duration_s)


def rate_system(rate_hz: float, duration_s: float) -> System:
    """The experiment with the DAQ at ``rate_hz`` (the physics step stays 50 µs)."""
    return load_system(SYSTEM, [f"daq.rate_hz={rate_hz!r}"], duration_s=duration_s)
