"""Closest Points of Approach (Appendix A, Algorithm 1), vectorised over consecutive pairs.

For footprints p, q with lateral directions u, v of equal length, the projected positions are
p + t·u and q + t·v for the t that brings them closest. The minimiser of
||(p − q) + t(u − v)||² is t = −(p − q)·(u − v) / ||u − v||²; the paper prints it without the
minus sign, which moves both points outward (measured on mocap footfalls), so both rules
here use the minimiser.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

SignRule = Literal["paper", "antiparallel"]

# Below this ||u - v||² the two lines are parallel: every t is equally close, keep t = 0.
PARALLEL_EPS = 1e-12


def orient_pairs(p: np.ndarray, q: np.ndarray, u: np.ndarray, v: np.ndarray, rule: SignRule) -> np.ndarray:
    """Return u, negated per pair as the sign rule says, so the approach lies between p and q.

    ``paper``: negate u when sgn(u·(p−q)) = sgn(v·(p−q)) (Algorithm 1, line 1). It picks the
    wrong case when the lateral gap is small against step length × sin(half the turn per
    step). ``antiparallel``: negate u when u·v > 0, so u and v always point at each other's side.
    """
    if rule == "paper":
        d = p - q
        flip = np.sign(np.einsum("ij,ij->i", u, d)) == np.sign(np.einsum("ij,ij->i", v, d))
    elif rule == "antiparallel":
        flip = np.einsum("ij,ij->i", u, v) > 0.0
    else:
        raise ValueError(f"unknown CPA sign rule {rule!r}")
    return np.where(flip[:, None], -u, u)


def closest_points(p: np.ndarray, q: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Projected positions p + t·u and q + t·v for each pair (rows), u already oriented."""
    w = u - v
    ww = np.einsum("ij,ij->i", w, w)
    dw = np.einsum("ij,ij->i", p - q, w)
    safe = ww > PARALLEL_EPS
    t = np.where(safe, -dw / np.where(safe, ww, 1.0), 0.0)
    return p + t[:, None] * u, q + t[:, None] * v


def project_footprints(
    positions: np.ndarray, lateral: np.ndarray, fixed: np.ndarray, rule: SignRule
) -> np.ndarray:
    """Project every footprint onto the path: CPA per consecutive pair, interior ones averaged.

    ``fixed`` footprints (merged double stances) stay where they are; their partners keep the
    symmetric CPA estimate (moving a partner the whole way to the fixed point's lateral
    level lets an end footprint slide along the path from one iteration to the next).
    """
    p, q = positions[:-1], positions[1:]
    v = lateral[1:]
    u = orient_pairs(p, q, lateral[:-1], v, rule)
    first, second = closest_points(p, q, u, v)
    sums = np.zeros_like(positions)
    counts = np.zeros(len(positions))
    sums[:-1] += first
    sums[1:] += second
    counts[:-1] += 1.0
    counts[1:] += 1.0
    projected = sums / counts[:, None]
    projected[fixed] = positions[fixed]
    return projected
