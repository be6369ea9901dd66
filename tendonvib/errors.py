"""Exceptions of tendonvib. Every error names the thing that is wrong and the reason."""


class TendonvibError(Exception):
    """Base class of all tendonvib errors."""


class ModelicaExportError(TendonvibError):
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
