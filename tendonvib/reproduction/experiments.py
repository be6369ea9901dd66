"""The ready systems as the reproduction runs them, and the studies beside the paper's tables:
the filter choices of section II-D, Fig. 5's feedforward, the encoder-mass sweep and small
displacements. Each study returns plain data (JSON-ready) and the arrays its figure needs;
``quick`` shortens the signals, not the experiments.

Every rate, scale and amplifier setting is read from the systems (their TOML files) or from
the runs (``run.attrs["daq_rate_hz"]``), never typed here.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from tendonvib.cosim.master import simulate
from tendonvib.cosim.system import load_config, load_system
from tendonvib.reproduction import paper
from tendonvib.signals.integration import integrate_acceleration
from tendonvib.signals.metrics import percent_error
from tendonvib.signals.sources import FrequencyProfile

__all__ = [
    "SWEEP_SYSTEM",
    "EXTRA_FILTERS",
    "FILTER_NOISE",
    "system_config",
    "run",
    "rate_of",
    "sweep_config",
    "sweep_duration",
    "add_sensor_noise",
    "amplifier_gain",
    "nominal",
    "setup",
    "eq1",
    "filter_study",
    "feedforward_model",
    "feedforward",
    "encoder_mass",
    "small_displacement",
]

#: Table I's ready system (the 1-50 Hz sweep, encoder attached).
SWEEP_SYSTEM = "sweep-encoder"
#: Beyond the paper's choices: order 3 at 1 Hz, for its remark that higher orders lead the phase more.
EXTRA_FILTERS = ((3, 1.0),)
#: Accelerometer noise of the filter study's second column, m/s^2/sqrt(Hz) on each sensor.
FILTER_NOISE = 3e-3


def system_config(name: str, duration_s: float | None = None) -> dict:
    """A ready system's configuration (a copy, to change).

    Parameters
    ----------
    name : str
        The ready system's name (``tendonvib/cosim/configs``).
    duration_s : float, optional
        The run's duration, s (default: the system's own).

    Returns
    -------
    dict
    """
    config = copy.deepcopy(load_config(name))
    if duration_s is not None:
        config["duration_s"] = duration_s
    return config


def run(config: dict):
    """Simulate a system configuration, in memory.

    Parameters
    ----------
    config : dict
        A system's configuration.

    Returns
    -------
    Channels
        The run (:class:`~tendonvib.channels.Channels`).
    """
    return simulate(load_system(config))


def rate_of(run_) -> float:
    """The DAQ rate a run was recorded at.

    Parameters
    ----------
    run_ : Channels
        A run.

    Returns
    -------
    float
        Rate, Hz.
    """
    return float(run_.attrs["daq_rate_hz"])


def sweep_config(duration_s: float, rate_hz: float | None = None) -> dict:
    """Table I's sweep system (:data:`SWEEP_SYSTEM`).

    Parameters
    ----------
    duration_s : float
        The run's and the swept sine's duration, s.
    rate_hz : float, optional
        The DAQ (loop) rate, Hz (default: the system's).

    Returns
    -------
    dict
        The configuration.
    """
    config = system_config(SWEEP_SYSTEM, duration_s)
    config["components"]["source"]["options"]["duration_s"] = duration_s
    if rate_hz is not None:
        config["daq"]["rate_hz"] = rate_hz
    return config


def sweep_duration(quick: bool) -> float:
    """Table I's 30-s sweep (the paper's), or 10 s with ``quick``.

    Parameters
    ----------
    quick : bool
        The quick reproduction's shorter signal.

    Returns
    -------
    float
        Duration, s.

    Examples
    --------
    >>> sweep_duration(False), sweep_duration(True)
    (30.0, 10.0)
    """
    return 10.0 if quick else paper.TABLE1_SWEEP["duration_s"]


def add_sensor_noise(config: dict, density: float) -> dict:
    """Add white noise on both accelerometers of a system, in place.

    Parameters
    ----------
    config : dict
        A system's configuration.
    density : float
        Noise density on each accelerometer, m/s^2/sqrt(Hz).

    Returns
    -------
    dict
        ``config``.
    """
    config.setdefault("noise", {}).update({"conditioning.a_cone": density, "conditioning.a_base": density})
    return config


def amplifier_gain(system: str) -> float:
    """The speaker's amplifier transconductance Ka set in a ready system.

    Parameters
    ----------
    system : str
        The ready system's name.

    Returns
    -------
    float
        Ka, A/V.
    """
    return float(load_config(system)["components"]["speaker"]["parameters"]["Ka"])


def nominal(model: str, parameter: str) -> float:
    """A parameter's start value in the Modelica source, read from the model's FMU.

    Parameters
    ----------
    model : str
        The Modelica class, e.g. ``"Vibrator.EncoderSlide"``.
    parameter : str
        The parameter's name.

    Returns
    -------
    float
        The start value, in the parameter's Modelica unit (SI).
    """
    from tendonvib.cosim.rig import start_values

    return start_values(model)[parameter]


def setup() -> dict:
    """The values of tendonvib's model that the report names: the amplifier setting of each
    ready system, and the parameters calibrated to the paper (read from the FMUs)."""
    calibrated = {("Vibrator.EncoderSlide", "m_slide"): "kg", ("Vibrator.EncoderSlide", "d_slide"): "N s/m",
                  ("Vibrator.Speaker", "m_cone"): "kg", ("Vibrator.Speaker", "d_susp"): "N s/m"}  # fmt: skip
    return {
        "Ka_A_per_V": {s: amplifier_gain(s) for s in ("multisine-encoder", "multisine-detached", "feedforward")},
        "calibrated": [
            {"model": m, "parameter": p, "value": nominal(m, p), "unit": unit} for (m, p), unit in calibrated.items()
        ],
        "joint_mode_stiffness_N_per_m": nominal("Vibrator.EncoderSlide", "k_joint"),
    }


def eq1(run_, estimate: str, reference: str = "encoder_mm") -> float:
    """Eq. (1) between two channels of a run, the paper's first 3 s dropped.

    Parameters
    ----------
    run_ : Channels
        A run.
    estimate : str
        The integrated channel, e.g. ``"analog_mm"``.
    reference : str
        The reference channel, in the same unit.

    Returns
    -------
    float
        Percent error, %.
    """
    return percent_error(run_[estimate], run_[reference], rate_of(run_), paper.TABLE1_SWEEP["discard_s"])


def _filter_rows(run20k, choices) -> list[dict]:
    fs = rate_of(run20k)
    rows = []
    for order, fc in choices:
        x = integrate_acceleration(run20k["accel_diff_mps2"], fs, order, fc) * 1e3
        pct = percent_error(x, run20k["encoder_mm"], fs, paper.TABLE1_SWEEP["discard_s"])
        rows.append({"order": order, "fc_hz": fc, "pct": pct, "paper_tested": (order, fc) in paper.FILTER_CHOICES})
    return rows


def filter_study(run20k) -> dict:
    """Section II-D: Eq. (1) for each Butterworth choice, integrating the 20-kHz sweep's
    acceleration channel offline, without and with accelerometer noise (a second run of the
    same sweep, :data:`FILTER_NOISE`).

    Parameters
    ----------
    run20k : Channels
        Table I's first row's run (its configuration is run again with the noise).

    Returns
    -------
    dict
        ``choices`` (per choice: ``order``, ``fc_hz``, ``pct`` and ``paper_tested``), ``best`` and
        ``paper_pick_pct``, and the same under ``noisy`` with ``noise_mps2_per_rtHz``.
    """
    choices = (*paper.FILTER_CHOICES, *EXTRA_FILTERS)
    config = add_sensor_noise(copy.deepcopy(run20k.config), FILTER_NOISE)
    out: dict[str, Any] = {"choices": _filter_rows(run20k, choices)}
    out["noisy"] = {"choices": _filter_rows(run(config), choices)}
    out["noisy"]["noise_mps2_per_rtHz"] = FILTER_NOISE
    for part in (out, out["noisy"]):
        best = min(part["choices"], key=lambda r: r["pct"])
        part["best"] = {"order": best["order"], "fc_hz": best["fc_hz"], "pct": best["pct"]}
        part["paper_pick_pct"] = next(
            c["pct"] for c in part["choices"] if (c["order"], c["fc_hz"]) == paper.PAPER_FILTER
        )
    return out


def _envelopes(run_, window) -> dict:
    from tendonvib.analysis.timefreq import envelope

    out = {}
    for label, channel in (("true", "cone_mm"), ("analog", "analog_mm"), ("digital", "digital_mm")):
        env = envelope(run_[channel], rate_of(run_))[window]
        out[label] = {
            "envelope_min_mm": float(env.min()),
            "envelope_max_mm": float(env.max()),
            "rms_deviation_from_1mm": float(np.sqrt(np.mean((env - paper.FEEDFORWARD["amplitude_mm"]) ** 2))),
        }
    return out


def feedforward_model(fit_row: dict) -> dict:
    """The feedforward's model from a detached fit: the static gain scaled from the detached
    amplifier setting to the feedforward system's (its TOML explains why).

    Parameters
    ----------
    fit_row : dict
        A fit's row: ``K_mm_per_V`` (mm/V), ``zeta``, ``wn_rad_s`` (rad/s).

    Returns
    -------
    dict
        Eq. (3) in m/V: ``K_m_per_V``, ``zeta``, ``wn_rad_s``.
    """
    scale = amplifier_gain("feedforward") / amplifier_gain("multisine-detached")
    return {"K_m_per_V": fit_row["K_mm_per_V"] * 1e-3 * scale, "zeta": fit_row["zeta"], "wn_rad_s": fit_row["wn_rad_s"]}


def feedforward(models: dict[str, dict], quick: bool = False) -> tuple[dict, dict]:
    """Fig. 5: +-1 mm over the 20 -> 100 Hz profile under feedforward, once per model; the arrays
    of the first model's run go to the figures.

    Parameters
    ----------
    models : dict
        Label -> Eq. (3) in m/V (:func:`feedforward_model`).
    quick : bool
        A 4-s profile instead of 10 s.

    Returns
    -------
    (data, arrays)
        ``data`` (JSON-ready): ``profile_hz``, ``duration_s``, ``dac_range_V`` and ``runs`` (label ->
        the model, ``max_command_V`` and the true, analog and digital envelopes, mm; the first
        with ``ridge_rms_deviation_hz``). ``arrays``: the first run, its spectrogram and profile.
    """
    from tendonvib.analysis.timefreq import spectrogram

    duration = 4.0 if quick else 10.0
    f0, f1 = paper.FEEDFORWARD["freqs_hz"]
    times = [0.0, 0.1 * duration, 0.9 * duration, duration]
    dac_range = float(system_config("feedforward")["daq"]["dac"]["range_V"])
    out: dict[str, Any] = {"profile_hz": [f0, f1], "duration_s": duration, "dac_range_V": dac_range, "runs": {}}
    arrays: dict[str, Any] = {}
    for label, model in models.items():
        config = system_config("feedforward", duration)
        options = config["components"]["source"]["options"]
        options["model"] = dict(model)
        options["profile"] = {"times_s": times, "freqs_hz": [f0, f0, f1, f1]}
        run_ = run(config)
        t = run_["time_s"]
        window = (t >= 0.1 * duration + 0.2) & (t <= duration - 0.05)  # after the start transient
        out["runs"][label] = {"model": model, "max_command_V": float(np.max(np.abs(run_["command_V"])))}
        out["runs"][label] |= _envelopes(run_, window)
        if not arrays:
            spec = spectrogram(run_["analog_mm"], rate_of(run_), window_s=0.2)
            ridge = spec.ridge(10.0, 150.0)
            desired = FrequencyProfile(times, [f0, f0, f1, f1]).frequency(spec.t_s)
            inside = (spec.t_s > 0.2) & (spec.t_s < duration - 0.2)
            out["runs"][label]["ridge_rms_deviation_hz"] = float(np.sqrt(np.mean((ridge - desired)[inside] ** 2)))
            arrays = {"run": run_, "spec": spec, "times": times, "freqs": [f0, f0, f1, f1], "label": label}
    return out, arrays


def encoder_mass(out_dir, quick: bool = False, workers: int = 2) -> dict:
    """Resonance, damping and -3 dB bandwidth vs encoder mass (0 = detached), 0 to 2x the
    nominal in 9 steps, from fits to the simulated FRF of the true cone displacement, run as a
    Dask sweep (the ready ``encoder-mass`` sweep on 9 points) in ``out_dir/sweep-encoder-mass``.

    Parameters
    ----------
    out_dir : pathlib.Path
        Folder of the sweep's working folder.
    quick : bool
        A 6-s multisine instead of 20 s.
    workers : int
        Dask worker processes.

    Returns
    -------
    dict
        ``rows`` (per mass: ``mass_kg``, ``mass_rel``, ``resonance_hz``, ``zeta``, ``bandwidth_hz``,
        ``error``), ``multisine_s`` (s) and ``engine``.
    """
    from tendonvib.sweeps import sweep
    from tendonvib.sweeps.spec import load_sweep

    duration = 6.0 if quick else 20.0
    m_slide = nominal("Vibrator.EncoderSlide", "m_slide")
    spec: dict[str, Any] = load_sweep("encoder-mass").config | {"duration_s": duration}
    spec["parameters"] = [spec["parameters"][0] | {"values": list(np.linspace(0.0, 2 * m_slide, 9))}]
    del spec["parameters"][0]["range"]
    ds = sweep(spec, out_dir / "sweep-encoder-mass", workers=workers, progress=False)
    rows = [
        {
            "mass_kg": float(m),
            "mass_rel": float(m / m_slide),
            "resonance_hz": float(ds["resonance_hz"][i]),
            "zeta": float(ds["zeta"][i]),
            "bandwidth_hz": float(ds["bandwidth_hz"][i]),
            "error": str(ds["error"].values[i]),
        }
        for i, m in enumerate(ds["encoder_mass_kg"].values)
    ]
    return {"rows": rows, "multisine_s": duration, "engine": f"Dask LocalCluster, {workers} worker processes"}


def _window_pct(run_, name: str, window) -> float:
    t = run_["time_s"]
    m = (t >= window[0]) & (t < window[1])
    return percent_error(run_[name][m], run_["encoder_mm"][m])


def small_displacement(quick: bool = False) -> dict:
    """Eq. (1) in the small-displacement part of the sweep (22-26 s of 30 s, around 38-45 Hz,
    displacements near 0.05 mm: Fig. 2 near t = 24 s) against ADC resolution and accelerometer
    noise, and with the ready system's ADC as the reference point.

    Parameters
    ----------
    quick : bool
        A 10-s sweep instead of 30 s (the window scaled with it).

    Returns
    -------
    dict
        ``window_s`` (s), ``nominal_adc_bits``, ``adc_bits``, ``by_bits`` (``analog_pct``,
        ``digital_pct`` per resolution, %), ``noise_mps2_per_rtHz`` and ``by_noise`` (per density).
    """
    duration = sweep_duration(quick)
    window = (duration * 22 / 30, duration * 26 / 30)
    nominal_bits = int(load_config(SWEEP_SYSTEM)["daq"]["adc"]["bits"])
    out: dict[str, Any] = {
        "window_s": list(window),
        "nominal_adc_bits": nominal_bits,
        "adc_bits": list(range(10, 17)),
        "by_bits": {"analog_pct": [], "digital_pct": []},
        "noise_mps2_per_rtHz": [0.0, 1e-3, 3e-3, 1e-2, 3e-2],
        "by_noise": {"analog_pct": [], "digital_pct": []},
    }
    for bits in out["adc_bits"]:
        config = sweep_config(duration)
        config["daq"]["adc"]["bits"] = bits
        r = run(config)
        out["by_bits"]["analog_pct"].append(_window_pct(r, "analog_mm", window))
        out["by_bits"]["digital_pct"].append(_window_pct(r, "digital_mm", window))
    for density in out["noise_mps2_per_rtHz"]:
        r = run(add_sensor_noise(sweep_config(duration), density))
        out["by_noise"]["analog_pct"].append(_window_pct(r, "analog_mm", window))
        out["by_noise"]["digital_pct"].append(_window_pct(r, "digital_mm", window))
    return out
