"""Where a performance on the table lands in an engine's world: the one table-to-world scale.

Axes are :func:`fwd.motion.paths.table_to_world`'s (X = table x, Z = table y toward the
user, Y up, right-handed). fwd edits motion at **finger scale**: the character's leg is the
finger, so one table millimetre is one world millimetre and a walk across the table stays
on the table (the previews and ``fwd view`` overlay it on the contacts). Engines and
animation tools expect a person: at **human scale** the character's leg is ``human_leg_m``
(by default the clip's own leg, 0.82 m for fwd's canonical clips) and one table
millimetre is ``human_leg_m / finger_mm`` metres (10.9 mm for a 75 mm finger). The world
origin is the table's ``origin_mm`` point (by default the table's (0, 0) corner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from fwd.errors import MotionError
from fwd.motion.skeleton import Clip

Scale = Literal["human", "finger"]
SCALES: tuple[Scale, ...] = ("human", "finger")
#: BVH has no unit field: numbers per metre of each unit a BVH file may be written in
BVH_UNITS = {"m": 1.0, "cm": 100.0}


@dataclass(frozen=True)
class WorldScale:
    """How table millimetres and finger-scale clips map to the output world."""

    scale: Scale = "human"
    #: the character's leg at human scale; None = the clip's own (canonical clips: 0.82 m)
    human_leg_m: float | None = None
    #: the table point that becomes the world origin
    origin_mm: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.scale not in SCALES:
            raise MotionError(f"scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        if self.human_leg_m is not None and not (math.isfinite(self.human_leg_m) and self.human_leg_m > 0):
            raise MotionError(f"human leg length must be a positive number of metres, got {self.human_leg_m!r}")

    def leg_m(self, finger_mm: float, clip_leg_m: float) -> float:
        """The character's leg in output metres."""
        if self.scale == "finger":
            return finger_mm / 1000.0
        return self.human_leg_m if self.human_leg_m is not None else clip_leg_m

    def metres_per_mm(self, finger_mm: float, clip_leg_m: float) -> float:
        """Output metres per table millimetre."""
        return self.leg_m(finger_mm, clip_leg_m) / finger_mm

    def ground(self, xy_mm: np.ndarray, finger_mm: float, clip_leg_m: float) -> np.ndarray:
        """(N, 2) table mm -> (N, 2) output ground-plane (X, Z) metres."""
        shifted = np.asarray(xy_mm, dtype=float) - np.asarray(self.origin_mm, dtype=float)
        return shifted * self.metres_per_mm(finger_mm, clip_leg_m)

    def clip(self, finger_clip: Clip, finger_mm: float, clip_leg_m: float) -> Clip:
        """A finger-scale clip (table world, metres) in the output world."""
        factor = self.metres_per_mm(finger_mm, clip_leg_m) * 1000.0
        out = finger_clip.scaled(factor)
        origin = np.asarray(self.origin_mm, dtype=float) * self.metres_per_mm(finger_mm, clip_leg_m)
        out.positions[:, 0, 0] -= origin[0]
        out.positions[:, 0, 2] -= origin[1]
        return out

    def describe(self, finger_mm: float, clip_leg_m: float) -> dict[str, Any]:
        """What a reader needs to place the output back on the table."""
        return {
            "scale": self.scale,
            "leg_m": self.leg_m(finger_mm, clip_leg_m),
            "finger_mm": finger_mm,
            "metres_per_table_mm": self.metres_per_mm(finger_mm, clip_leg_m),
            "origin_mm": list(self.origin_mm),
        }
