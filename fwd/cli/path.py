"""``fwd path FILE`` — estimate the central path of footprints given as JSON."""

from __future__ import annotations

import argparse
import json

from fwd.cli._common import LazyChoices, read_text_argument
from fwd.errors import AnalysisError


METHODS = LazyChoices("fwd.analysis.path", "METHODS")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "path", help="estimate the path of footprints from a JSON file (Appendix A)",
        description="Read {\"footprints\": [{\"x\", \"y\", \"t_down\", \"t_up\"}, ...]} (mm, s; '-' for stdin), "
        "merge double stances (contacts overlapping by at least 50% of either's duration), and print the "
        "estimated path: points at most 2 mm apart, iterations, length.",
        epilog="examples:\n  fwd path steps.json --json\n  fwd path steps.json --method body_centre --json\n"
        "  fwd path steps.json --method cpa_paper --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", help="footprints JSON file, or - for standard input")
    parser.add_argument("--json", action="store_true", help="print JSON (path and merged footprints)")
    parser.add_argument("--method", choices=METHODS, default="default", metavar="NAME",
                        help="estimator, one of %(choices)s (default: the body-aware root path; body_centre: its "
                        "smooth centre, no sway; cpa_lean: fwd's earlier CPA; cpa_paper: Appendix A as printed, "
                        "sign of t fixed)")
    parser.add_argument("--max-iterations", type=int, default=10, metavar="N", help="refinement limit (default 10)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fwd.analysis.footprints import footprints_from_json, merge_double_stances
    from fwd.analysis.path import estimate_path

    source = "<stdin>" if args.file == "-" else args.file
    text = read_text_argument(args.file, "a footprints JSON file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AnalysisError(f"{source}:{exc.lineno}: not JSON ({exc.msg})") from None
    footprints = merge_double_stances(footprints_from_json(data, source))
    if not footprints:
        raise AnalysisError(f"{source}: no footprints to estimate a path from")
    path = estimate_path(footprints, args.method, args.max_iterations)
    if args.json:
        body = {"path": path.to_json(), "footprints": [f.to_json() for f in footprints],
                "method": path.method, "converged": path.converged}
        print(json.dumps(body))
        return 0
    merged = sum(f.merged for f in footprints)
    print(f"footprints {len(footprints)} ({merged} merged)  method {path.method}  iterations {path.iterations}"
          f"{'' if path.converged else ' (not converged)'}  length {path.length_mm:.1f} mm  points {len(path.points)}")
    for footprint, projected, arc in zip(footprints, path.projected, path.arc_lengths):
        print(f"  ({footprint.x:8.1f}, {footprint.y:8.1f}) -> ({projected[0]:8.1f}, {projected[1]:8.1f})  s = {arc:7.1f} mm")
    return 0
