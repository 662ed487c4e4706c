"""Repeating a gait cycle: each repetition continues where the previous one ended (root
position and heading carried over), with the pose mismatch at the seam spread over the
cycle so the loop has no jump."""

from __future__ import annotations

import numpy as np

from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.contacts import ClipGeometry
from fwd.motion.paths import rotate_ground
from fwd.motion.skeleton import Clip


def cycle_clip(clip: Clip, start: int, stop: int, repeats: int) -> Clip:
    """``repeats`` copies of frames [start, stop); frame ``stop`` is where the next copy starts."""
    if not (0 <= start < stop < clip.frame_count):
        raise MotionError(
            f"loop range [{start}, {stop}) must lie inside the clip's {clip.frame_count} frames "
            "with frame 'stop' present"
        )
    if repeats < 1:
        raise MotionError("a clip must be repeated at least once")
    geometry = ClipGeometry.of(clip)
    facing = geometry.facing()
    turn = float(facing[stop] - facing[start])
    root_start = clip.positions[start, 0, [0, 2]]
    root_stop = clip.positions[stop, 0, [0, 2]]

    length = stop - start
    rotations = clip.rotations[start:stop].copy()
    positions = clip.positions[start:stop].copy()
    ramp = np.arange(length) / length
    # seam fix: frame `stop` (seen from `start`'s ground frame) should equal frame `start`
    target_root = quat.multiply(quat.yaw(turn), clip.rotations[start, 0])
    residual = np.concatenate(
        [
            quat.multiply(target_root, quat.conjugate(clip.rotations[stop, 0]))[None],
            quat.multiply(clip.rotations[start, 1:], quat.conjugate(clip.rotations[stop, 1:])),
        ]
    )
    correction = quat.slerp(quat.identity((length, clip.skeleton.joint_count)),
                            np.broadcast_to(residual, rotations.shape), np.repeat(ramp[:, None], residual.shape[0], 1))
    rotations = quat.normalize(quat.multiply(correction, rotations))
    local_fix = clip.positions[start, 1:] - clip.positions[stop, 1:]
    positions[:, 1:] += ramp[:, None, None] * local_fix[None]
    positions[:, 0, 1] += ramp * (clip.positions[start, 0, 1] - clip.positions[stop, 0, 1])
    # ramping the root yaw residual rotates the later frames slightly; the root path stays

    out_rot, out_pos = [], []
    offset, heading = np.zeros(2), 0.0
    for _ in range(repeats):
        rot = rotations.copy()
        pos = positions.copy()
        rot[:, 0] = quat.multiply(quat.yaw(heading), rot[:, 0])
        ground = rotate_ground(pos[:, 0, [0, 2]] - root_start, heading) + root_start + offset
        pos[:, 0, 0], pos[:, 0, 2] = ground[:, 0], ground[:, 1]
        out_rot.append(rot)
        out_pos.append(pos)
        step = rotate_ground(root_stop - root_start, heading)
        offset = offset + step
        heading += turn
    result = clip.copy(rotations=np.concatenate(out_rot), positions=np.concatenate(out_pos))
    result.meta["cycle_frames"] = length
    return result
