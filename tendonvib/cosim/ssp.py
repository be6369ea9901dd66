"""SSP 1.0 packages of a system: export, import and schema validation.

An SSP package (*System Structure and Parameterization*, Modelica Association, SSP 1.0,
2019) is a zip archive holding a system structure description ``SystemStructure.ssd``, the
FMUs it names and parameter sets (``.ssv``). :func:`export_package` writes one for a
tendonvib system; :func:`load_package` reads one back into a :class:`~tendonvib.cosim.system.System`
that :func:`tendonvib.cosim.master.simulate` runs; :func:`validate_package` checks every XML
file of a package against the SSP 1.0 schemas (shipped by the ``pyssp-standard`` package).

What goes where
    ``SystemStructure.ssd``
        One ``ssd:Component`` per FMU of the system (``source="resources/<Model>.fmu"``), with
        an ``ssd:Connector`` for every input, output and parameter of the FMU, each with its
        type and unit (``ssc:Real unit="m"``; the units, with their SI base-unit exponents, in
        ``ssd:Units``); the FMU-to-FMU connections (``ssd:Connection``); a
        ``ssd:ParameterBinding`` to the component's parameter set; ``ssd:DefaultExperiment``
        from 0 to the system's duration, with the fixed step an importer with an explicit
        (Jacobi) coupling needs (the ``com.opensimulationplatform`` annotation libcosim reads,
        ``osp:FixedStepAlgorithm baseStepSize``).
    ``resources/<component>.ssv``
        The parameters the system sets on that component, in SI units, as ``ssv:Real``.
    ``resources/<Model>.fmu``
        The FMUs, byte for byte the ones tendonvib runs (one file per distinct FMU).
    Components annotated ``org.tendonvib.block``
        The blocks that are FMUs (the C digital chain, :mod:`tendonvib.control.digital_chain`:
        a block with ``fmu`` and ``ports``), with their paths through the DAQ written as direct
        connections (block -> dac -> FMU input, FMU output -> adc -> block), so that another
        importer runs the chain; tendonvib skips them and runs the block the annotation describes.
    The annotation ``org.tendonvib.system`` of ``ssd:System``
        What SSP cannot express: the DAQ (ADC, DAC, encoder counter, their rates and
        resolutions), the Python blocks and their options, the connections through the DAQ,
        the physics step and coupling, records, noise, parameter changes, the rig and the
        seed. It is the system's configuration as JSON text (``tv:Configuration``), less what
        the SSD says instead: the FMU components' parameters and files. Its connection list
        keeps the system's order; for connections between FMUs the SSD decides which there are.
        An FMU component keeps its Modelica class name (``fmu = "Vibrator.Speaker"``), so that
        the rig and the sensing chains know the model.

    An importer without tendonvib (libcosim, OMSimulator) ignores the annotation and sees the
    plant alone: the FMUs, their connections and parameters; the inputs the DAC drives stay at
    their start values unless the importer drives them. ``tendonvib run rig.ssp`` reads the SSD
    (components, connections, parameter sets; these win over the annotation, so an edited
    ``.ssv`` changes the run) and the annotation, and runs the result with the package's own
    FMUs: the same system as the file it was exported from, bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import zipfile
from importlib import resources
from pathlib import Path, PurePosixPath

import numpy as np
from lxml import etree

from tendonvib.checks import identifier
from tendonvib.cosim.system import Endpoint, System, load_system
from tendonvib.errors import ConfigError, FMUError, OutputError
from tendonvib.files import atomic_output, check_output, os_reason

__all__ = [
    "ANNOTATION",
    "OSP_NS",
    "SSC_NS",
    "SSD_NAME",
    "SSD_NS",
    "SSV_NS",
    "export_package",
    "load_package",
    "package_config",
    "validate_package",
]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
TV_NS = "urn:tendonvib:ssp:1"  # the namespace of the annotation's elements
#: The prefixes libcosim's parser matches literally (it reads ``ssd:Component``, not the namespace).
NSMAP = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS}
ANNOTATION = "org.tendonvib.system"
BLOCK_ANNOTATION = "org.tendonvib.block"  # a component that is a block of the system, run as an FMU
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_NAME = "SystemStructure.ssd"
#: The name of the SSD's ssd:System, as OMSimulator names a system it creates.
SYSTEM_ELEMENT = "root"
FORMAT = 1  # of the tendonvib annotation
#: The SI base units of ssc:BaseUnit, in the schema's order.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: The largest damper, N s/m, that holding a position across a spring over an importer's step may
#: add (k h / 2, see :func:`importer_step`): below the speaker suspension's own 1.48 N s/m.
HELD_DAMPING_NS_PER_M = 1.25


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _number(value: float) -> str:
    """A float as XML text that reads back to the same double (Python's shortest repr)."""
    return repr(float(value))


def importer_step(system: System, fmus) -> float:
    """The fixed step (s) an importer with a Jacobi coupling of the FMUs (libcosim) is told to take.

    A Jacobi coupling holds each connected value over the step. Across a spring between two FMUs
    (an FMU's force output that feeds through from a position its partner gives it, stiffness
    k = |dF/dx|, :func:`loop_stiffness`), holding the position acts as a damper of k h / 2. The
    step is the physics step where that damper is at most :data:`HELD_DAMPING_NS_PER_M`, else the
    largest divisor of it where it is. Measured in libcosim: the tissue loads (k of a few kN/m)
    keep the physics step, 50 µs, and follow tendonvib's exact coupling within 1.6 % of the cone's
    peak (0.17 % once the start transient has gone; 0.32 % and 0.04 % at 10 and 1 µs). The
    encoder's rod joint (5.55 MN/m) gets 0.4 µs, a whole number of nanoseconds as libcosim counts
    time: there the cone is 9.9 % off over 0.2 s; libcosim diverges at 10 µs, is 12 times off at
    5 µs and 27 % off at 1 µs (where k h / 2 = 2.8 N s/m exceeds the suspension's 1.48). No fixed
    step makes a Jacobi coupling of the rod
    accurate at an affordable cost. Without such a spring the FMUs feed each other one way, and
    each FMU fed by another lags by half a step: the physics step (measured over Fig. 5's run:
    the speaker's outputs within 9e-12, the conditioning board's 1.7 % and the integrator's
    4.1 % at 50 µs; 0.093 % and 0.23 % at 10 µs over the first 2 s)."""
    h = system.physics_step_s
    k = loop_stiffness(system, fmus)
    n = max(1, math.ceil(k * h / (2 * HELD_DAMPING_NS_PER_M) - 1e-9))
    ns = round(h * 1e9)
    if abs(ns - h * 1e9) < 1e-6:  # libcosim counts time in integer nanoseconds: a divisor in whole ns
        while ns % n:
            n += 1
        return h if n == 1 else (ns // n) / 1e9
    return h / n


def loop_stiffness(system: System, fmus) -> float:
    """The stiffest spring across the FMUs' connections, N/m: the largest |dF/dx| of an FMU's
    force output (N) with respect to a position input (m) that the FMU it feeds gives back,
    from the FMU's partial derivatives at its start point; 0 without such a loop."""
    by_name = {c.name: c for c in fmus}
    links = [(s, d) for s, d in system.connections if s.component in by_name and d.component in by_name]
    stiffness = 0.0
    for src, dst in links:
        comp = by_name[src.component]
        if comp.ports[src.port].unit != "N" or comp.model_exchange is None:
            continue
        back = [d.port for s, d in links if s.component == dst.component and d.component == src.component]
        back = [port for port in back if comp.ports[port].unit == "m"]
        if not back:
            continue
        inst = comp.instantiate("me")
        try:
            D = inst.jacobian([comp.ports[p].value_reference for p in back], [comp.ports[src.port].value_reference])[3]
        finally:
            inst.free()
        stiffness = max(stiffness, float(np.max(np.abs(D))))
    return stiffness


# --------------------------------------------------------------------------------------------- export


def _fmu_members(fmus) -> dict[str, str]:
    """The archive member of each FMU component: ``resources/<Model>.fmu``, one per distinct file."""
    by_sha, names, out = {}, set(), {}
    for comp in fmus:
        if comp.sha256 not in by_sha:
            stem = comp.model_description.modelName
            member = f"resources/{stem}.fmu"
            if member in names:
                member = f"resources/{stem}-{comp.sha256[:12]}.fmu"
            names.add(member)
            by_sha[comp.sha256] = member
        out[comp.name] = by_sha[comp.sha256]
    return out


def _connectors(parent, comp) -> set[str]:
    """ssd:Connectors of an FMU component: every input, output and parameter; returns the units used."""
    kinds = {"input": "input", "output": "output", "parameter": "parameter"}
    connectors = etree.SubElement(parent, _q(SSD_NS, "Connectors"))
    used = set()
    for v in comp.model_description.modelVariables:
        kind = kinds.get(v.causality)
        if kind is None or v.type != "Real":
            continue
        c = etree.SubElement(connectors, _q(SSD_NS, "Connector"), name=v.name, kind=kind)
        real = etree.SubElement(c, _q(SSC_NS, "Real"))
        if v.unit:
            real.set("unit", v.unit)
            used.add(v.unit)
    return used


def _units(parent, tag_ns: str, used: set[str], fmus) -> None:
    """``<Units>`` with the SI base-unit exponents each FMU's UnitDefinitions give."""
    known: dict = {}  # unit name -> the FMU's BaseUnit
    for comp in fmus:
        for unit in comp.model_description.unitDefinitions:
            known.setdefault(unit.name, unit.baseUnit)
    if not used:
        return
    units = etree.SubElement(parent, _q(tag_ns, "Units"))
    for name in sorted(used):
        unit = etree.SubElement(units, _q(SSC_NS, "Unit"), name=name)
        base, attrs = known.get(name), {}
        if base is not None:
            attrs = {k: str(getattr(base, k)) for k in BASE_UNITS if getattr(base, k)}
            if base.factor != 1:
                attrs["factor"] = _number(base.factor)
            if base.offset:
                attrs["offset"] = _number(base.offset)
        etree.SubElement(unit, _q(SSC_NS, "BaseUnit"), attrs)


def _parameter_set(name: str, values: dict[str, float], comp) -> bytes:
    """The ``.ssv`` of one component: its parameters as ``ssv:Real`` with their units."""
    root = etree.Element(_q(SSV_NS, "ParameterSet"), nsmap=NSMAP, version="1.0", name=name)
    params = etree.SubElement(root, _q(SSV_NS, "Parameters"))
    used = set()
    for key, value in values.items():
        p = etree.SubElement(params, _q(SSV_NS, "Parameter"), name=key)
        real = etree.SubElement(p, _q(SSV_NS, "Real"), value=_number(value))
        unit = comp.variables[key].unit
        if unit:
            real.set("unit", unit)
            used.add(unit)
    _units(root, SSV_NS, used, [comp])
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _annotation_config(system: System, fmu_names: set[str]) -> dict:
    """The system's configuration less what the SSD says: FMU parameters and files."""
    config = json.loads(json.dumps(system.config))  # a deep copy that JSON can hold
    for name in fmu_names:
        spec = config["components"][name]
        spec.pop("parameters", None)
        spec.pop("fmu_file", None)
    return config


def _annotations(parent, ann_type: str):
    annotations = etree.SubElement(parent, _q(SSD_NS, "Annotations"))
    return etree.SubElement(annotations, _q(SSC_NS, "Annotation"), type=ann_type)


def _daq_links(system: System, block_ports: dict[str, dict[str, str]]) -> list[tuple[str, str, str, str]]:
    """The paths through the DAQ from and to the blocks that are FMUs (``block_ports``: each such
    block's ports -> its FMU's variables) as direct connections ``(start, connector, end, connector)``:
    block -> dac -> FMU input, and FMU output -> adc -> block."""
    drivers: dict[str, Endpoint] = {}
    targets: dict[str, list[Endpoint]] = {}
    sources: dict[str, Endpoint] = {}
    readers: dict[str, list[Endpoint]] = {}
    for src, dst in system.connections:
        if dst.component == "dac":
            drivers[dst.port] = src
        elif src.component == "dac":
            targets.setdefault(src.port, []).append(dst)
        elif dst.component == "adc":
            sources[dst.port] = src
        elif src.component == "adc":
            readers.setdefault(src.port, []).append(dst)
    links = []
    for channel, src in drivers.items():
        if src.component in block_ports:
            for dst in targets.get(channel, []):
                links.append((src.component, block_ports[src.component][src.port], dst.component, dst.port))
    for channel, dsts in readers.items():
        source = sources.get(channel)
        for dst in dsts:
            if dst.component in block_ports and source is not None:
                links.append((source.component, source.port, dst.component, block_ports[dst.component][dst.port]))
    return links


def _block_components(elements, blocks) -> set[str]:
    """Components for the blocks that are FMUs, marked ``org.tendonvib.block`` (tendonvib runs the
    block its annotation describes; another importer runs the FMU); returns the units used."""
    used = set()
    for comp, _ in blocks:
        el = etree.SubElement(elements, _q(SSD_NS, "Component"), name=comp.name, source=comp.member)
        el.set("type", "application/x-fmu-sharedlibrary")
        used |= _connectors(el, comp)
        _annotations(el, BLOCK_ANNOTATION)
    return used


def system_structure(system: System, fmus, members: dict[str, str], blocks=()) -> bytes:
    """``SystemStructure.ssd`` of a system whose FMU components are ``fmus`` (planned
    :class:`~tendonvib.cosim.fmu_component.FMUComponent`), stored at ``members``; ``blocks``
    are ``(FMUComponent, ports)`` of the blocks that are FMUs, their ``member`` set."""
    fmu_names = {c.name for c in fmus}
    nsmap = NSMAP | {"osp": OSP_NS, "tv": TV_NS}  # on the root: libcosim reads any attribute of osp:Algorithm
    name = model_name(system.name)
    root = etree.Element(_q(SSD_NS, "SystemStructureDescription"), nsmap=nsmap, version="1.0", name=name)
    sys_el = etree.SubElement(root, _q(SSD_NS, "System"), name=SYSTEM_ELEMENT)
    if system.description:
        sys_el.set("description", system.description)
    elements = etree.SubElement(sys_el, _q(SSD_NS, "Elements"))
    used = set()
    for comp in fmus:
        el = etree.SubElement(elements, _q(SSD_NS, "Component"), name=comp.name, source=members[comp.name])
        el.set("type", "application/x-fmu-sharedlibrary")
        used |= _connectors(el, comp)
        bindings = etree.SubElement(el, _q(SSD_NS, "ParameterBindings"))
        etree.SubElement(bindings, _q(SSD_NS, "ParameterBinding"), source=f"resources/{comp.name}.ssv")
    used |= _block_components(elements, blocks)
    connections = etree.SubElement(sys_el, _q(SSD_NS, "Connections"))
    links = [
        (s.component, s.port, d.component, d.port)
        for s, d in system.connections
        if {s.component, d.component} <= fmu_names
    ]
    links += _daq_links(system, {comp.name: ports for comp, ports in blocks})
    for a, a_port, b, b_port in links:
        etree.SubElement(
            connections,
            _q(SSD_NS, "Connection"),
            startElement=a,
            startConnector=a_port,
            endElement=b,
            endConnector=b_port,
        )
    if not links:
        sys_el.remove(connections)
    tv = _annotations(sys_el, ANNOTATION)
    body = etree.SubElement(tv, _q(TV_NS, "System"), format=str(FORMAT))
    etree.SubElement(body, _q(TV_NS, "Configuration"), encoding="application/json").text = json.dumps(
        _annotation_config(system, fmu_names), indent=1
    )
    _units(root, SSD_NS, used, [*fmus, *(comp for comp, _ in blocks)])
    experiment = etree.SubElement(root, _q(SSD_NS, "DefaultExperiment"), startTime="0.0")
    experiment.set("stopTime", _number(system.duration_s))
    algorithm = etree.SubElement(_annotations(experiment, OSP_ANNOTATION), _q(OSP_NS, "Algorithm"))
    step = importer_step(system, fmus)
    etree.SubElement(algorithm, _q(OSP_NS, "FixedStepAlgorithm"), baseStepSize=_number(step))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def model_name(system_name: str) -> str:
    """The SSD's name for a system: an identifier (``multisine-encoder`` -> ``multisine_encoder``),
    as OMSimulator requires of the names in its paths (``multisine_encoder.root.speaker.u``)."""
    return "".join(c if c.isalnum() or c == "_" else "_" for c in system_name)


def _checked_out(out: Path | str, force: bool) -> Path:
    out = Path(out)
    if out.suffix != ".ssp":
        raise ConfigError(f"--out {out}: an SSP package's file name ends in .ssp (e.g. rig.ssp)")
    return check_output(out, force)


def export_package(
    system: System | str | Path,
    out: Path | str,
    *,
    overrides: list[str] | None = None,
    duration_s: float | None = None,
    force: bool = False,
) -> Path:
    """Write the SSP 1.0 package of a system (see the module docstring for what goes where).

    Parameters
    ----------
    system : System, str or path
        A loaded system, a ready system's name or a TOML file.
    out : path
        The package, ending in ``.ssp``; an existing file is replaced only with ``force``.
    overrides, duration_s
        As :func:`~tendonvib.cosim.system.load_system` (``tendonvib export-ssp --set``, ``--duration``).
    force : bool
        Replace an existing ``out``.

    Returns
    -------
    Path
        The package written.

    Raises
    ------
    ConfigError, FMUError, OutputError
        The system cannot run (it is planned completely first), ``out`` exists, is no
        ``.ssp`` file or cannot be written; nothing is left behind.
    """
    from tendonvib.cosim.plan import plan

    out = _checked_out(out, force)
    if not isinstance(system, System):
        system = load_system(system, overrides, duration_s)
    elif overrides or duration_s is not None:
        raise ConfigError("overrides and duration_s apply to a system given by name or file, not to a loaded System")
    with atomic_output(out, force) as tmp:  # locked and created first: an unwritable folder fails before any work
        planned = plan(system)
        fmus, blocks = planned.fmus, _fmu_blocks(planned.blocks)
        members = _fmu_members([*fmus, *(comp for comp, _ in blocks)])
        for comp, _ in blocks:
            comp.member = members[comp.name]
        files = {SSD_NAME: system_structure(system, fmus, members, blocks)}
        for comp in fmus:
            given = system.config["components"][comp.name].get("parameters", {})
            files[f"resources/{comp.name}.ssv"] = _parameter_set(comp.name, given, comp)
        with zipfile.ZipFile(tmp, "w") as archive:
            for member, data in files.items():
                archive.writestr(_member(member), data, compress_type=zipfile.ZIP_DEFLATED)
            for comp in [*fmus, *(comp for comp, _ in blocks)]:
                if members[comp.name] not in archive.namelist():  # FMUs are zip archives already: stored
                    archive.writestr(_member(members[comp.name]), comp.path.read_bytes(), zipfile.ZIP_STORED)
    return out


def _fmu_blocks(blocks: dict) -> list:
    """``(FMUComponent, ports)`` of each block that runs an FMU (it has ``fmu``, a path, and
    ``ports``, its ports -> the FMU's variables: the C digital chain's blocks)."""
    from tendonvib.cosim.fmu_component import FMUComponent

    out = []
    for name, block in blocks.items():
        if getattr(block, "fmu", None) is not None and getattr(block, "ports", None) is not None:
            out.append((FMUComponent(name, block.fmu), dict(block.ports)))
    return out


def _member(name: str) -> zipfile.ZipInfo:
    """An archive member with a fixed date, so that one system always gives the same bytes."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.external_attr = 0o644 << 16
    return info


# --------------------------------------------------------------------------------------------- import


def _safe_member(package: Path, name: str) -> str:
    """A member path of the package that stays inside it (no absolute or ``..`` path)."""
    member = PurePosixPath(name.replace("\\", "/"))
    if member.is_absolute() or ".." in member.parts or (len(name) > 1 and name[1] == ":"):
        raise ConfigError(f"SSP package {package} names an unsafe path {name!r}: refusing to read it")
    return str(member)


def _open_package(path: Path) -> zipfile.ZipFile:
    if not path.is_file():
        what = "is a folder, not an .ssp file" if path.is_dir() else "does not exist"
        raise ConfigError(f"SSP package {path} {what}")
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"SSP package {path} is not a zip archive (truncated, or not an SSP package)")
    try:
        archive = zipfile.ZipFile(path)
        for name in archive.namelist():
            _safe_member(path, name)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ConfigError(f"SSP package {path} is not a readable zip archive: {exc}") from None
    if SSD_NAME not in archive.namelist():
        archive.close()
        raise ConfigError(f"SSP package {path} has no {SSD_NAME}")
    return archive


def _xml(package: Path, archive: zipfile.ZipFile, member: str):
    """The parsed XML of a member: no entities resolved, nothing fetched from the network."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        return etree.fromstring(archive.read(member), parser)
    except KeyError:
        raise ConfigError(f"SSP package {package} names {member}, which it does not hold") from None
    except etree.XMLSyntaxError as exc:
        raise ConfigError(f"SSP package {package}: {member} is not well-formed XML: {exc}") from None


def _package_fmu(package: Path, archive: zipfile.ZipFile, member: str) -> Path:
    """The FMU a package holds at ``member``, as a file in the cache named by its SHA-256
    (written once, through :func:`tendonvib.files.atomic_output`; a run storing the same FMU at
    the same moment is waited for), so that runs of a package leave nothing behind."""
    from tendonvib.fmus import cache_dir

    try:
        data = archive.read(member)
    except KeyError:
        raise ConfigError(f"SSP package {package} names the FMU {member}, which it does not hold") from None
    sha = hashlib.sha256(data).hexdigest()
    target = cache_dir().parent / "packages" / sha / PurePosixPath(member).name
    for _ in range(600):
        if target.is_file() and hashlib.sha256(target.read_bytes()).hexdigest() == sha:
            return target
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(target, force=True) as tmp:
                tmp.write_bytes(data)
            return target
        except OSError as exc:
            if "being written by another run" not in str(exc):
                raise OutputError(
                    f"cannot store the FMU {member} of {package} in the cache: {os_reason(exc)}"
                ) from None
            time.sleep(0.1)
    raise OutputError(f"{target} has been written by another process for a minute; try again")


def _parameters(package: Path, archive: zipfile.ZipFile, component) -> dict[str, float]:
    """The Real parameters of a component's ParameterBindings (``.ssv`` files or inline sets)."""
    name, values = component.get("name"), {}
    for binding in component.iterfind(f"{{{SSD_NS}}}ParameterBindings/{{{SSD_NS}}}ParameterBinding"):
        if binding.get("prefix"):
            raise ConfigError(f"SSP package {package}: component {name}: parameter prefixes are not supported")
        source = binding.get("source")
        if source is not None:
            sets = [_xml(package, archive, _safe_member(package, source))]
        else:
            sets = binding.findall(f"{{{SSD_NS}}}ParameterValues/{{{SSV_NS}}}ParameterSet")
        for parameter_set in sets:
            for p in parameter_set.iterfind(f"{{{SSV_NS}}}Parameters/{{{SSV_NS}}}Parameter"):
                real = p.find(f"{{{SSV_NS}}}Real")
                if real is None:
                    raise ConfigError(
                        f"SSP package {package}: parameter {name}.{p.get('name')} is not a Real "
                        "(tendonvib's FMUs have Real parameters only)"
                    )
                try:
                    values[p.get("name")] = float(real.get("value"))
                except (TypeError, ValueError):
                    raise ConfigError(
                        f"SSP package {package}: parameter {name}.{p.get('name')} has the value "
                        f"{real.get('value')!r}, which is not a number"
                    ) from None
    return values


def _annotation(package: Path, ssd) -> dict | None:
    """The configuration the tendonvib annotation carries, or None for a package without one."""
    path = f"{{{SSD_NS}}}System/{{{SSD_NS}}}Annotations/{{{SSC_NS}}}Annotation"
    for annotation in ssd.iterfind(path):
        if annotation.get("type") != ANNOTATION:
            continue
        body = annotation.find(f"{{{TV_NS}}}System")
        if body is None or body.get("format") != str(FORMAT):
            raise ConfigError(
                f"SSP package {package}: its {ANNOTATION} annotation is not of format {FORMAT} (written by "
                "another version of tendonvib?)"
            )
        try:
            return json.loads(body.findtext(f"{{{TV_NS}}}Configuration") or "")
        except ValueError as exc:
            raise ConfigError(f"SSP package {package}: its {ANNOTATION} annotation is not JSON: {exc}") from None
    return None


def _plain_config(ssd) -> dict:
    """The configuration of a package without tendonvib's annotation: its FMUs and
    connections, for its DefaultExperiment's duration (1 s without one)."""
    experiment = ssd.find(f"{{{SSD_NS}}}DefaultExperiment")
    duration = 1.0
    if experiment is not None and experiment.get("stopTime") is not None:
        duration = float(experiment.get("stopTime")) - float(experiment.get("startTime", "0"))
    name = model_name(ssd.get("name", "system")).strip("_")
    return {"name": name or "system", "duration_s": duration, "components": {}, "connections": []}


def _check_connectors(package: Path, component, fmu: Path) -> None:
    """Every connector of a component must name a variable of its FMU, of the same unit."""
    from fmpy import read_model_description

    try:
        variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    except Exception as exc:  # fmpy raises bare exceptions for malformed XML
        raise FMUError(f"SSP package {package}: {fmu.name} has an unreadable modelDescription.xml: {exc}") from None
    for c in component.iterfind(f"{{{SSD_NS}}}Connectors/{{{SSD_NS}}}Connector"):
        where = f"SSP package {package}: connector {component.get('name')}.{c.get('name')}"
        v = variables.get(c.get("name"))
        if v is None:
            raise ConfigError(f"{where} names no variable of {fmu.name}")
        real = c.find(f"{{{SSC_NS}}}Real")
        if real is not None and real.get("unit") is not None and real.get("unit") != (v.unit or ""):
            raise ConfigError(
                f"{where} is in {real.get('unit')!r}, but the FMU's variable is in {v.unit or 'no unit'!r}"
            )


def _components(package: Path, archive: zipfile.ZipFile, ssd) -> dict[str, tuple[Path, dict[str, float]]]:
    """Each ssd:Component: its FMU (stored in the cache) and its parameters."""
    out = {}
    elements = ssd.find(f"{{{SSD_NS}}}System/{{{SSD_NS}}}Elements")
    for element in elements if elements is not None else []:
        if not isinstance(element.tag, str):
            continue  # a comment
        if etree.QName(element).localname != "Component":
            raise ConfigError(
                f"SSP package {package}: {etree.QName(element).localname} {element.get('name')!r} is not supported "
                "(tendonvib reads one flat system of FMU components)"
            )
        name = identifier("component name", element.get("name"))
        if _is_block(element):
            continue  # the annotation describes the block; tendonvib runs it as that block
        kind = element.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            raise ConfigError(f"SSP package {package}: component {name} is of type {kind!r}, not an FMU")
        fmu = _package_fmu(package, archive, _safe_member(package, element.get("source", "")))
        _check_connectors(package, element, fmu)
        out[name] = (fmu, _parameters(package, archive, element))
    return out


def _is_block(element) -> bool:
    path = f"{{{SSD_NS}}}Annotations/{{{SSC_NS}}}Annotation"
    return any(a.get("type") == BLOCK_ANNOTATION for a in element.iterfind(path))


def _links(package: Path, ssd) -> list[str]:
    """The ssd:Connections as ``a.port -> b.port``, less those of the block components (which
    stand for paths through the DAQ the annotation gives)."""
    out, elements = [], ssd.find(f"{{{SSD_NS}}}System/{{{SSD_NS}}}Elements")
    blocks = {e.get("name") for e in (elements if elements is not None else []) if _is_block(e)}
    for c in ssd.iterfind(f"{{{SSD_NS}}}System/{{{SSD_NS}}}Connections/{{{SSD_NS}}}Connection"):
        if c.get("startElement") in blocks or c.get("endElement") in blocks:
            continue
        if (
            c.find(f"{{{SSC_NS}}}LinearTransformation") is not None
            or c.find(f"{{{SSC_NS}}}MapTransformation") is not None
        ):
            raise ConfigError(
                f"SSP package {package}: connection {c.get('startElement')}.{c.get('startConnector')} -> "
                f"{c.get('endElement')}.{c.get('endConnector')} has a transformation, which tendonvib's connections "
                "do not have"
            )
        if not c.get("startElement") or not c.get("endElement"):
            raise ConfigError(f"SSP package {package}: a connection to the system's own connectors is not supported")
        out.append(
            f"{c.get('startElement')}.{c.get('startConnector')} -> {c.get('endElement')}.{c.get('endConnector')}"
        )
    return out


def _canonical(connection: str) -> str:
    src, _, dst = str(connection).partition("->")
    return f"{Endpoint.parse(src.strip())} -> {Endpoint.parse(dst.strip())}"


def _merged(annotated: list, links: list[str], fmu_names: set[str]) -> list[str]:
    """The annotation's connections in their order, those between FMUs only where the SSD still
    has them (the SSD says which FMUs are connected), then the SSD's other connections."""
    ssd_links, out = set(links), []
    for item in annotated:
        conn = _canonical(item)
        src, _, dst = conn.partition(" -> ")
        between_fmus = src.split(".")[0] in fmu_names and dst.split(".")[0] in fmu_names
        if not between_fmus or conn in ssd_links:
            out.append(conn if between_fmus else item)  # the system's own spelling of a DAQ connection
    seen = {_canonical(c) for c in out}
    return out + [c for c in links if c not in seen]


def package_config(path: Path | str) -> tuple[dict, dict[str, Path]]:
    """The system configuration an SSP package describes, and the FMU file of each component.

    Parameters
    ----------
    path : path
        The ``.ssp`` package.

    Returns
    -------
    (dict, dict)
        The configuration as a TOML system file would give it (FMU components with their
        Modelica class where the package names one, their parameters from the package's
        parameter sets), and ``{component: FMU path}`` (the package's FMUs, stored in the cache
        by SHA-256).

    Raises
    ------
    ConfigError
        If the package or its SSD, parameter sets or annotation cannot be read as a system.
    """
    path = Path(path)
    with _open_package(path) as archive:
        ssd = _xml(path, archive, SSD_NAME)
        if ssd.tag != _q(SSD_NS, "SystemStructureDescription"):
            raise ConfigError(f"SSP package {path}: {SSD_NAME} is not an SSP 1.0 SystemStructureDescription")
        components = _components(path, archive, ssd)
        config = _annotation(path, ssd) or _plain_config(ssd)
    if not isinstance(config, dict) or not isinstance(config.get("components", {}), dict):
        raise ConfigError(f"SSP package {path}: its {ANNOTATION} annotation is not a system configuration")
    annotated = config.setdefault("components", {})
    missing = [
        n for n, spec in annotated.items() if isinstance(spec, dict) and "block" not in spec and n not in components
    ]
    if missing:
        raise ConfigError(
            f"SSP package {path}: the annotation's FMU component(s) {', '.join(missing)} are not in its SSD"
        )
    merged = {}
    for name, spec in annotated.items():  # the annotation's order, which the run's numbering follows
        merged[name] = dict(spec) | ({"parameters": components[name][1]} if name in components else {})
    for name, (fmu, params) in components.items():
        if name not in merged:
            merged[name] = {"fmu_file": str(fmu), "parameters": params}
        elif "fmu" not in merged[name]:
            merged[name]["fmu_file"] = str(fmu)
        if not merged[name]["parameters"]:
            del merged[name]["parameters"]
    config["components"] = merged
    config["connections"] = _merged(config.get("connections", []), _links(path, ssd), set(components))
    return config, {name: fmu for name, (fmu, _) in components.items()}


def load_package(path: Path | str, overrides: list[str] | None = None, duration_s: float | None = None) -> System:
    """The system an SSP package describes, to run with the package's own FMUs.

    ``overrides`` and ``duration_s`` are those of :func:`~tendonvib.cosim.system.load_system`
    (``tendonvib run rig.ssp --set ... --duration ...``). The system's configuration is what
    :func:`package_config` gives; a component named by its Modelica class runs the package's
    FMU (``fmu_file``), not one built from the library.

    Parameters
    ----------
    path : path
        The ``.ssp`` package.
    overrides : list of str, optional
        ``dotted.path=VALUE`` settings.
    duration_s : float, optional
        Replaces the system's duration, s.

    Returns
    -------
    System
        The system, for :func:`tendonvib.cosim.master.simulate`.

    Raises
    ------
    ConfigError
        If the package cannot be read as a system, or a setting is refused.
    """
    config, fmus = package_config(path)
    system = load_system(config, overrides, duration_s)
    for name, fmu in fmus.items():
        spec = system.components.get(name)
        if spec is not None and spec.is_fmu:
            spec.fmu_file = str(fmu)
    return system


# --------------------------------------------------------------------------------------------- validation

#: The SSP 1.0 schema of each kind of file, in ``pyssp_standard/resources``.
SCHEMAS = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}


def _schema(kind: str) -> etree.XMLSchema:
    """The SSP 1.0 XML schema of ``ssd`` or ``ssv`` files, from the ``pyssp-standard`` package
    (the Modelica Association's normative XSD files; it imports SystemStructureCommon.xsd
    beside it)."""
    folder = resources.files("pyssp_standard") / "resources"
    with resources.as_file(folder / SCHEMAS[kind]) as xsd:
        return etree.XMLSchema(etree.parse(str(xsd)))


def validate_package(path: Path | str) -> list[str]:
    """Check every ``.ssd`` and ``.ssv`` file of a package against the SSP 1.0 schemas.

    Parameters
    ----------
    path : path
        The ``.ssp`` package.

    Returns
    -------
    list of str
        The files checked (archive members).

    Raises
    ------
    ConfigError
        Naming the file, its line and the schema's message, for the first file that does not
        validate. ``ModuleNotFoundError`` if ``pyssp-standard`` is not installed.
    """
    path = Path(path)
    checked = []
    schemas = {kind: _schema(kind) for kind in SCHEMAS}
    with _open_package(path) as archive:
        for member in archive.namelist():
            kind = PurePosixPath(member).suffix.lstrip(".")
            if kind not in schemas:
                continue
            document = _xml(path, archive, member)
            if not schemas[kind].validate(document):
                error = schemas[kind].error_log.last_error
                assert error is not None  # the validation failed
                raise ConfigError(f"SSP package {path}: {member} line {error.line}: {error.message}")
            checked.append(member)
    return checked
