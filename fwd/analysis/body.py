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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg.lapack import dpbtrf, dpbtrs

# h/g (s²) for an adult pelvis (h ≈ 0.85 m).
PELVIS_TIME_S2 = 0.085
# Median contact time over median interval between landings: a run has flight phases.
RUN_DUTY_FACTOR = 0.9
CONVERGENCE_DEG = 1.0
# The lean never moves a point more than this fraction of the local turn radius.
MAX_LEAN_OF_RADIUS = 0.5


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


@dataclass
class CentreFit:
    centre: np.ndarray  # (n, 2) centre-curve points, one per footprint
    normals: np.ndarray  # (n, 2) unit left normals of the centre curve there
    width: float  # fitted half step width w (signed by parity)
    iterations: int
    converged: bool
    change_deg: float


def foot_parity(touch_counts: np.ndarray) -> np.ndarray:
    """±1 per footprint, alternating by feet landed so far (a merged double stance is two)."""
    landed = np.concatenate(([0], np.cumsum(np.maximum(touch_counts, 1))[:-1]))
    return np.where(landed % 2 == 0, 1.0, -1.0)


def duty_factor(t_down: np.ndarray, t_up: np.ndarray, fixed: np.ndarray) -> float:
    """Median contact time over median time between landings (inf when undefined).

    Merged double stances and contacts not lifted yet (t_up = t_down, as a live
    performance passes them) have no contact time of their own and do not count.
    """
    durations = t_up - t_down
    contacts = durations[~fixed & (durations > 0.0)]
    gaps = np.diff(t_down)
    if len(contacts) == 0 or len(gaps) == 0 or median(gaps) <= 0.0:
        return math.inf
    return median(contacts) / median(gaps)


def median(values: np.ndarray) -> float:
    """Median of a short array (np.median's general machinery costs more than the sort)."""
    ordered = np.sort(values)
    middle = len(ordered) // 2
    return float(ordered[middle] if len(ordered) % 2 else 0.5 * (ordered[middle - 1] + ordered[middle]))


def fit_centre(positions: np.ndarray, parity: np.ndarray, fixed: np.ndarray, width_cap: float,
               smoothing: float, max_iterations: int) -> CentreFit:
    """Fit the smooth centre curve c and half step width w, re-deriving normals until they settle.

    c and w minimise Σ|p_i − w·s_i·n_i − c_i|² + smoothing·Σ|c_{i−1} − 2c_i + c_{i+1}|²
    (a Whittaker smoother along the footprints, fixed points weighted so that c passes
    through them); n_i are the centre's normals from the previous pass, and |w| ≤ ``width_cap``.
    """
    count = len(positions)
    side = np.where(fixed, 0.0, parity)
    normals = _initial_normals(positions)
    if count < 3:
        return CentreFit(positions.copy(), normals, 0.0, 1, True, 0.0)
    smoother = _Smoother(positions, fixed, smoothing) if smoothing > 0.0 else _Unsmoothed(positions)
    change, iterations = math.inf, 0
    while True:
        iterations += 1
        centre, width = smoother.centre(side[:, None] * normals, width_cap)
        centre[fixed] = positions[fixed]  # exactly: the weight only brings it within rounding
        new_normals = chord_normals(centre, normals)
        change = _max_change_deg(normals, new_normals)
        normals = new_normals
        if change < CONVERGENCE_DEG or iterations >= max_iterations:
            return CentreFit(centre, normals, width, iterations, change < CONVERGENCE_DEG, change)


# Weight of a fixed point (merged double stance) against 1 for the others: c passes through it.
FIXED_WEIGHT = 1e6


# Second differences of the centre: c[i-1] - 2c[i] + c[i+1].
SECOND_DIFFERENCE = np.array([1.0, -2.0, 1.0])


class _Smoother:
    """Solves (W + λ·DᵀD)·x = W·y for one stretch's footprints (D: second differences).

    The banded Cholesky factor is computed once; each pass solves for new offsets only.
    """

    def __init__(self, positions: np.ndarray, fixed: np.ndarray, smoothing: float) -> None:
        if smoothing <= 0.0:
            raise ValueError("the smoother needs a positive smoothing weight")
        count = len(positions)
        stencil = SECOND_DIFFERENCE
        rows = count - len(stencil) + 1
        self.weight = np.where(fixed, FIXED_WEIGHT, 1.0)
        bands = len(stencil) - 1
        band = np.zeros((bands + 1, count))  # LAPACK's upper banded storage of the symmetric matrix
        band[bands] = self.weight
        for a, ca in enumerate(stencil):
            for b in range(a, len(stencil)):
                # row k of D touches columns k + a and k + b: entry (k + a, k + b) gains ca·cb
                band[bands - (b - a), b:b + rows] += smoothing * ca * stencil[b]
        self.factor, info = dpbtrf(band)
        if info != 0:
            raise ValueError(f"centre smoothing system is not positive definite (LAPACK dpbtrf info {info})")
        self.positions = positions
        self.smooth_positions = self._solve(positions)

    def _solve(self, values: np.ndarray) -> np.ndarray:
        solution, info = dpbtrs(self.factor, self.weight[:, None] * values)
        if info != 0:
            raise ValueError(f"centre smoothing solve failed (LAPACK dpbtrs info {info})")
        return solution

    def centre(self, offsets: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        """The smoothed centre S(p − w·a) and the w in [−cap, cap] that fits best.

        For a given w the fit's minimum over c is (p − w·a)ᵀ W (I − S)(p − w·a), a
        quadratic in w: minimised in closed form.
        """
        smooth_offsets = self._solve(offsets)
        weighted = self.weight[:, None] * offsets
        numerator = float((weighted * (self.positions - self.smooth_positions)).sum())
        denominator = float((weighted * (offsets - smooth_offsets)).sum())
        width = numerator / denominator if denominator > 1e-12 else 0.0
        width = min(max(width, -cap), cap)
        return self.smooth_positions - width * smooth_offsets, width


class _Unsmoothed:
    """The limit of no smoothing: c = p − w·a, with w minimising c's second differences."""

    def __init__(self, positions: np.ndarray) -> None:
        self.positions = positions
        self.bend = np.diff(positions, n=2, axis=0)

    def centre(self, offsets: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
        pattern = np.diff(offsets, n=2, axis=0)
        energy = float((pattern * pattern).sum())
        width = float((self.bend * pattern).sum()) / energy if energy > 1e-12 else 0.0
        width = min(max(width, -cap), cap)
        return self.positions - width * offsets, width


def _initial_normals(positions: np.ndarray) -> np.ndarray:
    """Normals of the same-foot chords p[i+1] − p[i−1], which step width does not tilt."""
    count = len(positions)
    if count < 3:
        tangent = np.repeat((positions[-1] - positions[0])[None, :], count, axis=0)
    else:
        tangent = np.empty_like(positions)
        tangent[1:-1] = positions[2:] - positions[:-2]
        tangent[0], tangent[-1] = tangent[1], tangent[-2]
    return left_normals(tangent)


def chord_normals(points: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit left normals of the chords between each point's neighbours (one-sided at the
    ends); where a chord has no length, ``fallback``'s normal is kept."""
    tangent = np.empty_like(points)
    tangent[1:-1] = points[2:] - points[:-2]
    tangent[0] = points[1] - points[0]
    tangent[-1] = points[-1] - points[-2]
    length = np.hypot(tangent[:, 0], tangent[:, 1])
    good = length > 1e-9
    normals = np.stack((-tangent[:, 1], tangent[:, 0]), axis=1) / np.where(good, length, 1.0)[:, None]
    return np.where(good[:, None], normals, fallback)


def discrete_curvature(points: np.ndarray) -> np.ndarray:
    """Signed curvature (+ turns left) of the circle through each point and its neighbours;
    the ends take their neighbour's."""
    curvature = np.zeros(len(points))
    if len(points) < 3:
        return curvature
    a = points[1:-1] - points[:-2]
    b = points[2:] - points[1:-1]
    c = points[2:] - points[:-2]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    denominator = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1]) * np.hypot(c[:, 0], c[:, 1])
    curvature[1:-1] = np.where(denominator > 1e-12, 2.0 * cross / np.maximum(denominator, 1e-12), 0.0)
    curvature[0], curvature[-1] = curvature[1], curvature[-2]
    return curvature


def end_tangents(points: np.ndarray, curvature: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents at the first and last of 2+ distinct points: the end chord turned by
    half the heading change the end curvature gives it (as on a circle)."""
    tangents = []
    for chord, kappa, sign in ((points[1] - points[0], curvature[0], -1.0),
                               (points[-1] - points[-2], curvature[-1], 1.0)):
        length = math.hypot(chord[0], chord[1])
        angle = math.atan2(chord[1], chord[0]) + sign * 0.5 * kappa * length
        tangents.append(np.array([math.cos(angle), math.sin(angle)]))
    return tangents[0], tangents[1]


def lean_offsets(centre: np.ndarray, times: np.ndarray, curvature: np.ndarray, time_s2: float) -> np.ndarray:
    """Signed move along the left normal toward each turn's centre: (h/g)·v²·κ, capped."""
    offset = time_s2 * local_speed(centre, times) ** 2 * curvature
    limit = MAX_LEAN_OF_RADIUS / np.maximum(np.abs(curvature), 1e-12)
    return np.clip(offset, -limit, limit)


def local_speed(points: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Speed at each footprint over its neighbours: a stride over its time where there are two."""
    count = len(points)
    if count < 2:
        return np.zeros(count)
    chords = np.diff(points, axis=0)
    steps = np.hypot(chords[:, 0], chords[:, 1])
    gaps = np.diff(times)
    distance = np.concatenate(([0.0], steps)) + np.concatenate((steps, [0.0]))
    elapsed = np.concatenate(([0.0], gaps)) + np.concatenate((gaps, [0.0]))
    with np.errstate(invalid="ignore", divide="ignore"):
        speed = distance / elapsed
    return np.where((elapsed > 0.0) & np.isfinite(speed), speed, 0.0)


def along_circle(start: np.ndarray, tangent: np.ndarray, curvature: float, arc: float) -> np.ndarray:
    """The point ``arc`` along (negative: back along) the circle of ``curvature`` leaving
    ``start`` in the unit direction ``tangent`` (+ curvature bends left)."""
    normal = np.array([-tangent[1], tangent[0]])
    bend = curvature * arc
    forward = arc * _sinc(bend)  # sin(bend) / curvature, exact as the curvature goes to 0
    sideways = arc * math.sin(0.5 * bend) * _sinc(0.5 * bend)  # (1 - cos(bend)) / curvature
    return start + forward * tangent + sideways * normal


def _sinc(x: float) -> float:
    return math.sin(x) / x if abs(x) > 1e-9 else 1.0 - x * x / 6.0


def left_normals(tangent: np.ndarray) -> np.ndarray:
    """Unit normals turned +90 degrees from each tangent (zero for a zero tangent)."""
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    unit = tangent / np.where(length > 0.0, length, 1.0)
    return np.stack((-unit[:, 1], unit[:, 0]), axis=1)


def _max_change_deg(old: np.ndarray, new: np.ndarray) -> float:
    cosine = np.einsum("ij,ij->i", old, new)
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))).max())
