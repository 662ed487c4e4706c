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
    """Piecewise cubic through ``knots`` with zero second derivative at both ends.

    Segment i is c0 + c1·u + c2·u² + c3·u³ for the local parameter u in [0, 1]; derivatives
    are with respect to chord length (u·h).
    """

    knots: np.ndarray  # (K, 2) distinct consecutive knots
    params: np.ndarray  # (K,) cumulative chord length at each knot
    second: np.ndarray  # (K, 2) second derivatives at the knots
    coef: np.ndarray  # (K-1, 4, 2) power-basis coefficients per segment
    inv_h: np.ndarray  # (K-1,) 1 / chord length per segment

    @property
    def segments(self) -> int:
        return max(len(self.knots) - 1, 0)

    def evaluate(self, segment: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
        """Position (order 0), first or second derivative at local parameter ``u`` in [0, 1].

        ``segment`` and ``u`` broadcast together; the result has a trailing axis of 2.
        """
        c = self.coef[segment]
        u = np.asarray(u, dtype=float)[..., None]
        if order == 0:
            return c[..., 0, :] + u * (c[..., 1, :] + u * (c[..., 2, :] + u * c[..., 3, :]))
        scale = self.inv_h[segment][..., None]
        if order == 1:
            return (c[..., 1, :] + u * (2.0 * c[..., 2, :] + 3.0 * u * c[..., 3, :])) * scale
        if order == 2:
            return (2.0 * c[..., 2, :] + 6.0 * u * c[..., 3, :]) * (scale * scale)
        raise ValueError(f"derivative order {order} is not 0, 1 or 2")


def collapse_coincident(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop knots that repeat their predecessor; returns (distinct knots, index of each input's knot)."""
    steps = _lengths(points[1:] - points[:-1])
    keep = np.concatenate(([True], steps > COINCIDENT_MM))
    owner = np.cumsum(keep) - 1
    return points[keep], owner


def fit_distinct_spline(points: np.ndarray) -> tuple[NaturalSpline, np.ndarray]:
    """The natural spline through ``points`` with repeated knots collapsed, and the index of
    each point's knot (the chords measured for the collapse are the fit's, when none repeats)."""
    knots = np.asarray(points, dtype=float)
    if len(knots) < 2:
        return fit_natural_spline(knots), np.zeros(len(knots), dtype=int)
    deltas = knots[1:] - knots[:-1]
    chords = _lengths(deltas)
    if (chords > COINCIDENT_MM).all():
        return _fit(knots, deltas, chords), np.arange(len(knots))
    distinct, owner = collapse_coincident(knots)
    return fit_natural_spline(distinct), owner


def fit_natural_spline(points: np.ndarray) -> NaturalSpline:
    """Fit the natural spline through distinct consecutive ``points`` (K >= 1, K x 2)."""
    knots = np.asarray(points, dtype=float)
    deltas = knots[1:] - knots[:-1]
    return _fit(knots, deltas, _lengths(deltas))


def _lengths(vectors: np.ndarray) -> np.ndarray:
    """Lengths of (n, 2) vectors (np.linalg.norm's generality costs more than this sum)."""
    return np.sqrt((vectors * vectors).sum(axis=1))


def _fit(knots: np.ndarray, deltas: np.ndarray, chords: np.ndarray) -> NaturalSpline:
    params = np.concatenate(([0.0], np.cumsum(chords)))
    second = np.zeros_like(knots)
    if len(knots) >= 3:
        second[1:-1] = _interior_second_derivatives(deltas, chords)
    return NaturalSpline(knots, params, second, _power_coefficients(knots, second, chords),
                         1.0 / np.where(chords > 0.0, chords, 1.0))


def _power_coefficients(knots: np.ndarray, second: np.ndarray, h: np.ndarray) -> np.ndarray:
    """From p0 + u(p1-p0) + h²/6·((A³-A)·m0 + (u³-u)·m1), A = 1-u, expanded in powers of u."""
    p0, p1 = knots[:-1], knots[1:]
    m0, m1 = second[:-1], second[1:]
    h2 = (h * h)[:, None]
    coef = np.empty((len(h), 4, 2))
    coef[:, 0] = p0
    coef[:, 1] = (p1 - p0) - h2 / 6.0 * (2.0 * m0 + m1)
    coef[:, 2] = h2 * m0 / 2.0
    coef[:, 3] = h2 / 6.0 * (m1 - m0)
    return coef


def _interior_second_derivatives(deltas: np.ndarray, h: np.ndarray) -> np.ndarray:
    slopes = deltas / h[:, None]
    rhs = 6.0 * (slopes[1:] - slopes[:-1])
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
    # d/du of each segment at the probes (its speed by chord length, times the chord)
    velocity = _PROBE_DERIVATIVE @ spline.coef[:, 1:, :]
    peak = np.sqrt((velocity * velocity).sum(axis=2).max(axis=1))
    counts = np.maximum(np.ceil(peak / (0.9 * max_step_mm)), 1).astype(int)
    while True:
        points, knot_index, gaps = _sample_counts(spline, counts)
        too_far = gaps > max_step_mm
        if not too_far.any():
            return points, knot_index
        counts = np.where(too_far, 2 * counts, counts)


# Rows [1, 2u, 3u²] at u = 0, 1/4, ..., 1: the derivative's power basis at the probes.
_PROBES = np.linspace(0.0, 1.0, 5)
_PROBE_DERIVATIVE = np.stack((np.ones_like(_PROBES), 2.0 * _PROBES, 3.0 * _PROBES**2), axis=1)


def _sample_counts(spline: NaturalSpline, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample segment i at counts[i] equal parameter steps; largest gap in each segment."""
    knot_index = np.concatenate(([0], np.cumsum(counts)))
    total = int(knot_index[-1])
    seg = np.repeat(np.arange(spline.segments), counts)
    u = ((np.arange(total) - knot_index[seg]) / counts[seg])[:, None]
    c = spline.coef[seg]
    points = np.empty((total + 1, 2))
    points[:-1] = c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * c[:, 3]))
    points[-1] = spline.knots[-1]
    step = _lengths(points[1:] - points[:-1])
    # segment i's samples are knot_index[i]..knot_index[i+1]-1, each with the step after it
    gaps = np.maximum.reduceat(step, knot_index[:-1])
    return points, knot_index, gaps


def polyline_arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline, starting at 0."""
    if len(points) == 0:
        return np.zeros(0)
    return np.concatenate(([0.0], np.cumsum(_lengths(points[1:] - points[:-1]))))
