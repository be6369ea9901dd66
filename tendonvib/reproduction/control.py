"""Amplitude control on a tendon load: Fig. 5's profile on the unloaded vibrator, on each named
tissue load and through a load step, under the paper's feedforward and the closed loop.

Two functions, for ``tendonvib reproduce``:

* :func:`control_study` runs the experiments and returns JSON-ready data (its ``loads`` are the
  ``control.json`` file's content, its ``settings`` go to ``setup.json``) and the arrays of the
  figures;
* :func:`control_figures` draws the envelopes of every controller, one figure per load.

The comparisons with the study's criteria are :func:`tendonvib.reproduction.comparisons.control`,
and the report's section is :func:`tendonvib.reproduction.sections.control_section`.

The experiment: ``+-1 mm`` over Fig. 5's profile (20 Hz for the first tenth of the run, a linear
ramp to 100 Hz, 100 Hz for the last tenth; 10 s, or 5 s with ``quick``), at 20 kHz, encoder
detached, the amplifier at the Table II setting. Loads: none (``unloaded``), the ``soft``,
``nominal`` and ``stiff`` named loads of ``tendonvib/models/tissue_loads.toml``, and ``step``:
soft, then stiff from the middle of the run. Each run starts at the static equilibrium under
the load's preload. Controllers, all from the model identified unloaded: ``feedforward``
(section III-B-3, the ready ``feedforward-loaded`` system), ``amplitude`` (the lock-in adaptive
inverse of :mod:`tendonvib.control.lockin_amplitude`, ``amplitude-control``) and, for
comparison, ``displacement`` (the feedforward plus PD feedback of the integrated displacement at
2 kHz, :mod:`tendonvib.control.displacement_pid`, ``displacement-pid``).

Measures, from the recorded channels:

* the **true amplitude**: the cone's displacement (the FMU's, not a sensor's) demodulated at the
  reference's phase with a centred window of two reference cycles (a triangle: two one-cycle
  averages in cascade, in the reference's phase), which removes the static offset of the
  preload, its change at the step, and harmonics; for a vibration at the reference frequency it
  is the Hilbert envelope, without the Hilbert transform's long reach from the ends and the step;
* ``max_dev_pct``, ``rms_dev_pct``: its largest and RMS deviation from 1 mm, in percent, over
  the profile after the stated settling: from ``SETTLE_S`` after the start, leaving out
  ``[t_step - 2 cycles, t_step + SETTLE_S)`` around the step (the window reaches two cycles
  across it) and the last two cycles (no full window);
* ``max_command_V``: the largest DAC command of the run;
* ``settling_s``: the time after the start (after the step for ``step``) from which the true
  amplitude stays within +-``BAND_PCT`` % of 1 mm to the end (None if it ends outside);
* ``sensed_vs_true_pct``: the largest relative difference between the amplitude sensed by the
  accelerometers (the digitally integrated displacement corrected by the chain's known response,
  demodulated the same way) and the true amplitude, over the same samples, in percent.
"""

from __future__ import annotations

import copy
import time
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from tendonvib.checks import real
from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_config, load_system
from tendonvib.errors import ConfigError
from tendonvib.signals.sources import FrequencyProfile

__all__ = [
    "LOADS",
    "CONTROLLERS",
    "SETTLE_S",
    "BAND_PCT",
    "WINDOW_CYCLES",
    "FIGURE_RATE_HZ",
    "named_loads",
    "profile_times",
    "system_config",
    "digital_response",
    "reference_amplitude",
    "run_experiment",
    "default_model",
    "control_study",
    "figure_name",
    "control_figures",
]

LOADS = ("unloaded", "soft", "nominal", "stiff", "step")
CONTROLLERS = ("feedforward", "amplitude", "displacement")
LABELS = {
    "feedforward": "feedforward (section III-B-3)",
    "amplitude": "lock-in amplitude control",
    "displacement": "feedforward + PD displacement feedback",
}
SYSTEMS = {"feedforward": "feedforward-loaded", "amplitude": "amplitude-control", "displacement": "displacement-pid"}
AMPLITUDE_MM = 1.0
SETTLE_S = 0.5  # settling left out after the start and after the load step, s
BAND_PCT = 5.0  # the study's band, +-% of 1 mm
WINDOW_CYCLES = 2  # the true amplitude's window (two one-cycle stages), reference cycles
FIGURE_RATE_HZ = 500.0  # sampling of the envelopes kept for the figures


def named_loads() -> tuple[dict[str, dict[str, float]], dict[str, str]]:
    """The named tissue loads (parameters of ``Vibrator.TissueLoad``) and their descriptions."""
    text = (resources.files("tendonvib") / "models" / "tissue_loads.toml").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    return data["loads"], data.get("descriptions", {})


def profile_times(duration_s: float) -> list[float]:
    """Fig. 5's profile over ``duration_s``: 20 Hz for a tenth, the ramp, 100 Hz for the last tenth.

    Parameters
    ----------
    duration_s : float
        The run's duration, s.

    Returns
    -------
    list of float
        The profile's corner times, s (frequencies 20, 20, 100, 100 Hz).

    Examples
    --------
    >>> profile_times(10.0)
    [0.0, 1.0, 9.0, 10.0]
    """
    return [0.0, 0.1 * duration_s, 0.9 * duration_s, duration_s]


def _drop_load(config: dict) -> None:
    """Take the tissue load out of a system: the speaker's F_ext is then free (0 N)."""
    del config["components"]["load"]
    config["connections"] = [c for c in config["connections"] if "load." not in c]
    config["record"] = {k: v for k, v in config["record"].items() if not v["from"].startswith("load.")}


def system_config(
    load: str,
    controller: str,
    duration_s: float,
    model: dict | None = None,
    rig: int | None = None,
    calibration: dict | None = None,
) -> dict:
    """The system of one experiment: the controller's ready system with the load, the profile,
    the duration and (optionally) the feedforward's model set; ``step`` changes the soft load
    to the stiff one at half the duration.

    Parameters
    ----------
    load : str
        One of :data:`LOADS`.
    controller : str
        ``"feedforward"``, ``"amplitude"`` or ``"displacement"``.
    duration_s : float
        The run's duration, s.
    model : dict, optional
        The feedforward's model, Eq. (3) in m/V: ``K_m_per_V``, ``zeta``, ``wn_rad_s`` (rad/s);
        default: the ready system's.
    rig : int, optional
        The seed of the rig the run is made on (None: the ideal rig).
    calibration : dict, optional
        The controller senses with this chain calibration
        (:func:`~tendonvib.analysis.calibration.calibrate_chain`'s result) instead of the nominal
        chain.

    Returns
    -------
    dict
        The system's configuration.

    Raises
    ------
    ConfigError
        An unknown load or controller, or a duration that is not a positive number.
    """
    if load not in LOADS:
        raise ConfigError(f"unknown load {load!r} (known: {', '.join(LOADS)})")
    if controller not in SYSTEMS:
        raise ConfigError(f"unknown controller {controller!r} (known: {', '.join(SYSTEMS)})")
    duration_s = real("duration_s", duration_s, positive=True, unit="s")
    config = copy.deepcopy(load_config(SYSTEMS[controller]))
    config["name"] = f"{controller}-{load}"
    config["duration_s"] = duration_s
    block = "source" if controller == "feedforward" else "control"
    options = config["components"][block]["options"]
    options["profile"] = {"times_s": profile_times(duration_s), "freqs_hz": [20.0, 20.0, 100.0, 100.0]}
    if model is not None:
        options["model"] = {k: float(model[k]) for k in ("K_m_per_V", "zeta", "wn_rad_s")}
    if rig is not None:
        config["rig"] = {"seed": int(rig)}
    if calibration is not None:
        from tendonvib.analysis.calibration import sensing_calibration

        options.setdefault("sensing", {})["calibration"] = sensing_calibration(calibration)
    loads, _ = named_loads()
    if load == "unloaded":
        _drop_load(config)
    else:
        config["components"]["load"]["parameters"] = dict(loads["soft" if load == "step" else load])
    if load == "step":
        config["changes"] = [
            {"at_s": duration_s / 2, "parameters": {f"load.{k}": v for k, v in loads["stiff"].items()}}
        ]
    return config


def digital_response(config: dict, f_hz) -> np.ndarray:
    """The known response of a system's ``digital_mm`` channel per mm of cone displacement: the
    digital path of the rig of its configuration (:class:`~tendonvib.cosim.rig.Rig`: the
    conditioning board, the integrating block's cascade and its sensitivity).

    Parameters
    ----------
    config : dict
        A system's configuration.
    f_hz : float or array_like
        Frequency, Hz.

    Returns
    -------
    numpy.ndarray
        Complex response, mm per mm.
    """
    from tendonvib.cosim.rig import Rig

    return Rig.from_config(config).channel("digital_mm").scaled(1e-3, "m_per_unit", "mm").response(f_hz)


def _centred_average(z: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Average of ``z`` over one reference cycle centred on each sample, in the reference's
    phase (trapezoidal integral, interpolated at the window's ends; clamped at the record's
    ends, which the caller discards)."""
    integral = np.concatenate([[0.0], np.cumsum(np.diff(phase) * 0.5 * (z[1:] + z[:-1]))])

    def at(p):
        return np.interp(p, phase, integral.real) + 1j * np.interp(p, phase, integral.imag)

    return (at(phase + np.pi) - at(phase - np.pi)) / (2 * np.pi)


def reference_amplitude(x: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Complex amplitude ``A`` of ``x = Im(A exp(j phase))`` at the reference's phase, averaged
    over a window of :data:`WINDOW_CYCLES` cycles centred on each sample (see the module).

    Parameters
    ----------
    x : numpy.ndarray
        The signal, any unit.
    phase : numpy.ndarray
        The reference's phase at the same samples, rad (increasing).

    Returns
    -------
    numpy.ndarray
        Complex amplitude, the unit of ``x``; NaN where the window leaves the record.

    Examples
    --------
    >>> phase = 2 * np.pi * 20.0 * np.arange(4000) / 20000.0
    >>> a = reference_amplitude(0.5 * np.sin(phase), phase)
    >>> round(float(abs(a[2000])), 6), bool(np.isnan(a[0]))
    (0.5, True)
    """
    z = 2j * np.asarray(x, dtype=complex) * np.exp(-1j * phase)
    for _ in range(WINDOW_CYCLES):
        z = _centred_average(z, phase)
    half = np.pi * WINDOW_CYCLES
    z[(phase - half < phase[0]) | (phase + half > phase[-1])] = np.nan
    return z


def _metrics(t, true_amp, sensed_amp, command, profile, step_s) -> dict:
    """The figures of one run (see the module's docstring), with the signed worst deviation and
    the reference frequency where it occurs."""
    band = BAND_PCT / 100.0
    dev = true_amp / AMPLITUDE_MM - 1.0
    keep = (t >= SETTLE_S) & np.isfinite(dev)
    start = 0.0
    if step_s is not None:
        before = WINDOW_CYCLES / float(profile.frequency(step_s))
        keep &= ~((t >= step_s - before) & (t < step_s + SETTLE_S))
        start = step_s
    after = (t >= start) & np.isfinite(dev)
    outside = after & (np.abs(dev) > band)
    if np.any(outside & (t == t[after][-1])) or not np.any(after):
        settling = None
    else:
        settling = float(t[outside][-1] - start) if np.any(outside) else 0.0
    ratio = sensed_amp[keep] / true_amp[keep] - 1.0
    worst = int(np.argmax(np.abs(dev[keep])))
    return {
        "max_dev_pct": float(100 * np.abs(dev[keep][worst])),
        "rms_dev_pct": float(100 * np.sqrt(np.mean(dev[keep] ** 2))),
        "max_command_V": float(np.max(np.abs(command))),
        "settling_s": settling,
        "sensed_vs_true_pct": float(100 * np.max(np.abs(ratio))),
        "worst_dev_pct": float(100 * dev[keep][worst]),
        "worst_at_hz": float(profile.frequency(t[keep][worst])),
    }


def run_experiment(
    load: str, controller: str, duration_s: float, model: dict | None = None, **rig
) -> tuple[dict, dict]:
    """Run one load under one controller and measure it (see the module).

    Parameters
    ----------
    load : str
        One of :data:`LOADS`.
    controller : str
        ``"feedforward"``, ``"amplitude"`` or ``"displacement"``.
    duration_s : float
        The run's duration, s.
    model : dict, optional
        The feedforward's model (:func:`system_config`).
    **rig
        :func:`system_config`'s ``rig`` and ``calibration``.

    Returns
    -------
    (figures, arrays)
        ``figures``: the run's measures (see the module's docstring), with ``worst_dev_pct``,
        ``worst_at_hz``, ``base_motion_pct``, ``min_contact_N`` on a load and ``wall_s``.
        ``arrays``: ``t_s`` (s), ``amplitude_mm`` (mm) and ``frequency_hz`` (Hz) at
        :data:`FIGURE_RATE_HZ`.

    Raises
    ------
    ConfigError
        An unknown load or controller.
    """
    config = system_config(load, controller, duration_s, model, **rig)
    system = load_system(config)
    t0 = time.perf_counter()
    run = simulate(system)
    wall = time.perf_counter() - t0
    t = run["time_s"]
    block = "source" if controller == "feedforward" else "control"
    profile = FrequencyProfile(**config["components"][block]["options"]["profile"])
    phase, f = profile.phase(t), profile.frequency(t)
    true_amp = np.abs(reference_amplitude(run["cone_mm"], phase))
    sensed = run["digital_mm"] / digital_response(config, f)  # the true displacement as the accelerometers see it
    sensed_amp = np.abs(reference_amplitude(sensed, phase))
    relative_amp = np.abs(reference_amplitude(run["cone_mm"] - run["base_mm"], phase))
    step_s = duration_s / 2 if load == "step" else None
    figures = _metrics(t, true_amp, sensed_amp, run["command_V"], profile, step_s)
    # what the differential accelerometers cannot see: the base's motion
    figures["base_motion_pct"] = _metrics(t, true_amp, relative_amp, run["command_V"], profile, step_s)[
        "sensed_vs_true_pct"
    ]
    if "contact_N" in run.units:
        figures["min_contact_N"] = float(np.min(run["contact_N"]))
    figures["wall_s"] = wall
    every = max(1, int(round(system.daq_rate_hz / FIGURE_RATE_HZ)))
    arrays = {"t_s": t[::every], "amplitude_mm": true_amp[::every], "frequency_hz": f[::every]}
    return figures, arrays


def default_model() -> dict:
    """The model identified unloaded that the ready systems use (Eq. 4's zeta and wn, Table II's gain)."""
    return dict(load_config("feedforward")["components"]["source"]["options"]["model"])


def _update_hz(controller: str) -> float:
    """How often a controller of the study updates its law, Hz (its ready system's DAQ rate / latency)."""
    config = load_config(SYSTEMS[controller])
    return float(config["daq"]["rate_hz"]) / float(config["components"]["control"]["options"]["update_periods"])


def control_study(quick: bool = False, model: dict | None = None, progress=None) -> tuple[dict, dict]:
    """Run every load under every controller.

    Parameters
    ----------
    quick : bool
        A 5-s profile instead of 10 s (the same experiments; for CI).
    model : dict, optional
        The feedforward's model, Eq. (3) in m/V: ``K_m_per_V``, ``zeta``, ``wn_rad_s`` (e.g. the
        one the reproduction identified unloaded, scaled to the Table II amplifier setting);
        default :func:`default_model`.
    progress : callable, optional
        Called with a line of text before each run.

    Returns
    -------
    (data, arrays)
        ``data`` is JSON-ready: ``settings`` (profile, duration, settling, band, model, step
        time, the DAC's range) and ``loads`` (load -> controller -> figures, see the module's
        docstring; plus ``worst_dev_pct``, ``worst_at_hz``, ``base_motion_pct``,
        ``min_contact_N`` on a load and ``wall_s``). ``arrays`` holds, per load and controller,
        ``t_s``, ``amplitude_mm`` and ``frequency_hz`` at ``FIGURE_RATE_HZ``.
    """
    duration = 5.0 if quick else 10.0
    model = default_model() if model is None else {k: float(model[k]) for k in ("K_m_per_V", "zeta", "wn_rad_s")}
    _, descriptions = named_loads()
    data: dict[str, Any] = {
        "settings": {
            "duration_s": duration,
            "profile": {"times_s": profile_times(duration), "freqs_hz": [20.0, 20.0, 100.0, 100.0]},
            "amplitude_mm": AMPLITUDE_MM,
            "settling_s": SETTLE_S,
            "band_pct": BAND_PCT,
            "step_at_s": duration / 2,
            "step_frequency_hz": float(
                FrequencyProfile(profile_times(duration), [20, 20, 100, 100]).frequency(duration / 2)
            ),
            "model": model,
            "displacement_update_hz": _update_hz("displacement"),
            "amplitude_update_hz": _update_hz("amplitude"),
            "dac_range_V": float(load_config(SYSTEMS["amplitude"])["daq"]["dac"]["range_V"]),
            "load_descriptions": {k: descriptions.get(k, "") for k in LOADS if k in descriptions},
            "quick": quick,
        },
        "loads": {},
    }
    arrays: dict = {}
    for load in LOADS:
        data["loads"][load], arrays[load] = {}, {}
        for controller in CONTROLLERS:
            if progress is not None:
                progress(f"control study: {controller} on {load}")
            data["loads"][load][controller], arrays[load][controller] = run_experiment(
                load, controller, duration, model
            )
    return data, arrays


def figure_name(load: str) -> str:
    """File name of a load's envelope figure.

    Parameters
    ----------
    load : str
        One of :data:`LOADS`.

    Returns
    -------
    str

    Examples
    --------
    >>> figure_name("soft")
    'control_soft.png'
    """
    return f"control_{load}.png"


def control_figures(data: dict, arrays: dict, out_dir: Path | str, force: bool = False) -> list[Path]:
    """One figure per load: the true amplitude under every controller, the +-5 % band, the
    settling left out, and the reference frequency; saved as ``control_<load>.png``.

    Parameters
    ----------
    data : dict
        :func:`control_study`'s data (its ``settings``).
    arrays : dict
        :func:`control_study`'s arrays.
    out_dir : path-like
        Folder of the figures.
    force : bool
        Replace existing figures.

    Returns
    -------
    list of pathlib.Path
        The figures written, in the order of :data:`LOADS`.

    Raises
    ------
    OutputError
        A figure exists and ``force`` is false, or it cannot be written.
    """
    import matplotlib.pyplot as plt

    from tendonvib.analysis.plots import new_figure, save_figure

    settings = data["settings"]
    paths = []
    for load in LOADS:
        fig, (ax, axf) = new_figure(2, 4.6)
        ax.axhspan(AMPLITUDE_MM * (1 - BAND_PCT / 100), AMPLITUDE_MM * (1 + BAND_PCT / 100), color="0.9", label="+-5 %")
        for i, controller in enumerate(CONTROLLERS):
            a = arrays[load][controller]
            ax.plot(a["t_s"], a["amplitude_mm"], color=f"C{i}", lw=1.0, label=LABELS[controller])
        spans = [(0.0, SETTLE_S)]
        if load == "step":
            step = settings["step_at_s"]
            spans.append((step, step + SETTLE_S))
            ax.axvline(step, color="k", lw=0.8, ls="--")
            axf.axvline(step, color="k", lw=0.8, ls="--")
        for i, (a0, a1) in enumerate(spans):
            ax.axvspan(a0, a1, color="C3", alpha=0.08, lw=0, label=None if i else "settling, left out")
        ax.set_ylabel("true amplitude (mm)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        name = {"unloaded": "unloaded", "step": "soft -> stiff load"}.get(load, f"{load} load")
        ax.set_title(f"{name}: +-1 mm over 20 -> 100 Hz")
        a = arrays[load][CONTROLLERS[0]]
        axf.plot(a["t_s"], a["frequency_hz"], "k", lw=1.0)
        axf.set_ylabel("frequency (Hz)")
        axf.set_xlabel("time (s)")
        axf.grid(True, alpha=0.3)
        paths.append(save_figure(fig, Path(out_dir) / figure_name(load), force=force))
        plt.close(fig)
    return paths
