"""The DAQ board (Quanser Q4/Q8 family): ADC, DAC and encoder counter.

Defaults: analog inputs 14 bit, +-10 V; analog outputs 12 bit, +-10 V; encoder 1 um per
count (Renishaw RGH24X read head). All are configurable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendonvib.errors import TendonvibError

__all__ = ["Converter", "adc", "dac", "encoder_counts"]


@dataclass
class Converter:
    """A uniform mid-tread quantizer with clipping, for an ADC or a DAC.

    Parameters
    ----------
    bits : int
        Resolution; the step is ``2 range_V / 2**bits``.
    range_V : float
        Full scale, V: values are clipped to ``[-range_V, range_V - step]``.
    """

    bits: int
    range_V: float = 10.0

    def __post_init__(self):
        if not 1 <= int(self.bits) <= 32:
            raise TendonvibError(f"converter resolution must be 1 to 32 bits, got {self.bits!r}")
        if not self.range_V > 0:
            raise TendonvibError(f"converter range must be positive, got {self.range_V!r} V")

    @property
    def lsb_V(self) -> float:
        """Quantization step, V."""
        return 2.0 * self.range_V / 2 ** int(self.bits)

    def convert(self, volts: np.ndarray) -> tuple[np.ndarray, int]:
        """Quantize and clip, V -> V; returns the values and how many of them were clipped (they
        lay beyond the range).

        Parameters
        ----------
        volts : array_like
            Analog values, V.

        Returns
        -------
        numpy.ndarray
            The converted values, V, of the input's shape.
        int
            How many values were clipped.

        Examples
        --------
        >>> values, clipped = Converter(bits=3, range_V=4.0).convert([0.4, 0.6, 9.0])
        >>> values.tolist(), clipped
        ([0.0, 1.0, 3.0], 1)
        """
        q = self.lsb_V
        levels = np.round(np.asarray(volts, dtype=float) / q) * q
        low, high = -self.range_V, self.range_V - q
        return np.clip(levels, low, high), int(np.count_nonzero((levels < low) | (levels > high)))


def adc(bits: int = 14, range_V: float = 10.0) -> Converter:
    """Analog input of the Q4: 14 bit, +-10 V by default.

    Parameters
    ----------
    bits : int
        Resolution, 1 to 32 bits.
    range_V : float
        Full scale, V.

    Returns
    -------
    Converter
        The ADC's quantizer.

    Raises
    ------
    TendonvibError
        For a resolution outside 1 to 32 bits or a range that is not positive.

    Examples
    --------
    >>> adc().lsb_V
    0.001220703125
    """
    return Converter(bits, range_V)


def dac(bits: int = 12, range_V: float = 10.0) -> Converter:
    """Analog output of the Q4: 12 bit, +-10 V by default.

    Parameters
    ----------
    bits : int
        Resolution, 1 to 32 bits.
    range_V : float
        Full scale, V.

    Returns
    -------
    Converter
        The DAC's quantizer.

    Raises
    ------
    TendonvibError
        For a resolution outside 1 to 32 bits or a range that is not positive.
    """
    return Converter(bits, range_V)


def encoder_counts(position_m: np.ndarray, resolution_m: float = 1e-6) -> np.ndarray:
    """Position counted by an incremental encoder, m: ``round(x / resolution) * resolution``, zero at the start.

    Parameters
    ----------
    position_m : array_like
        Position, m.
    resolution_m : float
        Length of one count, m (Renishaw RGH24X: 1 um).

    Returns
    -------
    numpy.ndarray
        The counted position, m.

    Raises
    ------
    TendonvibError
        If ``resolution_m`` is not positive.

    Examples
    --------
    >>> encoder_counts([0.4e-6, 2.6e-6]).tolist()
    [0.0, 3e-06]
    """
    if not resolution_m > 0:
        raise TendonvibError(f"encoder resolution must be positive, got {resolution_m!r} m")
    return np.round(np.asarray(position_m, dtype=float) / resolution_m) * resolution_m
