"""Quality figures of an animation: path adherence, stride length, foot skate, joint speed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.ndimage import uniform_filter1d

from fwd.motion import quat
from fwd.motion.contacts import SIDES, ClipGeometry, Stance, foot_contacts, stances

# a marker counts as planted while within this height (leg lengths) of its floor level
# (its 3rd-percentile height over the clip, as in the contact rule): 1.5 cm for a 0.82 m
# leg; the horizontal travel of planted markers during a stance is the foot skate
PLANTED_BAND_LEG = 0.015 / 0.82


def marker_floors(markers: np.ndarray) -> np.ndarray:
    """(M,) floor level of each marker track in (F, M, 3)."""
    return np.percentile(markers[:, :, 1], 3, axis=0)


def planted(markers: np.ndarray, floors: np.ndarray, leg: float) -> np.ndarray:
    """(S, M) which markers are planted on each frame."""
    return markers[:, :, 1] < floors[None, :] + PLANTED_BAND_LEG * leg


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """(N,) distance of each 2-D point to the polyline (M, 2)."""
    if len(polyline) == 1:
        return np.linalg.norm(points - polyline[0], axis=1)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    rel = points[:, None, :] - a[None]
    t = np.clip(np.sum(rel * ab[None], axis=2) / length2[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)


def stance_slides(geometry: ClipGeometry, found: list[Stance] | None = None) -> np.ndarray:
    """Horizontal travel (clip units) of the planted marker(s) of each stance."""
    found = stances(foot_contacts(geometry)) if found is None else found
    slides = []
    floors = {side: marker_floors(geometry.markers(side)) for side in SIDES}
    for stance in found:
        markers = geometry.markers(stance.side)[stance.start : stance.stop]
        if len(markers) < 2:
            continue
        low_all = planted(markers, floors[stance.side], geometry.leg)
        worst = 0.0
        for m in range(markers.shape[1]):
            track = markers[:, m]
            low = low_all[:, m]
            both = low[1:] & low[:-1]
            steps = np.linalg.norm(np.diff(track[:, [0, 2]], axis=0), axis=1)
            worst = max(worst, float(np.sum(steps[both])))
        slides.append(worst)
    return np.asarray(slides)


def body_path_arc(root_xz: np.ndarray, window: int) -> np.ndarray:
    """(F,) distance travelled along the body's path: the root ground track with the gait's
    sway averaged out over ``window`` frames (one gait cycle)."""
    if len(root_xz) < 2:
        return np.zeros(len(root_xz))
    centre = uniform_filter1d(root_xz, size=max(1, window), axis=0, mode="nearest")
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])


def stride_lengths_along_path(
    geometry: ClipGeometry, arc: np.ndarray, found: list[Stance] | None = None
) -> np.ndarray:
    """Stride length as the distance the body travels along its path between mid-stances
    of consecutive plants of the same foot (interior stances only): on a curve the inner
    and the outer foot count the same travel, as a stride does on a straight line.
    ``arc`` (F,) is the distance along the path per frame (e.g. :func:`body_path_arc`)."""
    found = stances(foot_contacts(geometry)) if found is None else found
    n = geometry.clip.frame_count
    result = []
    for side in SIDES:
        mids = [s.middle for s in found if s.side == side and s.start > 0 and s.stop < n]
        result += [float(arc[b] - arc[a]) for a, b in zip(mids, mids[1:])]
    return np.asarray(result)


def stride_lengths(geometry: ClipGeometry, found: list[Stance] | None = None) -> np.ndarray:
    """Distances between consecutive plants of the same foot (clip units), interior stances only."""
    found = stances(foot_contacts(geometry)) if found is None else found
    n = geometry.clip.frame_count
    result = []
    for side in SIDES:
        plants = [
            geometry.markers(side)[s.middle].mean(axis=0)[[0, 2]]
            for s in found
            if s.side == side and s.start > 0 and s.stop < n
        ]
        result += [float(np.linalg.norm(b - a)) for a, b in zip(plants, plants[1:])]
    return np.asarray(result)


def joint_speeds(rotations: np.ndarray, fps: float, end_sites: Sequence[bool]) -> np.ndarray:
    """(F-1,) the fastest joint's angular speed per frame step (radians per second) of
    local rotations (F, J, 4); end sites (no rotation of their own) are left out. A
    quaternion and its negative are the same rotation and count as no motion."""
    joints = np.flatnonzero(~np.asarray(end_sites, dtype=bool))
    if len(rotations) < 2:
        return np.zeros(0)
    rel = quat.multiply(quat.conjugate(rotations[:-1, joints]), rotations[1:, joints])
    return quat.angle(rel).max(axis=1) * fps
