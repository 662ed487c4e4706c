"""Path accuracy on real motion capture: each estimator against the clip's true root path.

Footprints are the footfalls of ../shared/corpus/mocap/derived (first point of contact,
contacts under way at the start or still on at the end skipped), scaled so leg length is a
75 mm finger. Error = mean distance from the true root path (between the mid-times of the
first and last contact) to the estimate, in finger lengths. Run: python bench/path_accuracy.py
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fwd.analysis.mocap import GROUPS, NO_LEAN, evaluate_clip, load_clips
from fwd.analysis.path import METHODS as ESTIMATORS

METHODS = (*ESTIMATORS, NO_LEAN)

DEFAULT_MOCAP = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "mocap"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", type=Path, default=DEFAULT_MOCAP, help="corpus mocap folder")
    args = parser.parse_args(argv)
    if not (args.mocap / "manifest.json").is_file():
        print(f"no mocap corpus at {args.mocap}", file=sys.stderr)
        return 1
    clips = [clip for clip in load_clips(args.mocap) if len(clip.footprints) >= 2]
    rows = [(clip, evaluate_clip(clip, METHODS)) for clip in clips]
    header = f"{'clip':46} {'group':14} {'n':>3} " + " ".join(f"{m:>16}" for m in METHODS) + "  iters paper"
    print(header)
    print("-" * len(header))
    for clip, result in rows:
        cells = " ".join(f"{result[m][0]:16.3f}" for m in METHODS)
        iters = f"{result['default'][1]:5d} {result['cpa_paper'][1]:5d}"
        print(f"{clip.name[:46]:46} {clip.group:14} {len(clip.footprints):3d} {cells}  {iters}")
    print()
    print(f"{'group (mean over clips)':46} {'clips':>18} " + " ".join(f"{m:>16}" for m in METHODS))
    selections = [(g, [r for r in rows if r[0].group == g]) for g in GROUPS]
    selections.append(("turning clips", [r for r in rows if r[0].turning]))
    selections.append(("all", rows))
    for name, chosen in selections:
        if not chosen:
            continue
        means = [np.mean([r[1][m][0] for r in chosen]) for m in METHODS]
        print(f"{name:46} {len(chosen):18d} " + " ".join(f"{v:16.3f}" for v in means))
    worst = max(r[1]["default"][1] for r in rows)
    print(f"\nerrors in finger lengths (75 mm); default estimator: at most {worst} iterations on any clip;")
    print(f"{NO_LEAN}: the default estimator with its lean into turns switched off (ablation)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
