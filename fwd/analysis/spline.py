"""C2 natural cubic interpolating splines in the plane, parametrised by chord length.

Appendix A fits "a C2 natural cubic interpolating spline" through the projected footprints.
Chord-length parameters keep the curve well behaved when steps vary in length; knots that
coincide are collapsed first (a zero-length chord has no parameter interval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgtsv

# Knots closer than this (mm) are one knot: the chord between them has no direction.
COINCIDENT_MM = 1e-6


@dataclass(frozen=True)
class NaturalSpline:
    """Piecewise cubic through ``knots`` with zero second derivative at both ends."""

    knots: np.ndarray  # (K, 2) distinct consecutive knots
    params: np.ndarray  # (K,) cumulative chord length at each knot
    second: np.ndarray  # (K, 2) second derivatives at the knots

    @property
    def segments(self) -> int:
        return max(len(self.knots) - 1, 0)

    def evaluate(self, segment: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
        """Position (order 0), first or second derivative at local parameter ``u`` in [0, 1].

        ``segment`` and ``u`` broadcast together; the result has a trailing axis of 2.
        """
        seg = np.asarray(segment)
        u = np.asarray(u, dtype=float)
        h = (self.params[seg + 1] - self.params[seg])[..., None]
        p0, p1 = self.knots[seg], self.knots[seg + 1]
        m0, m1 = self.second[seg], self.second[seg + 1]
        a = (1.0 - u)[..., None]
        b = u[..., None]
        if order == 0:
            return a * p0 + b * p1 + (h * h / 6.0) * ((a**3 - a) * m0 + (b**3 - b) * m1)
        if order == 1:
            return (p1 - p0) / h + (h / 6.0) * ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1)
        if order == 2:
            return a * m0 + b * m1
        raise ValueError(f"derivative order {order} is not 0, 1 or 2")


def collapse_coincident(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop knots that repeat their predecessor; returns (distinct knots, index of each input's knot)."""
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate(([True], steps > COINCIDENT_MM))
    owner = np.cumsum(keep) - 1
    return points[keep], owner


def fit_natural_spline(points: np.ndarray) -> NaturalSpline:
    """Fit the natural spline through distinct consecutive ``points`` (K >= 1, K x 2)."""
    knots = np.asarray(points, dtype=float)
    count = len(knots)
    chords = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    params = np.concatenate(([0.0], np.cumsum(chords)))
    second = np.zeros_like(knots)
    if count >= 3:
        second[1:-1] = _interior_second_derivatives(knots, chords)
    return NaturalSpline(knots=knots, params=params, second=second)


def _interior_second_derivatives(knots: np.ndarray, h: np.ndarray) -> np.ndarray:
    slopes = np.diff(knots, axis=0) / h[:, None]
    rhs = 6.0 * np.diff(slopes, axis=0)
    off = h[1:-1].copy()
    diagonal = 2.0 * (h[:-1] + h[1:])
    if len(diagonal) == 1:
        return rhs / diagonal[:, None]
    # LAPACK's tridiagonal solver directly: the general wrappers cost more than the solve
    _, _, _, solution, info = dgtsv(off, diagonal, off.copy(), rhs)
    if info != 0:
        raise ValueError(f"natural spline system is singular (LAPACK dgtsv info {info})")
    return solution


def sample_spline(spline: NaturalSpline, max_step_mm: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Points along the spline at most ``max_step_mm`` apart, and each knot's index in them.

    Each segment gets samples for its estimated arc length; segments whose samples still
    end up too far apart (a bulge the estimate missed) are resampled more finely.
    """
    if spline.segments == 0:
        return spline.knots.copy(), np.zeros(len(spline.knots), dtype=int)
    h = np.diff(spline.params)
    probe = np.linspace(0.0, 1.0, 5)
    seg_probe = np.repeat(np.arange(spline.segments), len(probe))
    speed = np.linalg.norm(spline.evaluate(seg_probe, np.tile(probe, spline.segments), order=1), axis=1)
    peak = speed.reshape(spline.segments, len(probe)).max(axis=1)
    counts = np.maximum(np.ceil(peak * h / (0.9 * max_step_mm)), 1).astype(int)
    while True:
        points, knot_index, gaps = _sample_counts(spline, counts)
        too_far = gaps > max_step_mm
        if not too_far.any():
            return points, knot_index
        counts = np.where(too_far, 2 * counts, counts)


def _sample_counts(spline: NaturalSpline, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample segment i at counts[i] equal parameter steps; largest gap in each segment."""
    knot_index = np.concatenate(([0], np.cumsum(counts)))
    total = int(knot_index[-1])
    seg = np.repeat(np.arange(spline.segments), counts)
    u = (np.arange(total) - knot_index[seg]) / counts[seg]
    points = np.concatenate((spline.evaluate(seg, u), spline.knots[-1:]))
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    gaps = np.zeros(spline.segments)
    np.maximum.at(gaps, seg, step)
    return points, knot_index, gaps


def polyline_arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline, starting at 0."""
    if len(points) == 0:
        return np.zeros(0)
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
