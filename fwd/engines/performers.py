"""The live characters under way, from the daemon's ``skeleton`` / ``pose`` / ``performance``
messages: each one's skeleton in the output world, and which one an engine follows.

Poses carry table millimetres at finger scale (z up, as contacts); engines get the
configured world (:class:`fwd.motion.world.WorldScale`, human scale by default), so every
character keeps the metres per table millimetre its skeleton implies.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from fwd.errors import MotionError
from fwd.motion.skeleton import Skeleton, leg_length
from fwd.motion.world import WorldScale

Selection = Literal["first", "latest"]
SELECTIONS: tuple[Selection, ...] = ("first", "latest")
Key = tuple[str, int]  # (device, performance)


def heading(w: float, x: float, y: float, z: float) -> float:
    """Heading (radians about +Y, 0 = +Z) of the forward (+Z) direction of rotation (w, x, y, z)."""
    return math.atan2(2.0 * (x * z + w * y), 1.0 - 2.0 * (x * x + y * y))


@dataclass
class Character:
    device: str
    performance: int
    skeleton: Skeleton  # offsets in output metres, fwd axes (Y up)
    metres_per_mm: float
    origin_mm: tuple[float, float]

    def hips(self, root_mm: Sequence[float]) -> tuple[float, float, float]:
        """A pose's root (table mm, z up) as a world position (fwd axes, metres)."""
        m = self.metres_per_mm
        return ((root_mm[0] - self.origin_mm[0]) * m, root_mm[2] * m, (root_mm[1] - self.origin_mm[1]) * m)


def character_of(device: str, body: dict[str, Any], world: WorldScale) -> Character:
    """The character a ``skeleton`` message describes (offsets in mm at finger scale)."""
    names, parents = list(body["joints"]), list(body["parents"])
    offsets_mm = np.asarray(body["offsets"], dtype=float).reshape(len(names), 3)
    end_sites = tuple(body.get("end_sites") or [False] * len(names))
    channels = tuple(() for _ in names)
    finger_skeleton = Skeleton(tuple(names), tuple(parents), offsets_mm / 1000.0, channels, end_sites)
    finger_leg_m = leg_length(finger_skeleton)
    finger_mm = float(body.get("finger_mm") or finger_leg_m * 1000.0)
    factor = float(body.get("scale_factor") or 0.0)
    if not (math.isfinite(factor) and factor > 0):
        raise MotionError(f"{device}: skeleton of performance {body.get('performance')}: scale_factor must be positive")
    m = world.metres_per_mm(finger_mm, finger_leg_m / factor)
    skeleton = Skeleton(tuple(names), tuple(parents), offsets_mm * m, channels, end_sites)
    origin = (float(world.origin_mm[0]), float(world.origin_mm[1]))
    return Character(device, int(body["performance"]), skeleton, m, origin)


#: the kinds of published message :meth:`Performers.observe` and :meth:`Performers.release` read
OBSERVED_KINDS = frozenset({"skeleton", "performance", "pose"})


class Performers:
    """Characters by (device, performance), in the order they began; one is followed."""

    def __init__(self, world: WorldScale, selection: Selection = "first", device: str | None = None) -> None:
        if selection not in SELECTIONS:
            raise ValueError(f"performer selection must be one of {', '.join(SELECTIONS)}, got {selection!r}")
        self.world = world
        self.selection = selection
        self.device = device
        self.characters: dict[Key, Character] = {}

    def observe(self, kind: str, device: str, body: dict[str, Any]) -> Character | None:
        """Take one message; for a ``pose`` returns its character (None when unknown)."""
        if kind == "skeleton":
            self.characters[(device, int(body["performance"]))] = character_of(device, body, self.world)
        elif kind == "performance" and body.get("state") == "end" and body.get("discarded"):
            self.characters.pop((device, int(body["performance"])), None)  # a stray tap: no final pose
        elif kind == "pose":
            return self.characters.get((device, int(body["performance"])))
        return None

    def release(self, kind: str, device: str, body: dict[str, Any]) -> None:
        """After a message went out: a character's final pose (the performance has ended,
        ``provisional`` false) is its last."""
        if kind == "pose" and not body.get("provisional", True):
            self.characters.pop((device, int(body["performance"])), None)

    def followed(self) -> Character | None:
        """The character an engine shows: the first (or latest) one under way, of ``device``."""
        under_way = [c for c in self.characters.values() if self.device is None or c.device == self.device]
        if not under_way:
            return None
        return under_way[0] if self.selection == "first" else under_way[-1]
