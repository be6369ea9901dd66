"""Excitation signals against their closed forms."""

import numpy as np
import pytest

from tendonvib.errors import TendonvibError
from tendonvib.signals.sources import FrequencyProfile, Multisine, ProfileSine, SweptSine, schroeder_phases


@pytest.mark.parametrize(("lines", "expected"), [(10, 1.92), (50, 1.72), (200, 1.69)])
def test_schroeder_crest_factor(lines, expected):
    """Crest factors of Schroeder phases over consecutive lines, computed independently (the
    peak of the densely sampled sum of cosines): 1.92, 1.72 and 1.69 for 10, 50 and 200 lines, to
    0.02 (the two decimals quoted, plus the peak's sampling error)."""
    T = 1.6384
    m = Multisine(f_min_hz=1 / T, f_max_hz=lines / T, period_s=T)
    assert len(m.lines) == lines
    assert m.crest_factor == pytest.approx(expected, abs=0.02)
    assert m.crest_factor <= 2.0


def test_paper_multisine_is_periodic_with_flat_lines():
    m = Multisine()  # 1-100 Hz, period 2^15 / 20 kHz
    t = np.arange(2**15) / 20000.0
    x = m(t)
    np.testing.assert_allclose(m(t + m.period_s), x, atol=1e-9)
    spectrum = np.abs(np.fft.rfft(x))
    k = np.rint(m.lines * m.period_s).astype(int)
    assert k[0] == 2 and k[-1] == 163  # 1.22 Hz to 99.5 Hz
    np.testing.assert_allclose(spectrum[k], spectrum[k[0]], rtol=5e-14)  # flat (FFT rounding: 4e-16)
    others = np.delete(spectrum, k)
    assert others.max() < 2e-14 * spectrum[k[0]]  # nothing between the lines: no leakage (2.2e-16)
    assert np.max(np.abs(x)) == pytest.approx(1.0)


def test_schroeder_phase_formula():
    np.testing.assert_allclose(schroeder_phases(4), -np.pi * np.array([0, 2, 6, 12]) / 4)


def test_multisine_band_above_nyquist_is_refused():
    with pytest.raises(TendonvibError, match="Nyquist"):
        Multisine(f_max_hz=300.0, fs_hz=500.0)


@pytest.mark.parametrize("law", ["linear", "log"])
def test_swept_sine_phase_is_the_integral_of_its_frequency(law):
    """The phase against the trapezoidal integral of the frequency on a 0.1 ms grid: exact for the
    linear law up to the rounding of 3e5 summed terms (measured 5e-12 rad), of error O(h^2) for the
    log law (measured 3.3e-8 rad, a quarter of it at half the step)."""
    s = SweptSine(1.0, 50.0, 30.0, law=law)
    t = np.linspace(0, 30, 300001)
    numeric = (
        2 * np.pi * np.concatenate([[0], np.cumsum(0.5 * (s.frequency(t[1:]) + s.frequency(t[:-1])) * np.diff(t))])
    )
    np.testing.assert_allclose(s.phase(t), numeric, rtol=0, atol={"linear": 5e-10, "log": 5e-6}[law])


def test_profile_phase_is_exact_for_a_ramp():
    p = FrequencyProfile([0.0, 10.0], [20.0, 100.0])
    t = np.array([0.0, 5.0, 10.0, 12.0])
    cycles = np.array([0.0, 20 * 5 + 0.5 * 8 * 25, 20 * 10 + 0.5 * 8 * 100, 600 + 200])
    np.testing.assert_allclose(p.phase(t) / (2 * np.pi), cycles)
    np.testing.assert_allclose(ProfileSine(p, 2.0)(t), 2.0 * np.sin(2 * np.pi * cycles), atol=1e-9)


def test_feedforward_inverts_the_model_along_the_profile():
    """u = X / |G(j 2 pi f)| sin(phi - angle G): through G the displacement is X sin(phi) (quasi-static)."""
    import control

    from tendonvib.control.feedforward import Feedforward
    from tendonvib.signals.second_order import SecondOrder

    G = control.tf([-0.6789e-3 * 80.09**2], [1, 2 * 0.2499 * 80.09, 80.09**2])  # the reference, python-control
    profile = FrequencyProfile([0.0, 1.0], [40.0, 40.0])
    ff = Feedforward(SecondOrder(-0.6789e-3, 0.2499, 80.09), profile, amplitude_m=1e-3, compensate_phase=True)
    t = np.arange(2000) / 20000.0
    g = complex(np.squeeze(G(2j * np.pi * 40.0)))
    expected = 1e-3 / abs(g) * np.sin(2 * np.pi * 40.0 * t - np.angle(g))
    np.testing.assert_allclose(ff(t), expected, rtol=0, atol=1e-12 * np.max(np.abs(expected)))
