"""H1 estimate, coherence and random error against a known system (no cosim involved)."""

import control
import numpy as np
import pytest
from signals import FS, PERIOD, respond, schroeder, true_response

from tendonvib.analysis.frf import equivalent_averages, h1
from tendonvib.errors import TendonvibError

N = int(60 * FS)  # the paper's 60-s record


@pytest.fixture(scope="module")
def record():
    """60 s of steady state: one extra period is simulated and dropped (the start transient)."""
    u = schroeder(N + PERIOD)
    return u[PERIOD:], respond(u)[PERIOD:]


def test_h1_recovers_a_known_system(record):
    """|G| within 0.5 % and angle G within 0.5 degree over 5-100 Hz (issue 4), with the window
    matched to the multisine's period (rectangular, 2**15 samples): no leakage."""
    u, y = record
    frf = h1(u, y, FS, window="boxcar")
    e = frf.band(5.0, 100.0)
    ratio = e.H / true_response(e.f_hz)
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.005
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.5
    assert frf.f_hz[1] - frf.f_hz[0] == pytest.approx(0.6104, abs=1e-4)  # the paper's 0.610 Hz
    assert np.max(np.abs(np.abs(ratio) - 1)) < 1e-3  # measured: 1e-4, the lsim interpolation error
    frd = frf.to_frd()
    assert isinstance(frd, control.FrequencyResponseData)
    np.testing.assert_allclose(np.squeeze(frd.complex), frf.H)


def test_hann_window_smooths_the_frf_over_one_line(record):
    """The paper's Hann window on a periodic multisine averages G over neighbouring lines,
    H1 = (2/3) G_k + (1/6) (G_k-1 + G_k+1): 1.3 % bias at the resonance. The formula neglects
    the cross terms between neighbouring lines, which cancel over segment shifts of a quarter
    period only for a multiple of 4 segments (143 here): it holds to 2e-3."""
    u, y = record
    e = h1(u, y, FS).band(5.0, 99.0)
    df = FS / 2**15
    G = true_response(e.f_hz)
    smoothed = 2 / 3 * G + (true_response(e.f_hz - df) + true_response(e.f_hz + df)) / 6
    np.testing.assert_allclose(e.H, smoothed, rtol=2e-3)
    assert np.max(np.abs(np.abs(e.H / G) - 1)) > 0.005  # the bias the matching window avoids


def test_noise_lowers_coherence_and_the_error_bound_holds(record):
    """With white output noise: the coherence follows gamma^2 = 1 / (1 + S_nn / (|G|^2 S_uu))
    within 4 of its standard deviations, sqrt(2) (1 - gamma^2) |gamma| / sqrt(n_d) (Bendat &
    Piersol), and the actual errors stay within the stated bound: at least 90 % of the lines
    inside 2 sigma (95 % expected for Gaussian errors), for magnitude and for phase."""
    u, y = record
    rng = np.random.default_rng(0)
    sigma = 0.05  # mm
    frf = h1(u, y + sigma * rng.standard_normal(y.size), FS, window="boxcar")
    e = frf.band(5.0, 100.0)
    lines = np.isin(np.rint(e.f_hz * 2**15 / FS), np.arange(2, 164))
    G = true_response(e.f_hz)
    Snn = sigma**2 * 2 / FS  # one-sided white-noise density
    expected_g2 = 1 / (1 + Snn / (np.abs(G) ** 2 * e.Puu))
    assert e.coherence[lines].min() < 0.7  # the noise shows where |G| is small (near 100 Hz)
    std_g2 = np.sqrt(2) * (1 - expected_g2) * np.sqrt(expected_g2) / np.sqrt(frf.n_averages)
    assert np.all(np.abs(e.coherence[lines] - expected_g2[lines]) < 4 * std_g2[lines])
    eps = e.random_error[lines]
    mag_err = np.abs(np.abs(e.H[lines]) / np.abs(G[lines]) - 1)
    phase_err = np.abs(np.angle(e.H[lines] / G[lines]))
    assert np.mean(mag_err < 2 * eps) > 0.9
    assert np.mean(phase_err < 2 * eps) > 0.9


def test_welch_equivalent_averages_for_hann_75_percent():
    """Welch (1967): 75 % overlap with Hann gives about K / 1.92 independent averages."""
    w = np.hanning(2**15 + 1)[:-1]
    assert equivalent_averages(w, 2**13, 143) == pytest.approx(143 / 1.924, rel=0.01)


def test_bad_input():
    with pytest.raises(TendonvibError, match="fewer than one window"):
        h1(np.ones(100), np.ones(100), FS)
    x = np.ones(2**15)
    x[5] = np.nan
    with pytest.raises(TendonvibError, match="NaN"):
        h1(x, np.ones(2**15), FS)
