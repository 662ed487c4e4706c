"""C2 natural cubic interpolating splines in the plane, parametrised by chord length.

Appendix A fits "a C2 natural cubic interpolating spline" through the projected footprints.
Chord-length parameters keep the curve well behaved when steps vary in length; knots that
coincide are collapsed first (a zero-length chord has no parameter interval).

Points in the plane are complex numbers inside (x + iy; (n, 2) float arrays at the
interface): the estimators sample a spline on every footprint of a live performance, and
one complex operation does what the x and y columns of an (n, 2) array need several
strided ones for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgtsv

# Knots closer than this (mm) are one knot: the chord between them has no direction.
COINCIDENT_MM = 1e-6


def as_complex(points: np.ndarray) -> np.ndarray:
    """(n, 2) float points as n complex numbers x + iy (a view when the rows are contiguous)."""
    return np.ascontiguousarray(points, dtype=float).view(complex).reshape(-1)


def as_xy(points: np.ndarray) -> np.ndarray:
    """Complex points of any shape as float arrays with a trailing axis of 2 (a view when
    they are contiguous)."""
    points = np.ascontiguousarray(points)
    return points.view(float).reshape(*points.shape, 2)


@dataclass(frozen=True)
class NaturalSpline:
    """Piecewise cubic through ``knots`` with zero second derivative at both ends.

    Segment i is c0 + c1·u + c2·u² + c3·u³ for the local parameter u in [0, 1]; derivatives
    are with respect to chord length (u·h).
    """

    knots: np.ndarray  # (K, 2) distinct consecutive knots
    params: np.ndarray  # (K,) cumulative chord length at each knot
    coef: np.ndarray  # (4, K-1) complex power-basis coefficients c0..c3, one column per segment
    inv_h: np.ndarray  # (K-1,) 1 / chord length per segment

    @property
    def segments(self) -> int:
        return max(len(self.knots) - 1, 0)

    def evaluate(self, segment: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
        """Position (order 0), first or second derivative at local parameter ``u`` in [0, 1].

        ``segment`` and ``u`` broadcast together; the result has a trailing axis of 2.
        """
        return as_xy(self.evaluate_complex(segment, u, order))

    def evaluate_complex(self, segment: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
        """``evaluate`` as complex numbers (a real u times a complex coefficient is exactly
        the product of each coordinate)."""
        c0, c1, c2, c3 = np.take(self.coef, segment, axis=1)  # np.take: faster than indexing
        u = np.asarray(u, dtype=float)
        if order == 0:
            # u as complex once: numpy has no complex-by-real loop and would cast in each step
            u = u.astype(complex)
            value = c3 * u
            value += c2
            value *= u
            value += c1
            value *= u
            value += c0
            return value
        scale = np.take(self.inv_h, segment)
        if order == 1:
            return (c1 + u * (2.0 * c2 + 3.0 * u * c3)) * scale
        if order == 2:
            return (2.0 * c2 + 6.0 * u * c3) * (scale * scale)
        raise ValueError(f"derivative order {order} is not 0, 1 or 2")


def collapse_coincident(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop knots that repeat their predecessor; returns (distinct knots, index of each input's knot)."""
    z = as_complex(points)
    keep = np.concatenate(([True], np.abs(z[1:] - z[:-1]) > COINCIDENT_MM))
    owner = np.cumsum(keep) - 1
    return points[keep], owner


def fit_distinct_spline(points: np.ndarray) -> tuple[NaturalSpline, np.ndarray]:
    """The natural spline through ``points`` (K x 2) with repeated knots collapsed, and the
    index of each point's knot (the chords measured for the collapse are the fit's, when
    none repeats)."""
    knots = np.ascontiguousarray(points, dtype=float)
    z = as_complex(knots)
    deltas = z[1:] - z[:-1]
    chords = np.abs(deltas)
    if (chords > COINCIDENT_MM).all():
        return _fit(knots, z, deltas, chords), np.arange(len(knots))
    distinct, owner = collapse_coincident(knots)
    return fit_natural_spline(distinct), owner


def fit_natural_spline(points: np.ndarray) -> NaturalSpline:
    """Fit the natural spline through distinct consecutive ``points`` (K >= 1, K x 2)."""
    knots = np.ascontiguousarray(points, dtype=float)
    z = as_complex(knots)
    deltas = z[1:] - z[:-1]
    return _fit(knots, z, deltas, np.abs(deltas))


def _fit(knots: np.ndarray, z: np.ndarray, deltas: np.ndarray, h: np.ndarray) -> NaturalSpline:
    """From p0 + u(p1-p0) + h²/6·((A³-A)·m0 + (u³-u)·m1), A = 1-u, expanded in powers of u
    (m: second derivatives at the knots, zero at the ends)."""
    second = np.zeros_like(z)
    if len(z) >= 3:
        second[1:-1] = _interior_second_derivatives(deltas, h)
    m0, m1 = second[:-1], second[1:]
    h2 = h * h
    coef = np.empty((4, len(h)), dtype=complex)
    coef[0] = z[:-1]
    coef[1] = deltas - h2 / 6.0 * (2.0 * m0 + m1)
    coef[2] = h2 * m0 / 2.0
    coef[3] = h2 / 6.0 * (m1 - m0)
    return NaturalSpline(knots, np.concatenate(([0.0], np.cumsum(h))), coef,
                         1.0 / np.where(h > 0.0, h, 1.0))


def _interior_second_derivatives(deltas: np.ndarray, h: np.ndarray) -> np.ndarray:
    slopes = deltas / h
    rhs = 6.0 * (slopes[1:] - slopes[:-1])
    off = h[1:-1].copy()
    diagonal = 2.0 * (h[:-1] + h[1:])
    if len(diagonal) == 1:
        return rhs / diagonal
    # LAPACK's tridiagonal solver directly: the general wrappers cost more than the solve
    _, _, _, solution, info = dgtsv(off, diagonal, off.copy(), as_xy(rhs))
    if info != 0:
        raise ValueError(f"natural spline system is singular (LAPACK dgtsv info {info})")
    return as_complex(solution)


# Rows [1, 2u, 3u²] at u = 0, 1/4, ..., 1: the derivative's power basis at the probes.
_PROBES = np.linspace(0.0, 1.0, 5)
_PROBE_DERIVATIVE = np.stack((np.ones_like(_PROBES), 2.0 * _PROBES, 3.0 * _PROBES**2), axis=1)


def sample_spline(spline: NaturalSpline, max_step_mm: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Points along the spline at most ``max_step_mm`` apart, and each knot's index in them.

    Each segment gets samples for its estimated arc length; segments whose samples still
    end up too far apart (a bulge the estimate missed) are resampled more finely.
    """
    if spline.segments == 0:
        return spline.knots.copy(), np.zeros(len(spline.knots), dtype=int)
    # d/du of each segment at the probes: its speed by chord length, times the chord
    peak = np.abs(_PROBE_DERIVATIVE @ spline.coef[1:]).max(axis=0)
    counts = np.maximum(np.ceil(peak / (0.9 * max_step_mm)), 1).astype(int)
    while True:
        points, knot_index, gaps = _sample_counts(spline, counts)
        too_far = gaps > max_step_mm
        if not too_far.any():
            return as_xy(points), knot_index
        counts = np.where(too_far, 2 * counts, counts)


def _sample_counts(spline: NaturalSpline, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample segment i at counts[i] equal parameter steps (complex points); largest gap in
    each segment."""
    knot_index = np.concatenate(([0], np.cumsum(counts)))
    total = int(knot_index[-1])
    seg = np.repeat(np.arange(spline.segments), counts)
    u = (np.arange(total) - np.repeat(knot_index[:-1], counts)) / np.repeat(counts, counts)
    points = np.empty(total + 1, dtype=complex)
    points[:-1] = spline.evaluate_complex(seg, u)
    points[-1] = complex(*spline.knots[-1])
    step = np.abs(points[1:] - points[:-1])
    # segment i's samples are knot_index[i]..knot_index[i+1]-1, each with the step after it
    gaps = np.maximum.reduceat(step, knot_index[:-1])
    return points, knot_index, gaps


def polyline_arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline (N x 2), starting at 0."""
    if len(points) == 0:
        return np.zeros(0)
    z = as_complex(points)
    return np.concatenate(([0.0], np.cumsum(np.abs(z[1:] - z[:-1]))))
