"""Analytic two-bone leg IK, vectorised over frames.

The knee bends in the plane it already bends in (the source pose's knee direction is kept),
then the whole leg swings about the hip so the ankle lands on the target.
"""

from __future__ import annotations

import numpy as np

from fwd.motion import quat
from fwd.motion.skeleton import Clip, Leg

MAX_REACH = 0.9995  # of the straight leg: avoids the knee snapping at full extension


def _angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    un = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    vn = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    return np.arccos(np.clip(np.sum(un * vn, axis=-1), -1.0, 1.0))


def _bend_axis(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, hip_rot: np.ndarray) -> np.ndarray:
    axis = np.cross(ankle - hip, knee - hip)
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    # a straight leg has no bend plane: fall back to the hip's own sideways axis
    fallback = quat.rotate(hip_rot, np.broadcast_to(np.array([1.0, 0.0, 0.0]), hip.shape))
    return np.where(norm > 1e-6, axis / np.maximum(norm, 1e-12), fallback)


def solve_leg(
    clip: Clip,
    leg: Leg,
    global_rot: np.ndarray,
    global_pos: np.ndarray,
    target_ankle: np.ndarray,
    target_foot_rot: np.ndarray,
    frames: np.ndarray,
) -> None:
    """Set hip, knee and ankle local rotations of ``frames`` so the ankle reaches
    ``target_ankle`` (len(frames), 3) with global foot rotation ``target_foot_rot``.
    ``global_rot``/``global_pos`` are the clip's current FK results; ``clip`` is edited in place."""
    if len(frames) == 0:
        return
    parents = clip.skeleton.parents
    h, k, a = global_pos[frames, leg.hip], global_pos[frames, leg.knee], global_pos[frames, leg.ankle]
    hip_rot, knee_rot = global_rot[frames, leg.hip], global_rot[frames, leg.knee]
    thigh = np.linalg.norm(k - h, axis=-1)
    shin = np.linalg.norm(a - k, axis=-1)
    want = np.clip(np.linalg.norm(target_ankle - h, axis=-1), 1e-9, MAX_REACH * (thigh + shin))
    want = np.maximum(want, np.abs(thigh - shin) + 1e-9)

    hip_angle_now = _angle_between(a - h, k - h)
    knee_angle_now = _angle_between(h - k, a - k)
    hip_angle = np.arccos(np.clip((shin**2 - thigh**2 - want**2) / (-2.0 * thigh * want), -1.0, 1.0))
    knee_angle = np.arccos(np.clip((want**2 - thigh**2 - shin**2) / (-2.0 * thigh * shin), -1.0, 1.0))

    axis = _bend_axis(h, k, a, hip_rot)
    r_hip = quat.from_axis_angle(axis, hip_angle - hip_angle_now)
    r_knee = quat.from_axis_angle(axis, knee_angle - knee_angle_now)
    new_ankle = h + quat.rotate(r_hip, (k - h) + quat.rotate(r_knee, a - k))
    r_swing = quat.between(new_ankle - h, target_ankle - h)

    hip_global = quat.multiply(r_swing, quat.multiply(r_hip, hip_rot))
    knee_global = quat.multiply(r_swing, quat.multiply(r_hip, quat.multiply(r_knee, knee_rot)))
    hip_parent = global_rot[frames, parents[leg.hip]]
    clip.rotations[frames, leg.hip] = quat.multiply(quat.conjugate(hip_parent), hip_global)
    # the knee's parent may be an intermediate joint between hip and knee: keep it rigid
    between = quat.multiply(quat.conjugate(hip_rot), global_rot[frames, parents[leg.knee]])
    knee_parent = quat.multiply(hip_global, between)
    clip.rotations[frames, leg.knee] = quat.multiply(quat.conjugate(knee_parent), knee_global)
    ankle_parent_old = global_rot[frames, parents[leg.ankle]]
    chain = quat.multiply(quat.conjugate(knee_rot), ankle_parent_old)
    ankle_parent = quat.multiply(knee_global, chain)
    clip.rotations[frames, leg.ankle] = quat.normalize(
        quat.multiply(quat.conjugate(ankle_parent), target_foot_rot)
    )
