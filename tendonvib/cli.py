"""Command-line interface of tendonvib."""

from __future__ import annotations

import argparse
import sys

from tendonvib.errors import TendonvibError

#: Per-setup amplifier gains (A/V), see README "Calibration": the encoder-attached setup
#: (Table II) and the detached one (Eq. 4) differ by a factor 10.7 in static gain.
KA_ATTACHED = -0.13483
KA_DETACHED = -0.012570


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
    result = simulate(system, out=out, progress=not args.quiet, resume=args.resume)
    print(
        f"{result.path}: {system.duration_s:g} s at {system.daq_rate_hz:g} Hz, "
        f"{len(result.units)} channels, {result.wall_s:.1f} s wall"
    )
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
