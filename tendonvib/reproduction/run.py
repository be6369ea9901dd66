"""``tendonvib reproduce``: run section III's experiments, write their JSON files and figures,
and the report whose text :mod:`.sections` chooses from the comparisons of :mod:`.comparisons`.

Every output goes through :mod:`tendonvib.files` (written whole, then renamed) into a temporary
folder beside the output folder, and all of them are moved into it only when the reproduction
is complete: an error or Ctrl-C leaves nothing. A folder that holds any of them is refused
before anything runs, unless ``force`` is given. The output folder is locked while a
reproduction runs (:func:`tendonvib.files.output_lock`): a second reproduction into it is
refused at once, and the one holding the lock removes the staging folders a killed one left.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tendonvib import files, interrupts
from tendonvib.errors import OutputError
from tendonvib.files import output_lock, write_json
from tendonvib.reproduction import (
    comparisons,
    figures,
    realism,
    rig_spread,
    rig_spread_section,
    sections,
    valve_section,
)
from tendonvib.reproduction import control as amplitude_control
from tendonvib.reproduction import experiments as ex
from tendonvib.reproduction.identification import detached, table2
from tendonvib.reproduction.register import register
from tendonvib.reproduction.report import Report
from tendonvib.reproduction.table1 import table1

__all__ = [
    "JSON_FILES",
    "REPORT_FILES",
    "SECTIONS",
    "RIG",
    "outputs",
    "output_folder",
    "staging",
    "publish",
    "reproduce",
    "build_report",
]

#: Result name -> its JSON file in the output folder.
JSON_FILES = {
    "setup": "setup.json",
    "table1": "table1.json",
    "filters": "filters.json",
    "table2": "table2.json",
    "detached": "detached.json",
    "feedforward": "feedforward.json",
    "encoder_mass": "encoder_mass.json",
    "small_displacement": "small_displacement.json",
    "realism": "realism.json",
    "control": "control.json",
    "valve": "valve.json",
    "conclusions": "conclusions.json",
}
REPORT_FILES = ("report.md", "report.html")
#: The report's sections, in order; each takes (report, results, comparisons) and is left out
#: when a result it needs is missing.
SECTIONS = (
    (sections.intro, "setup"),
    (sections.not_reproduced_section, "setup"),
    (sections.table1_section, "table1"),
    (sections.filters_section, "filters"),
    (sections.table2_section, "table2"),
    (sections.detached_section, "detached"),
    (sections.feedforward_section, "feedforward"),
    (sections.encoder_mass_section, "encoder_mass"),
    (sections.small_displacement_section, "small_displacement"),
    (realism.section, "realism"),
    (rig_spread_section.section, "realism"),
    (sections.control_section, "control"),
    (valve_section.section, "valve"),
    (sections.register_section, "setup"),
)
#: The rig every run of this reproduction is made on.
RIG = {
    "name": "ideal",
    "description": "every part at its Modelica start value, no component tolerances, and no sensor noise except "
    "where a study adds it",
}


def outputs() -> list[str]:
    """The name of every file ``reproduce`` writes into its folder."""
    control_figures = [amplitude_control.figure_name(load) for load in amplitude_control.LOADS]
    return [*JSON_FILES.values(), *figures.NAMES.values(), *control_figures, valve_section.FIGURE, *REPORT_FILES]


def output_folder(out_dir: Path | str, force: bool = False) -> Path:
    """The reproduction's folder, checked but not created: refused if it is a file, cannot be
    written, or holds any output of a previous reproduction (unless ``force``).

    Parameters
    ----------
    out_dir : path-like
        The output folder.
    force : bool
        Accept a folder that holds outputs of a previous reproduction (they will be replaced).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        It is a file, cannot be written, or holds outputs and ``force`` is false.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out} is a file; give a folder for the report")
    present = [name for name in outputs() if (out / name).exists()]
    if present and not force:
        what = "a previous reproduction" if "report.md" in present else "outputs of a reproduction"
        raise OutputError(
            f"{out} holds {what} ({', '.join(present[:4])}{', ...' if len(present) > 4 else ''}); "
            "give --force (force=True) to replace them"
        )
    if out.is_dir() and not os.access(out, os.W_OK):
        raise OutputError(f"cannot write into {out}: permission denied")
    return out


def _make_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns those it created, innermost first."""
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {folder}: {exc.strerror or exc}") from None
    return missing


#: A staging folder's name: ``mkdtemp``'s prefix, its 8 random characters, its suffix.
_STAGE = r"\.{prefix}\.[a-z0-9_]{{8}}\.partial"


def _stage_places(place: Path) -> tuple[tuple[Path, str], ...]:
    """Where staging folders of output folder ``place`` go, and their prefix: beside it, or
    inside it when only ``place`` can be written."""
    return (place.parent, place.name), (place, "reproduce")


def _remove_stale(place: Path) -> None:
    """Remove the staging folders that killed reproductions into ``place`` left (SIGKILL, a
    power cut): with the lock of ``place`` held, none of their owners is running."""
    for folder, prefix in _stage_places(place):
        pattern = re.compile(_STAGE.format(prefix=re.escape(prefix)))
        with contextlib.suppress(OSError):
            for path in folder.iterdir():
                if pattern.fullmatch(path.name) and path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path, ignore_errors=True)


def _make_stage(place: Path) -> Path:
    """A new empty staging folder beside ``place`` (inside it when only ``place`` can be written)."""
    (beside, prefix), (inside, own) = _stage_places(place)
    try:
        return Path(tempfile.mkdtemp(prefix=f".{prefix}.", suffix=".partial", dir=beside))
    except OSError as exc:
        if not place.is_dir():
            raise OutputError(f"cannot write into {beside}: {exc.strerror or exc}") from None
    try:
        return Path(tempfile.mkdtemp(prefix=f".{own}.", suffix=".partial", dir=inside))
    except OSError as exc:
        raise OutputError(f"cannot write into {place}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def staging(out: Path, force: bool = False) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``out`` (inside it when only ``out`` can be
    written), with ``out`` locked; it is removed when the block ends, on any exception including
    KeyboardInterrupt, and so are the parents of ``out`` this created if the block fails.

    Under the lock, ``out`` is checked again (:func:`output_folder`) and the staging folders of
    killed reproductions are removed; a reproduction into ``out`` running meanwhile holds the
    lock, and this one is refused at once (:class:`~tendonvib.errors.OutputError`), its staging
    folder untouched.

    Parameters
    ----------
    out : pathlib.Path
        The output folder.
    force : bool
        As :func:`output_folder`'s.

    Yields
    ------
    pathlib.Path
        The staging folder.

    Raises
    ------
    OutputError
        ``out`` is the root folder or refused by :func:`output_folder`, a reproduction into it is
        running, or no staging folder can be made.
    """
    place = out.resolve()
    if not place.name:
        raise OutputError(f"--out {out} is the root folder; give a folder for the report")
    created = _make_folders(out.parent)
    writable_parent = os.access(place.parent, os.W_OK) or not place.is_dir()
    try:
        with output_lock(place if writable_parent else place / ".reproduce"):
            output_folder(out, force)  # again, now that no other reproduction can change it
            _remove_stale(place)
            stage = _make_stage(place)
            try:
                yield stage
            finally:
                shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        files.remove_empty_folders(created)
        raise


def publish(stage: Path, out: Path) -> None:
    """Move every output from ``stage`` into ``out`` (created if needed), replacing earlier ones,
    the reports last, all or none (:func:`tendonvib.files.publish`: after a failure every earlier
    output is as it was); anything else in ``stage`` (the Dask sweep's working folder) is left.

    Parameters
    ----------
    stage : pathlib.Path
        The staging folder, holding every output.
    out : pathlib.Path
        The output folder.

    Raises
    ------
    OutputError
        ``out`` cannot be made, or an output cannot be moved.
    """
    with interrupts.deferred(drop=True):  # the renames are not cut in half
        try:
            out.mkdir(exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot move the reproduction into {out}: {exc.strerror or exc}") from None
        names = sorted(outputs(), key=lambda n: n in REPORT_FILES)
        files.publish([(stage / name, out / name) for name in names])


def _identify_and_control(r: dict, out: Path, quick: bool, stage) -> None:
    stage("identification, attached and detached (Table II, Figs. 3-4)")
    r["table2"], att = table2(quick)
    r["detached"], det = detached(r["table2"], quick)
    figures.fig3(att, out)
    figures.fig4(det, out)
    stage("feedforward tracking (Fig. 5)")
    models = {
        "paper-method": ex.feedforward_model(r["detached"]["paper_method"]["1-100 Hz"]["digital"]),
        "chain-compensated": ex.feedforward_model(r["detached"]["pipeline"]["digital"]),
    }
    r["feedforward"], ffx = ex.feedforward(models, quick)
    figures.fig5(ffx, out)
    stage("amplitude control on tissue loads")
    study, arrays = amplitude_control.control_study(quick, model=models["chain-compensated"])
    amplitude_control.control_figures(study, arrays, out)
    r["control"], r["setup"]["control"] = study["loads"], study["settings"]


def _run(out: Path, quick: bool, progress) -> dict:
    """Run everything and write every output into the empty folder ``out``."""
    t_start = time.perf_counter()
    count = iter(range(1, 9))

    def stage(text):
        progress(f"[{next(count)}/8] {text} ({time.perf_counter() - t_start:.0f} s)")

    r: dict[str, Any] = {"setup": ex.setup() | {"rig": RIG}, "quick": quick}
    stage("Table I: sweeps at seven rates, decimated, swept cosine, corners")
    r["table1"], t1x = table1(quick)
    r["table1"]["fig2_inset"] = figures.inset(t1x["run20k"])
    figures.fig2(t1x["run20k"], out)
    figures.table1_plot(r["table1"], out)
    stage("filter study")
    r["filters"] = ex.filter_study(t1x["run20k"])
    figures.filters_plot(r["filters"], out)
    _identify_and_control(r, out, quick, stage)
    stage("encoder-mass sweep (Dask)")
    r["encoder_mass"] = ex.encoder_mass(out, quick)
    figures.mass_plot(r["encoder_mass"], out)
    stage("small-displacement study; filters, noise and small displacements on a drawn rig")
    r["small_displacement"] = ex.small_displacement(quick)
    figures.small_plot(r["small_displacement"], out)
    r["realism"], realism_arrays = realism.study(quick)
    realism.figures(r["realism"], realism_arrays, out)
    stage("identification and lock-in control over drawn rigs")
    model = ex.feedforward_model(r["detached"]["paper_method"]["1-100 Hz"]["digital"])
    r["realism"] |= rig_spread.study(model, quick, progress)
    rig_spread_section.figure(r["realism"], out)
    r["valve"] = valve_section.study(quick)
    valve_section.figure(r["valve"], out)
    r["setup"]["register"] = register(r)
    r["wall_s"] = time.perf_counter() - t_start
    report, r["conclusions"] = build_report(r)
    for name, file in JSON_FILES.items():
        write_json(r[name], out / file)
    report.write(out)
    return r


def reproduce(out_dir: Path | str, quick: bool = False, force: bool = False, progress=print) -> dict:
    """Run everything and write ``out_dir/report.{md,html}``, the JSON files and the figures;
    returns the results (name -> the data of its JSON file).

    The outputs are written into a temporary folder beside ``out_dir`` and moved into it only
    when all of them are; an error or Ctrl-C leaves ``out_dir`` as it was and nothing beside it.
    ``out_dir`` is locked meanwhile: a second reproduction into it is refused at once, and a
    staging folder a killed one left beside it is removed.
    Ctrl-C, however a library passes it on, is one KeyboardInterrupt saying nothing was written.

    Parameters
    ----------
    out_dir : path-like
        The output folder.
    quick : bool
        Shorter signals (the same experiments; for CI).
    force : bool
        Replace the outputs of a previous reproduction there.
    progress : callable
        Called with a line of text at each stage.

    Returns
    -------
    dict
        Result name -> the data of its JSON file.

    Raises
    ------
    OutputError
        The folder is refused (:func:`output_folder`) or cannot be written.
    KeyboardInterrupt
        On Ctrl-C; nothing was written.
    """
    out = output_folder(out_dir, force)

    def checked(line):  # Ctrl-C is taken at every stage, and in the runs and fits within them
        interrupts.check()
        progress(line)

    try:
        with staging(out, force) as stage, interrupts.deferred():
            r = _run(stage, quick, checked)
            interrupts.check()
            publish(stage, out)
    except BaseException as exc:
        if interrupts.from_interrupt(exc):
            raise KeyboardInterrupt(f"nothing was written to {out}") from exc
        raise
    progress(f"done in {r['wall_s']:.0f} s: {out / 'report.html'}")
    return r


def build_report(results: dict) -> tuple[Report, dict]:
    """The report of a reproduction's results, and the comparisons its sentences were chosen
    from: each claim and cause that a sentence states carries that sentence's words (``said``).

    Parameters
    ----------
    results : dict
        Result name -> the data of its JSON file; a section whose result is missing is left out
        (:data:`SECTIONS`).

    Returns
    -------
    (Report, dict)
        The report (:class:`~.report.Report`) and the comparisons (``conclusions.json``).
    """
    found = comparisons.all_comparisons(results)
    realism.comparisons(results, found)
    rig_spread_section.comparisons(results, found)
    valve_section.comparisons(results, found)
    title = "Reproduction of Celik, Gilbert & O'Malley (2013), section III"
    rep = Report(title + (" — quick run" if results.get("quick") else ""))
    for section, needs in SECTIONS:
        if needs in results:
            section(rep, results, found)
    for kind in ("claims", "causes"):
        for cid, entry in found[kind].items():
            if cid in rep.phrases[kind]:
                entry["said"] = rep.phrases[kind][cid]
    return rep, found
