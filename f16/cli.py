"""The ``f16-robust`` command (also ``python -m f16``)."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = argparse.ArgumentParser(
        prog="f16-robust",
        description="Probabilistic robust LPV control of the F-16: the paper's section IV.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the section IV pipeline and write a report")
    rep.add_argument("--quick", action="store_true", help="smaller samples (about a minute)")
    rep.add_argument("--out", default="out", help="output directory (default: out)")
    rep.add_argument("--seed", type=int, default=2011, help="random seed (default: 2011)")
    rep.add_argument("--resume", action="store_true", help="reuse finished stages in --out")
    rep.add_argument("--gamma-factor", type=float, default=None,
                     help="design γ as a multiple of the nominal γ* (default 60/48.47 = 1.238)")
    rep.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    args = build_parser().parse_args(argv)
    from .reproduce import ReproduceConfig, reproduce

    config = ReproduceConfig.make(quick=args.quick, seed=args.seed, gamma_factor=args.gamma_factor)
    try:
        report = reproduce(config, out=args.out, resume=args.resume,
                           progress=not args.no_progress)
    except KeyboardInterrupt:
        print("interrupted: finished stages are saved; rerun with --resume", file=sys.stderr)
        return 130
    print(f"report written to {report['paths']['report_md']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
