"""The six features of a finger performance (section 4.1) in four variants (section 4.2).

Features, in order (FEATURE_NAMES):
- ``p0``, ``p1``, ``p2``: proportions of the performance's span (first touch down to last
  touch up) with 0, 1 and 2 (or more) active contacts;
- ``velocity``: distance travelled over that span;
- ``stride_frequency``: footprints per second between the first and the last landing;
- ``contact_distance``: mean distance between consecutive footprints' first points of contact.

Variants: distances in absolute units (mm) or relative units (finger lengths), and measured
directly between footprints or as path arc length between their projections on the path
(estimated with FEATURE_PATH_METHOD).
Frequencies and proportions are the same in every variant.
"""

from __future__ import annotations

import math

import numpy as np

from fwd.analysis.path import PathEstimate
from fwd.errors import AnalysisError
from fwd.model import Footprint, Performance

FEATURE_NAMES = ("p0", "p1", "p2", "velocity", "stride_frequency", "contact_distance")
# The path whose arc length is the "forward" step distance: the CPA centre line with its lean.
# The default path (the body's root, swaying toward the feet) measures more than the walk
# progresses, and the shipped model was trained on this one.
FEATURE_PATH_METHOD = "cpa_lean"
VARIANTS = ("absolute_direct", "absolute_path", "relative_direct", "relative_path")


def compute_features(performance: Performance, path: PathEstimate, finger_mm: float) -> dict[str, np.ndarray]:
    """All four feature variants of one performance, each a vector of 6 floats."""
    if not (math.isfinite(finger_mm) and finger_mm > 0.0):
        raise AnalysisError(f"finger length must be a positive number of mm, not {finger_mm}")
    intervals = active_intervals(performance)
    span = (intervals[:, 0].min(), intervals[:, 1].max()) if len(intervals) else (
        performance.t_begin, performance.t_end)
    proportions = contact_proportions(intervals, *span)
    footprints = performance.footprints
    frequency = stride_frequency(footprints)
    duration = span[1] - span[0]
    steps = {"direct": direct_steps(footprints), "path": path_steps(path, len(footprints))}
    scales = {"absolute": 1.0, "relative": 1.0 / finger_mm}
    result: dict[str, np.ndarray] = {}
    for variant in VARIANTS:
        units, distances = variant.split("_")
        step, scale = steps[distances], scales[units]
        travelled = float(step.sum()) * scale
        velocity = travelled / duration if duration > 0.0 else 0.0
        mean_step = float(step.mean()) * scale if len(step) else 0.0
        result[variant] = np.array([*proportions, velocity, frequency, mean_step], dtype=float)
    return result


def active_intervals(performance: Performance) -> np.ndarray:
    """(t_down, t_up) of every touch the segmenter kept (excluded ones do not count).

    A performance built from footprints alone (no touches, e.g. a footprints JSON file) uses
    the footprints' intervals; a merged double stance then counts as one contact.
    """
    rows = [(t.t_down, t.t_up) for t in performance.touches if not t.excluded and t.samples]
    if not performance.touches:
        rows = [(f.t_down, f.t_up) for f in performance.footprints]
    return np.array(rows, dtype=float).reshape(-1, 2)


def contact_proportions(intervals: np.ndarray, begin: float, end: float) -> tuple[float, float, float]:
    """Share of [begin, end] with 0, 1 and >= 2 touches down (a sweep over the boundaries)."""
    total = end - begin
    if total <= 0.0 or len(intervals) == 0:
        # an instant: what is down then is all there is
        count = min(len(intervals), 2)
        return tuple(float(count == k) for k in range(3))  # type: ignore[return-value]
    times = np.concatenate((intervals[:, 0], intervals[:, 1]))
    change = np.concatenate((np.ones(len(intervals)), -np.ones(len(intervals))))
    order = np.lexsort((-change, times))  # at equal times, downs before ups
    times, change = np.clip(times[order], begin, end), change[order]
    active = np.cumsum(change)[:-1]
    widths = np.diff(times)
    shares = [float(widths[active == k].sum()) for k in (0, 1)]
    shares.append(float(widths[active >= 2].sum()))
    shares[0] += max(0.0, times[0] - begin) + max(0.0, end - times[-1])
    return tuple(s / total for s in shares)  # type: ignore[return-value]


def stride_frequency(footprints: list[Footprint]) -> float:
    """Footprints per second between the first and the last landing (0 with fewer than two)."""
    if len(footprints) < 2:
        return 0.0
    elapsed = footprints[-1].t_down - footprints[0].t_down
    return (len(footprints) - 1) / elapsed if elapsed > 0.0 else 0.0


def direct_steps(footprints: list[Footprint]) -> np.ndarray:
    """Straight-line distance between consecutive first points of contact (mm)."""
    positions = np.array([[f.x, f.y] for f in footprints], dtype=float).reshape(-1, 2)
    return np.linalg.norm(np.diff(positions, axis=0), axis=1)


def path_steps(path: PathEstimate, count: int) -> np.ndarray:
    """Arc length along the path between consecutive projected footprints (mm)."""
    if len(path.arc_lengths) != count:
        raise AnalysisError(f"the path was estimated for {len(path.arc_lengths)} footprints, not {count}")
    return np.abs(np.diff(path.arc_lengths))
