"""The filter study of section II-D (tendonvib/reproduction/filter_study.py) against closed forms:
each Butterworth cascade's response against its analog prototype through the bilinear map, the
study's amplitude and phase errors against the chain's analytic response, and a drift of known
spectrum through each filter against its analytic attenuation."""

import numpy as np
import pytest
from scipy import signal

from tendonvib.cosim.rig import Rig, sos_response
from tendonvib.reproduction import filter_study as fst
from tendonvib.reproduction.rig_signals import RigPaths, drive, record
from tendonvib.signals.integration import double_integrator_sos, integrate_acceleration

FS = 20000.0


def closed_form(f_hz, fs_hz, order, fc_hz):
    """HPF^3 / s^2 of section II-D through the bilinear map with pre-warping: the analog Butterworth
    prototype (scipy.signal.butter, analog) at Omega = (2/T) tan(w T / 2), and the trapezoid
    T/2 (1 + z^-1) / (1 - z^-1) = 1 / (j Omega)."""
    T = 1.0 / fs_hz
    omega = 2 / T * np.tan(np.pi * np.asarray(f_hz) * T)
    omega_c = 2 / T * np.tan(np.pi * fc_hz * T)
    b, a = signal.butter(order, omega_c, btype="highpass", analog=True)
    _, hpf = signal.freqs(b, a, worN=omega)
    return hpf**3 / (1j * omega) ** 2


@pytest.mark.parametrize("order, fc", fst.FILTERS)
def test_each_cascade_is_its_butterworth_prototype_through_the_bilinear_map(order, fc):
    """Gain and phase from 0.05 to 1000 Hz: 1e-7 relative (the sections' coefficients at fc / fs down
    to 1.25e-5 are rounded, their poles within 1e-4 of z = 1: measured 6e-9; sos_response keeps full
    precision at low w T)."""
    f = np.geomspace(0.05, 1000.0, 80)
    got = sos_response(double_integrator_sos(FS, order, fc), f, FS)
    want = closed_form(f, FS, order, fc)
    assert np.max(np.abs(got / want - 1)) < 1e-7
    # and the magnitude's own closed form: Omega^-2 (1 + (Omega_c / Omega)^(2 n))^(-3/2), to the
    # same rounding of the coefficients (measured 6e-9 again)
    T = 1 / FS
    omega, omega_c = 2 / T * np.tan(np.pi * f * T), 2 / T * np.tan(np.pi * fc * T)
    assert np.allclose(np.abs(got), omega**-2 * (1 + (omega_c / omega) ** (2 * order)) ** -1.5, rtol=1e-7)


@pytest.mark.parametrize("order, fc", [(2, 1.0), (1, 0.5), (3, 1.0)])
def test_study_amplitude_and_phase_errors_are_the_chains_response(order, fc):
    """A 20-Hz sine on the ideal rig: the study's amplitude error (%) and phase error (deg) are those
    of the digital path's analytic response (board times cascade, cosim/rig.py) within 0.02 % and
    0.02 deg: the ADC's 14-bit rounding averaged over 7 s (measured 2e-3 % and 1e-3 deg) and the
    paths' ZOH discretisation, exact at the instants."""
    f0, n = 20.0, int(10 * FS)
    t = np.arange(n) / FS
    x, u = drive(np.sin(2 * np.pi * f0 * t), FS)
    paths = RigPaths.make(None)
    acc = record(paths, u, paths.added(n))["accel_mps2"]
    m = fst.metrics(integrate_acceleration(acc, FS, order, fc), fst._Window(x, f0, FS))
    h = Rig.nominal(FS, order=order, fc_hz=fc).path("digital").response(f0)
    assert m["amplitude_error_pct"] == pytest.approx(100 * (abs(h) - 1), abs=0.02)
    assert m["phase_error_deg"] == pytest.approx(np.degrees(np.angle(h)), abs=0.02)


@pytest.mark.parametrize("order, fc", [(1, 0.25), (2, 1.0), (3, 1.0)])
def test_a_drift_of_known_spectrum_is_attenuated_as_the_closed_form_says(order, fc):
    """A 0.2-Hz acceleration drift of 1 mm/s^2 (at 1 kHz, 130 s, the first 30 s of the filters'
    start dropped, 20 whole cycles left): the study's drift measure (RMS below 0.5 Hz) is
    |D(0.2 Hz)| / sqrt(2) of it within 2e-8 (the start transient's remainder after 30 s and what
    leaks in of a 2-Hz component beside it, which is not counted: measured 1.6e-10 at third order,
    where the drift is attenuated to 2e-10 of itself)."""
    fs, f_drift, amplitude = 1000.0, 0.2, 1e-3
    t = np.arange(int(130 * fs)) / fs
    a = amplitude * np.sin(2 * np.pi * f_drift * t) + 1e-2 * np.sin(2 * np.pi * 2.0 * t)
    y = integrate_acceleration(a, fs, order, fc)[int(30 * fs) :]
    want = amplitude * abs(closed_form(f_drift, fs, order, fc)) / np.sqrt(2)
    assert fst.low_content_rms(y, fs) == pytest.approx(want, rel=2e-8, abs=0.0)


def test_low_content_rms_is_parseval():
    """The FFT-bin RMS below 0.5 Hz of a DC level plus a 0.25-Hz sine and a 3-Hz sine: the DC and
    the 0.25-Hz sine's RMS exactly (whole cycles: 1e-12)."""
    fs = 100.0
    t = np.arange(int(40 * fs)) / fs
    x = 0.3 + np.sin(2 * np.pi * 0.25 * t) + 5 * np.sin(2 * np.pi * 3.0 * t)
    assert fst.low_content_rms(x, fs) == pytest.approx(np.sqrt(0.3**2 + 0.5), rel=1e-12, abs=0.0)


def test_labels_are_json_path_keys():
    """A filter's key has no dot (comparisons.lookup splits paths at dots)."""
    assert [fst.label(n, fc) for n, fc in fst.FILTERS][:2] == ["n1_0p25Hz", "n1_0p5Hz"]
    assert all("." not in fst.label(n, fc) for n, fc in fst.FILTERS)


def test_the_studys_eq1_is_the_metrics_module_s():
    """The study's Eq. (1) (its own sum, the reference's norm kept) is signals.metrics.percent_error
    after the paper's 3 s, to rounding (1e-12)."""
    from tendonvib.signals.metrics import percent_error

    rng = np.random.default_rng(0)
    x = np.sin(np.arange(int(5 * FS)) / 300.0)
    e = x * 1.05 + 1e-3 * rng.standard_normal(x.size)
    got = fst.metrics(e, fst._Window(x, None, FS))["eq1_pct"]
    assert got == pytest.approx(percent_error(e, x, FS, 3.0), rel=1e-12, abs=0.0)
