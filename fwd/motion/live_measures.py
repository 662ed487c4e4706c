"""How well a stream of live poses moves: the figures the live character is held to.

Shared by ``bench/live_latency.py`` and the tests, over the poses as published (table mm,
z up, at finger scale; local joint rotations in skeleton order):

- a footprint is *planted* on from the first pose with a foot within 0.25 finger lengths of
  it, lower than 0.05 finger lengths and slower than the corpus contact rule's speed;
- *skate* is :func:`fwd.motion.metrics.stance_slides` of the poses at human scale, the
  measure the corpus motion capture gets;
- *joint speed* is :func:`fwd.motion.metrics.joint_speeds` between consecutive poses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fwd.motion import quat
from fwd.motion.contacts import CONTACT_SPEED_LEG, ClipGeometry
from fwd.motion.metrics import stance_slides
from fwd.motion.skeleton import Clip, Skeleton

PLANTED_DISTANCE_FL = 0.25
PLANTED_HEIGHT_FL = 0.05


def first_planted(t: np.ndarray, frame: np.ndarray, feet: np.ndarray, x: float, y: float, t_down: float,
                  finger_mm: float, wait_s: float) -> int | None:
    """Index of the first pose from ``t_down`` to ``t_down + wait_s`` with a foot planted on
    the footprint at (x, y); ``t`` (N,) stream times, ``frame`` (N,) frame numbers, ``feet``
    (N, 2, 3) left and right foot. None: never within the wait."""
    if len(t) < 2:
        return None
    dt = np.maximum(np.diff(t), 1e-9)
    speed = np.r_[np.zeros((1, 2)), np.linalg.norm(np.diff(feet, axis=0), axis=2) / dt[:, None]]
    consecutive = np.r_[False, np.diff(frame) == 1]  # a speed needs the pose before
    near = np.hypot(feet[..., 0] - x, feet[..., 1] - y) < PLANTED_DISTANCE_FL * finger_mm
    low = feet[..., 2] < PLANTED_HEIGHT_FL * finger_mm
    still = (speed < CONTACT_SPEED_LEG * finger_mm) & consecutive[:, None]
    window = (t >= t_down - 1e-6) & (t <= t_down + wait_s)
    hits = np.flatnonzero(np.any(near & low & still, axis=1) & window)
    return int(hits[0]) if len(hits) else None


def pose_clip(skeleton: dict[str, Any], root_mm: np.ndarray, joints: np.ndarray, fps: float) -> Clip:
    """The poses as a clip of the skeleton message's skeleton (metres at finger scale)."""
    names = tuple(skeleton["joints"])
    parents = tuple(skeleton["parents"])
    ends = tuple(skeleton["end_sites"])
    channels = tuple(("xposition", "yposition", "zposition", "zrotation", "xrotation", "yrotation") if p < 0
                     else (() if e else ("zrotation", "xrotation", "yrotation")) for p, e in zip(parents, ends))
    offsets = np.asarray(skeleton["offsets"], dtype=float) / 1000.0
    frames = len(root_mm)
    positions = np.broadcast_to(offsets, (frames, len(names), 3)).copy()
    positions[:, 0] = np.asarray(root_mm)[:, [0, 2, 1]] / 1000.0  # table mm, z up -> world m, Y up
    return Clip(Skeleton(names, parents, offsets, channels, ends), fps, quat.normalize(np.asarray(joints)), positions)


def stance_skate_cm(skeleton: dict[str, Any], root_mm: np.ndarray, joints: np.ndarray, fps: float) -> np.ndarray:
    """Foot skate of each stance of the poses, centimetres at human scale."""
    clip = pose_clip(skeleton, root_mm, joints, fps)
    return stance_slides(ClipGeometry.of(clip)) / float(skeleton["scale_factor"]) * 100.0
