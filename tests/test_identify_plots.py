"""Bode figures: phase unwrapped from a reference inside the band, and figures written like every
other output (atomically, an existing file replaced only with force)."""

import numpy as np
import pytest

from tendonvib.analysis.frf import FRF
from tendonvib.analysis.plots import bode_plot, unwrap_from
from tendonvib.errors import OutputError

F = np.linspace(1.0, 100.0, 163)


def plant(f):
    s = 2j * np.pi * f
    return -0.6789 * 80.09**2 / (s**2 + 2 * 0.2499 * 80.09 * s + 80.09**2)


def noisy_start(H):
    """The same response with its first bins winding once round the origin, as noisy bins near 1 Hz
    of an integrated channel can: unwrapped from the first bin, everything after is 360 degrees off."""
    H = H.copy()
    H[:3] = np.abs(H[:3]) * np.exp(1j * (np.angle(H[3]) - np.array([2.0, 4.0, 6.0])))
    return H


def test_unwrap_from_a_reference_inside_the_band():
    """Unwrapped from its first bin, the noisy curve ends 360 degrees away from the clean one; from a
    reference at 10 Hz both agree above the scrambled bins (to rounding: 5e-14 rad, measured 4e-16,
    one ulp)."""
    clean, noisy = plant(F), noisy_start(plant(F))
    assert abs(np.unwrap(np.angle(noisy))[-1] - np.unwrap(np.angle(clean))[-1]) == pytest.approx(2 * np.pi)
    a, b = unwrap_from(F, clean, 10.0), unwrap_from(F, noisy, 10.0, anchor_rad=None)
    np.testing.assert_allclose(a[3:], b[3:], rtol=0, atol=5e-14)
    shifted = unwrap_from(F, clean, 10.0, anchor_rad=np.angle(clean[np.argmin(abs(F - 10))]) + 2 * np.pi)
    np.testing.assert_allclose(shifted, a + 2 * np.pi, rtol=0, atol=5e-14)  # the branch nearest the anchor


def test_bode_curves_that_agree_in_the_band_overlay(tmp_path):
    frf = {
        name: FRF(F, H, np.ones_like(F), 1, 1.0, np.ones_like(F))
        for name, H in (("encoder", plant(F)), ("integrated", noisy_start(plant(F))))
    }
    fig = bode_plot(frf, {"model": lambda f: plant(f)})
    ax_p = fig.axes[1]
    enc, integ, model = (line.get_ydata() for line in ax_p.lines)
    np.testing.assert_allclose(enc[3:], integ[3:], rtol=0, atol=5e-12)  # degrees: rounding, measured 3e-14
    f_model = ax_p.lines[2].get_xdata()
    np.testing.assert_allclose(np.interp(F, f_model, model), enc, atol=0.5)  # degrees, 400-point line


def test_figures_are_not_replaced_without_force(tmp_path):
    frf = {"x": FRF(F, plant(F), np.ones_like(F), 1, 1.0, np.ones_like(F))}
    path = tmp_path / "bode.png"
    path.write_bytes(b"keep")
    with pytest.raises(OutputError, match="--force"):
        bode_plot(frf, path=path)
    assert path.read_bytes() == b"keep"
    bode_plot(frf, path=path, force=True)
    assert path.stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["bode.png"]


def test_a_fit_is_drawn_in_its_estimates_colour(tmp_path):
    """Fits named after an estimate (up to " / " or ",") take its colour, the second fit of one
    estimate dashed; a fit of no estimate takes a colour of its own."""
    frf = FRF(F, plant(F), np.ones_like(F), 1, 1.0, np.ones_like(F))
    frfs = {"encoder": frf, "analog_mm / its chain": frf}
    fits = {"analog_mm, fit 1-100 Hz": plant, "analog_mm, fit 10-100 Hz": plant, "encoder, fit": plant}
    fits["Eq. (4)"] = plant
    fig = bode_plot(frfs, fits)
    lines = {line.get_label().split(" (H1")[0]: line for line in fig.axes[0].get_lines()}
    colour = {name: line.get_color() for name, line in lines.items()}
    analog = colour["analog_mm / its chain"]
    assert colour["analog_mm, fit 1-100 Hz"] == colour["analog_mm, fit 10-100 Hz"] == analog
    assert colour["encoder, fit"] == colour["encoder"] != analog
    assert lines["analog_mm, fit 10-100 Hz"].get_linestyle() == "--"
    assert colour["Eq. (4)"] not in (colour["encoder"], analog)
