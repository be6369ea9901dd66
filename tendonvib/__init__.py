"""tendonvib: simulate, identify and control a speaker-based tendon vibrator sensed by accelerometers.

The system is the one of Celik, Gilbert and O'Malley, "Dynamic Displacement Sensing, System
Identification, and Control of a Speaker-Based Tendon Vibrator via Accelerometers",
IEEE/ASME Trans. Mechatronics 18(2), 2013.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tendonvib")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"


def sweep(*args, **kwargs):
    """Run a parameter sweep on Dask; see :func:`tendonvib.sweeps.runner.sweep`."""
    from tendonvib.sweeps.runner import sweep as _sweep

    return _sweep(*args, **kwargs)
