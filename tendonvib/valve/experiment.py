"""The valve experiment: both ready systems (``emva-open-loop``, ``emva-decoupling``), their
impact velocities (exact and fitted, :mod:`tendonvib.valve.impacts`), ``emva.json``, a histogram
and the comparison beside the fragment's figures (the fragment: the bench results of the EMVA
study's section VI, :data:`FRAGMENT`).

``python -m tendonvib.valve.experiment --out DIR`` writes into ``DIR``: the two run files
(``emva-open-loop.h5``, ``emva-decoupling.h5``: ``x_mm`` and the ``land``, ``seat`` and ``open``
events tables), ``emva.json`` and ``emva_histogram.png`` (matplotlib, the ``plot`` extra). The
fragment's numbers are a check of the model, not a target it was tuned to: the comparison says by
how much the model differs and which modelling choice that rests on.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tendonvib.files import atomic_outputs
from tendonvib.valve.cycles import SCHEDULE
from tendonvib.valve.impacts import BAND, FIT_SAMPLES, SOFT, fit_error_bound, landings, statistics

__all__ = [
    "SYSTEMS",
    "FRAGMENT",
    "CHOICES",
    "summary",
    "comparison",
    "run_controllers",
    "fit_settings",
    "histogram",
    "run_experiment",
    "main",
]

SYSTEMS = {"open-loop": "emva-open-loop", "decoupling": "emva-decoupling"}

#: What the bench study of the EMVA (its section VI) reports, and nothing else.
FRAGMENT = {
    "open-loop": {"fraction_in_band": 0.85, "mean_mps": 0.5},
    "decoupling": {"mean_below_mps": 0.1, "fraction_below_soft_above": 0.55, "max_below_mps": 0.5},
}

#: The modelling choices a difference from the fragment rests on (tendonvib/models/valve/README.md).
CHOICES = (
    "magnet and supply parameters are typical, not the rig's (no published values were found): a 42-V "
    "supply against the motional EMF near the stop limits how fast the catching flux can change",
    "the decoupling law is our closest form of the 2010 paper's, which is not available here",
    "seeded plant variation (gas force, supply, coil temperature, friction) has typical, not measured, spreads",
    "the stops are rigid impacts with a constant restitution (0.3) and no seat damping or valve lash",
)


def _transitions(run) -> int:
    """Releases within the run: an opening and a closing per whole cycle."""
    s = SCHEDULE
    return 2 * int((float(run.attrs["config"]["duration_s"]) - s.first_release_s) // s.period_s)


def summary(run) -> dict:
    """Every landing's velocities and the statistics of the exact and the fitted ones.

    Parameters
    ----------
    run : Channels
        A valve run (:func:`~tendonvib.valve.impacts.landings`).

    Returns
    -------
    dict
        ``transitions`` (releases in the run), ``landings``, per landing ``time_s`` (s), ``side``,
        ``exact_mps`` and ``fitted_mps`` (m/s); the :class:`~tendonvib.valve.impacts.Statistics`
        of the ``exact`` and the ``fitted`` ones (as dicts), ``fit_minus_exact_max_mps`` (m/s), and
        the exact statistics per stop, ``seat`` and ``opening_magnet`` (None without landings there).

    Raises
    ------
    RecordingError
        Not a valve run, or no landing in it.
    """
    found = landings(run)
    exact, fitted = found["exact_mps"], found["fitted_mps"]
    return {
        "transitions": _transitions(run),
        "landings": int(len(exact)),
        "time_s": [float(t) for t in found["time_s"]],
        "side": [int(s) for s in found["side"]],
        "exact_mps": [float(v) for v in exact],
        "fitted_mps": [float(v) for v in fitted],
        "exact": statistics(exact).as_dict(),
        "fitted": statistics(fitted).as_dict(),
        "fit_minus_exact_max_mps": float(np.nanmax(np.abs(fitted - exact))),
        "seat": statistics(exact[found["side"] < 0]).as_dict() if np.any(found["side"] < 0) else None,
        "opening_magnet": statistics(exact[found["side"] > 0]).as_dict() if np.any(found["side"] > 0) else None,
    }


def comparison(results: dict) -> list[dict]:
    """The model's figures beside the fragment's (:data:`FRAGMENT`), with the difference.

    Parameters
    ----------
    results : dict
        Controller (``"open-loop"``, ``"decoupling"``) -> :func:`summary`.

    Returns
    -------
    list of dict
        Per figure: ``controller``, ``quantity``, ``fragment``, ``model`` (the exact velocities'
        figure) and ``difference`` (model minus fragment), in the quantity's unit.
    """
    rows = []
    ol, dc = results["open-loop"]["exact"], results["decoupling"]["exact"]
    for controller, quantity, fragment, model in (
        ("open-loop", "fraction of impact velocities in 0.2-0.8 m/s", 0.85, ol["fraction_in_band"]),
        ("open-loop", "mean impact velocity (m/s)", 0.5, ol["mean_mps"]),
        ("decoupling", "mean impact velocity (m/s), fragment: below", 0.1, dc["mean_mps"]),
        ("decoupling", "fraction below 0.1 m/s, fragment: more than", 0.55, dc["fraction_below_soft"]),
        ("decoupling", "largest impact velocity (m/s), fragment: below", 0.5, dc["max_mps"]),
    ):
        rows.append(
            {
                "controller": controller,
                "quantity": quantity,
                "fragment": fragment,
                "model": model,
                "difference": model - fragment,
            }
        )
    return rows


def run_controllers(n_cycles: int | None = None) -> dict:
    """Run both ready systems in memory (no run files).

    Parameters
    ----------
    n_cycles : int or None
        Cycles to run of each (None: all of them, :data:`~tendonvib.valve.cycles.CYCLES`).

    Returns
    -------
    dict
        Controller (``"open-loop"``, ``"decoupling"``) -> :func:`summary`.
    """
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import load_system

    s = SCHEDULE
    duration = None if n_cycles is None else round(s.first_release_s + n_cycles * s.period_s, 9)
    return {c: summary(simulate(load_system(name, duration_s=duration), keep=True)) for c, name in SYSTEMS.items()}


def fit_settings() -> dict:
    """The offline fit's window and its error bound at 1000 m/s^2 (the ready systems' DAQ: 20 kHz,
    14-bit ADC over +-10 V at 1 V/mm)."""
    rate, lsb = 20000.0, 20.0 / 2**14 * 1e-3  # the DAQ's rate; the ADC's step in m (1 V/mm)
    return {
        "samples": FIT_SAMPLES,
        "window_s": FIT_SAMPLES / rate,
        "error_bound_mps_at_1000_mps2": fit_error_bound(1000.0, rate, lsb),
    }


def histogram(results: dict, path: Path) -> None:
    """Histograms of the exact impact velocities of both controllers, with the fragment's bands
    (matplotlib, the ``plot`` extra).

    Parameters
    ----------
    results : dict
        Controller -> :func:`summary`.
    path : pathlib.Path
        The PNG file to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    top = max(max(r["exact_mps"], default=0.0) for r in results.values())
    bins = np.linspace(0.0, max(top, 1.0) * 1.05, 41)
    for name, r in results.items():
        ax.hist(r["exact_mps"], bins=bins, alpha=0.6, label=f"{name} ({r['landings']} landings)")  # type: ignore[arg-type]
    ax.axvspan(*BAND, color="0.9", zorder=0, label="0.2-0.8 m/s")
    ax.axvline(SOFT, color="k", ls="--", lw=1, label="0.1 m/s")
    ax.set_xlabel("impact velocity (m/s), exact, from the state events")
    ax.set_ylabel("landings")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=120)
    plt.close(fig)


def run_experiment(out: Path | str, force: bool = False, duration_s: float | None = None) -> dict:
    """Run both ready systems into ``out`` and write ``emva.json`` and ``emva_histogram.png``.

    Parameters
    ----------
    out : path-like
        Folder for the run files, ``emva.json`` and the histogram (made if missing).
    force : bool
        Replace earlier results there.
    duration_s : float or None
        Shorter runs, s (a quick look; the tests); None: the systems' own duration.

    Returns
    -------
    dict
        The JSON's content: ``systems``, ``fit`` (:func:`fit_settings`), ``controllers``
        (:func:`summary` each), ``fragment``, ``comparison`` (:func:`comparison`) and
        ``modelling_choices``.

    Raises
    ------
    OutputError
        An output exists and ``force`` is false, or cannot be written.
    """
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import load_system

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for controller, name in SYSTEMS.items():
        run = simulate(load_system(name, duration_s=duration_s), out / f"{name}.h5", force=force, keep=True)
        results[controller] = summary(run)
    content = {
        "systems": SYSTEMS,
        "fit": fit_settings(),
        "controllers": results,
        "fragment": FRAGMENT,
        "comparison": comparison(results),
        "modelling_choices": list(CHOICES),
    }
    with atomic_outputs([out / "emva.json", out / "emva_histogram.png"], force) as (json_path, png_path):
        json_path.write_text(json.dumps(content, indent=2) + "\n", encoding="utf-8")
        histogram(results, png_path)
    return content


def main(argv=None) -> int:  # pragma: no cover - the command line of the experiment
    """``python -m tendonvib.valve.experiment``: :func:`run_experiment`, then the comparison printed.

    Parameters
    ----------
    argv : list of str or None
        The arguments (``--out DIR``, ``--force``, ``--duration S``); None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status, 0.
    """
    parser = argparse.ArgumentParser(prog="python -m tendonvib.valve.experiment", description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True, help="folder for the run files, emva.json and the histogram")
    parser.add_argument("--force", action="store_true", help="replace earlier results there")
    parser.add_argument("--duration", type=float, help="shorter runs, s")
    args = parser.parse_args(argv)
    content = run_experiment(args.out, args.force, args.duration)
    for row in content["comparison"]:
        print(
            f"{row['controller']:10s} {row['quantity']:50s} fragment {row['fragment']:6.3f}  model {row['model']:6.3f}"
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
