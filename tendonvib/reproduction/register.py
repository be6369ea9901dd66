"""The register of modelling choices: every value the reproduction's model and experiments use
that the paper does not give, what the paper says about it, where the value comes from, and the
comparisons that depend on it.

Each value is read where it is set (a Modelica start value through the model's FMU, a ready
system's TOML file, a study's constant or its results), never typed here. An entry's ``source``
is ``calibrated`` (solved so that the model gives one of the paper's values), ``data sheet``
(a part's published value), ``literature`` (published measurements; models/README.md) or
``assumed`` (no source gives it); ``affects`` lists the claim groups of :mod:`.comparisons`
(``table1`` stands for every group that starts with it) whose numbers depend on the value.
"""

from __future__ import annotations

from tendonvib.cosim.system import load_config
from tendonvib.reproduction import paper
from tendonvib.reproduction.experiments import FILTER_NOISE, nominal

__all__ = ["SOURCES", "register"]

SPEAKER, SLIDE = "Vibrator.Speaker", "Vibrator.EncoderSlide"
CONDITIONING, INTEGRATOR, LOAD = (
    "Vibrator.AccelerometerConditioning",
    "Vibrator.AnalogDoubleIntegrator",
    "Vibrator.TissueLoad",
)
G = 9.80665  # m/s^2 per g
#: The sources an entry's value may have (see the module's docstring).
SOURCES = ("calibrated", "data sheet", "literature", "assumed")
#: Every comparison of the identification and control runs, which use the calibrated plant.
PLANT = ["table1", "fig2", "table2", "eq4", "resonance", "fig5", "drive", "control", "encoder_mass", "small"]


def _entry(eid: str, what: str, value: str, source: str, affects: list[str], paper_says: str, note: str = "") -> dict:
    return {
        "id": eid,
        "what": what,
        "value": value,
        "paper": paper_says,
        "source": source,
        "note": note,
        "affects": affects,
    }


def _option(system: str, path: str):
    node = load_config(system)
    for key in path.split("."):
        node = node[key]
    return node


def _plant(setup: dict) -> list[dict]:
    cal = {c["parameter"]: c for c in setup["calibrated"]}
    ka = setup["Ka_A_per_V"]
    v = {p: f"{cal[p]['value']:.6g} {cal[p]['unit']}" for p in cal}
    eq4, t2 = "Eq. (4)'s wn and zeta", "Table II's encoder row (wn, zeta)"
    return [
        _entry(
            "m_cone, d_susp",
            "moving mass and suspension damping of the cone",
            f"{v['m_cone']}, {v['d_susp']}",
            "calibrated",
            PLANT,
            "not given",
            f"to {eq4}",
        ),
        _entry(
            "m_slide, d_slide",
            "encoder slide's mass and friction",
            f"{v['m_slide']}, {v['d_slide']}",
            "calibrated",
            PLANT,
            "not given",
            f"to {t2}",
        ),
        _entry(
            "Ka",
            "amplifier transconductance, attached and detached",
            f"{ka['multisine-encoder']:g}, {ka['multisine-detached']:g} A/V",
            "calibrated",
            PLANT,
            "not given",
            "to Table II's and Eq. (4)'s static gains: one gain per setup",
        ),
        _entry(
            "Ka, Fig. 5",
            "amplifier setting of Fig. 5 and of the control study",
            f"{ka['feedforward']:g} A/V ({ka['feedforward'] / ka['multisine-detached']:.2f} x the detached)",
            "assumed",
            ["fig5", "drive", "control"],
            "not given",
            "the Table II setting, so that the drive fits the DAC's range",
        ),
    ]


def _mechanics() -> list[dict]:
    top = paper.MULTISINE["f_max_hz"]
    return [
        _entry(
            "Bl, Re, k_susp",
            "voice coil and suspension",
            f"{nominal(SPEAKER, 'Bl'):g} N/A, {nominal(SPEAKER, 'Re'):g} ohm, {nominal(SPEAKER, 'k_susp'):g} N/m",
            "data sheet",
            PLANT,
            f"a {paper.SPEAKER['diameter_in']:g}-inch, {paper.SPEAKER['impedance_ohm']:g}-ohm speaker",
            "one such driver's (models/README.md)",
        ),
        _entry(
            "m_base, k_mount, d_mount",
            "speaker frame and its mount",
            f"{nominal(SPEAKER, 'm_base'):g} kg, {nominal(SPEAKER, 'k_mount'):.5g} N/m, "
            f"{nominal(SPEAKER, 'd_mount'):.5g} N s/m",
            "assumed",
            ["control", "table2", "eq4"],
            "not given",
            "the base's motion is what the differential accelerometers subtract",
        ),
        _entry(
            "f_bw",
            "the amplifier's current-loop bandwidth",
            f"{nominal(SPEAKER, 'f_bw'):g} Hz",
            "assumed",
            PLANT,
            "current mode, bandwidth not given",
        ),
        _entry(
            "k_joint, d_joint",
            "the rod's joint to the cone",
            f"{nominal(SLIDE, 'k_joint'):.3g} N/m, {nominal(SLIDE, 'd_joint'):g} N s/m",
            "assumed",
            ["table1", "fig2", "table2"],
            "rigidly attached",
            f"a joint mode far above {top:g} Hz",
        ),
        _entry(
            "f_coulomb",
            "the slide's Coulomb friction",
            f"{nominal(SLIDE, 'f_coulomb'):g} N",
            "assumed",
            ["table1", "table2"],
            "not given",
            "Table II fits a linear model",
        ),
    ]


def _chain() -> list[dict]:
    from tendonvib.cosim.rig import ANALOG_DESIGN_V_PER_M, Rig
    from tendonvib.reproduction.table1 import corners_hz

    corners = corners_hz({})
    after_ad620 = Rig.nominal().adc_sensitivity / (paper.ANTI_ALIAS["gain"] * paper.GAIN_STAGE) * G * 1e3
    gain = 1 / (nominal(INTEGRATOR, "R_in") * nominal(INTEGRATOR, "C_f"))
    design = ANALOG_DESIGN_V_PER_M / 1e3
    sense = ["table1", "fig2", "table2", "eq4", "fig5", "control", "small", "filters"]
    hp, lp = paper.ANALOG_CORNERS_HZ["high_pass"], paper.ANALOG_CORNERS_HZ["integrator"]
    amplitude, top = paper.FEEDFORWARD["amplitude_mm"], paper.FEEDFORWARD["freqs_hz"][1]
    stage = _option("amplitude-control", "components.conditioning.parameters.R_g2_f") / nominal(CONDITIONING, "R_g2_in")
    return [
        _entry(
            "analog corners",
            "the analog double integrator's high-pass and integrator corners",
            f"{corners['high_pass']:.4g} Hz, {corners['integrator']:.4g} Hz",
            "assumed",
            sense,
            f"close to {hp:g} and {lp:g} Hz",
            "the paper's approximate values taken as exact",
        ),
        _entry(
            "integrator gain",
            "the analog integrators' 1/(R_in C_f)",
            f"{gain:.5g} 1/s",
            "assumed",
            ["table1", "fig2", "table2", "eq4", "fig5"],
            "not given (its reference [17])",
            f"{design:g} V per mm above the corners",
        ),
        _entry(
            "AD620 gains",
            "the accelerometer channels after their AD620s",
            f"{after_ad620:.4g} mV/g",
            "assumed",
            ["small", "fig5", "control"],
            "gains matched to the sensitivities",
            f"{paper.ACCELEROMETER_FULL_SCALE_G:g} g reach the ADC's full scale",
        ),
        _entry(
            "anti-alias order",
            "the digital path's low-pass",
            "first order (one RC in the feedback)",
            "assumed",
            ["table1", "fig2", "table2", "eq4", "small"],
            f"gain {paper.ANTI_ALIAS['gain']:g}, {paper.ANTI_ALIAS['fc_hz']:g} Hz; order not given",
        ),
        _entry(
            "gain stage, control",
            "the gain stage in the systems of Fig. 5 and of the control study",
            f"{stage:g}",
            "assumed",
            ["fig5", "control"],
            f"gain {paper.GAIN_STAGE:g}",
            f"so that +-{amplitude:g} mm at {top:g} Hz does not clip the ADC",
        ),
        _entry(
            "ideal parts",
            "op-amps, accelerometers, amplifier",
            "noise-free, no offsets, no bandwidth limits",
            "assumed",
            ["noise", "filters", "small", "table1", "fig2"],
            "LF412 op-amps, AD620s; noise not given",
        ),
    ]


def _daq() -> list[dict]:
    daq = load_config("sweep-encoder")["daq"]
    adc, dac = daq["adc"], daq["dac"]
    return [
        _entry(
            "ADC",
            "analog inputs",
            f"{adc['bits']} bits, +-{adc['range_V']:g} V",
            "data sheet",
            ["small", "table1", "fig5", "control"],
            "a Quanser Q4, resolution not given",
            "the Q4's",
        ),
        _entry(
            "DAC",
            "analog output",
            f"{dac['bits']} bits, +-{dac['range_V']:g} V",
            "data sheet",
            ["drive", "fig5", "control", "table1"],
            "a Quanser Q4, range not given",
            "the Q4's",
        ),
    ]


def _experiments(r: dict) -> list[dict]:
    from tendonvib.reproduction.table1 import CORNER_STEPS, DECIMATION, EXACT_RATE_HZ

    source = load_config("sweep-encoder")["components"]["source"]["options"]
    sweep = paper.TABLE1_SWEEP
    amplitudes = [
        _option(s, "components.source.options.amplitude") for s in ("multisine-encoder", "multisine-detached")
    ]
    rows = ", ".join(f"{label:g} Hz is {1e3 / rate:g} ms" for label, rate in EXACT_RATE_HZ.items())
    sd = r["small_displacement"]
    return [
        _entry(
            "sweep law",
            "Table I's swept sine",
            f"{source['law']}, {source['amplitude']:g} V",
            "assumed",
            ["table1", "fig2", "filters", "small"],
            f"a swept sine, {sweep['f0_hz']:g}-{sweep['f1_hz']:g} Hz, {sweep['duration_s']:g} s; law and amplitude "
            "not given",
        ),
        _entry(
            "loop",
            "Table I's loop at a row's rate",
            f"the drive held by the DAC between loop samples; {rows}",
            "assumed",
            ["table1"],
            "sampling rates; the loop's structure not given",
        ),
        _entry(
            "Table I variants",
            "decimated record; swept-cosine law; corner steps",
            f"{DECIMATION}; {', '.join(f'{s:+.0%}' for s in CORNER_STEPS)}",
            "assumed",
            ["table1"],
            "not given",
            "variants to test explanations, not the paper's experiment",
        ),
        _entry(
            "multisine amplitude",
            "the identification drive, attached and detached",
            f"{amplitudes[0]:g} V, {amplitudes[1]:g} V",
            "assumed",
            ["table2", "eq4", "resonance"],
            "not given",
        ),
        _entry(
            "filter-study noise",
            "white accelerometer noise, both sensors",
            f"{FILTER_NOISE:g} m/s^2/sqrt(Hz)",
            "assumed",
            ["filters"],
            "not given",
        ),
        _entry(
            "small-displacement study",
            "window; ADC bits; noise densities",
            f"{sd['window_s'][0]:g}-{sd['window_s'][1]:g} s; {sd['adc_bits'][0]}-{sd['adc_bits'][-1]} bits; "
            f"{', '.join(f'{n:g}' for n in sd['noise_mps2_per_rtHz'])} m/s^2/sqrt(Hz)",
            "assumed",
            ["small"],
            f"near t = {paper.SMALL_DISPLACEMENT_T_S:g} s of Fig. 2",
        ),
        _entry(
            "encoder-mass sweep",
            "masses",
            f"0 to {r['encoder_mass']['rows'][-1]['mass_rel']:g} x the slide's, "
            f"{len(r['encoder_mass']['rows'])} points",
            "assumed",
            ["encoder_mass"],
            "the two setups only",
        ),
    ]


def _control(r: dict) -> list[dict]:
    from tendonvib.reproduction.control import named_loads

    s = r["setup"]["control"]
    times, freqs = s["profile"]["times_s"], s["profile"]["freqs_hz"]
    loads, _ = named_loads()
    lock = _option("amplitude-control", "components.control.options")
    pd = _option("displacement-pid", "components.control.options")
    return [
        _entry(
            "Fig. 5 profile",
            "the frequency profile of Fig. 5 and the control study",
            " -> ".join(f"{f:g} Hz at {t:g} s" for t, f in zip(times, freqs, strict=True)),
            "assumed",
            ["fig5", "control"],
            "the white curve of Fig. 5(b), not given numerically",
        ),
        _entry(
            "tissue loads",
            "skin and tendon under the tip (soft, nominal, stiff)",
            "; ".join(
                f"{k}: k_skin {v['k_skin']:g} N/m, k_tendon {v['k_tendon']:g} N/m, F_pre {v['F_pre']:g} N"
                for k, v in loads.items()
            ),
            "literature",
            ["control"],
            "none (Fig. 5 is unloaded)",
            "MyotonPRO stiffness ranges (models/README.md, Tissue load); the model's form is assumed",
        ),
        _entry(
            "load step",
            "the step's time and loads",
            f"soft -> stiff at {s['step_at_s']:g} s",
            "assumed",
            ["control"],
            "none",
        ),
        _entry(
            "criteria",
            "the study's band and settling time",
            f"+-{s['band_pct']:g} %, {s['settling_s']:g} s",
            "assumed",
            ["control"],
            "none",
        ),
        _entry(
            "lock-in control",
            "memory, update, command limit",
            f"{lock['time_constant_s']:g} s, every {lock['update_periods']} samples, {lock['u_max_V']:g} V",
            "assumed",
            ["control"],
            "none",
        ),
        _entry(
            "PD gains",
            "the displacement feedback's gains",
            f"kp {pd['kp_V_per_m']:g} V/m, td {pd['td_s']:g} s, ti {pd['ti_s']:g} s, "
            f"filter {pd['derivative_filter']:g}, every {pd['update_periods']} samples",
            "assumed",
            ["control"],
            "none",
            "one gain set",
        ),
    ]


def _drawn_rig() -> list[dict]:
    from tendonvib.reproduction import filter_study as fst
    from tendonvib.reproduction import noise_study as nst
    from tendonvib.reproduction import realism

    bands = ", ".join(f"{f:g}" for f in fst.BAND_HZ)
    noise_bands = ", ".join(f"{lo:g}-{f'{hi:g}' if hi else 'Nyquist'} Hz" for lo, hi in nst.BANDS_HZ.values())
    return [
        _entry(
            "drawn rig",
            "the rig of the filter, noise and small-displacement studies on a drawn rig",
            f"seed {realism.SEED} (every part within its tolerance, offsets, drift, 1/f and white noise)",
            "assumed",
            ["filters", "noise", "small"],
            "one rig, its parts' values and noise not given",
            "one draw: the spread over rigs is not measured by these studies",
        ),
        _entry(
            "filter score",
            "the figure of merit that picks the best filter",
            f"mean Eq. (1) over the sweep and sines at {bands} Hz; drift below {fst.DRIFT_HZ:g} Hz",
            "assumed",
            ["filters"],
            "the most accurate in amplitude and phase from swept and constant-frequency sines; no figure given",
        ),
        _entry(
            "noise drive",
            "the drive and bands of the analog against digital noise study",
            f"{nst.DRIVE_HZ:g} Hz; RMS over {noise_bands}",
            "assumed",
            ["noise", "small"],
            "digital integration less noisy than analog; no band or drive given",
        ),
        _entry(
            "drawn-rig tolerances",
            "the tolerances of the drawn rig's noise comparisons",
            f"{realism.NOISE_TOL:.0%} between paths, {realism.PREDICTED_TOL:.0%} against the closed form, "
            f"drift {realism.DRIFT_TOL + 1:g}x, phase {realism.PHASE_TOL_DEG:g} deg",
            "assumed",
            ["noise", "filters"],
            "none given",
            "from the spread of a Welch estimate over the record's segments (see the study's module)",
        ),
    ]


def register(results: dict) -> list[dict]:
    """Every value the reproduction uses that the paper does not give (see the module's
    docstring), from the results' ``setup`` and studies.

    Parameters
    ----------
    results : dict
        The results so far (result name -> the data of its JSON file): ``setup`` (its
        ``calibrated`` parameters, ``Ka_A_per_V`` and ``control``) and ``small_displacement``.

    Returns
    -------
    list of dict
        The entries (setup.json's ``register``), each with ``id``, ``what``, ``value`` (with its
        unit), ``paper`` (what the paper says), ``source`` (one of :data:`SOURCES`), ``note`` and
        ``affects`` (claim groups of :mod:`.comparisons`).
    """
    return [
        *_plant(results["setup"]),
        *_mechanics(),
        *_chain(),
        *_daq(),
        *_experiments(results),
        *_control(results),
        *_drawn_rig(),
    ]
