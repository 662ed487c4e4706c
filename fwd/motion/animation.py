"""An edited animation: the clip in the animation world plus what it was made from, its
BVH and JSON forms and its quality figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fwd.model import Footprint
from fwd.motion.bvh import write_bvh
from fwd.motion.contacts import ClipGeometry, foot_contacts, stances
from fwd.motion.metrics import (
    body_path_arc,
    distance_to_polyline,
    stance_slides,
    stride_lengths,
    stride_lengths_along_path,
)
from fwd.motion.paths import table_to_world
from fwd.motion.skeleton import Clip
from fwd.motion.world import BVH_UNITS, WorldScale

JSON_DECIMALS = 6


@dataclass
class Animation:
    """``clip`` is in metres of the table world (X = table x, Z = table y, Y up) at finger
    scale (leg = finger); ``scale`` = animation metres per metre of the source clip. The
    BVH and JSON forms are in the output world of a :class:`WorldScale` (human by default)."""

    clip: Clip
    path_xy_mm: np.ndarray
    footprints: tuple[Footprint, ...]
    locomotion_type: str
    scale: float
    human_leg_m: float
    _geometry: ClipGeometry | None = field(default=None, repr=False)

    @property
    def geometry(self) -> ClipGeometry:
        if self._geometry is None:
            self._geometry = ClipGeometry.of(self.clip)
        return self._geometry

    @property
    def finger_mm(self) -> float:
        return self.scale * self.human_leg_m * 1000.0

    def world_clip(self, world: WorldScale = WorldScale()) -> Clip:
        """The clip in ``world`` (metres)."""
        return world.clip(self.clip, self.finger_mm, self.human_leg_m)

    def to_bvh(self, world: WorldScale = WorldScale(), unit: str = "m") -> str:
        if unit not in BVH_UNITS:
            raise ValueError(f"BVH unit must be one of {', '.join(BVH_UNITS)}, got {unit!r}")
        return write_bvh(self.world_clip(world).scaled(BVH_UNITS[unit]))

    def to_json(self, world: WorldScale = WorldScale()) -> dict[str, Any]:
        clip = self.world_clip(world)
        sk = clip.skeleton
        r = JSON_DECIMALS
        root = np.round(clip.positions[:, 0], r) + 0.0
        rotations = np.round(clip.rotations, r) + 0.0
        mapping = world.describe(self.finger_mm, self.human_leg_m)
        return {
            "format": "fwd-animation",
            "version": 1,
            "locomotion_type": self.locomotion_type,
            "units": "m",
            "up_axis": "Y",
            "quaternion_order": "wxyz",
            **mapping,
            "axis_mapping": "X = (table x - origin x) * metres_per_table_mm, "
            "Z = (table y - origin y) * metres_per_table_mm (toward the user), Y up",
            "skeleton": {
                "joints": list(sk.names),
                "parents": list(sk.parents),
                "offsets": (np.round(sk.offsets, r) + 0.0).tolist(),
                "end_sites": list(sk.end_sites),
            },
            "fps": clip.fps,
            "frames": [
                {"root_position": root[f].tolist(), "rotations": rotations[f].tolist()}
                for f in range(clip.frame_count)
            ],
        }

    def summary(self) -> dict[str, Any]:
        """Frame count, duration and quality: path adherence and foot skate."""
        g = self.geometry
        human = self.human_leg_m / g.leg  # animation metres -> source (human) metres
        path = table_to_world(self.path_xy_mm)
        deviation = distance_to_polyline(g.root_xz(), path)
        found = stances(foot_contacts(g))
        slides = stance_slides(g, found) * human
        chords = stride_lengths(g, found) * human
        arc = self.clip.meta.get("path_arc")
        if arc is None or len(arc) != self.clip.frame_count:
            window = int(self.clip.meta.get("cycle_frames") or round(self.clip.fps))
            arc = body_path_arc(g.root_xz(), window)
        strides = stride_lengths_along_path(g, np.asarray(arc), found) * human
        return {
            "frames": self.clip.frame_count,
            "fps": self.clip.fps,
            "duration_s": self.clip.duration,
            "leg_mm": g.leg * 1000.0,
            "scale": self.scale,
            "path_adherence": {
                "mean_mm": float(deviation.mean() * 1000.0),
                "max_mm": float(deviation.max() * 1000.0),
                "mean_leg": float(deviation.mean() / g.leg),
                "max_leg": float(deviation.max() / g.leg),
            },
            "foot_skate": {
                "stances": int(len(slides)),
                "mean_cm_human": float(slides.mean() * 100.0) if len(slides) else 0.0,
                "max_cm_human": float(slides.max() * 100.0) if len(slides) else 0.0,
                "human_leg_m": self.human_leg_m,
            },
            "stride_m_human": float(strides.mean()) if len(strides) else None,
            "stride_chord_m_human": float(chords.mean()) if len(chords) else None,
        }
