"""One FMU of a co-simulation: extracted safely, instantiated with fmpy, stepped by value reference."""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from tendonvib.errors import TendonvibError


class FMUError(TendonvibError):
    """An FMU file is missing, unsafe or unusable."""


def file_sha256(path: Path | str) -> str:
    """SHA-256 of a file, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def check_archive(path: Path | str) -> None:
    """Refuse an FMU archive that is missing, not a zip, or has absolute or ``..`` member paths.

    Checked before anything is extracted (zip-slip protection).
    """
    path = Path(path)
    if not path.is_file():
        raise FMUError(f"FMU file {path} does not exist")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"FMU file {path} is not a zip archive")
    with zipfile.ZipFile(path) as archive:
        for name in archive.namelist():
            member = PurePosixPath(name.replace("\\", "/"))
            if member.is_absolute() or ".." in member.parts or (len(name) > 1 and name[1] == ":"):
                raise FMUError(f"FMU file {path} has an unsafe member path {name!r}: refusing to extract it")
        if "modelDescription.xml" not in archive.namelist():
            raise FMUError(f"FMU file {path} has no modelDescription.xml")


def extract_fmu(path: Path | str, into: Path | str | None = None) -> Path:
    """Extract a checked FMU into a fresh folder (one per call, so each process has its own copy)."""
    check_archive(path)
    folder = Path(tempfile.mkdtemp(prefix="tendonvib-fmu-", dir=into))
    with zipfile.ZipFile(path) as archive:
        archive.extractall(folder)
    return folder


@dataclass
class Port:
    """An FMU variable used as a co-simulation port."""

    name: str
    value_reference: int
    unit: str
    causality: str


class FMUComponent:
    """A Co-Simulation FMU instance with its parameters applied.

    Parameters
    ----------
    name : str
        Instance name in the system.
    path : path
        The ``.fmu`` file.
    parameters : dict
        Start values (name -> value, SI units), applied before initialisation.
    max_step : float, optional
        ``solver.maxStep`` in s (the FMU's internal RK4 step).
    """

    def __init__(
        self, name: str, path: Path | str, parameters: dict[str, float] | None = None, max_step: float | None = None
    ):
        self.name = name
        self.path = Path(path)
        check_archive(self.path)
        self.sha256 = file_sha256(self.path)
        self.model_description = read_model_description(str(self.path))
        self.ports: dict[str, Port] = {}
        for v in self.model_description.modelVariables:
            self.ports[v.name] = Port(v.name, v.valueReference, v.unit or "", v.causality)
        self.parameters = dict(parameters or {})
        if max_step is not None:
            self.parameters["solver.maxStep"] = max_step
        for key in self.parameters:
            port = self.ports.get(key)
            if port is None or port.causality != "parameter":
                raise FMUError(f"component {name!r} ({self.path.name}) has no parameter {key!r}")
        self.start_values = {
            v.name: float(v.start) for v in self.model_description.modelVariables if v.causality == "parameter"
        } | {k: float(v) for k, v in self.parameters.items()}
        self._unzipdir: Path | None = None
        self.fmu: FMU2Slave | None = None

    def port(self, port_name: str, causality: str) -> Port:
        """A port of the given causality ('input' or 'output'), or a clear error."""
        port = self.ports.get(port_name)
        if port is None or port.causality != causality:
            raise FMUError(
                f"component {self.name!r} ({self.model_description.modelName}) has no {causality} {port_name!r}"
            )
        return port

    def instantiate(self, start_time: float = 0.0) -> FMU2Slave:
        """Extract, load and initialise a fresh slave (fmpy unloads the library on free)."""
        self._unzipdir = extract_fmu(self.path)
        md = self.model_description
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(self._unzipdir),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for key, value in self.parameters.items():
            self.fmu.setReal([self.ports[key].value_reference], [float(value)])
        self.fmu.exitInitializationMode()
        return self.fmu

    def free(self) -> None:
        """Terminate and free the instance and remove its extracted copy."""
        if self.fmu is not None:
            try:
                self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
                self.fmu = None
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None
