"""Live editing: an animation that grows step by step along a growing path (the paper's
conclusion: frames streamed while the performance is still going).

Each call re-edits the whole path so far (editing is cheap: tens of ms) and releases only
the frames that lie at least ``settle_leg`` leg lengths behind the path's current end, so
later footprints no longer change them; ``finish`` releases the rest. Frames already
released are never revised.
"""

from __future__ import annotations

import numpy as np

from fwd.errors import MotionError
from fwd.motion.animation import Animation
from fwd.motion.edit import animate_along_path
from fwd.motion.gaits import CYCLIC_TYPES, LOCOMOTION_TYPES
from fwd.motion.skeleton import Clip

SETTLE_LEG = 1.5  # target smoothing (3 sigma) and replant blending reach less far back


class LiveAnimator:
    def __init__(self, locomotion_type: str, finger_mm: float, clip: Clip | None = None,
                 settle_leg: float = SETTLE_LEG) -> None:
        if locomotion_type not in LOCOMOTION_TYPES:
            raise MotionError(f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}")
        self.locomotion_type = locomotion_type
        self.finger_mm = finger_mm
        self.clip = clip
        self.settle_mm = settle_leg * finger_mm
        self.released = 0
        self.latest: Animation | None = None

    def extend(self, path_xy_mm: np.ndarray) -> Clip | None:
        """New settled frames for the path so far, or None (too short yet, or a jump, which
        is placed whole when the performance ends)."""
        if self.locomotion_type not in CYCLIC_TYPES:
            return None
        try:
            animation = animate_along_path(path_xy_mm, self.locomotion_type, self.finger_mm, clip=self.clip)
        except MotionError as exc:
            if "shorter than one step" in str(exc):
                return None
            raise
        self.latest = animation
        arc_mm = np.asarray(animation.clip.meta["path_arc"]) * 1000.0
        length_mm = float(np.sum(np.linalg.norm(np.diff(np.asarray(path_xy_mm, float), axis=0), axis=1)))
        settled = int(np.searchsorted(arc_mm, length_mm - self.settle_mm))
        return self._release(animation.clip, settled)

    def finish(self, path_xy_mm: np.ndarray) -> Clip | None:
        """Every frame not yet released, edited along the final path."""
        animation = animate_along_path(path_xy_mm, self.locomotion_type, self.finger_mm, clip=self.clip)
        self.latest = animation
        return self._release(animation.clip, animation.clip.frame_count)

    def _release(self, clip: Clip, upto: int) -> Clip | None:
        if upto <= self.released:
            return None
        chunk = clip.frames(self.released, upto)
        chunk.meta.pop("path_arc", None)
        chunk.meta["first_frame"] = self.released
        self.released = upto
        return chunk
