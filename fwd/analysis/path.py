"""Path estimation from footprints: the paper's CPA method (Appendix A), fwd's body-aware
path, and baselines.

Methods:
- ``default``: the body-aware path of the character's root (fwd.analysis.body). Where it
  departs from Appendix A:
  - it does not project footprints by closest points of approach. It fits a centre curve
    and one half step width w per stretch: footprint i lies w·s_i off the curve along its
    normal, with s_i = ±1 alternating by feet landed (a merged double stance counts as two
    feet). c and w minimise the fit plus 0.1 times the centre's squared second differences
    (a Whittaker smoother over the footprints); normals come from the chord between each
    point's neighbours, not from the spline's nearest point; the iteration stops, as in the
    paper, when no normal turns by 1 degree or more;
  - runs (median contact over median time between landings below 0.9) cap |w| at 0.08 of
    the median step and are not smoothed: a run's feet land nearly in line, and with few
    footprints a free fit would read a turn as a wide stance;
  - each free centre point moves toward the centre of its turn by 1.15·(h/g)·v²·κ, with
    h/g = 0.085 s², v the local speed (the step chords on either side over their time)
    and κ the curvature of the circle through it and its neighbours (the end points take
    their neighbour's); at most half the turn radius;
  - then a fifth of the way back toward its footprint (the pelvis sways over the stance
    foot), and the path continues 0.2 of the end step past each free end along the end's
    circle (at the last footprint's mid-stance the pelvis is already past it);
  - like ``cpa_lean``, it splits the path at reversals and pivots (corners it passes
    through), and merged double stances are fixed points it passes exactly.
  The settings are ``BodyModel`` fields, fitted on the motion-capture corpus
  (bench/path_accuracy.py gives leave-one-clip-out figures); docs/analysis.md measures them.
- ``body_centre``: the same without sway and end continuation: the smooth centre of the
  body, for analysis that wants no zigzag.
- ``cpa_lean``: fwd's earlier default. CPA with anti-parallel lateral directions, the
  nearest-point search restricted to each footprint's own stretch of path, the path split at
  reversals and pivots, and the lean (h/g)·v²·κ (h/g = 0.09 s²) applied to the projections.
  The features' forward step distance is measured along it.
- ``cpa_paper``: Appendix A literally (its sign rule, global nearest point), with the t sign fix.
- ``midpoint_spline``: the temporary spline through the midpoints of consecutive footprints.
- ``footprint_spline``: a natural spline through the footprints themselves.

Every method interpolates its points with the C2 natural cubic spline of Appendix A.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fwd.analysis.body import (
    RUN_DUTY_FACTOR,
    BodyModel,
    CentreFit,
    Polyline,
    continued_end,
    duty_factor,
    fit_centre,
    foot_parity,
    lean_offsets,
    left_normals,
    median,
)
from fwd.analysis.cpa import SignRule, project_footprints
from fwd.analysis.nearest import nearest_parameters, unit_normals
from fwd.analysis.spline import (
    COINCIDENT_MM,
    NaturalSpline,
    as_complex,
    as_xy,
    collapse_coincident,
    fit_distinct_spline,
    fit_natural_spline,
    polyline_arc_lengths,
    sample_spline,
)
from fwd.errors import AnalysisError
from fwd.model import Footprint

METHODS = ("default", "body_centre", "cpa_lean", "cpa_paper", "midpoint_spline", "footprint_spline")
MAX_SAMPLE_STEP_MM = 2.0
CONVERGENCE_DEG = 1.0
# cpa_lean's lean time constant h/g (s²): hip height ~0.9 m over g. Scale-free: distances
# scale, time does not.
LEAN_TIME_S2 = 0.09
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


DEFAULT_BODY = BodyModel()


def estimate_path(
    footprints: Sequence[Footprint], method: str = "default", max_iterations: int = 10,
    lean_time_s2: float = LEAN_TIME_S2, body: BodyModel = DEFAULT_BODY,
) -> PathEstimate:
    """Estimate the path of a sequence of footprints (in order of landing).

    ``default`` is the body-aware root path and ``body_centre`` its clean centre path (both
    set by ``body``); ``lean_time_s2`` (h/g, s²) scales ``cpa_lean``'s lean into turns (0
    turns it off). Cheap enough to call again on every new footprint of a live performance.
    """
    if method not in METHODS:
        raise AnalysisError(f"unknown path method {method!r}; known: {', '.join(METHODS)}")
    if max_iterations < 1:
        raise AnalysisError(f"max_iterations must be at least 1, not {max_iterations}")
    table = footprint_table(footprints)
    positions = np.ascontiguousarray(table[:, :2])
    if len(positions) == 0:
        empty = np.zeros((0, 2))
        return PathEstimate(empty, 0, 0.0, empty, np.zeros(0), method, footprint_positions=empty)
    if _one_spot(positions):
        return _single_point(positions, method)
    if method == "footprint_spline":
        return _spline_through(positions, positions, method)
    if method == "midpoint_spline":
        return _midpoint_path(positions, method)
    steps = _Steps.of(table, positions)
    if method in ("default", "body_centre"):
        model = body if method == "default" else body.centre()
        return _on_distinct(steps, lambda s: _body_path(s, method, max_iterations, model))
    return _on_distinct(steps, lambda s: _cpa_path(s.positions, s.fixed, s.t_down, method, max_iterations,
                                                  lean_time_s2))


@dataclass(frozen=True, eq=False)
class _Steps:
    """The footprints as arrays: positions, double stances, contact times, feet per plant."""

    positions: np.ndarray
    fixed: np.ndarray
    t_down: np.ndarray
    t_up: np.ndarray
    feet: np.ndarray

    @classmethod
    def of(cls, table: np.ndarray, positions: np.ndarray) -> _Steps:
        """From ``footprint_table``'s rows; a merged double stance is at least two feet."""
        fixed = table[:, 4] > 0.0
        return cls(positions, fixed, table[:, 2], table[:, 3],
                   np.maximum(table[:, 5], 1.0 + fixed).astype(int))

    def distinct(self) -> tuple[_Steps, np.ndarray]:
        """Consecutive footprints on one spot as one plant; and each footprint's plant."""
        z = as_complex(self.positions)
        if (np.abs(z[1:] - z[:-1]) > COINCIDENT_MM).all():  # the usual case, checked cheaply
            return self, np.arange(len(z))
        distinct, owner = collapse_coincident(self.positions)
        first = np.flatnonzero(np.concatenate(([True], np.diff(owner) > 0)))
        fixed = np.zeros(len(distinct), dtype=bool)
        np.logical_or.at(fixed, owner, self.fixed)
        feet = np.zeros(len(distinct), dtype=int)
        np.maximum.at(feet, owner, self.feet)  # a foot set down again on its own spot is one foot
        last = np.concatenate((first[1:] - 1, [len(owner) - 1]))
        return _Steps(distinct, fixed, self.t_down[first], self.t_up[last], feet), owner


def footprint_table(footprints: Sequence[Footprint]) -> np.ndarray:
    """Footprints as (F, 6) rows x, y, t_down, t_up, merged (0/1), touch count, in one pass.

    NaN or infinite coordinates or times are an error.
    """
    table = np.array([(fp.x, fp.y, fp.t_down, fp.t_up, fp.merged, len(fp.touches)) for fp in footprints],
                     dtype=float).reshape(-1, 6)
    if np.isfinite(table[:, :4]).all():
        return table
    bad = ~np.isfinite(table[:, :2]).all(axis=1)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise AnalysisError(f"footprint {index} has a non-finite position ({table[index, 0]}, {table[index, 1]})")
    index = int(np.flatnonzero(~np.isfinite(table[:, 2:4]).all(axis=1))[0])
    raise AnalysisError(f"footprint {index} has a non-finite time")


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
    spline, _ = fit_distinct_spline(knots)
    points, knot_index = sample_spline(spline, MAX_SAMPLE_STEP_MM)
    cumulative = polyline_arc_lengths(points)
    if spline.segments == 0:
        projected = np.repeat(spline.knots, len(positions), axis=0)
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


def _on_distinct(steps: _Steps, solve: Any) -> PathEstimate:
    """Consecutive footprints on the same spot are one plant; all get its projection."""
    distinct, owner = steps.distinct()
    estimate = solve(distinct)
    if distinct is steps:
        return estimate
    return replace(estimate, projected=estimate.projected[owner], arc_lengths=estimate.arc_lengths[owner],
                   footprint_positions=steps.positions)


# --- the body-aware path -----------------------------------------------------------------


def _body_path(steps: _Steps, method: str, max_iterations: int, model: BodyModel) -> PathEstimate:
    """Centre curve with alternating step width, lean into turns, sway and end continuation,
    estimated per stretch between corners (which it passes through)."""
    points = as_complex(steps.positions)
    line = Polyline.of(points)
    pieces = _split_at_corners(line, steps.fixed)
    parity = foot_parity(steps.feet, steps.t_down, line, steps.fixed)
    running = duty_factor(steps.t_down, steps.t_up, steps.fixed) < RUN_DUTY_FACTOR
    cap = model.run_width_cap * median(line.lengths) if running else math.inf
    smoothing = model.run_smoothing if running else model.smoothing
    whole = len(pieces) == 1
    projected = np.empty_like(points)
    clean: list[np.ndarray] = []
    fits: list[CentreFit] = []
    for piece in pieces:
        pinned = steps.fixed[piece].copy()
        if not whole:  # a corner between stretches is passed exactly
            pinned[0] |= piece.start > 0
            pinned[-1] |= piece.stop < len(points)
        fit = fit_centre(points[piece], parity[piece], pinned, cap, smoothing, max_iterations,
                         line if whole else None)
        leaned = _lean_knots(fit, pinned, steps.t_down[piece], model)
        projected[piece] = leaned + model.sway * ~pinned * (points[piece] - leaned)
        clean.append(leaned)
        fits.append(fit)
    knots, lead, trail = _continue_ends([projected[piece] for piece in pieces], clean, steps.fixed,
                                        model.end_steps)
    sampled, knot_arcs, length = _sample_pieces([as_xy(k) for k in knots])
    knot_arcs[0] = knot_arcs[0][lead:]
    knot_arcs[-1] = knot_arcs[-1][:len(knot_arcs[-1]) - trail]
    return _joined_estimate(sampled, length, knot_arcs, pieces, as_xy(projected), steps.positions, method, fits)


def _lean_knots(fit: CentreFit, pinned: np.ndarray, times: np.ndarray, model: BodyModel) -> np.ndarray:
    """The centre moved toward each turn's centre by gain·(h/g)·v²·κ (fixed points stay)."""
    if fit.line is None:
        return fit.centre.copy()
    offset = lean_offsets(fit.line.local_speed(times), fit.line.curvature(), model.lean_gain * model.pelvis_time_s2)
    offset[pinned] = 0.0
    return fit.centre + offset * fit.normals


def _continue_ends(pieces: list[np.ndarray], clean: list[np.ndarray], fixed: np.ndarray,
                   end_steps: float) -> tuple[list[np.ndarray], int, int]:
    """Add a knot ``end_steps`` of the end step beyond each free end of the path.

    It follows the circle of the end's curvature, heading as the end heads; both are read
    from the path before sway (``clean``), whose zigzag is no turn. Pieces are complex.
    Returns the pieces and how many knots were added before the first and after the last.
    """
    result = list(pieces)
    if end_steps <= 0.0:
        return result, 0, 0
    lead = trail = 0
    if not fixed[0]:
        extra = continued_end(clean[0][:3].tolist(), True, complex(result[0][0]), end_steps)
        if extra is not None:
            result[0] = np.concatenate(([extra], result[0]))
            lead = 1
    if not fixed[-1]:
        extra = continued_end(clean[-1][-3:].tolist(), False, complex(result[-1][-1]), end_steps)
        if extra is not None:
            result[-1] = np.concatenate((result[-1], [extra]))
            trail = 1
    return result, lead, trail


@dataclass
class _PieceResult:
    projected: np.ndarray
    iterations: int
    converged: bool
    change_deg: float


def _cpa_path(positions: np.ndarray, fixed: np.ndarray, times: np.ndarray, method: str,
              max_iterations: int, lean_time_s2: float) -> PathEstimate:
    literal = method == "cpa_paper"
    pieces = [slice(0, len(positions))] if literal else _split_at_corners(Polyline.of(as_complex(positions)), fixed)
    projected = np.empty_like(positions)
    results = []
    knots_per_piece = []
    for piece in pieces:
        pinned = fixed[piece].copy()
        if len(pieces) > 1:
            pinned[0] |= piece.start > 0
            pinned[-1] |= piece.stop < len(positions)
        result = _iterate_cpa(positions[piece], pinned, literal, max_iterations)
        if not literal:
            result.projected = _lean_into_turns(result.projected, pinned, times[piece], lean_time_s2)
        projected[piece] = result.projected
        results.append(result)
        knots_per_piece.append(result.projected)
    points, knot_arcs, length = _sample_pieces(knots_per_piece)
    return _joined_estimate(points, length, knot_arcs, pieces, projected, positions, method, results)


def _joined_estimate(points: np.ndarray, length: float, knot_arcs: list[np.ndarray], pieces: list[slice],
                     projected: np.ndarray, positions: np.ndarray, method: str,
                     results: Sequence[CentreFit | _PieceResult]) -> PathEstimate:
    """The estimate of a path sampled piece by piece, with its pieces' iteration records."""
    return PathEstimate(
        points,
        max(r.iterations for r in results),
        length,
        projected,
        _piece_arcs_to_footprints(pieces, knot_arcs, len(positions)),
        method,
        converged=all(r.converged for r in results),
        max_direction_change_deg=max(r.change_deg for r in results),
        footprint_positions=positions,
    )


def _split_at_corners(line: Polyline, fixed: np.ndarray) -> list[slice]:
    """The stretches between corners of distinct points; neighbouring stretches share the corner.

    A corner is a reversal, or a pivot: a double stance (fixed point) where the walk turns by
    more than PIVOT_DEG, or either footprint of a hairpin: a reversal made in two steps,
    where the step after them heads back within 180 - HAIRPIN_DEG degrees of the step
    before them. The path is only C0 there, as the walker's heading jumps.
    """
    count = len(line.points)
    corners = np.zeros(count, dtype=bool)
    unit = line.chords / line.lengths
    if count >= 3:  # a step turns by more than an angle when its cosine with the last is below the angle's
        turn_cosine = (unit[:-1].conjugate() * unit[1:]).real
        corners[1:-1] = (turn_cosine < _COS_REVERSAL) | (fixed[1:-1] & (turn_cosine < _COS_PIVOT))
    if count >= 4:
        hairpin = (unit[:-2].conjugate() * unit[2:]).real < _COS_HAIRPIN
        corners[1:-2] |= hairpin
        corners[2:-1] |= hairpin
    if not corners.any():
        return [slice(0, count)]
    bounds = [0, *np.flatnonzero(corners).tolist(), count - 1]
    return [slice(a, b + 1) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


_COS_REVERSAL = math.cos(math.radians(REVERSAL_DEG))
_COS_PIVOT = math.cos(math.radians(PIVOT_DEG))
_COS_HAIRPIN = math.cos(math.radians(HAIRPIN_DEG))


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
        spline, owner = fit_distinct_spline(projected)
        if spline.segments == 0:
            return _PieceResult(projected, iterations, True, 0.0)
        new_lateral = _lateral_from_spline(spline, positions, owner, literal)
        change = _max_change_deg(lateral, new_lateral)
        lateral = new_lateral
        if change < CONVERGENCE_DEG:
            converged = True
            break
    return _PieceResult(projected, iterations, converged, float(change))


def _sample_pieces(pieces: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray], float]:
    """Sample each piece's spline and join them end to end; arc length of each piece's
    knots, and the whole length."""
    chunks: list[np.ndarray] = []
    knot_rows: list[np.ndarray] = []
    start = 0
    last: np.ndarray | None = None
    for knots in pieces:
        spline, owner = fit_distinct_spline(knots)
        points, knot_index = sample_spline(spline, MAX_SAMPLE_STEP_MM)
        if last is not None and _same_point(points[0], last):
            points, knot_index = points[1:], knot_index - 1  # the shared corner point
        knot_rows.append(start + knot_index[owner])
        chunks.append(points)
        start += len(points)
        if len(points):
            last = points[-1]
    joined = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
    cumulative = polyline_arc_lengths(joined)
    return joined, [np.take(cumulative, rows, mode="clip") for rows in knot_rows], float(cumulative[-1])


def _same_point(a: np.ndarray, b: np.ndarray) -> bool:
    """np.allclose(a, b) for two points, without its general machinery."""
    return all(abs(p - q) <= 1e-8 + 1e-5 * abs(q) for p, q in zip(a.tolist(), b.tolist()))


def _piece_arcs_to_footprints(pieces: list[np.ndarray], knot_arcs: list[np.ndarray], count: int) -> np.ndarray:
    arcs = np.zeros(count)
    for piece, values in zip(pieces, knot_arcs):
        arcs[piece] = values
    return arcs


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


def knot_normals(spline: NaturalSpline) -> np.ndarray:
    """Unit left normals of the spline at its knots."""
    return left_normals(knot_derivatives(spline)[0])


def knot_derivatives(spline: NaturalSpline) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives (by chord length) at every knot."""
    last = spline.segments - 1
    seg = np.minimum(np.arange(len(spline.knots)), last)
    u = np.where(np.arange(len(spline.knots)) > last, 1.0, 0.0)
    return spline.evaluate(seg, u, order=1), spline.evaluate(seg, u, order=2)


def knot_curvature(spline: NaturalSpline) -> np.ndarray:
    """Signed curvature at each knot (+ turns left); the ends take their neighbour's.

    The natural end condition makes the spline straight at its ends, which is an artefact of
    the fit, not of the walk.
    """
    first, second = knot_derivatives(spline)
    speed = np.linalg.norm(first, axis=1)
    cross = first[:, 0] * second[:, 1] - first[:, 1] * second[:, 0]
    curvature = cross / np.maximum(speed**3, 1e-12)
    if len(curvature) >= 3:
        curvature[0], curvature[-1] = curvature[1], curvature[-2]
    return curvature


def _lean_into_turns(projected: np.ndarray, fixed: np.ndarray, times: np.ndarray, lean_time_s2: float) -> np.ndarray:
    """Move each free projected point toward the centre of its turn by (h/g)·v²·κ."""
    spline, owner = fit_distinct_spline(projected)
    if spline.segments == 0 or lean_time_s2 == 0.0:
        return projected
    speed = Polyline.of(as_complex(projected)).local_speed(times)
    offset = lean_offsets(speed, knot_curvature(spline)[owner], lean_time_s2)
    offset[fixed] = 0.0
    return projected + offset[:, None] * knot_normals(spline)[owner]
