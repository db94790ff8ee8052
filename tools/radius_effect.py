"""What the nominal SDP's radius does to the reproduction: two ``report.json`` side by side.

Usage::

    f16-robust reproduce --out out                      # radius 10⁴ (the paper's)
    python tools/radius_effect.py --run out_free        # the same run without a radius
    python tools/radius_effect.py out/report.json out_free/report.json

With ``--run DIR`` it runs the reproduction with ``nominal_radius=None`` (the only setting
changed) into DIR; with two reports it prints a markdown table of γ*, the design γ,
‖(svec R, svec S, γ)‖ of the nominal optimum, P(13-15), P(20), the controllers' largest
poles and the doublet campaign of both runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path


def _pct(entry: dict | None) -> str:
    return "–" if not entry else f"{100 * entry['p']:.2f} %"


def _rows(report: dict) -> dict[str, str]:
    prob, ctrl = report["probability"], report["controllers"]
    sim = report["simulation"]["controllers"]
    nominal = report["nominal"]
    radius = report["config"].get("nominal_radius")
    out = {
        "radius of the nominal SDP": "none" if radius is None else f"{radius:g}",
        "nominal γ*": f"{report['gamma_nominal']:.4f}",
        "‖(svec R, svec S, γ)‖ of the nominal optimum": f"{nominal['norm']:.3g}",
        "design γ (60/48.47 γ*)": f"{report['gamma_design']:.4f}",
        "ellipsoid: iterations": f"{report['ellipsoid']['iterations']:,}",
        "P(13–15), robust design (uniform Cmq)": _pct(prob.get("robust")),
        "P(13–15), nominal design": _pct(prob.get("nominal")),
        "P(13–15), normal-case design": _pct(prob.get("robust_normal")),
        "P(20), robust design": _pct(prob.get("closed_loop")),
    }
    for name in ("nominal", "robust", "vertex"):
        if name in ctrl:
            out[f"largest controller pole, {name} [1/s]"] = f"{ctrl[name]['pole_max']:.3g}"
            out[f"worst frozen-Δ ‖T_ed‖∞, {name}"] = f"{ctrl[name]['worst_hinf_norm']:.2f}"
    for name in ("nominal", "robust", "vertex"):
        if name in sim:
            med = sim[name]["median"]
            out[f"doublets, {name}: median RMS [deg] / overshoot [%] / departed"] = (
                f"{med['rms_error']:.2f} / {med['overshoot']:.1f} / "
                f"{sim[name]['n_departed']} of {sim[name]['n_samples']}")
    return out


def table(first: dict, second: dict) -> str:
    """The markdown table of two reproduction reports."""
    a, b = _rows(first), _rows(second)
    lines = ["| quantity | " + a["radius of the nominal SDP"] + " | "
             + b["radius of the nominal SDP"] + " |", "|---|---|---|"]
    lines += [f"| {k} | {a.get(k, '–')} | {b.get(k, '–')} |" for k in a
              if k != "radius of the nominal SDP"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reports", nargs="*", help="two report.json files")
    parser.add_argument("--run", metavar="DIR", help="run the reproduction without a radius")
    parser.add_argument("--quick", action="store_true", help="with --run: the --quick samples")
    args = parser.parse_args(argv)
    if args.run:
        import f16
        from f16.paper.config import ReproduceConfig

        cfg = replace(ReproduceConfig.make(quick=args.quick), nominal_radius=None)
        f16.reproduce(cfg, out=args.run, progress=False)
        return 0
    if len(args.reports) != 2:
        parser.error("give two report.json files (or --run DIR)")
    first, second = (json.loads(Path(p).read_text("utf-8")) for p in args.reports)
    print(table(first, second))
    return 0


if __name__ == "__main__":
    sys.exit(main())
