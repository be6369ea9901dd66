"""Test signals made here, independently of tendonvib.cosim: a Schroeder multisine and the
exact response of a continuous system to it (scipy.signal.lsim, which interpolates the input
linearly between samples: error ~ (w T)^2 / 8 = 1e-4 at 100 Hz and 20 kHz)."""

import numpy as np
from scipy import signal

FS = 20000.0
PERIOD = 2**15
K_TRUE, ZETA_TRUE, WN_TRUE = -0.6789, 0.2499, 80.09  # mm/V, -, rad/s: Table II's encoder row


def schroeder(n_samples: int, k_lines=range(2, 164), period=PERIOD) -> np.ndarray:
    """Unit-peak-free multisine: cos(2 pi k n / period + phi_k), phi_k = -pi k' (k' - 1) / K."""
    k = np.asarray(list(k_lines))
    kk = np.arange(1, k.size + 1)
    phases = -np.pi * kk * (kk - 1) / k.size
    spectrum = np.zeros(period // 2 + 1, dtype=complex)
    spectrum[k] = np.exp(1j * phases)
    one = np.fft.irfft(spectrum, n=period) * period / 2
    return np.resize(one / np.max(np.abs(one)), n_samples)


def plant():
    """Eq. (3) with Table II's encoder row, as a scipy LTI system (mm per V)."""
    return signal.lti([K_TRUE * WN_TRUE**2], [1, 2 * ZETA_TRUE * WN_TRUE, WN_TRUE**2])


def respond(u: np.ndarray, fs: float = FS, system=None) -> np.ndarray:
    t = np.arange(u.size) / fs
    _, y, _ = signal.lsim(system or plant(), u, t)
    return y


def true_response(f_hz):
    return np.squeeze(plant().freqresp(2 * np.pi * np.asarray(f_hz))[1])
