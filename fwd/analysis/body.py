"""The body-aware path: where a walker's pelvis goes, given where its feet landed.

Three facts of human locomotion shape it (each measured on the motion-capture corpus):

- **Step width.** Left and right footprints sit about ±w either side of a smooth centre
  curve. c and w are fitted by least squares: the centre c_i near p_i − w·s_i·n_i (s_i = ±1
  by foot parity, n_i the curve's normal) that bends least (second differences). Runs
  (duty factor below RUN_DUTY_FACTOR) put their feet nearly on one line; with few
  footprints an unconstrained fit there trades the turn for a wide stance, so |w| is capped.
- **Lean into turns.** The footprints' centre line (the mean centre of pressure) lies
  outside the pelvis by (h/g)·v²·κ on a turn, with v the local speed and κ the curvature.
  Only time is kept when a body is scaled to a finger, so h/g is the same for both.
- **Sway and ends.** The pelvis sways toward the stance foot, and at the last footprint's
  mid-stance it is already past it.

Points in the plane are complex numbers here (x + iy): a left normal is 1j·t, a length
|t|, a cross product Im(conj(a)·b). A live performance calls this at every footprint, and
with a few dozen points each numpy call costs more than its arithmetic; complex arrays
halve the calls that an (n, 2) layout needs.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dpbtrf, dpbtrs

from fwd.analysis.spline import as_complex, as_xy

# h/g (s²) for an adult pelvis (h ≈ 0.85 m).
PELVIS_TIME_S2 = 0.085
# Median contact time over median interval between landings: a run has flight phases.
RUN_DUTY_FACTOR = 0.9
CONVERGENCE_DEG = 1.0
# The lean never moves a point more than this fraction of the local turn radius.
MAX_LEAN_OF_RADIUS = 0.5
# Points closer than this (mm) are one point: the chord between them has no direction.
SAME_POINT_MM = 1e-6
# A landing this many step periods after the one before may be a missed step's: the same
# foot again (sooner, it is the other foot's). The live character's feet and the path share it.
MISSED_STEP_PERIODS = 1.5


@dataclass(frozen=True)
class BodyModel:
    """Settings of the body-aware path (fitted on the motion-capture corpus, see docs)."""

    lean_gain: float = 1.15  # times h/g·v²·κ
    run_width_cap: float = 0.08  # |w| at most this many step lengths for runs
    smoothing: float = 0.1  # weight of a walk's centre second differences against its fit
    # the same for runs: none, as a run's feet land nearly in line, so what the capped width
    # leaves is real, and smoothing a run's few footprints would flatten its turn
    run_smoothing: float = 0.0
    sway: float = 0.2  # share of the way from the centre path back toward each footprint
    end_steps: float = 0.2  # each end continues this many end steps along its curvature
    pelvis_time_s2: float = PELVIS_TIME_S2

    def centre(self) -> BodyModel:
        """The clean centre path: lean kept, no sway toward the feet, no end continuation."""
        return replace(self, sway=0.0, end_steps=0.0)


@dataclass(frozen=True, eq=False)
class Polyline:
    """Consecutive points' chords and neighbour spans, computed once for every use."""

    points: np.ndarray  # (n,) complex, n >= 2
    chords: np.ndarray  # (n-1,) points[i+1] - points[i]
    lengths: np.ndarray  # (n-1,) |chords|
    spans: np.ndarray  # (n,) points[i+1] - points[i-1]; the end chord at each end
    span_lengths: np.ndarray  # (n,) |spans|

    @classmethod
    def of(cls, points: np.ndarray) -> Polyline:
        chords = points[1:] - points[:-1]
        spans = np.empty_like(points)
        spans[1:-1] = chords[1:] + chords[:-1]
        spans[0], spans[-1] = chords[0], chords[-1]
        return cls(points, chords, np.abs(chords), spans, np.abs(spans))

    def normals(self, fallback: np.ndarray) -> np.ndarray:
        """Unit left normals of each point's span; where a span has no length, ``fallback``'s."""
        good = self.span_lengths > 1e-9
        if good.all():
            return 1j * self.spans / self.span_lengths
        return np.where(good, 1j * self.spans / np.where(good, self.span_lengths, 1.0), fallback)

    def sides(self) -> np.ndarray:
        """+1 where a point lies left of its span (the chord between its neighbours), −1
        right, 0 on it and at the ends. Alternate feet lie on alternate sides."""
        side = np.zeros(len(self.points))
        side[1:-1] = np.sign((self.spans[1:-1].conjugate() * self.chords[:-1]).imag)
        return side

    def curvature(self) -> np.ndarray:
        """Signed curvature (+ turns left) of the circle through each point and its
        neighbours; the ends take their neighbour's (zero with fewer than three points)."""
        curvature = np.zeros(len(self.points))
        if len(self.points) < 3:
            return curvature
        a, b = self.chords[:-1], self.chords[1:]
        cross = (a.conjugate() * b).imag
        denominator = self.lengths[:-1] * self.lengths[1:] * self.span_lengths[1:-1]
        curvature[1:-1] = np.where(denominator > 1e-12, 2.0 * cross / np.maximum(denominator, 1e-12), 0.0)
        curvature[0], curvature[-1] = curvature[1], curvature[-2]
        return curvature

    def local_speed(self, times: np.ndarray) -> np.ndarray:
        """Speed at each point over its neighbours: a stride over its time where there are two."""
        distance = _neighbour_sums(self.lengths)
        elapsed = _neighbour_sums(times[1:] - times[:-1])
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = distance / elapsed
        return np.where((elapsed > 0.0) & np.isfinite(speed), speed, 0.0)


def _neighbour_sums(values: np.ndarray) -> np.ndarray:
    """values[i-1] + values[i] for each of len(values) + 1 points (one term at the ends)."""
    sums = np.zeros(len(values) + 1)
    sums[:-1] = values
    sums[1:] += values
    return sums


@dataclass
class CentreFit:
    centre: np.ndarray  # (n,) complex centre-curve points, one per footprint
    normals: np.ndarray  # (n,) complex unit left normals of the centre curve there
    width: float  # fitted half step width w (signed by parity)
    iterations: int
    converged: bool
    change_deg: float
    line: Polyline | None  # the centre's chords (None for a single point)


def foot_parity(touch_counts: np.ndarray, t_down: np.ndarray, line: Polyline,
                fixed: np.ndarray) -> np.ndarray:
    """±1 per footprint, alternating by feet landed so far (a merged double stance is two).

    A landing more than MISSED_STEP_PERIODS step periods (the median time between landings)
    after the one before may follow a missed step (a finger touched too lightly to be seen):
    it is the same foot again when the two footprints lie on the same side of their
    neighbours' chords, as one foot's do. Counting on past a missed step would put every
    later footprint on the wrong side. Where the chords cannot tell (an end), the late
    landing is a slow step, the other foot's, and a double stance (``fixed``) takes its
    time with both feet down. ``line`` is the footprints' ``Polyline``.
    """
    feet = np.maximum(touch_counts, 1).astype(int)
    gaps = t_down[1:] - t_down[:-1]
    if len(gaps) > 1:
        late = np.flatnonzero((gaps > MISSED_STEP_PERIODS * median(gaps)) & ~fixed[:-1] & ~fixed[1:])
        if len(late):
            side = line.sides()
            feet[late] += side[late] * side[late + 1] > 0.0
    landed = np.concatenate(([0], np.cumsum(feet)[:-1]))
    return np.where(landed % 2 == 0, 1.0, -1.0)


def duty_factor(t_down: np.ndarray, t_up: np.ndarray, fixed: np.ndarray) -> float:
    """Median contact time over median time between landings (inf when undefined).

    Merged double stances and contacts not lifted yet (t_up = t_down, as a live
    performance passes them) have no contact time of their own and do not count.
    """
    durations = t_up - t_down
    contacts = durations[~fixed & (durations > 0.0)]
    gaps = t_down[1:] - t_down[:-1]
    if len(contacts) == 0 or len(gaps) == 0 or median(gaps) <= 0.0:
        return math.inf
    return median(contacts) / median(gaps)


def median(values: np.ndarray) -> float:
    """Median of a short array (np.median's general machinery costs more than the sort)."""
    ordered = np.sort(values)
    middle = len(ordered) // 2
    return float(ordered[middle] if len(ordered) % 2 else 0.5 * (ordered[middle - 1] + ordered[middle]))


def fit_centre(points: np.ndarray, parity: np.ndarray, fixed: np.ndarray, width_cap: float,
               smoothing: float, max_iterations: int, line: Polyline | None = None) -> CentreFit:
    """Fit the smooth centre curve c and half step width w, re-deriving normals until they settle.

    c and w minimise Σ|p_i − w·s_i·n_i − c_i|² + smoothing·Σ|c_{i−1} − 2c_i + c_{i+1}|²
    (a Whittaker smoother along the footprints, fixed points weighted so that c passes
    through them); n_i are the centre's normals from the previous pass, and |w| ≤ ``width_cap``.
    ``points`` are complex; ``line``, when given, is ``Polyline.of(points)``.
    """
    count = len(points)
    if count < 2:
        return CentreFit(points.copy(), np.zeros(count, dtype=complex), 0.0, 1, True, 0.0, None)
    line = Polyline.of(points) if line is None else line
    normals = _initial_normals(line)
    if count < 3:
        return CentreFit(points.copy(), normals, 0.0, 1, True, 0.0, line)
    side = np.where(fixed, 0.0, parity)
    smoother = _Smoother(points, fixed, smoothing) if smoothing > 0.0 else _Unsmoothed(line)
    pin = fixed.any()
    iterations = 0
    while True:
        iterations += 1
        centre, width = smoother.centre(side * normals, width_cap)
        if pin:
            centre[fixed] = points[fixed]  # exactly: the weight only brings it within rounding
        centre_line = Polyline.of(centre)
        new_normals = centre_line.normals(normals)
        cosine = float((new_normals * normals.conjugate()).real.min())
        change = math.degrees(math.acos(min(max(cosine, -1.0), 1.0)))
        normals = new_normals
        if change < CONVERGENCE_DEG or iterations >= max_iterations:
            return CentreFit(centre, normals, width, iterations, change < CONVERGENCE_DEG, change, centre_line)


# Weight of a fixed point (merged double stance) against 1 for the others: c passes through it.
FIXED_WEIGHT = 1e6


# Second differences of the centre: c[i-1] - 2c[i] + c[i+1].
SECOND_DIFFERENCE = np.array([1.0, -2.0, 1.0])


@lru_cache(maxsize=256)
def _bending_band(count: int, smoothing: float) -> np.ndarray:
    """smoothing·DᵀD (D: second differences of ``count`` points) in LAPACK's upper banded
    storage; it depends on the count alone, so it is built once per count."""
    stencil = SECOND_DIFFERENCE
    rows = count - len(stencil) + 1
    bands = len(stencil) - 1
    band = np.zeros((bands + 1, count))
    for a, ca in enumerate(stencil):
        for b in range(a, len(stencil)):
            # row k of D touches columns k + a and k + b: entry (k + a, k + b) gains ca·cb
            band[bands - (b - a), b:b + rows] += smoothing * ca * stencil[b]
    band.flags.writeable = False
    return band


class _Smoother:
    """Solves (W + λ·DᵀD)·x = W·y for one stretch's footprints (D: second differences).

    The banded Cholesky factor is computed once; each pass solves for new offsets only.
    """

    def __init__(self, points: np.ndarray, fixed: np.ndarray, smoothing: float) -> None:
        if smoothing <= 0.0:
            raise ValueError("the smoother needs a positive smoothing weight")
        self.weight = np.where(fixed, FIXED_WEIGHT, 1.0)
        band = _bending_band(len(points), smoothing).copy()
        band[-1] += self.weight
        self.factor, info = dpbtrf(band)
        if info != 0:
            raise ValueError(f"centre smoothing system is not positive definite (LAPACK dpbtrf info {info})")
        self.smooth_points = self._solve(self.weight * points)
        # W·(p − S·p): the part of the fit that does not depend on w
        self.weighted_residual = self.weight * (points - self.smooth_points)

    def _solve(self, weighted: np.ndarray) -> np.ndarray:
        solution, info = dpbtrs(self.factor, as_xy(weighted))
        if info != 0:
            raise ValueError(f"centre smoothing solve failed (LAPACK dpbtrs info {info})")
        return as_complex(solution)

    def centre(self, offsets: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        """The smoothed centre S(p − w·a) and the w in [−cap, cap] that fits best.

        For a given w the fit's minimum over c is (p − w·a)ᵀ W (I − S)(p − w·a), a
        quadratic in w: minimised in closed form.
        """
        weighted = self.weight * offsets
        smooth_offsets = self._solve(weighted)
        numerator = float(np.vdot(offsets, self.weighted_residual).real)
        denominator = float(np.vdot(weighted, offsets - smooth_offsets).real)
        width = numerator / denominator if denominator > 1e-12 else 0.0
        width = min(max(width, -cap), cap)
        return self.smooth_points - width * smooth_offsets, width


class _Unsmoothed:
    """The limit of no smoothing: c = p − w·a, with w minimising c's second differences."""

    def __init__(self, line: Polyline) -> None:
        self.points = line.points
        self.bend = line.chords[1:] - line.chords[:-1]

    def centre(self, offsets: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        steps = offsets[1:] - offsets[:-1]
        pattern = steps[1:] - steps[:-1]
        energy = float(np.vdot(pattern, pattern).real)
        width = float(np.vdot(self.bend, pattern).real) / energy if energy > 1e-12 else 0.0
        width = min(max(width, -cap), cap)
        return self.points - width * offsets, width


def _initial_normals(line: Polyline) -> np.ndarray:
    """Normals of the same-foot chords p[i+1] − p[i−1], which step width does not tilt."""
    if len(line.points) < 3:
        tangent = np.full(len(line.points), line.points[-1] - line.points[0])
        length = np.abs(tangent)
    else:
        tangent, length = line.spans.copy(), line.span_lengths.copy()
        tangent[0], tangent[-1] = tangent[1], tangent[-2]
        length[0], length[-1] = length[1], length[-2]
    return 1j * tangent / np.where(length > 0.0, length, 1.0)


def lean_offsets(speed: np.ndarray, curvature: np.ndarray, time_s2: float) -> np.ndarray:
    """Signed move along the left normal toward each turn's centre: (h/g)·v²·κ, capped."""
    offset = time_s2 * speed**2 * curvature
    limit = MAX_LEAN_OF_RADIUS / np.maximum(np.abs(curvature), 1e-12)
    return np.maximum(np.minimum(offset, limit), -limit)  # np.clip's wrapper costs more


def continued_end(points: list[complex], at_start: bool, end: complex, end_steps: float) -> complex | None:
    """The point ``end_steps`` of the end step beyond ``end`` (before it at the start).

    It follows the circle through the end's three ``points`` (the path's first or last
    three), leaving as the end chord turned by half the heading change that circle gives
    it; None when the points hold fewer than two distinct ones. Plain Python numbers: for
    three points they cost less than arrays.
    """
    distinct = [points[0]]
    for point in points[1:]:
        if abs(point - distinct[-1]) > SAME_POINT_MM:
            distinct.append(point)
    if len(distinct) < 2:
        return None
    curvature = 0.0
    if len(distinct) == 3:
        a, b = distinct[1] - distinct[0], distinct[2] - distinct[1]
        denominator = abs(a) * abs(b) * abs(a + b)
        curvature = 2.0 * (a.conjugate() * b).imag / denominator if denominator > 1e-12 else 0.0
    chord = distinct[1] - distinct[0] if at_start else distinct[-1] - distinct[-2]
    step = abs(chord)
    sign = -1.0 if at_start else 1.0
    heading = cmath.exp(1j * (cmath.phase(chord) + sign * 0.5 * curvature * step))
    return along_circle(end, heading, curvature, sign * end_steps * step)


def along_circle(start: complex, tangent: complex, curvature: float, arc: float) -> complex:
    """The point ``arc`` along (negative: back along) the circle of ``curvature`` leaving
    ``start`` in the unit direction ``tangent`` (+ curvature bends left)."""
    bend = curvature * arc
    forward = arc * _sinc(bend)  # sin(bend) / curvature, exact as the curvature goes to 0
    sideways = arc * math.sin(0.5 * bend) * _sinc(0.5 * bend)  # (1 - cos(bend)) / curvature
    return start + tangent * complex(forward, sideways)


def _sinc(x: float) -> float:
    return math.sin(x) / x if abs(x) > 1e-9 else 1.0 - x * x / 6.0


def left_normals(tangent: np.ndarray) -> np.ndarray:
    """Unit normals turned +90 degrees from each (n, 2) tangent (zero for a zero tangent)."""
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    unit = tangent / np.where(length > 0.0, length, 1.0)
    return np.stack((-unit[:, 1], unit[:, 0]), axis=1)
