"""Path accuracy on real motion capture: each estimator against the clip's true root path.

Footprints are the footfalls of ../shared/corpus/mocap/derived (first point of contact,
contacts under way at the start or still on at the end skipped), scaled so leg length is a
75 mm finger. Error = mean distance from the true root path (between the mid-times of the
first and last contact) to the estimate, in finger lengths.

Three tables: every method with its shipped settings, per clip and per group; then, for
each estimator with settings fitted on this corpus, those settings re-fitted on 25 clips
and tested on the 26th (leave-one-clip-out), per clip class; then the time per call at 20
and 100 footprints. Run: python bench/path_accuracy.py
"""

from __future__ import annotations

import argparse
import itertools
from collections import Counter
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fwd.analysis.mocap import (
    CLASSES, GROUPS, NO_LEAN, MocapClip, evaluate_clip, leave_one_clip_out, load_clips, path_error,
)
from fwd.analysis.path import DEFAULT_BODY, LEAN_TIME_S2, METHODS as ESTIMATORS, PathEstimate, estimate_path
from fwd.model import Footprint

sys.path.insert(0, str(Path(__file__).resolve().parent))
from path_speed import curving_walk, per_call_seconds  # noqa: E402  (the speed bench's walk)

METHODS = (*ESTIMATORS, NO_LEAN)
DEFAULT_MOCAP = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "mocap"
TIMED_SIZES = (20, 100)


@dataclass(frozen=True)
class Tuning:
    """An estimator whose settings were chosen on this corpus, and the values tried."""

    name: str
    grid: dict[str, tuple[float, ...]]
    shipped: dict[str, float]
    estimate: Callable[[list[Footprint], dict[str, float]], PathEstimate]

    def points(self) -> list[dict[str, float]]:
        keys = list(self.grid)
        return [dict(zip(keys, values)) for values in itertools.product(*self.grid.values())]


TUNINGS = (
    Tuning(
        "default",
        {
            "lean_gain": (0.7, 1.0, 1.15, 1.3, 1.5),
            "run_width_cap": (0.04, 0.08, 0.15),
            "smoothing": (0.0, 0.1, 0.3),
            "run_smoothing": (0.0, 0.1),
            "sway": (0.1, 0.2, 0.3),
            "end_steps": (0.0, 0.2, 0.4),
        },
        {name: getattr(DEFAULT_BODY, name)
         for name in ("lean_gain", "run_width_cap", "smoothing", "run_smoothing", "sway", "end_steps")},
        lambda footprints, values: estimate_path(footprints, "default", body=replace(DEFAULT_BODY, **values)),
    ),
    Tuning(
        "cpa_lean",
        {"lean_time_s2": tuple(round(LEAN_TIME_S2 * g, 4) for g in (0.0, 0.5, 0.7, 0.85, 1.0, 1.15, 1.3, 1.5, 2.0))},
        {"lean_time_s2": LEAN_TIME_S2},
        lambda footprints, values: estimate_path(footprints, "cpa_lean", **values),
    ),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", type=Path, default=DEFAULT_MOCAP, help="corpus mocap folder")
    parser.add_argument("--no-timing", action="store_true", help="skip the time-per-call table")
    args = parser.parse_args(argv)
    if not (args.mocap / "manifest.json").is_file():
        print(f"no mocap corpus at {args.mocap}", file=sys.stderr)
        return 1
    clips = [clip for clip in load_clips(args.mocap) if len(clip.footprints) >= 2]
    print_method_table(clips)
    for tuning in TUNINGS:
        print_cross_validation(clips, tuning)
    if not args.no_timing:
        print_timing()
    return 0


def print_method_table(clips: list[MocapClip]) -> None:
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
    selections = [(g, [r for r in rows if r[0].group == g]) for g in GROUPS if g != "jumps"]
    selections += [(c, [r for r in rows if r[0].path_class == c]) for c in CLASSES]
    selections.append(("turning clips", [r for r in rows if r[0].turning]))
    selections.append(("all", rows))
    for name, chosen in selections:
        if not chosen:
            print(f"{name:46} {0:18d}   (no clip with two or more footprints)")
            continue
        means = [np.mean([r[1][m][0] for r in chosen]) for m in METHODS]
        print(f"{name:46} {len(chosen):18d} " + " ".join(f"{v:16.3f}" for v in means))
    worst = max(r[1]["default"][1] for r in rows)
    unconverged = [r[0].name for r in rows if not r[1]["default"][2]]
    print(f"\nerrors in finger lengths (75 mm); default estimator: at most {worst} iterations on any clip, "
          f"{'converged on every clip' if not unconverged else 'NOT converged on ' + ', '.join(unconverged)};")
    print(f"{NO_LEAN}: the default estimator with its lean into turns switched off (ablation)")


def error_matrix(clips: list[MocapClip], tuning: Tuning) -> tuple[list[dict[str, float]], np.ndarray]:
    """Error of every clip (rows) at every grid point (columns)."""
    points = tuning.points()
    errors = np.empty((len(clips), len(points)))
    for row, clip in enumerate(clips):
        print(f"\r{tuning.name}: {len(points)} settings on clip {row + 1}/{len(clips)}", end="", file=sys.stderr)
        errors[row] = [path_error(clip, tuning.estimate(clip.footprints, values)) for values in points]
    print(file=sys.stderr)
    return points, errors


def print_cross_validation(clips: list[MocapClip], tuning: Tuning) -> None:
    points, errors = error_matrix(clips, tuning)
    shipped_column = points.index(tuning.shipped)
    in_sample = errors[:, shipped_column]
    chosen, held_out = leave_one_clip_out(errors)
    best_column = int(np.argmin(errors.mean(axis=0)))
    print(f"\n{tuning.name}: settings fitted on the corpus: " + ", ".join(
        f"{k} in {{{', '.join(f'{v:g}' for v in values)}}}" for k, values in tuning.grid.items()))
    print(f"  shipped: {_describe(tuning.shipped)}; best on all {len(clips)} clips: {_describe(points[best_column])}")
    picks = Counter(int(c) for c in chosen)
    print(f"  leave-one-clip-out (fit on {len(clips) - 1}, test on the one left out) picks:")
    for column, folds in picks.most_common():
        left_out = "" if folds > 3 else " (leaving out " + ", ".join(
            clips[i].name for i in np.flatnonzero(chosen == column)) + ")"
        print(f"    {folds:2d} of {len(clips)} folds: {_describe(points[column])}{left_out}")
    print(f"  {'clips (mean error, finger lengths)':36} {'clips':>5} {'in-sample':>10} {'left out':>9}")
    selections = [(c, [i for i, clip in enumerate(clips) if clip.path_class == c]) for c in CLASSES]
    selections.append(("turning clips", [i for i, clip in enumerate(clips) if clip.turning]))
    selections.append(("all", list(range(len(clips)))))
    for name, rows in selections:
        if not rows:
            print(f"  {name:36} {0:5d} {'-':>10} {'-':>9}")
            continue
        print(f"  {name:36} {len(rows):5d} {in_sample[rows].mean():10.4f} {held_out[rows].mean():9.4f}")


def _describe(values: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in values.items())


def print_timing() -> None:
    """CPU time per call on the speed bench's curving walk: the median, and the best (the
    undisturbed cost; a shared machine only ever adds to it)."""
    timed = ("default", "body_centre", "cpa_lean", "cpa_paper")
    print(f"\n{'time per call, CPU ms (median / best)':36} " + " ".join(f"{n:>15} fp" for n in TIMED_SIZES))
    for method in timed:
        cells = []
        for count in TIMED_SIZES:
            footprints = curving_walk(count)
            per_call_seconds(footprints, method, 5)  # warm-up
            times = per_call_seconds(footprints, method, 200 if count <= 20 else 50)
            cells.append(f"{times.median_cpu * 1e3:10.3f} / {times.best_cpu * 1e3:5.3f}")
        print(f"{method:36} " + " ".join(cells))


if __name__ == "__main__":
    raise SystemExit(main())
