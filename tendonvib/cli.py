"""Command-line interface: ``tendonvib build-fmus`` and ``tendonvib summary``."""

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


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tendonvib`` console command."""
    parser = argparse.ArgumentParser(prog="tendonvib", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("build-fmus", help="build (or fetch from the cache) every FMU and print its path")
    p.add_argument("--out", help="also copy the FMUs into this folder")
    p.set_defaults(func=_build_fmus)
    p = sub.add_parser("summary", help="build the FMUs and print the vibrator's frequency-response summary")
    p.set_defaults(func=_summary)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except TendonvibError as exc:
        print(f"tendonvib: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
