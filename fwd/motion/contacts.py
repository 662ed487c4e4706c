"""Foot contacts, stances, facing and gait cycles of a clip (scale-free: thresholds are in
leg lengths, so the same rules work at human scale and at finger scale).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_closing, binary_opening

from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.skeleton import Clip, Leg, find_legs, forward_kinematics, leg_length

# the corpus contact rule (derived/README.md): 5 cm above the marker's own low percentile
# and slower than 1 m/s, for a 0.82 m leg; gaps and islands under 0.05 s are cleaned
CONTACT_HEIGHT_LEG = 0.05 / 0.82
CONTACT_SPEED_LEG = 1.0 / 0.82
CONTACT_MIN_S = 0.05
SIDES = ("left", "right")


@dataclass(frozen=True)
class Stance:
    side: str
    start: int
    stop: int  # exclusive

    @property
    def middle(self) -> int:
        return (self.start + self.stop - 1) // 2


@dataclass
class ClipGeometry:
    """What editing and metrics need of a clip, computed once by forward kinematics."""

    clip: Clip
    legs: dict[str, Leg]
    leg: float
    global_rot: np.ndarray
    global_pos: np.ndarray

    @classmethod
    def of(cls, clip: Clip) -> ClipGeometry:
        legs = find_legs(clip.skeleton)
        rot, pos = forward_kinematics(clip)
        return cls(clip, legs, leg_length(clip.skeleton, legs), rot, pos)

    def markers(self, side: str) -> np.ndarray:
        """(F, 2, 3) ankle and toe positions of one foot."""
        leg = self.legs[side]
        return self.global_pos[:, [leg.ankle, leg.toe]]

    def root_xz(self) -> np.ndarray:
        return self.global_pos[:, 0, [0, 2]]

    def facing(self) -> np.ndarray:
        """(F,) heading angle (0 = +Z, positive toward +X) from the hip joints."""
        left = self.global_pos[:, self.legs["left"].hip]
        right = self.global_pos[:, self.legs["right"].hip]
        across = left - right
        forward = np.cross(across, np.array([0.0, 1.0, 0.0]))
        return np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))


def marker_contact(positions: np.ndarray, fps: float, leg: float) -> np.ndarray:
    """(F,) contact of one marker trajectory (F, 3): low and slow."""
    if len(positions) == 0:
        return np.zeros(0, dtype=bool)
    height = positions[:, 1] - np.percentile(positions[:, 1], 3)
    velocity = np.gradient(positions, axis=0) * fps if len(positions) > 1 else np.zeros_like(positions)
    speed = np.linalg.norm(velocity, axis=1)
    return (height < CONTACT_HEIGHT_LEG * leg) & (speed < CONTACT_SPEED_LEG * leg)


def foot_contacts(geometry: ClipGeometry) -> dict[str, np.ndarray]:
    """(F,) bool per side: ankle or toe in contact, short gaps and islands removed."""
    clip = geometry.clip
    size = max(1, int(round(CONTACT_MIN_S * clip.fps)))
    structure = np.ones(size + 1, dtype=bool)
    result = {}
    for side in SIDES:
        markers = geometry.markers(side)
        contact = marker_contact(markers[:, 0], clip.fps, geometry.leg) | marker_contact(
            markers[:, 1], clip.fps, geometry.leg
        )
        if len(contact) > 2 * size:
            contact = binary_closing(contact, structure) | contact
            contact = binary_opening(contact, structure) & contact
            # closing/opening leave the border frames as they were
        result[side] = contact
    return result


def stances(contacts: dict[str, np.ndarray]) -> list[Stance]:
    """Contact intervals of both feet, in order of start frame."""
    found = []
    for side, contact in contacts.items():
        edges = np.diff(np.concatenate([[0], contact.astype(int), [0]]))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            found.append(Stance(side, int(start), int(stop)))
    return sorted(found, key=lambda s: (s.start, s.side))


def flights(contacts: dict[str, np.ndarray], fps: float, min_s: float = 0.08) -> list[tuple[int, int]]:
    """Intervals (start, stop) with both feet off the ground for at least ``min_s``."""
    airborne = ~(contacts["left"] | contacts["right"])
    edges = np.diff(np.concatenate([[0], airborne.astype(int), [0]]))
    pairs = zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))
    n = len(airborne)
    return [(int(a), int(b)) for a, b in pairs if (b - a) / fps >= min_s and a > 0 and b < n]


def find_cycle(clip: Clip, geometry: ClipGeometry | None = None) -> tuple[int, int]:
    """A loopable range [start, stop): one gait cycle from a left strike to the next, chosen
    (and nudged by up to 3 frames) where the pose at ``stop`` best matches ``start``."""
    geometry = geometry or ClipGeometry.of(clip)
    strikes = [s.start for s in stances(foot_contacts(geometry)) if s.side == "left" and s.start > 0]
    if len(strikes) < 2:
        raise MotionError(
            f"clip {clip.name!r} has fewer than two left-foot strikes; give its loop range in the manifest"
        )
    best: tuple[float, int, int] | None = None
    for a, b in zip(strikes, strikes[1:]):
        for da in range(-3, 4):
            for db in range(-3, 4):
                start, stop = a + da, b + db
                if start < 1 or stop >= clip.frame_count - 1 or stop - start < 4:
                    continue
                cost = pose_distance(clip, start, stop)
                if best is None or cost < best[0]:
                    best = (cost, start, stop)
    if best is None:
        raise MotionError(f"clip {clip.name!r} is too short to hold a whole gait cycle")
    return best[1], best[2]


def pose_distance(clip: Clip, a: int, b: int) -> float:
    """Sum of joint rotation differences (radians, root excluded) plus root height and
    velocity differences in leg lengths, between frames ``a`` and ``b``."""
    rel = quat.multiply(quat.conjugate(clip.rotations[a, 1:]), clip.rotations[b, 1:])
    angles = float(np.sum(quat.angle(rel)))
    height = abs(clip.positions[a, 0, 1] - clip.positions[b, 0, 1])
    va = clip.positions[a + 1, 0] - clip.positions[a - 1, 0]
    vb = clip.positions[b + 1, 0] - clip.positions[b - 1, 0]
    leg = leg_length(clip.skeleton)
    return angles + (height + float(np.linalg.norm(va - vb)) * clip.fps * 0.1) / leg
