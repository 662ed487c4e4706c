"""Ground paths: table-to-world axis mapping, arc-length curves and handle placement.

Axis mapping: table millimetres (x right, y toward the user, seen from above) map to the
animation's BVH ground plane in metres as X = x / 1000, Z = y / 1000, Y up. Seen from
above (+Y), BVH +X is right and +Z toward the user, so the mapping neither mirrors nor
rotates: a character walking up the table (toward -y) walks toward -Z.
Headings are angles about +Y: 0 faces +Z, positive turns toward +X.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from fwd.errors import MotionError


def table_to_world(xy_mm: np.ndarray) -> np.ndarray:
    """(N, 2) table mm -> (N, 2) ground-plane (X, Z) metres."""
    return np.asarray(xy_mm, dtype=float) / 1000.0


def heading_of(vectors: np.ndarray) -> np.ndarray:
    """Heading angle of ground vectors (..., 2) given as (x, z)."""
    return np.arctan2(vectors[..., 0], vectors[..., 1])


def rotate_ground(vectors: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate ground vectors (..., 2) about +Y by ``angle`` (same sense as quat.yaw)."""
    c, s = np.cos(angle), np.sin(angle)
    x, z = vectors[..., 0], vectors[..., 1]
    return np.stack([x * c + z * s, -x * s + z * c], axis=-1)


class GroundCurve:
    """A polyline resampled by arc length and lightly smoothed; evaluated at any arc
    length, extended straight along its end tangents beyond either end."""

    def __init__(
        self, points: np.ndarray, spacing: float, smoothing: float = 0.0, hairpin_radius: float = 0.0
    ) -> None:
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or len(points) == 0:
            raise MotionError(f"a path must be an (N, 2) array of points, got shape {points.shape}")
        if not np.all(np.isfinite(points)):
            raise MotionError("path has non-finite coordinates")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-12])
        points = points[keep]
        self.raw = points
        self.hairpins = 0
        if len(points) == 1:
            self.samples = points.copy()
            self.arc = np.zeros(1)
            self.length = 0.0
            return
        samples = _resample(points, spacing)
        if smoothing > 0 and len(samples) > 3:
            samples = _smooth(samples, smoothing / spacing)
        if hairpin_radius > 0 and len(samples) > 3:
            samples, self.hairpins = _open_hairpins(samples, spacing, hairpin_radius)
            if self.hairpins and smoothing > 0:
                samples = _smooth(_resample(samples, spacing), smoothing / spacing)
        seg = np.linalg.norm(np.diff(samples, axis=0), axis=1)
        self.samples = samples
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.arc[-1])

    def _end_directions(self) -> tuple[np.ndarray, np.ndarray]:
        if len(self.samples) < 2:
            default = np.array([0.0, -1.0])  # away from the user, up the table
            return default, default
        first = self.samples[min(2, len(self.samples) - 1)] - self.samples[0]
        last = self.samples[-1] - self.samples[max(0, len(self.samples) - 3)]
        return first / np.linalg.norm(first), last / np.linalg.norm(last)

    def point(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        start_dir, end_dir = self._end_directions()
        if len(self.samples) == 1:
            return self.samples[0] + s[..., None] * start_dir
        inside = np.stack([np.interp(s, self.arc, self.samples[:, i]) for i in (0, 1)], axis=-1)
        before = self.samples[0] + np.minimum(s, 0.0)[..., None] * start_dir
        after = self.samples[-1] + np.maximum(s - self.length, 0.0)[..., None] * end_dir
        return np.where((s < 0)[..., None], before, np.where((s > self.length)[..., None], after, inside))

    def heading(self, s: np.ndarray) -> np.ndarray:
        """Unwrapped tangent heading at arc lengths ``s``."""
        s = np.asarray(s, dtype=float)
        start_dir, end_dir = self._end_directions()
        if len(self.samples) < 2:
            return np.full(np.shape(s), float(heading_of(start_dir)))
        tangents = np.gradient(self.samples, axis=0)
        angles = np.unwrap(heading_of(tangents))
        return np.interp(s, self.arc, angles)


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(seg)])
    count = max(2, int(np.ceil(cumulative[-1] / spacing)) + 1)
    s = np.linspace(0.0, cumulative[-1], count)
    return np.stack([np.interp(s, cumulative, points[:, i]) for i in (0, 1)], axis=1)


def _smooth(samples: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing (sigma in samples) that keeps both end points and directions."""
    pad = int(np.ceil(3 * sigma)) + 1
    start_dir = samples[1] - samples[0]
    end_dir = samples[-1] - samples[-2]
    before = samples[0] - start_dir * np.arange(pad, 0, -1)[:, None]
    after = samples[-1] + end_dir * np.arange(1, pad + 1)[:, None]
    padded = np.concatenate([before, samples, after])
    smoothed = gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[pad:-pad]
    smoothed[0], smoothed[-1] = samples[0], samples[-1]
    return smoothed


HAIRPIN_TURN = np.radians(150.0)


def _has_hairpin(samples: np.ndarray, spacing: float, radius: float) -> bool:
    """Does the path reverse within less than a half circle of ``radius``?"""
    heading = np.unwrap(heading_of(np.gradient(samples, axis=0)))
    half = max(1, int(round(np.pi * radius / spacing / 2)))
    n = len(samples)
    lo, hi = np.clip(np.arange(n) - half, 0, n - 1), np.clip(np.arange(n) + half, 0, n - 1)
    return bool(np.any(np.abs(heading[hi] - heading[lo]) > HAIRPIN_TURN))


def _open_hairpins(samples: np.ndarray, spacing: float, radius: float) -> tuple[np.ndarray, int]:
    """A path that reverses more tightly than a walker can turn (a turn on the spot, a
    reversal corner) is replaced by the track of a follower that steers toward the path's
    direction, corrected for its sideways distance from the path, turning no tighter than
    ``radius``: it follows the path where it can and swings round a loop of about that
    radius where the path doubles back."""
    if not _has_hairpin(samples, spacing, radius):
        return samples, 0
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))])
    tangent_heading = np.unwrap(heading_of(np.gradient(samples, axis=0)))
    total = arc[-1]
    gain = 1.0 / (2.0 * radius)  # sideways error of 2 radii asks for 45 degrees back
    max_turn = spacing / radius
    position = samples[0].copy()
    heading = float(tangent_heading[0])
    progress = 0.0
    track = [position.copy()]
    for _ in range(int(4 * total / spacing) + 200):
        # look only ahead: where the path doubles back, the way in lies under the way out
        window = np.flatnonzero((arc >= progress) & (arc <= progress + 3.0 * radius))
        nearest = int(window[np.argmin(np.linalg.norm(samples[window] - position, axis=1))])
        progress = max(progress, float(arc[nearest]))
        if progress >= total - spacing:
            break
        along = int(np.searchsorted(arc, progress).clip(0, len(arc) - 1))
        direction = tangent_heading[along]
        offset = position - samples[along]
        # signed sideways distance: positive when the follower is to the path's +heading side
        side = float(offset[0] * np.cos(direction) - offset[1] * np.sin(direction))
        wanted = direction - np.arctan(gain * side)
        error = float(np.angle(np.exp(1j * (wanted - heading))))
        if abs(error) > np.pi - 1e-3:
            error = np.pi  # straight behind: turn left
        heading += float(np.clip(error, -max_turn, max_turn))
        position = position + spacing * np.array([np.sin(heading), np.cos(heading)])
        track.append(position.copy())
    else:
        return samples, 0  # the follower did not get round: keep the path as it is
    return np.asarray(track), 1
