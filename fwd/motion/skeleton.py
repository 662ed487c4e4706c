"""Skeleton and clip: the in-memory motion model, in metres, Y up, (w, x, y, z) quaternions.

A clip stores each joint's local rotation and local translation per frame. The local
translation is the joint's OFFSET unless the joint has position channels, which replace
it (the convention with which every corpus source lands its feet on the floor).
BVH End Sites are kept as channel-less joints named ``<parent>_End`` so foot tips are
addressable like joints.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from fwd.errors import MotionError
from fwd.motion import quat

Array = np.ndarray


@dataclass(frozen=True)
class Skeleton:
    names: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for the root; parents always precede children
    offsets: Array  # (J, 3) metres
    channels: tuple[tuple[str, ...], ...]  # lower-case BVH channel names per joint
    end_sites: tuple[bool, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if not (len(self.parents) == len(self.channels) == len(self.end_sites) == n):
            raise MotionError("skeleton arrays disagree in length")
        if np.shape(self.offsets) != (n, 3):
            raise MotionError(f"skeleton offsets must be ({n}, 3), got {np.shape(self.offsets)}")
        for j, p in enumerate(self.parents):
            if p >= j or (p < 0 and j != 0):
                raise MotionError(f"joint {self.names[j]!r} must follow its parent; root first")

    @property
    def joint_count(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            lowered = [n.lower() for n in self.names]
            if name.lower() in lowered:
                return lowered.index(name.lower())
            raise MotionError(f"no joint named {name!r} in skeleton") from None

    def children(self, joint: int) -> list[int]:
        return [j for j, p in enumerate(self.parents) if p == joint]

    def rotation_order(self, joint: int) -> str:
        return "".join(c[0].upper() for c in self.channels[joint] if c.endswith("rotation"))

    def scaled(self, factor: float) -> Skeleton:
        return replace(self, offsets=self.offsets * factor)

    def rest_positions(self) -> Array:
        """World positions of the joints with every rotation zero (J, 3)."""
        pos = np.zeros((self.joint_count, 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] + (pos[p] if p >= 0 else 0.0)
        return pos


@dataclass
class Clip:
    skeleton: Skeleton
    fps: float
    rotations: Array  # (F, J, 4) local
    positions: Array  # (F, J, 3) local translations, metres
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        j = self.skeleton.joint_count
        if self.rotations.ndim != 3 or self.rotations.shape[1:] != (j, 4):
            raise MotionError(f"rotations must be (F, {j}, 4), got {self.rotations.shape}")
        if self.positions.shape != self.rotations.shape[:2] + (3,):
            raise MotionError(f"positions must be (F, {j}, 3), got {self.positions.shape}")
        if not self.fps > 0:
            raise MotionError(f"frame rate must be positive, got {self.fps}")

    @property
    def frame_count(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def duration(self) -> float:
        return self.frame_count / self.fps

    def copy(self, **changes: object) -> Clip:
        values = dict(
            skeleton=self.skeleton,
            fps=self.fps,
            rotations=self.rotations.copy(),
            positions=self.positions.copy(),
            name=self.name,
            meta=dict(self.meta),
        )
        values.update(changes)
        return Clip(**values)  # type: ignore[arg-type]

    def frames(self, start: int, stop: int) -> Clip:
        return self.copy(
            rotations=self.rotations[start:stop].copy(), positions=self.positions[start:stop].copy()
        )

    def scaled(self, factor: float) -> Clip:
        return self.copy(skeleton=self.skeleton.scaled(factor), positions=self.positions * factor)


def forward_kinematics(clip: Clip) -> tuple[Array, Array]:
    """Global rotations (F, J, 4) and positions (F, J, 3) of every joint."""
    sk = clip.skeleton
    rot = np.empty_like(clip.rotations)
    pos = np.empty_like(clip.positions)
    for j, p in enumerate(sk.parents):
        if p < 0:
            rot[:, j] = clip.rotations[:, j]
            pos[:, j] = clip.positions[:, j]
        else:
            rot[:, j] = quat.multiply(rot[:, p], clip.rotations[:, j])
            pos[:, j] = pos[:, p] + quat.rotate(rot[:, p], clip.positions[:, j])
    return rot, pos


@dataclass(frozen=True)
class Leg:
    hip: int
    knee: int
    ankle: int
    toe: int


_SIDE_PATTERNS = {
    "left": re.compile(r"^(l(?=[A-Z_\-.]|eft|[a-z]{3,})|left)|(_l|\.l|left)$|^l_", re.IGNORECASE),
    "right": re.compile(r"^(r(?=[A-Z_\-.]|ight|[a-z]{3,})|right)|(_r|\.r|right)$|^r_", re.IGNORECASE),
}
_ANKLE_WORDS = ("foot", "ankle")


def _side_of(name: str) -> str | None:
    lowered = name.lower()
    if "left" in lowered:
        return "left"
    if "right" in lowered:
        return "right"
    for side, pattern in _SIDE_PATTERNS.items():
        if pattern.search(name):
            return side
    return None


def find_legs(skeleton: Skeleton) -> dict[str, Leg]:
    """Hip, knee, ankle and toe joints of each leg, found by name ("left"/"l" + foot/ankle)."""
    return {side: find_leg(skeleton, side) for side in ("left", "right")}


def find_leg(skeleton: Skeleton, side: str) -> Leg:
    """One leg's joints; ``side`` is "left" or "right"."""
    if True:
        candidates = [
            j
            for j, n in enumerate(skeleton.names)
            if not skeleton.end_sites[j]
            and any(w in n.lower() for w in _ANKLE_WORDS)
            and _side_of(n) == side
            and skeleton.parents[j] >= 0
            and skeleton.parents[skeleton.parents[j]] >= 0
        ]
        if not candidates:
            raise MotionError(f"cannot find the {side} ankle (a joint named like '{side}Foot')")
        ankle = min(candidates, key=lambda j: _depth(skeleton, j))
        knee = skeleton.parents[ankle]
        hip = skeleton.parents[knee]
        toe = _toe_of(skeleton, ankle)
        return Leg(hip, knee, ankle, toe)


def _depth(skeleton: Skeleton, joint: int) -> int:
    depth = 0
    while skeleton.parents[joint] >= 0:
        joint = skeleton.parents[joint]
        depth += 1
    return depth


def _toe_of(skeleton: Skeleton, ankle: int) -> int:
    """The toe joint, or the foot's End Site when the skeleton has no toe."""
    children = skeleton.children(ankle)
    if not children:
        raise MotionError(f"ankle {skeleton.names[ankle]!r} has no child to serve as toe")
    joints = [c for c in children if not skeleton.end_sites[c]]
    pool = joints or children
    # the toe points forward: the child with the longest horizontal offset
    return max(pool, key=lambda c: float(np.hypot(skeleton.offsets[c][0], skeleton.offsets[c][2])))


def leg_length(skeleton: Skeleton, legs: dict[str, Leg] | None = None) -> float:
    """Hip-to-knee plus knee-to-ankle bone length, mean of both legs (metres)."""
    legs = legs or find_legs(skeleton)
    lengths = [
        np.linalg.norm(skeleton.offsets[leg.knee]) + np.linalg.norm(skeleton.offsets[leg.ankle])
        for leg in legs.values()
    ]
    return float(np.mean(lengths))


def resample(clip: Clip, times: Array) -> Clip:
    """Clip evaluated at ``times`` (seconds from frame 0), slerp/lerp between frames."""
    if clip.frame_count == 0:
        raise MotionError("cannot resample a clip without frames")
    f = np.clip(np.asarray(times, dtype=float) * clip.fps, 0.0, clip.frame_count - 1)
    lo = np.floor(f).astype(int)
    hi = np.minimum(lo + 1, clip.frame_count - 1)
    w = f - lo
    rot = quat.slerp(clip.rotations[lo], clip.rotations[hi], np.repeat(w[:, None], clip.skeleton.joint_count, 1))
    pos = clip.positions[lo] * (1 - w)[:, None, None] + clip.positions[hi] * w[:, None, None]
    return clip.copy(rotations=rot, positions=pos)
