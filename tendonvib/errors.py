"""The exceptions of tendonvib, one hierarchy on built-in bases (as python-control's ``exception.py``).

Every error names the thing that is wrong, the value and the reason, and where there is one,
the option or setting that fixes it. Each class also derives from the built-in exception a
Python user would expect, so ``except ValueError`` catches a bad parameter whether it came
from a system file, a recording or a keyword argument.

=========================  ==================  =====================================================
class                      built-in base       raised for
=========================  ==================  =====================================================
``TendonvibError``         ``Exception``       (base of all below)
``ConfigError``            ``ValueError``      a bad setting, parameter, option or argument
``RecordingError``         ``ValueError``      a recording that cannot be read or used
``IdentificationError``    ``ValueError``      data that cannot support the model, a fit that is not credible
``OutputError``            ``OSError``         an output that exists, cannot be written, or a partial run file
``FMUError``               ``RuntimeError``    an FMU that is missing, unsafe, corrupt or fails a call
``ModelicaExportError``    ``RuntimeError``    a Modelica model that cannot be exported
``SimulationError``        ``RuntimeError``    a run that produced a value that cannot be right (NaN, inf)
``MetricError``            ``ValueError``      a sweep point's metric that is not a finite number
=========================  ==================  =====================================================
"""

__all__ = [
    "ConfigError",
    "FMUError",
    "IdentificationError",
    "MetricError",
    "ModelicaExportError",
    "OutputError",
    "RecordingError",
    "SaturationWarning",
    "SimulationError",
    "TendonvibError",
]


class TendonvibError(Exception):
    """Base class of all tendonvib errors."""


class ConfigError(TendonvibError, ValueError):
    """A setting, parameter, option or argument is malformed or out of range."""


class RecordingError(TendonvibError, ValueError):
    """A recording cannot be read or used; the message names the file and the reason."""


class IdentificationError(TendonvibError, ValueError):
    """The data cannot support the model, or the fitted model is not credible."""

    #: The refused fit, a :class:`tendonvib.analysis.fit.FitResult`, where a fit was refused (set
    #: by the raiser; absent otherwise). Not imported here: errors is the bottom layer.
    fit: object


class OutputError(TendonvibError, OSError):
    """An output file exists (and ``force`` was not given), cannot be written, or a partial
    run file cannot be used."""


class FMUError(TendonvibError, RuntimeError):
    """An FMU file is missing, unsafe, corrupt, or one of its calls failed."""


class ModelicaExportError(TendonvibError, RuntimeError):
    """A Modelica model could not be turned into an FMU.

    Parameters
    ----------
    model : str
        Fully qualified Modelica class name, e.g. ``"Vibrator.Speaker"``.
    reason : str
        What is wrong with it.
    """

    def __init__(self, model: str, reason: str):
        self.model = model
        self.reason = reason
        super().__init__(f"cannot export Modelica model {model!r}: {reason}")


class SimulationError(TendonvibError, RuntimeError):
    """A simulation produced a value that cannot be right, such as NaN or inf."""


class MetricError(TendonvibError, ValueError):
    """A sweep point's metric is not a finite number (NaN or infinite); the message names the
    metric and the reason (which channels are not finite, the warnings the run gave)."""


class SaturationWarning(UserWarning):
    """A converter of the DAQ clipped its signal: the command or a measurement is not what the
    model produced (``tendonvib run`` prints it as one ``tendonvib: warning:`` line)."""
