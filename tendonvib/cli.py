"""Command-line interface of tendonvib."""

from __future__ import annotations

import argparse
import sys

from tendonvib.errors import TendonvibError
from tendonvib.reproduction.paper import KA_ATTACHED, KA_DETACHED


def _build_fmus(args) -> int:
    from tendonvib.fmus import build_all

    for name, path in build_all(out_dir=args.out).items():
        print(f"{name:40s} {path}")
    return 0


def _summary(args) -> int:
    from tendonvib.analysis.linearize import linearize_fmu, modal_summary
    from tendonvib.fmus import build_fmu

    cases = [
        (
            "with encoder (read head)",
            "Vibrator.VibratorWithEncoder",
            "x_head",
            {"speaker.Ka": KA_ATTACHED},
            "Table II encoder row: K = -0.6789 mm/V, zeta = 0.2499, wn = 80.09 rad/s",
        ),
        (
            "without encoder (cone)",
            "Vibrator.Speaker",
            "x_cone",
            {"Ka": KA_DETACHED},
            "Eq. (4): K = -0.0633 mm/V, zeta = 0.177, wn = 237.2 rad/s",
        ),
    ]
    print("Frequency response of the vibrator, command voltage -> displacement (linearised FMUs)")
    print(
        f"{'setup':28s} {'K (mm/V)':>10s} {'zeta (-)':>9s} {'wn (rad/s)':>11s} {'fn (Hz)':>8s} "
        f"{'peak (Hz)':>10s} {'|G| peak (mm/V)':>16s}"
    )
    for label, model, output, params, reference in cases:
        s = modal_summary(linearize_fmu(build_fmu(model), ["u"], [output], params))
        print(
            f"{label:28s} {s.static_gain * 1e3:10.4f} {s.zeta:9.4f} {s.wn_rad_s:11.2f} {s.fn_hz:8.2f} "
            f"{s.peak_hz:10.2f} {s.peak_gain * 1e3:16.4f}"
        )
        print(f"{'':28s} paper, {reference}")
    return 0


def _run(args) -> int:
    from tendonvib.cosim.master import simulate
    from tendonvib.cosim.system import ConfigError, load_system, ready_systems

    if args.list:
        from tendonvib.cosim.system import load_config

        for name in ready_systems():
            print(f"{name:22s} {load_config(name).get('description', '')}")
        return 0
    if not args.system:
        raise ConfigError("give a system (a TOML file or a ready system's name; see --list)")
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f"--duration must be positive, got {args.duration} s")
    system = load_system(args.system, args.set, duration_s=args.duration)
    out = args.out or f"{system.name}.h5"
    result = simulate(system, out=out, progress=not args.quiet, resume=args.resume, engine=args.engine)
    print(
        f"{result.path}: {system.duration_s:g} s at {system.daq_rate_hz:g} Hz, "
        f"{len(result.units)} channels, {result.wall_s:.1f} s wall"
    )
    return 0


def _identify(args) -> int:
    from tendonvib.analysis.identify import identify, write_json
    from tendonvib.analysis.plots import bode_plot

    result = identify(
        args.file,
        args.input,
        args.output,
        output_kind=args.output_kind,
        fs_hz=args.fs,
        resample=args.resample,
        nperseg=args.nperseg,
        overlap=args.overlap,
        band_hz=tuple(args.band),
        weight_band_hz=tuple(args.weight_band),
        weight=args.weight,
        model_order=tuple(args.order) if args.order else None,
        delay=args.delay,
    )
    report = result.summary()
    p, se = result.fit.params, result.fit.stderr
    print(
        f"{args.file}: {result.output_name} / {result.input_name}, fs = {result.fs_hz:g} Hz, "
        f"{result.frf.n_segments} segments ({result.frf.n_averages:.1f} equivalent averages)"
    )
    for name, value in p.items():
        print(f"  {name:10s} = {value:+.6g} +- {se[name]:.2g}")
    if "fn_hz" in report:
        print(f"  fn         = {report['fn_hz']:.4g} Hz;  K in {result.units}")
    print(
        f"  fit residual {report['residual']:.3g} (normalised), mean coherence in band "
        f"{report['mean_coherence_in_band']:.3f}"
    )
    if args.json:
        write_json(report, args.json)
    if args.plot:
        bode_plot(
            {result.output_name: result.frf},
            {"Eq. (3) fit": result.fit},
            unit=result.units,
            band=tuple(args.band),
            path=args.plot,
            title=str(args.file),
        )
    return 0


def _bench(args) -> int:
    from tendonvib.bench import format_table, run_benchmark, write_json

    if not args.duration > 0 or not args.peer_duration > 0 or args.repeats < 1:
        from tendonvib.cosim.system import ConfigError

        raise ConfigError("--duration and --peer-duration must be positive and --repeats at least 1")
    result = run_benchmark(
        args.duration, args.peer_duration, args.repeats, args.memory or None, scaling=args.sweep_scaling
    )
    print(format_table(result))
    if args.json:
        write_json(result, args.json)
    return 0


def _reproduce(args) -> int:
    from tendonvib.reproduction import reproduce

    reproduce(args.out, quick=args.quick)
    return 0


def _sweep(args) -> int:
    from tendonvib.sweeps import ready_sweeps, sweep

    if args.list:
        for name in ready_sweeps():
            print(name)
        return 0
    if not args.sweep:
        from tendonvib.cosim.system import ConfigError

        raise ConfigError("give a sweep (a TOML file or a ready sweep's name; see --list)")
    ds = sweep(
        args.sweep,
        args.out or f"sweep-{args.sweep}".replace("/", "_"),
        workers=args.workers,
        scheduler=args.scheduler,
        save_runs=args.save_runs,
        progress=not args.quiet,
    )
    print(ds)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tendonvib`` console command."""
    parser = argparse.ArgumentParser(prog="tendonvib", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("build-fmus", help="build (or fetch from the cache) every FMU and print its path")
    p.add_argument("--out", help="also copy the FMUs into this folder")
    p.set_defaults(func=_build_fmus)
    p = sub.add_parser("summary", help="build the FMUs and print the vibrator's frequency-response summary")
    p.set_defaults(func=_summary)
    p = sub.add_parser("run", help="run a co-simulation and write its result file (HDF5)")
    p.add_argument("system", nargs="?", help="TOML system file, or the name of a ready system")
    p.add_argument("--out", help="result file (default: <system name>.h5)")
    p.add_argument("--duration", type=float, help="simulated duration, s")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a setting, e.g. daq.rate_hz=500 or components.speaker.parameters.Ka=-0.1",
    )
    p.add_argument("--list", action="store_true", help="list the ready systems")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--resume", action="store_true", help="continue an interrupted run of the same system from its last checkpoint"
    )
    p.set_defaults(func=_run)
    p = sub.add_parser("identify", help="identify the second-order model (Eq. 3) from a recording")
    p.add_argument("file", help="CSV, MAT or HDF5 recording, or a tendonvib run file")
    p.add_argument("--input", required=True, help="input column (name or 0-based index), e.g. command_V")
    p.add_argument("--output", required=True, help="output column, e.g. encoder_mm")
    p.add_argument(
        "--output-kind",
        choices=["displacement", "acceleration"],
        default="displacement",
        help="acceleration: double-integrate first (section II-D)",
    )
    p.add_argument("--fs", type=float, help="sampling rate, Hz (when the file has no time column)")
    p.add_argument("--resample", action="store_true", help="interpolate non-uniform time stamps onto a uniform grid")
    p.add_argument("--nperseg", type=int, default=2**15, help="H1 window length, samples (default 2^15)")
    p.add_argument("--overlap", type=float, default=0.75, help="H1 window overlap (default 0.75)")
    p.add_argument(
        "--band", type=float, nargs=2, default=[1.0, 100.0], metavar=("F0", "F1"), help="fit band, Hz (default 1 100)"
    )
    p.add_argument(
        "--weight-band",
        type=float,
        nargs=2,
        default=[10.0, 100.0],
        metavar=("F0", "F1"),
        help="weighted band, Hz (default 10 100)",
    )
    p.add_argument("--weight", type=float, default=6.0, help="weight inside the weighted band (default 6)")
    p.add_argument("--order", type=int, nargs=2, metavar=("NNUM", "NDEN"), help="fit a rational model instead")
    p.add_argument("--delay", action="store_true", help="also fit a pure delay")
    p.add_argument("--json", help="write the result as JSON")
    p.add_argument("--plot", help="draw the Bode figure (PNG, PDF, SVG)")
    p.set_defaults(func=_identify)
    p = sub.add_parser("bench", help="time the project's path against fmpy, libcosim and a pure-C loop")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds of the full experiment (60)")
    p.add_argument("--peer-duration", type=float, default=5.0, help="simulated seconds for the slow peers (5)")
    p.add_argument("--repeats", type=int, default=3, help="repetitions of each route (3)")
    p.add_argument(
        "--memory",
        type=float,
        default=0.0,
        metavar="S",
        help="also measure the peak memory of an S-second run streamed to disk (e.g. 1200)",
    )
    p.add_argument(
        "--sweep-scaling", action="store_true", help="also time the 16-point encoder-mass sweep on 1 and 2 Dask workers"
    )
    p.add_argument("--json", help="write the table as JSON")
    p.set_defaults(func=_bench)
    p = sub.add_parser("reproduce", help="run the paper's section III and write DIR/report.html and report.md")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quick", action="store_true", help="shorter signals, same experiments (tests, CI)")
    p.set_defaults(func=_reproduce)
    p = sub.add_parser("sweep", help="run a parameter sweep on Dask (LocalCluster of processes by default)")
    p.add_argument("sweep", nargs="?", help="sweep TOML file, or the name of a ready sweep")
    p.add_argument("--out", help="output folder (default: sweep-<name>)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (2)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler instead")
    p.add_argument("--save-runs", action="store_true", help="keep each point's HDF5 run file")
    p.add_argument("--list", action="store_true", help="list the ready sweeps")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except TendonvibError as exc:
        print(f"tendonvib: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "tendonvib: interrupted; a run interrupted after its first checkpoint keeps <out>.partial, "
            "continue it with --resume",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    sys.exit(main())
