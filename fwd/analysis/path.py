"""Path estimation from footprints: the paper's CPA method (Appendix A) and baselines.

Methods:
- ``default``: CPA with anti-parallel lateral directions, the nearest-point search restricted
  to each footprint's own stretch of path, the path split at reversals and pivots (corners,
  which it passes through), and a lean correction that moves the path into turns (a
  walker's body, and the animation root, lean into a turn by (h/g)·v²·κ: the feet land
  outside the body's path). docs/analysis.md measures each choice on motion capture.
- ``cpa_paper``: Appendix A literally (its sign rule, global nearest point), with the t sign fix.
- ``midpoint_spline``: the temporary spline through the midpoints of consecutive footprints.
- ``footprint_spline``: a natural spline through the footprints themselves.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fwd.analysis.cpa import SignRule, project_footprints
from fwd.analysis.nearest import nearest_parameters, unit_normals
from fwd.analysis.spline import (
    NaturalSpline,
    collapse_coincident,
    fit_natural_spline,
    polyline_arc_lengths,
    sample_spline,
)
from fwd.errors import AnalysisError
from fwd.model import Footprint

METHODS = ("default", "cpa_paper", "midpoint_spline", "footprint_spline")
MAX_SAMPLE_STEP_MM = 2.0
CONVERGENCE_DEG = 1.0
# Lean time constant h/g (s²): hip height ~0.9 m over g. Scale-free: distances scale, time not.
LEAN_TIME_S2 = 0.09
# The lean never moves a point more than this fraction of the local turn radius.
MAX_LEAN_OF_RADIUS = 0.5
# A step that turns back by more than this from the one before marks a reversal.
REVERSAL_DEG = 120.0
# Two steps that together turn back by more than this make a hairpin reversal.
HAIRPIN_DEG = 150.0
# A double stance where the walk turns by more than this is a pivot (a corner of the path).
PIVOT_DEG = 60.0
# Footprints within this of one another count as one spot (mm).
SAME_SPOT_MM = 1e-6


@dataclass(frozen=True, eq=False)
class PathEstimate:
    """An estimated central path: dense points and each footprint's place on it."""

    points: np.ndarray  # (N, 2) mm, consecutive points at most 2 mm apart
    iterations: int
    length_mm: float
    projected: np.ndarray  # (F, 2) each footprint's projection onto the path
    arc_lengths: np.ndarray  # (F,) arc length of each projection along the path
    method: str
    converged: bool = True
    max_direction_change_deg: float = 0.0
    footprint_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def to_json(self) -> dict[str, Any]:
        return {
            "points": [[float(x), float(y)] for x, y in self.points],
            "iterations": int(self.iterations),
            "length_mm": float(self.length_mm),
        }


def estimate_path(
    footprints: Sequence[Footprint], method: str = "default", max_iterations: int = 10,
    lean_time_s2: float = LEAN_TIME_S2,
) -> PathEstimate:
    """Estimate the central path of a sequence of footprints (in order of landing).

    ``lean_time_s2`` (h/g, s²) scales the default method's lean into turns; 0 turns it off.
    """
    if method not in METHODS:
        raise AnalysisError(f"unknown path method {method!r}; known: {', '.join(METHODS)}")
    if max_iterations < 1:
        raise AnalysisError(f"max_iterations must be at least 1, not {max_iterations}")
    positions = footprint_array(footprints)
    fixed = np.array([fp.merged for fp in footprints], dtype=bool)
    times = np.array([fp.t_down for fp in footprints], dtype=float)
    if len(positions) == 0:
        empty = np.zeros((0, 2))
        return PathEstimate(empty, 0, 0.0, empty, np.zeros(0), method, footprint_positions=empty)
    if _one_spot(positions):
        return _single_point(positions, method)
    if method == "footprint_spline":
        return _spline_through(positions, positions, method)
    if method == "midpoint_spline":
        return _midpoint_path(positions, method)
    return _cpa_on_distinct(positions, fixed, times, method, max_iterations, lean_time_s2)


def footprint_array(footprints: Sequence[Footprint]) -> np.ndarray:
    """Footprint positions as an (F, 2) array; NaN or infinite coordinates are an error."""
    positions = np.array([[fp.x, fp.y] for fp in footprints], dtype=float).reshape(-1, 2)
    bad = ~np.isfinite(positions).all(axis=1)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise AnalysisError(
            f"footprint {index} has a non-finite position ({positions[index, 0]}, {positions[index, 1]})"
        )
    times = np.array([[fp.t_down, fp.t_up] for fp in footprints], dtype=float).reshape(-1, 2)
    if not np.isfinite(times).all():
        index = int(np.flatnonzero(~np.isfinite(times).all(axis=1))[0])
        raise AnalysisError(f"footprint {index} has a non-finite time")
    return positions


def project_onto_path(path: PathEstimate, xy: Any) -> float | np.ndarray:
    """Arc length (mm) of the point of ``path`` nearest ``xy`` (one point or an M x 2 array)."""
    query = np.asarray(xy, dtype=float)
    single = query.ndim == 1
    query = query.reshape(-1, 2)
    if not np.isfinite(query).all():
        raise AnalysisError("cannot project a non-finite point onto the path")
    if len(path.points) == 0:
        raise AnalysisError("cannot project onto an empty path")
    result = _project_polyline(path.points, query)
    return float(result[0]) if single else result


def _project_polyline(points: np.ndarray, query: np.ndarray) -> np.ndarray:
    cumulative = polyline_arc_lengths(points)
    if len(points) == 1:
        return np.zeros(len(query))
    a, b = points[:-1], points[1:]
    ab = b - a
    ab2 = np.maximum((ab**2).sum(axis=1), 1e-18)
    out = np.empty(len(query))
    for i, point in enumerate(query):  # chunked per query point keeps memory at O(N)
        t = np.clip(((point - a) * ab).sum(axis=1) / ab2, 0.0, 1.0)
        d2 = ((a + t[:, None] * ab - point) ** 2).sum(axis=1)
        k = int(np.argmin(d2))
        out[i] = cumulative[k] + t[k] * math.sqrt(ab2[k])
    return out


def distance_to_polyline(points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Distance of each query point (M x 2) to the polyline ``points`` (N x 2), exactly.

    The segments whose midpoints are nearest each query are measured exactly; a query whose
    k-th candidate might still hide a nearer segment (its midpoint distance minus the
    longest half segment is below the best found) is measured against every segment.
    """
    query = np.asarray(query, dtype=float).reshape(-1, 2)
    if len(points) == 1:
        return np.linalg.norm(query - points[0], axis=1)
    from scipy.spatial import cKDTree  # only the accuracy benchmark measures many points

    a, ab = points[:-1], np.diff(points, axis=0)
    k = min(_CANDIDATE_SEGMENTS, len(a))
    mid_distance, index = cKDTree(a + 0.5 * ab).query(query, k=k)
    index = index.reshape(len(query), k)
    best = _segment_distances(query[:, None, :], a[index], ab[index]).min(axis=1)
    reach = 0.5 * float(np.sqrt((ab**2).sum(axis=1)).max())
    unsure = np.asarray(mid_distance).reshape(len(query), k)[:, -1] - reach < best
    if k < len(a) and unsure.any():
        rows = np.flatnonzero(unsure)
        best[rows] = [_segment_distances(query[i][None, None, :], a[None], ab[None]).min() for i in rows]
    return best


_CANDIDATE_SEGMENTS = 16


def _segment_distances(query: np.ndarray, a: np.ndarray, ab: np.ndarray) -> np.ndarray:
    """Distance from each query (..., 1, 2) to segments a -> a + ab (..., S, 2)."""
    ab2 = np.maximum((ab**2).sum(axis=-1), 1e-18)
    rel = query - a
    t = np.clip((rel * ab).sum(axis=-1) / ab2, 0.0, 1.0)
    return np.sqrt(((rel - t[..., None] * ab) ** 2).sum(axis=-1))


# --- degenerate inputs -------------------------------------------------------------------


def _one_spot(positions: np.ndarray) -> bool:
    return bool(np.abs(positions - positions[0]).max() <= SAME_SPOT_MM)


def _single_point(positions: np.ndarray, method: str) -> PathEstimate:
    centre = positions.mean(axis=0, keepdims=True)
    projected = np.repeat(centre, len(positions), axis=0)
    return PathEstimate(
        centre, 0, 0.0, projected, np.zeros(len(positions)), method, footprint_positions=positions
    )


# --- baselines ---------------------------------------------------------------------------


def _spline_through(knots: np.ndarray, positions: np.ndarray, method: str,
                    windows: np.ndarray | None = None) -> PathEstimate:
    distinct, _ = collapse_coincident(knots)
    spline = fit_natural_spline(distinct)
    points, knot_index = sample_spline(spline, MAX_SAMPLE_STEP_MM)
    cumulative = polyline_arc_lengths(points)
    if spline.segments == 0:
        projected = np.repeat(distinct, len(positions), axis=0)
        arcs = np.zeros(len(positions))
    else:
        seg, u = nearest_parameters(spline, positions, windows)
        projected = spline.evaluate(seg, u)
        arcs = _arc_length_at(cumulative, knot_index, seg, u)
    return PathEstimate(points, 0, float(cumulative[-1]), projected, arcs, method,
                        footprint_positions=positions)


def _arc_length_at(cumulative: np.ndarray, knot_index: np.ndarray, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Arc length at spline parameters, from the dense samples (uniform in u per segment)."""
    start, stop = knot_index[seg], knot_index[seg + 1]
    position = start + u * (stop - start)
    return np.interp(position, np.arange(len(cumulative)), cumulative)


def _midpoint_path(positions: np.ndarray, method: str) -> PathEstimate:
    midpoints = 0.5 * (positions[:-1] + positions[1:])
    return _spline_through(midpoints, positions, method, _midpoint_windows(len(positions), midpoints))


def _midpoint_windows(count: int, midpoints: np.ndarray) -> np.ndarray:
    """Footprint i lies between midpoints i-1 and i: segment i-1 of the midpoint spline."""
    _, owner = collapse_coincident(midpoints)
    segments = max(int(owner[-1]), 1)
    index = np.arange(count)
    lo = np.clip(owner[np.clip(index - 1, 0, len(owner) - 1)] - 1, 0, segments - 1)
    hi = np.clip(owner[np.clip(index, 0, len(owner) - 1)], 0, segments - 1)
    return np.stack((lo, np.maximum(lo, hi)), axis=1)


# --- CPA ---------------------------------------------------------------------------------


def _cpa_on_distinct(positions: np.ndarray, fixed: np.ndarray, times: np.ndarray, method: str,
                     max_iterations: int, lean_time_s2: float) -> PathEstimate:
    """Consecutive footprints on the same spot are one plant for CPA; all get its projection."""
    distinct, owner = collapse_coincident(positions)
    if len(distinct) == len(positions):
        return _cpa_path(positions, fixed, times, method, max_iterations, lean_time_s2)
    first = np.flatnonzero(np.concatenate(([True], np.diff(owner) > 0)))
    group_fixed = np.zeros(len(distinct), dtype=bool)
    np.logical_or.at(group_fixed, owner, fixed)
    estimate = _cpa_path(distinct, group_fixed, times[first], method, max_iterations, lean_time_s2)
    return replace(estimate, projected=estimate.projected[owner], arc_lengths=estimate.arc_lengths[owner],
                   footprint_positions=positions)


@dataclass
class _PieceResult:
    projected: np.ndarray
    iterations: int
    converged: bool
    change_deg: float


def _cpa_path(positions: np.ndarray, fixed: np.ndarray, times: np.ndarray, method: str,
              max_iterations: int, lean_time_s2: float) -> PathEstimate:
    literal = method == "cpa_paper"
    pieces = [np.arange(len(positions))] if literal else _split_at_corners(positions, fixed)
    projected = np.empty_like(positions)
    results = []
    knots_per_piece = []
    for piece in pieces:
        pinned = fixed[piece].copy()
        if len(pieces) > 1:
            pinned[[0, -1]] |= [piece[0] > 0, piece[-1] < len(positions) - 1]
        result = _iterate_cpa(positions[piece], pinned, literal, max_iterations)
        if not literal:
            result.projected = _lean_into_turns(result.projected, pinned, times[piece], lean_time_s2)
        projected[piece] = result.projected
        results.append(result)
        knots_per_piece.append(result.projected)
    points, knot_arcs = _sample_pieces(knots_per_piece)
    return PathEstimate(
        points,
        max(r.iterations for r in results),
        float(polyline_arc_lengths(points)[-1]),
        projected,
        _piece_arcs_to_footprints(pieces, knot_arcs, len(positions)),
        method,
        converged=all(r.converged for r in results),
        max_direction_change_deg=max(r.change_deg for r in results),
        footprint_positions=positions,
    )


def _split_at_corners(positions: np.ndarray, fixed: np.ndarray) -> list[np.ndarray]:
    """Index ranges of the stretches between corners; neighbouring stretches share the corner.

    A corner is a reversal, or a pivot: a double stance (fixed point) where the walk turns by
    more than PIVOT_DEG. The path is only C0 there, as the walker's heading jumps.
    """
    turn = step_turn_deg(positions)
    corners = (turn > REVERSAL_DEG) | (fixed & (turn > PIVOT_DEG)) | hairpin_footprints(positions)
    cuts = np.flatnonzero(corners)
    bounds = [0, *cuts.tolist(), len(positions) - 1]
    return [np.arange(a, b + 1) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def _iterate_cpa(positions: np.ndarray, fixed: np.ndarray, literal: bool, max_iterations: int) -> _PieceResult:
    """Project, fit, re-derive lateral directions; stop when they change by < 1 degree."""
    if len(positions) < 2 or _one_spot(positions):
        return _PieceResult(np.repeat(positions.mean(axis=0, keepdims=True), len(positions), axis=0), 0, True, 0.0)
    rule: SignRule = "paper" if literal else "antiparallel"
    lateral = _initial_lateral(positions, literal)
    iterations, converged, change = 0, False, math.inf
    projected = positions
    while iterations < max_iterations:
        projected = project_footprints(positions, lateral, fixed, rule)
        iterations += 1
        distinct, owner = collapse_coincident(projected)
        spline = fit_natural_spline(distinct)
        if spline.segments == 0:
            return _PieceResult(projected, iterations, True, 0.0)
        new_lateral = _lateral_from_spline(spline, positions, owner, literal)
        change = _max_change_deg(lateral, new_lateral)
        lateral = new_lateral
        if change < CONVERGENCE_DEG:
            converged = True
            break
    return _PieceResult(projected, iterations, converged, float(change))


def _sample_pieces(pieces: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Sample each piece's spline and join them end to end; arc length of each piece's knots."""
    chunks: list[np.ndarray] = []
    knot_rows: list[np.ndarray] = []
    start = 0
    last: np.ndarray | None = None
    for knots in pieces:
        distinct, owner = collapse_coincident(knots)
        points, knot_index = sample_spline(fit_natural_spline(distinct), MAX_SAMPLE_STEP_MM)
        if last is not None and np.allclose(points[0], last):
            points, knot_index = points[1:], knot_index - 1  # the shared corner point
        knot_rows.append(start + knot_index[owner])
        chunks.append(points)
        start += len(points)
        if len(points):
            last = points[-1]
    joined = np.concatenate(chunks)
    cumulative = polyline_arc_lengths(joined)
    return joined, [cumulative[np.clip(rows, 0, len(joined) - 1)] for rows in knot_rows]


def _piece_arcs_to_footprints(pieces: list[np.ndarray], knot_arcs: list[np.ndarray], count: int) -> np.ndarray:
    arcs = np.zeros(count)
    for piece, values in zip(pieces, knot_arcs):
        arcs[piece] = values
    return arcs


def hairpin_footprints(positions: np.ndarray) -> np.ndarray:
    """Both footprints of a reversal made in two steps: the step after them heads back
    within 180 - HAIRPIN_DEG degrees of the step before them."""
    flags = np.zeros(len(positions), dtype=bool)
    if len(positions) < 4:
        return flags
    steps = np.diff(positions, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    dot = np.einsum("ij,ij->i", steps[:-2], steps[2:])
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.nan_to_num(dot / (lengths[:-2] * lengths[2:]), nan=1.0)
    hairpin = cosine < math.cos(math.radians(HAIRPIN_DEG))
    flags[1:-2] |= hairpin
    flags[2:-1] |= hairpin
    return flags


def step_turn_deg(positions: np.ndarray) -> np.ndarray:
    """Angle (degrees) between the step into and the step out of each footprint; 0 at the ends."""
    turn = np.zeros(len(positions))
    if len(positions) < 3:
        return turn
    steps = np.diff(positions, axis=0)
    lengths = np.linalg.norm(steps, axis=1)
    dot = np.einsum("ij,ij->i", steps[:-1], steps[1:])
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.nan_to_num(dot / (lengths[:-1] * lengths[1:]), nan=1.0)
    turn[1:-1] = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return turn


def _initial_lateral(positions: np.ndarray, literal: bool) -> np.ndarray:
    """Lateral directions from the temporary spline through consecutive midpoints."""
    midpoints = 0.5 * (positions[:-1] + positions[1:])
    distinct, _ = collapse_coincident(midpoints)
    if len(distinct) < 2:
        return np.repeat(_principal_normal(positions)[None, :], len(positions), axis=0)
    spline = fit_natural_spline(distinct)
    windows = None if literal else _midpoint_windows(len(positions), midpoints)
    seg, u = nearest_parameters(spline, positions, windows)
    return unit_normals(spline, seg, u)


def _principal_normal(positions: np.ndarray) -> np.ndarray:
    """Normal of the main axis of the footprints: for two steps, perpendicular to the step."""
    centred = positions - positions.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    axis = vt[0]
    return np.array([-axis[1], axis[0]])


def _lateral_from_spline(spline: NaturalSpline, positions: np.ndarray, owner: np.ndarray,
                         literal: bool) -> np.ndarray:
    """Normals at each footprint's nearest spline point (own stretch only unless literal)."""
    windows = None
    if not literal:
        last = spline.segments - 1
        windows = np.stack((np.clip(owner - 1, 0, last), np.clip(owner, 0, last)), axis=1)
    seg, u = nearest_parameters(spline, positions, windows)
    return unit_normals(spline, seg, u)


def _max_change_deg(old: np.ndarray, new: np.ndarray) -> float:
    """Largest angle between old and new lateral directions, taken as lines (sign-free)."""
    cosine = np.abs(np.einsum("ij,ij->i", old, new))
    return float(np.degrees(np.arccos(np.clip(cosine, 0.0, 1.0))).max())


def _lean_into_turns(projected: np.ndarray, fixed: np.ndarray, times: np.ndarray, lean_time_s2: float) -> np.ndarray:
    """Move each free projected point toward the centre of its turn by (h/g)·v²·κ."""
    distinct, owner = collapse_coincident(projected)
    spline = fit_natural_spline(distinct)
    if spline.segments == 0 or lean_time_s2 == 0.0:
        return projected
    last = spline.segments - 1
    seg = np.clip(owner, 0, last)
    u = np.where(owner > last, 1.0, 0.0)
    first = spline.evaluate(seg, u, order=1)
    second = spline.evaluate(seg, u, order=2)
    speed = np.linalg.norm(first, axis=1)
    cross = first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0]
    curvature = cross / np.maximum(speed**3, 1e-12)  # signed, + turns left (toward +normal)
    if len(curvature) >= 3:
        # the natural end condition makes the ends straight: take the turn of the neighbour
        curvature[0], curvature[-1] = curvature[1], curvature[-2]
    normal = np.stack((-first[:, 1], first[:, 0]), axis=1) / np.maximum(speed, 1e-12)[:, None]
    velocity = _speed_along(projected, times)
    offset = lean_time_s2 * velocity**2 * curvature
    limit = MAX_LEAN_OF_RADIUS / np.maximum(np.abs(curvature), 1e-12)
    offset = np.clip(offset, -limit, limit)
    offset[fixed] = 0.0
    return projected + offset[:, None] * normal


def _speed_along(projected: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Speed at each footprint: distance over time to its neighbours (central where possible)."""
    steps = np.linalg.norm(np.diff(projected, axis=0), axis=1)
    gaps = np.diff(times)
    count = len(projected)
    before = np.concatenate(([0.0], steps))
    after = np.concatenate((steps, [0.0]))
    dt = np.concatenate(([0.0], gaps)) + np.concatenate((gaps, [0.0]))
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = (before + after) / dt
    return np.where((dt > 0.0) & np.isfinite(speed), speed, 0.0) if count > 1 else np.zeros(count)
