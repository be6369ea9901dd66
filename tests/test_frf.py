"""FRF estimates against known systems and scipy (no cosim involved).

References: scipy.signal.welch/csd (the same estimator where the segments coincide), the exact
zero-order-hold response of the plant from scipy.signal.cont2discrete, closed-form noise
statistics, and Monte Carlo repetitions.
"""

import numpy as np
import pytest
from lab_recordings import eq3, held_response, schroeder
from scipy import signal

from tendonvib.analysis.frf import (
    MIN_AVERAGES,
    averages_of,
    default_nperseg,
    detect_period,
    equivalent_averages,
    estimate_frf,
    h1,
    periodic_frf,
    segment_starts,
)
from tendonvib.errors import ConfigError, IdentificationError, RecordingError, TendonvibError

FS = 20000.0
PERIOD = 2**15


def zoh_response(f_hz, fs=FS, num_den=None):
    """The plant's exact response to a DAC-held input, sampled: scipy's ZOH discretisation."""
    b, a, _ = signal.cont2discrete(num_den or eq3(), 1 / fs, method="zoh")
    return signal.freqz(np.ravel(b), a, worN=np.asarray(f_hz), fs=fs)[1]


@pytest.fixture(scope="module")
def record():
    """20 s of steady state (one extra period simulated and dropped: the start transient)."""
    n = int(20 * FS)
    u = schroeder(FS, PERIOD / FS, n + PERIOD)
    y = held_response(*eq3(), u, FS)
    return u[PERIOD:], y[PERIOD:]


def test_segments_tile_the_record_to_the_last_sample():
    """Every sample is in a segment, the last segment ends at the last sample, and the step is at
    most (1 - overlap) nperseg; scipy.signal.welch leaves up to one step out."""
    for n in (60 * 2000, 100_003, 2**15 + 1, 2**15):
        starts = segment_starts(n, 4096, 0.75)
        assert starts[0] == 0 and starts[-1] + 4096 == n
        assert np.all(np.diff(starts) <= 1024) and np.all(np.diff(starts) > 0)
        covered = np.zeros(n, bool)
        for s in starts:
            covered[s : s + 4096] = True
        assert covered.all()
    f, _ = signal.welch(np.ones(100_003), nperseg=4096, noverlap=3072)
    scipy_segments = 1 + (100_003 - 4096) // 1024
    assert scipy_segments * 1024 + 3072 < 100_003  # scipy's last segment ends before the record does


def test_h1_matches_scipy_where_the_segments_coincide(record):
    """With a record of K segments exactly (n - L a multiple of the step), h1 is Welch's estimate:
    H1 = Pxy / Pxx and the coherence from scipy.signal.csd/welch/coherence, to 1e-12 (measured
    1.3e-14: the same averages, their FFTs rounded in another order)."""
    u, y = record
    n = 2**15 + 40 * 2**13
    rng = np.random.default_rng(0)
    y = y[:n] + 0.01 * rng.standard_normal(n)
    u = u[:n]
    frf = h1(u, y, FS)
    kw = dict(fs=FS, window="hann", nperseg=2**15, noverlap=3 * 2**13)
    _, Pxx = signal.welch(u, **kw)
    _, Pxy = signal.csd(u, y, **kw)
    _, coh = signal.coherence(u, y, **kw)
    assert frf.n_segments == 41
    band = (frf.f_hz > 1.0) & (frf.f_hz < 99.0)  # the multisine's lines (elsewhere both are 0 / 0)
    np.testing.assert_allclose(frf.H[band], (Pxy / Pxx)[band], rtol=1e-12)
    np.testing.assert_allclose(frf.coherence[band], coh[band], rtol=1e-12)
    np.testing.assert_allclose(frf.Puu[band], Pxx[band], rtol=1e-12)


def test_periodic_averaging_is_exact_on_a_multisine(record):
    """Whole periods, rectangular window: no leakage; H equals the exact ZOH response at the
    multisine's lines to 1e-9 (measured 8e-12, the rounding of the simulated record; the lines are
    2..163 of 2**15 at 20 kHz) and the estimated variance is zero to rounding (below 2e-11 of |H|,
    measured 2.4e-13)."""
    u, y = record
    frf = periodic_frf(u, y, FS, PERIOD)
    lines = np.arange(2, 164)
    e = frf.select(np.isin(np.arange(frf.f_hz.size), lines))
    np.testing.assert_allclose(e.H, zoh_response(e.f_hz), rtol=1e-9)
    assert np.max(np.sqrt(e.variance) / np.abs(e.H)) < 2e-11
    assert frf.method == "periodic" and frf.n_segments == 11  # 12 periods, the first dropped
    auto = estimate_frf(u, y, FS)
    assert auto.method == "periodic" and auto.nperseg == PERIOD


def test_hann_window_smooths_the_frf_over_one_line(record):
    """The paper's Hann window on a periodic multisine averages G over neighbouring lines,
    H1 = (2/3) G_k + (1/6) (G_k-1 + G_k+1): about 1 % bias at the resonance. The formula neglects
    the cross terms between neighbouring lines, which cancel only for some segment counts; it
    holds to 3e-3 here."""
    u, y = record
    e = h1(u, y, FS).band(5.0, 99.0)
    df = FS / 2**15
    G = zoh_response(e.f_hz)
    smoothed = 2 / 3 * G + (zoh_response(e.f_hz - df) + zoh_response(e.f_hz + df)) / 6
    np.testing.assert_allclose(e.H, smoothed, rtol=3e-3)
    assert np.max(np.abs(np.abs(e.H / G) - 1)) > 0.005  # the bias periodic averaging avoids


def test_noise_lowers_coherence_as_predicted(record):
    """With white output noise of known density, the coherence follows gamma^2 = 1 / (1 + Snn /
    (|G|^2 Suu)) within 4 of its standard deviations, sqrt(2) (1 - gamma^2) |gamma| / sqrt(n_d)
    (Bendat & Piersol); window matched to the multisine's period, so no leakage."""
    u, y = record
    rng = np.random.default_rng(1)
    sigma = 0.05  # mm
    frf = h1(u, y + sigma * rng.standard_normal(y.size), FS, window="boxcar")
    e = frf.band(5.0, 100.0)
    lines = np.isin(np.rint(e.f_hz * 2**15 / FS), np.arange(2, 164))
    G = zoh_response(e.f_hz)
    Snn = sigma**2 * 2 / FS  # one-sided white-noise density
    expected_g2 = 1 / (1 + Snn / (np.abs(G) ** 2 * e.Puu))
    assert e.coherence[lines].min() < 0.7  # the noise shows where |G| is small (near 100 Hz)
    std_g2 = np.sqrt(2) * (1 - expected_g2) * np.sqrt(expected_g2) / np.sqrt(frf.n_averages)
    assert np.all(np.abs(e.coherence[lines] - expected_g2[lines]) < 4 * std_g2[lines])


def test_welch_variance_covers_the_errors_for_a_random_input():
    """Band-limited noise input, white output noise: the stated variance (1 - gamma^2) Pyy /
    (n_d Puu) covers the actual errors, |H - G|^2 / var averaging to 1 within 0.25 over the 160
    bins of 2-100 Hz (sampling spread about 0.1; Hann leakage near the resonance adds a bias
    error the variance does not contain)."""
    from lab_recordings import band_noise

    rng = np.random.default_rng(1)
    n = int(60 * FS)
    u = band_noise(FS, n, rng, 0.5, 150.0)
    y = held_response(*eq3(), u, FS)
    frf = h1(u, y + 0.2 * rng.standard_normal(n), FS)
    e = frf.band(2.0, 100.0)
    ratio = np.abs(e.H - zoh_response(e.f_hz)) ** 2 / e.variance
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.25)


def test_periodic_variance_matches_the_scatter_of_repeated_records():
    """The period-to-period variance estimate against Monte Carlo: over 200 records with white
    output noise, the mean estimated variance of H at each line equals the scatter of H over the
    records within 10 % (the sampling error of 200 repetitions is 7 %, of the mean estimate 2 %)."""
    fs, period, m = 2000.0, 2000, 8
    u = schroeder(fs, 1.0, (m + 1) * period)
    y = held_response(*eq3(), u, fs)
    rng = np.random.default_rng(2)
    lines = np.arange(5, 60)
    H, var = [], []
    for _ in range(200):
        e = periodic_frf(u, y + 0.02 * rng.standard_normal(y.size), fs, period)
        H.append(e.H[lines])
        var.append(e.variance[lines])
    H, var = np.array(H), np.array(var)
    scatter = np.mean(np.abs(H - H.mean(axis=0)) ** 2, axis=0)
    assert np.median(np.mean(var, axis=0) / scatter) == pytest.approx(1.0, abs=0.1)


def test_welch_equivalent_averages_for_hann_75_percent():
    """Welch (1967): 75 % overlap with Hann gives about K / 1.92 independent averages; unevenly
    spaced starts reduce to the same number when the spacing is even."""
    w = np.hanning(2**15 + 1)[:-1]
    # Welch's figure is for many segments: 143 of them give 3e-3 fewer (the ends), within the 1 %
    assert equivalent_averages(w, 2**13, 143) == pytest.approx(143 / 1.924, rel=0.01)
    assert averages_of(w, np.arange(143) * 2**13) == pytest.approx(equivalent_averages(w, 2**13, 143), rel=1e-12)
    assert averages_of(np.ones(100), np.arange(10) * 100) == pytest.approx(10.0)  # no overlap: independent


def test_period_detection():
    """A multisine's period is found (also with 10 dB of input noise and when the record holds a
    fractional number of periods); noise, chirps and stepped sines are not periodic; a period that is
    not a whole number of samples gives its smallest whole multiple."""
    rng = np.random.default_rng(3)
    assert detect_period(schroeder(2000.0, 2.0, 60_000)) == 4000
    assert detect_period(schroeder(1000.0, 1.0, 7_500)) == 1000
    noisy = schroeder(2000.0, 2.0, 60_000)
    noisy = noisy + rng.standard_normal(noisy.size) * np.std(noisy) * 10 ** (-10 / 20)
    assert detect_period(noisy) == 4000
    assert detect_period(rng.standard_normal(50_000)) is None
    t = np.arange(60_000) / 2000
    assert detect_period(signal.chirp(t, 1, t[-1], 100)) is None
    steps = np.concatenate([np.sin(2 * np.pi * f * t[:4000]) for f in np.geomspace(2, 90, 15)])
    assert detect_period(steps) is None
    # lines k / 1.6384 s sampled at 1 kHz: a period of 1638.4 samples, 5 periods are 8192
    k = np.arange(2, 164)
    n = np.arange(20_000)
    fractional = np.cos(2 * np.pi * np.outer(n / 1000.0, k / 1.6384) - np.pi * k * (k - 1) / k.size).sum(axis=1)
    assert detect_period(fractional) == 8192


def test_default_segment_length():
    """The paper's 2**15 at 20 kHz for a 60-s record; shorter records get shorter segments with
    at least the stated number of averages; never longer than the record."""
    assert default_nperseg(60 * 20000, 20000.0) == 2**15
    for n, fs in ((8000, 1000.0), (4000, 500.0), (100_000, 1000.0), (3000, 20000.0)):
        length = default_nperseg(n, fs)
        assert length <= n
        assert averages_of(signal.get_window("hann", length), segment_starts(n, length, 0.75)) >= MIN_AVERAGES
    # 8 s at 1 kHz: 2048 samples (0.49 Hz) would give 6.8 averages, 1024 (0.98 Hz) gives 15
    assert default_nperseg(8000, 1000.0) == 1024


def test_bad_input():
    with pytest.raises(RecordingError, match="fewer than one segment.*give a smaller nperseg"):
        h1(np.ones(100), np.ones(100), FS)
    x = np.ones(2**15)
    x[5] = np.nan
    with pytest.raises(TendonvibError, match="NaN"):
        h1(x, np.ones(2**15), FS)
    with pytest.raises(ConfigError, match=r"segment length \(nperseg\)"):
        h1(np.ones(1000), np.ones(1000), FS, nperseg=0)
    with pytest.raises(ConfigError, match=r"window \(window\) must be one of"):
        h1(np.ones(1000), np.ones(1000), FS, nperseg=100, window="hamming")
    with pytest.raises(ConfigError, match=r"sampling rate \(fs_hz\)"):
        h1(np.ones(1000), np.ones(1000), float("inf"), nperseg=100)
    with pytest.raises(IdentificationError, match="constant"):
        h1(np.ones(1000), np.arange(1000.0), FS, nperseg=100)
    with pytest.raises(RecordingError, match='periodic="yes": the input is not periodic'):
        estimate_frf(np.random.default_rng(0).standard_normal(5000), np.ones(5000), FS, periodic="yes")
