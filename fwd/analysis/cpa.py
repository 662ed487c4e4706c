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

    ``fixed`` footprints (merged double stances) stay where they are; the partner of a fixed
    footprint moves along its lateral direction to the fixed point's lateral level.
    """
    p, q = positions[:-1], positions[1:]
    v = lateral[1:]
    u = orient_pairs(p, q, lateral[:-1], v, rule)
    first, second = closest_points(p, q, u, v)
    fixed_p, fixed_q = fixed[:-1], fixed[1:]
    first, second = _hold_fixed(p, q, u, v, first, second, fixed_p, fixed_q)
    sums = np.zeros_like(positions)
    counts = np.zeros(len(positions))
    sums[:-1] += first
    sums[1:] += second
    counts[:-1] += 1.0
    counts[1:] += 1.0
    projected = sums / counts[:, None]
    projected[fixed] = positions[fixed]
    return projected


def _hold_fixed(
    p: np.ndarray,
    q: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    fixed_p: np.ndarray,
    fixed_q: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """With one end of a pair fixed, only the other moves: to the fixed end's lateral level."""
    if not (fixed_p.any() or fixed_q.any()):
        return first, second
    first, second = first.copy(), second.copy()
    only_p = fixed_p & ~fixed_q
    only_q = fixed_q & ~fixed_p
    both = fixed_p & fixed_q
    t_q = np.einsum("ij,ij->i", p - q, v) / np.maximum(np.einsum("ij,ij->i", v, v), PARALLEL_EPS)
    t_p = np.einsum("ij,ij->i", q - p, u) / np.maximum(np.einsum("ij,ij->i", u, u), PARALLEL_EPS)
    first[only_p] = p[only_p]
    second[only_p] = q[only_p] + t_q[only_p, None] * v[only_p]
    second[only_q] = q[only_q]
    first[only_q] = p[only_q] + t_p[only_q, None] * u[only_q]
    first[both] = p[both]
    second[both] = q[both]
    return first, second
