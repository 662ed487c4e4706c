"""Nearest points on a spline, searched either everywhere or in a window of segments."""

from __future__ import annotations

import numpy as np

from fwd.analysis.spline import NaturalSpline

# Samples per segment for the coarse search; a parabola through the best three refines it.
SAMPLES_PER_SEGMENT = 8


def nearest_parameters(
    spline: NaturalSpline, points: np.ndarray, windows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Segment index and local parameter u of the point of ``spline`` nearest each point.

    ``windows`` (M x 2, inclusive segment ranges) restricts each search to its own stretch of
    path; None searches the whole spline (the literal reading of Appendix A).
    """
    u = np.linspace(0.0, 1.0, SAMPLES_PER_SEGMENT + 1)
    if windows is None:
        segs = np.arange(spline.segments)[None, :]
        segs = np.broadcast_to(segs, (len(points), spline.segments))
    else:
        width = int((windows[:, 1] - windows[:, 0]).max()) + 1
        segs = np.minimum(windows[:, 0:1] + np.arange(width)[None, :], windows[:, 1:2])
    seg_grid = np.repeat(segs, len(u), axis=1)  # (M, S)
    u_grid = np.broadcast_to(np.tile(u, segs.shape[1]), seg_grid.shape)
    if windows is None:
        samples = spline.evaluate(seg_grid[0], u_grid[0])[None, :, :]
    else:
        samples = spline.evaluate(seg_grid, u_grid)  # (M, S, 2)
    d2 = ((points[:, None, :] - samples) ** 2).sum(axis=2)
    best = np.argmin(d2, axis=1)
    rows = np.arange(len(points))
    seg = seg_grid[rows, best]
    local = u_grid[rows, best] + _parabolic_offset(d2, best, seg_grid) / SAMPLES_PER_SEGMENT
    return seg, np.clip(local, 0.0, 1.0)


def _parabolic_offset(d2: np.ndarray, best: np.ndarray, seg_grid: np.ndarray) -> np.ndarray:
    """Sub-sample offset (in samples, within [-0.5, 0.5]) of the minimum through 3 samples."""
    rows = np.arange(len(best))
    last = d2.shape[1] - 1
    left = np.clip(best - 1, 0, last)
    right = np.clip(best + 1, 0, last)
    same = seg_grid[rows, best]
    inside = (left < best) & (right > best) & (seg_grid[rows, left] == same) & (seg_grid[rows, right] == same)
    f0, f1, f2 = d2[rows, left], d2[rows, best], d2[rows, right]
    with np.errstate(invalid="ignore", divide="ignore"):
        denom = f0 - 2.0 * f1 + f2
        offset = np.where(denom > 0.0, 0.5 * (f0 - f2) / denom, 0.0)
    offset = np.where(inside & np.isfinite(offset), offset, 0.0)
    return np.clip(offset, -0.5, 0.5)


def unit_normals(spline: NaturalSpline, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Left normals (tangent turned +90 degrees) at the given spline parameters."""
    tangent = spline.evaluate(seg, u, order=1)
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    tangent = tangent / np.where(length > 0.0, length, 1.0)
    return np.stack((-tangent[:, 1], tangent[:, 0]), axis=1)
