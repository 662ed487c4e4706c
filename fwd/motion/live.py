"""The live character: a full-body pose at any moment of a performance still under way.

Pure state machine fed footprints and times (``land``, ``lift``, ``revise``, ``set_type``)
and asked for poses at increasing times (``pose``). What it does:

- feet: each finger touch is a foot plant from the moment it lands (:mod:`live_steps`); a
  lifted foot swings toward its predicted next plant; when the real plant differs from
  where the swing foot was, the difference fades out (:mod:`blend`) within a fraction of a
  second, so the foot is down at once and no joint jumps;
- root: on the central path the default estimator draws through the footprints so far,
  re-estimated at every landing; the root's progress along it is interpolated between the
  landings (midway between the feet at each touch-down) and, past the last footprint, heads
  at the walk's pace for the midpoint of it and the next one as the step model predicts it
  (through airborne phases too) until that landing is due;
- body: the canonical clip of the current type, sampled at the gait phase the landings set
  (jumps: crouch, flight and landing mapped onto the contact timing); the legs are solved
  by two-bone IK to reach the feet, the root lowered (smoothly) where a foot is out of reach,
  and lifted where a leg held by the joint speed limit has not come down as far as the body
  (no foot goes through the table); the limit is the type's, held to what the contact
  timing reads (no faster gait's than the cadence); a planted foot whose leg is catching
  up comes down onto its footprint from above instead of sliding along the table to it;
- type: the current guess; a change fades from the old gait's pose to the new one's.

Positions are table millimetres (x, y as contacts, z up) at finger scale; rotations are in
the animation world of the ``animation`` clip (X = table x, Y up, Z = table y), wxyz.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from fwd.analysis.provisional import MIN_FOOTPRINTS
from fwd.errors import MotionError
from fwd.model import Footprint
from fwd.motion import pose1, quat
from fwd.motion.blend import RotationOffset, VectorOffset
from fwd.motion.contacts import ClipGeometry, flights, foot_contacts
from fwd.motion.gaits import CYCLIC_TYPES, LOCOMOTION_TYPES, canonical_clip
from fwd.motion.ik import MAX_REACH
from fwd.motion.live_steps import MIN_SWING_S, SIDES, FootState, Plant, StepModel
from fwd.motion.metrics import joint_speeds
from fwd.motion.skeleton import Clip, Skeleton, find_legs

ROOT_BLEND_S = 0.3  # path revisions fade out over this
# ... and the facing turns no faster than this part of the joint speed limit (at the
# fade's fastest, FADE_PEAK times its mean): the legs of the feet on the table turn the
# other way as fast, on top of the gait's own motion
FACING_TURN_SHARE = 0.5
FADE_PEAK = 1.5
BODY_BLEND_S = 0.3  # gait type changes
FOOT_TURN_S = 0.08  # a foot's rotation settles this fast on landing and frees itself after lift-off
FOOT_TURN_HEIGHT_FL = 0.05  # ... once it is this high (finger lengths)
TOE_CLEAR_FL = 0.025  # ... but not before this high, and its toe comes no lower than this above the table
TOE_CLEAR_STEPS = 10  # bisections of the turn that keeps it there
PHASE_LOCK_S = 0.15  # the gait phase closes on the landings' phase with this time constant
FOOT_CORRECTION_FL_S = 0.75  # a landing correction moves the foot this fast (finger lengths/s) ...
FOOT_BLEND_MIN_S, FOOT_BLEND_MAX_S = 0.05, 0.2  # ... within these bounds
FOOT_SNAP_FL_S = 6.0  # a foot planted away from where it swung reaches its footprint about this fast
FOOT_DROP_FL_S = 2.0  # a foot in the air when its finger lands comes down this fast (within half those bounds)
HEADING_SPAN_FL = 0.3  # the heading is the path's direction over +- this (rounds corners)
DROP_RELEASE_S = 0.25  # the root comes back up this slowly after a reach drop
MAX_DROP_FL = 0.25  # deeper than this the character does not crouch: the foot falls short
# no joint turns faster than this times the fastest joint of the current type's clip: a
# correction too large for one frame (a foot planted far from where it swung, a gait
# change) is caught up at that speed instead of popping
JOINT_SPEED_MARGIN = 1.3
# ... and of no faster gait than the contact timing reads: finger steps (seconds from one
# landing to the next) shorter than these read as a jog and as a run (the fingers' walks
# step about every 0.53 s, their jogs 0.35 and their runs 0.22: much faster than a
# full-body run's 0.33)
CADENCE_GAITS = ((0.28, "run"), (0.43, "jog"))
CADENCE_RANK = {"walk": 0, "march": 0, "sneak": 0, "jog": 1, "run": 2}  # how fast a gait's steps come
# a planted foot whose leg is still catching up aims above its footprint by this part of
# the horizontal distance left beyond CATCH_UP_FREE_FL finger lengths (down as it gets there)
CATCH_UP_RISE = 0.3
CATCH_UP_FREE_FL = 0.2
# a planted foot this near its target (finger lengths) is on its footprint: from the next
# pose on the body is held back where its leg cannot follow, the foot stays
ON_FOOTPRINT_FL = 0.01
ON_FOOTPRINT_MOVE_FL = 0.05  # ... while its target moves no further than this a frame (coming down onto it)
STAND_RELEASE_S = 0.1  # once no foot holds it back, the body comes back with this time constant
STAND_ROUNDING_M = 1e-9
# A character standing still (both feet down, no fade under way, no joint catching up)
# whose gait phase, root arc and root drop moved less than this since its last computed
# pose keeps that pose: the fastest canonical clip turns a joint 0.53 rad a frame, so
# STILL_FRAMES moves no quaternion component by 6e-7, and the others no point by 1e-6 mm.
STILL_FRAMES = 2e-6
STILL_ARC_MM = 1e-6
STILL_DROP_M = 1e-9
UP = (0.0, 1.0, 0.0)  # the animation world's vertical


@dataclass(frozen=True)
class GaitSampler:
    """One type's canonical clip, ready to sample at a fractional frame."""

    locomotion_type: str
    clip: Clip
    ankle_rotations: np.ndarray  # (F, 2, 4) global rotation of the left and right ankle
    cycle: int  # frames of one gait cycle (cyclic types)
    leg: float  # metres (human)
    ankle_height: float  # metres above the floor of a planted ankle
    swing_height_fl: float  # how high a foot rises in swing, leg (= finger) lengths
    flight: tuple[int, int]  # jumps: take-off and landing frames
    stance_rotations: np.ndarray  # (2, 4) each ankle's global rotation when its foot strikes
    stance_floats: tuple[pose1.Quat, pose1.Quat]  # ... in plain floats (every swinging foot's pose reads them)
    max_joint_speed: float  # radians per second: the clip's fastest joint turn
    sampled: np.ndarray  # (F, J + 2, 4) the clip's local rotations, then ankle_rotations, per frame
    slerp: tuple[quat.SlerpTable, ...]  # sampled's slerp from each frame to the next (the last: to itself)
    root_track: tuple[tuple[float, float, float], ...]  # the root's local position per frame

    @classmethod
    def of(cls, locomotion_type: str) -> GaitSampler:
        return _sampler(locomotion_type)

    @property
    def cyclic(self) -> bool:
        return self.locomotion_type in CYCLIC_TYPES

    def at(self, frame: float) -> tuple[np.ndarray, np.ndarray]:
        """Local rotations (J + 2, 4: the joints, then the two ankles' global rotations) and
        the root's local position (3,) at a fractional ``frame``."""
        last = self.clip.frame_count - 1
        f = min(max(frame, 0.0), float(last))
        lo = int(f)
        hi = min(lo + 1, last)
        w = f - lo
        (ax, ay, az), (bx, by, bz) = self.root_track[lo], self.root_track[hi]
        root = (ax * (1.0 - w) + bx * w, ay * (1.0 - w) + by * w, az * (1.0 - w) + bz * w)
        return self.slerp[lo].at(w), root


@lru_cache(maxsize=None)
def _sampler(locomotion_type: str) -> GaitSampler:
    if locomotion_type not in LOCOMOTION_TYPES:
        raise MotionError(f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}")
    clip = canonical_clip(locomotion_type)
    geometry = ClipGeometry.of(clip)
    legs = [geometry.legs[side] for side in SIDES]
    ankles = np.stack([geometry.global_rot[:, leg.ankle] for leg in legs], axis=1)
    heights = np.stack([geometry.global_pos[:, leg.ankle, 1] for leg in legs], axis=1)
    floor = float(heights.min())
    cycle = int(clip.meta["loop"][1]) if locomotion_type in CYCLIC_TYPES else clip.frame_count - 1
    found = flights(foot_contacts(geometry), clip.fps)
    flight = found[0] if found else (clip.frame_count // 3, 2 * clip.frame_count // 3)
    strikes = [0, cycle // 2] if locomotion_type in CYCLIC_TYPES else [flight[1], flight[1]]
    stance = np.stack([ankles[strikes[i], i] for i in range(2)])
    fastest = float(joint_speeds(clip.rotations, clip.fps, clip.skeleton.end_sites).max())
    sampled = np.concatenate([clip.rotations, ankles], axis=1)
    slerps = quat.SlerpTable.of(sampled, np.concatenate([sampled[1:], sampled[-1:]]))
    root_track = tuple(tuple(p) for p in clip.positions[:, 0].tolist())
    return GaitSampler(locomotion_type, clip, ankles, cycle, geometry.leg, floor,
                       float((heights.max() - floor) / geometry.leg), flight, stance, _quats(stance), fastest,
                       sampled, tuple(slerps[i] for i in range(len(sampled))), root_track)


@dataclass(frozen=True)
class LivePose:
    t: float
    locomotion_type: str
    confidence: float
    root: np.ndarray  # (3,) table mm, z up
    feet: dict[str, np.ndarray]  # side -> (3,) table mm, z up (the ankle's ground point)
    joints: np.ndarray  # (J, 4) local rotations, skeleton order; joints[0] is the root's world rotation
    planted: dict[str, bool]  # each foot's finger is down

    @property
    def root_rotation(self) -> np.ndarray:
        return self.joints[0]


@dataclass
class _Raw:
    root: np.ndarray  # (3,) table mm
    yaw: float
    feet: dict[str, np.ndarray]
    planted: dict[str, bool]
    body: np.ndarray  # (J, 4) local rotations
    foot_rotations: list[pose1.Quat]  # left and right ankle, relative to the character's facing
    grounded: tuple[float, float]  # how much of each foot's rotation keeps its heading on the table (1: planted)


@dataclass(frozen=True)
class _Still:
    """The last pose computed while standing still, and what it was computed from."""

    frame: float  # gait clip frame
    arc: float  # root arc length, mm
    drop: float  # root drop it was solved with, m
    need: float  # the drop the feet needed then (the same while nothing moves)
    pose: LivePose


@dataclass
class _Path:
    """The root's path: dense points, their arc lengths, and the root's progress knots."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    cumulative: np.ndarray = field(default_factory=lambda: np.zeros(0))
    knot_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    knot_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: unit direction the root goes on in past the path's end, toward where it will be when
    #: the next footprint lands (None: the end's own direction)
    beyond: np.ndarray | None = None
    _floats: _PathFloats | None = field(default=None, repr=False, compare=False)

    def floats(self) -> _PathFloats:
        """The path in plain floats (made once: every pose looks points up on it several
        times, where numpy's cost per call outweighs the arithmetic)."""
        if self._floats is None:
            ends = ((0.0, -1.0), (0.0, -1.0))
            if len(self.points) >= 2:
                ends = tuple(tuple(_end_direction(self.points, self.cumulative, start).tolist())  # type: ignore[assignment]
                             for start in (True, False))
            self._floats = _PathFloats(self.cumulative.tolist(), self.points[:, 0].tolist(), self.points[:, 1].tolist(),
                                       *ends, self.knot_t.tolist(), self.knot_s.tolist())
        return self._floats


@dataclass(frozen=True)
class _PathFloats:
    cumulative: list[float]
    xs: list[float]
    ys: list[float]
    start: tuple[float, float]  # unit direction at each end (paths of two points or more)
    end: tuple[float, float]
    knot_t: list[float]
    knot_s: list[float]


class LiveCharacter:
    def __init__(self, finger_mm: float, locomotion_type: str = "walk") -> None:
        if not (math.isfinite(finger_mm) and finger_mm > 0):
            raise MotionError(f"finger length must be a positive number of mm, got {finger_mm!r}")
        self.finger_mm = float(finger_mm)
        self.steps = StepModel(self.finger_mm)
        if locomotion_type not in LOCOMOTION_TYPES:
            raise MotionError(f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}")
        self.locomotion_type = locomotion_type
        self.confidence = 0.0
        skeleton = self._sampler().clip.skeleton
        self.skeleton: Skeleton = skeleton
        self._path = _Path()
        self._root_offset = VectorOffset(3)
        self._yaw_offset = VectorOffset(1)
        self._foot_offsets = {side: VectorOffset(3) for side in SIDES}  # horizontal corrections
        self._foot_drops = {side: VectorOffset(3) for side in SIDES}  # vertical ones, faster
        self._body_offset = RotationOffset(skeleton.joint_count)
        self._foot_rotation_offset = RotationOffset(2)
        self._phase = 0.0
        self._phase_t: float | None = None
        self._last_t = -math.inf
        self._drop = 0.0
        self._pull = (0.0, 0.0)  # world metres the root is drawn toward an out-of-reach planted foot
        self._pulling = False  # ... and not there yet (then the pose cannot stand still)
        self._last_joints: list[pose1.Quat] | None = None  # the last pose's, for the speed limit
        self._need = 0.0  # the drop the last solved pose needed
        self._ankles: dict[str, tuple[float, float, float]] = {}  # world ankle positions the last pose reached
        self._on_footprint: dict[str, tuple[float, float, float]] = {}  # the targets planted feet were on then
        self._held_back = (0.0, 0.0, 0.0)  # world metres the body is held back by the foot it stands on
        self._still: _Still | None = None
        self._held = False
        self._flat_feet: dict[int, tuple[tuple[str, int, float], pose1.Quat]] = {}
        self._legs = find_legs(skeleton)  # as ClipGeometry finds them, without its whole-clip kinematics
        # what solving the legs reads: the joints from the root down to each ankle
        self._leg_joints = sorted({j for leg in self._legs.values() for j in _ancestors(skeleton.parents, leg.ankle)})
        self._leg_joint_set = frozenset(self._leg_joints)
        # an end site has no rotation of its own (the identity in every clip): it never turns
        self._turning = [j for j, end in enumerate(skeleton.end_sites) if not end]
        offsets = skeleton.offsets * self.scale
        self._offsets = [tuple(o) for o in offsets.tolist()]
        # the joints a solve sets: the root's facing, and each leg's
        self._solved_joints = [0, *(j for leg in self._legs.values() for j in (leg.hip, leg.knee, leg.ankle))]
        # a planted foot this near its target is on its footprint, while its target moves no further than the other
        self._on_footprint_m = tuple(fl * self.finger_mm / 1000.0 for fl in (ON_FOOTPRINT_FL, ON_FOOTPRINT_MOVE_FL))
        self._reach = {side: MAX_REACH * float(np.linalg.norm(offsets[leg.knee]) + np.linalg.norm(offsets[leg.ankle]))
                       for side, leg in self._legs.items()}

    # -- scale -------------------------------------------------------------------------
    @property
    def scale(self) -> float:
        """Finger-scale metres per metre of the (human) canonical clip."""
        return self._scale_of(self._sampler())

    def _scale_of(self, sampler: GaitSampler) -> float:
        return (self.finger_mm / 1000.0) / sampler.leg

    def skeleton_json(self) -> dict[str, Any]:
        """Names, parents and offsets (mm at finger scale, the skeleton's own Y-up axes)."""
        sk = self.skeleton
        offsets = np.round(sk.offsets * self.scale * 1000.0, 4) + 0.0
        return {
            "joints": list(sk.names), "parents": list(sk.parents), "offsets": offsets.tolist(),
            "end_sites": list(sk.end_sites), "scale_factor": self.scale, "finger_mm": self.finger_mm,
            "units": "mm", "up_axis": "Y",
            "quaternion_order": "wxyz",
            "rotation_frame": "X = table x, Y up, Z = table y (toward the user), as the animation clip",
        }

    # -- events ------------------------------------------------------------------------
    def land(self, touch: int, x: float, y: float, t: float, footprints: Sequence[Footprint] = ()) -> None:
        """A finger came down at (x, y): that foot is planted there from ``t``."""
        at = max(float(t), self._last_t) if math.isfinite(self._last_t) else float(t)
        headings = self._foot_headings(at) if self.steps.plants else None

        def change() -> None:
            before = self.steps.latest_by_side()
            self.steps.land(touch, x, y, t)
            if headings is not None:
                self._keep_headings(before, headings)
            if footprints:
                self._estimate_path(footprints)
        self._revise(t, change, landing=True)

    def _foot_headings(self, t: float) -> dict[str, float]:
        """Each foot's heading on the table at ``t``: its footprint's while it stands on one,
        else the body's facing (a swinging foot comes down with it, see _swing_flat; one
        standing beside the first footprint takes the clip's rotation)."""
        facing = self._facing(self._path_at(self._root_arc(t))[1])
        headings = {}
        for side in SIDES:
            state = self.steps.foot(side, t, 0.0)
            headings[side] = state.plant.yaw if state.planted and state.plant is not None else facing
        return headings

    def _keep_headings(self, before: Mapping[str, Plant], headings: dict[str, float]) -> None:
        """A foot given a footprint by a landing (its own, or one the feet were told apart
        anew by) keeps the heading it had: the footprints' heading can be far from where the
        body faces, and a foot turning on the table slides its toe."""
        for side, plant in self.steps.latest_by_side().items():
            if before.get(side) is not plant:
                plant.yaw = headings[side]

    def lift(self, touch: int, t: float) -> None:
        if self.steps.owns(touch):
            self._revise(t, lambda: self.steps.lift(touch, t))

    def revise(self, footprints: Sequence[Footprint], t: float) -> None:
        """The footprints so far changed (decided, merged): estimate the path again."""
        if footprints:
            self._revise(t, lambda: self._estimate_path(footprints))

    def set_type(self, locomotion_type: str, confidence: float, t: float) -> None:
        if locomotion_type not in LOCOMOTION_TYPES:
            raise MotionError(f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}")
        self.confidence = float(confidence)
        if locomotion_type == self.locomotion_type:
            return

        def change() -> None:
            self.locomotion_type = locomotion_type
        self._revise(t, change)

    # -- poses -------------------------------------------------------------------------
    def pose(self, t: float) -> LivePose:
        """The pose at ``t`` (times must not decrease; an earlier one is taken as the last)."""
        t = max(float(t), self._last_t)
        if self.steps.should_stop(t):
            at = t
            self._revise(t, lambda: self._stop(at))
        still = self._stillness(t)
        if still is not None and self._keeps_still_pose(t, *still):
            return self._still_pose(t)
        raw = self._raw(t)
        root = self._root_offset.added(t, raw.root)
        yaw = raw.yaw + float(self._yaw_offset.at(t)[0]) if self._yaw_offset.active(t) else raw.yaw
        feet = {}
        for side in SIDES:
            foot = self._foot_drops[side].added(t, self._foot_offsets[side].added(t, raw.feet[side]))
            if foot[2] < 0.0:  # anew: with nothing fading it is the raw foot's own array
                foot = np.array([foot[0], foot[1], 0.0])
            feet[side] = foot
        body = self._body_offset.apply(t, raw.body)
        foot_rotations = raw.foot_rotations
        if self._foot_rotation_offset.moves(t):
            foot_rotations = list(map(tuple, self._foot_rotation_offset.apply(t, np.array(foot_rotations)).tolist()))
        turn = yaw - raw.yaw
        if turn != 0.0:
            # a foot on the table keeps its heading while the facing's correction fades, and
            # one lifting off only as it turns over to the clip's rotation: at once, its toe
            # would sweep along the table by the whole correction left
            for i, grounded in enumerate(raw.grounded):
                if grounded:
                    back = pose1.axis_angle(UP, -turn * grounded)
                    foot_rotations[i] = pose1.qmul(back, foot_rotations[i])
        joints, root, feet = self._solve(t, root, yaw, feet, body, foot_rotations, raw.planted)
        self._advance_phase(t)
        self._last_t = t
        pose = LivePose(t, self.locomotion_type, self.confidence, root, feet, joints, raw.planted)
        held = self._held or self._pulling or any(self._held_back)
        self._still = None if still is None or held else _Still(*still, self._drop, self._need, pose)
        return pose

    def _stillness(self, t: float) -> tuple[float, float] | None:
        """(gait frame, root arc) at ``t`` when nothing but these can move the pose: both
        feet down (or standing beside the first), no correction or type change fading."""
        if not self.steps.all_down(t):
            return None  # a foot in the air (or turning after lift-off): most poses of a walk
        offsets = (self._root_offset, self._yaw_offset, *self._foot_offsets.values(), *self._foot_drops.values(),
                   self._body_offset, self._foot_rotation_offset)
        if any(offset.active(t) for offset in offsets):
            return None
        return self._frame_at(t, self._sampler()), self._root_arc(t)

    def _keeps_still_pose(self, t: float, frame: float, arc: float) -> bool:
        still = self._still
        if still is None or abs(frame - still.frame) > STILL_FRAMES or abs(arc - still.arc) > STILL_ARC_MM:
            return False
        # the drop as _reach_drop would have it, the feet needing what they needed then
        dt = t - self._last_t if math.isfinite(self._last_t) else 0.0
        drop = max(still.need, self._drop * math.exp(-dt / DROP_RELEASE_S))
        if abs(drop - still.drop) > STILL_DROP_M:
            return False
        self._drop = drop
        return True

    def _still_pose(self, t: float) -> LivePose:
        """The still pose again at ``t`` (its arrays shared: poses are read, never changed)."""
        assert self._still is not None
        kept = self._still.pose
        self._advance_phase(t)
        self._last_t = t
        return LivePose(t, self.locomotion_type, self.confidence, kept.root, kept.feet, kept.joints, kept.planted)

    # -- internals ---------------------------------------------------------------------
    def _sampler(self) -> GaitSampler:
        return GaitSampler.of(self.locomotion_type)

    def _revise(self, t: float, change: Any, landing: bool = False) -> None:
        """Apply ``change`` at ``t`` keeping every output where it was (offsets fade)."""
        at = max(float(t), self._last_t) if math.isfinite(self._last_t) else float(t)
        self._still = None
        if not self.steps.plants:  # the character appears with its first footprint
            change()
            return
        before = self._raw(at)
        change()
        after = self._raw(at)
        self._root_offset.fold(at, before.root - after.root, ROOT_BLEND_S)
        jump = (before.yaw - after.yaw + math.pi) % (2 * math.pi) - math.pi
        self._yaw_offset.fold(at, np.array([jump]), self._turn_duration(float(self._yaw_offset.at(at)[0]) + jump))
        self._body_offset.fold(at, before.body, after.body, BODY_BLEND_S)
        self._foot_rotation_offset.fold(at, np.array(before.foot_rotations), np.array(after.foot_rotations), FOOT_TURN_S)
        for i, side in enumerate(SIDES):
            if after.planted[side]:
                self._plant_foot(i, side, at, before.feet[side] - after.feet[side])
            else:
                self._correct_foot(side, at, before.feet[side] - after.feet[side])

    def _turn_duration(self, turn: float) -> float:
        """Seconds the facing's correction by ``turn`` radians fades over: ``ROOT_BLEND_S``,
        or longer for a turn the legs of a planted foot could not follow at the joint speed
        limit (it would drag the foot round with the body, or sweep its toe)."""
        fastest = FADE_PEAK * abs(turn) / (FACING_TURN_SHARE * self._joint_speed_limit())
        return max(ROOT_BLEND_S, fastest)

    def _plant_foot(self, index: int, side: str, t: float, delta: np.ndarray) -> None:
        """A planted foot is on its footprint at once, never sliding into place: the leg
        catches up within the joint speed limit while the foot, still above the ground,
        comes down only as fast as it gets there."""
        self._foot_offsets[side] = VectorOffset(3)
        self._foot_rotation_offset.clear(index)
        drops = self._foot_drops[side]
        height = float(drops.at(t)[2]) + float(delta[2])
        self._foot_drops[side] = drops = VectorOffset(3)
        if height > 0.0:
            across = math.hypot(float(delta[0]), float(delta[1]))
            duration = min(max((across + height) / (FOOT_SNAP_FL_S * self.finger_mm), FOOT_BLEND_MIN_S / 2),
                           FOOT_BLEND_MAX_S / 2)
            drops.fold(t, np.array([0.0, 0.0, height]), duration)

    def _correct_foot(self, side: str, t: float, delta: np.ndarray) -> None:
        """Fade a foot's jump: sideways at ``FOOT_CORRECTION_FL_S``, down faster (a foot
        still in the air when its finger lands comes straight down)."""
        if not np.any(delta):
            return
        finger = self.finger_mm
        across = np.array([delta[0], delta[1], 0.0])
        distance = float(np.linalg.norm(across))
        if distance > 0.0:
            duration = min(max(distance / (FOOT_CORRECTION_FL_S * finger), FOOT_BLEND_MIN_S), FOOT_BLEND_MAX_S)
            self._foot_offsets[side].fold(t, across, duration)
        if delta[2] != 0.0:
            duration = min(max(abs(delta[2]) / (FOOT_DROP_FL_S * finger), FOOT_BLEND_MIN_S / 2), FOOT_BLEND_MAX_S / 2)
            self._foot_drops[side].fold(t, np.array([0.0, 0.0, delta[2]]), duration)

    def _phase_at(self, t: float) -> float:
        """The gait phase at ``t``: it runs on at the cadence from the last pose's."""
        if self._phase_t is None or len(self.steps.plants) < 2:
            return self.steps.phase(t)
        return (self._phase + (t - self._phase_t) * 0.5 / self.steps.period()) % 1.0

    def _advance_phase(self, t: float) -> None:
        """Lock the phase onto the landings' (a landing early or late steers it, never
        makes it jump) and never let it run backwards."""
        if self._phase_t is None or len(self.steps.plants) < 2:
            self._phase, self._phase_t = self.steps.phase(t), t
            return
        predicted = self._phase + (t - self._phase_t) * 0.5 / self.steps.period()
        error = (self.steps.phase(t) - predicted + 0.5) % 1.0 - 0.5
        steered = predicted + error * min(1.0, (t - self._phase_t) / PHASE_LOCK_S)
        self._phase, self._phase_t = max(steered, self._phase), t

    def _frame_at(self, t: float, sampler: GaitSampler) -> float:
        return self._phase_at(t) * sampler.cycle if sampler.cyclic else self._jump_frame(t, sampler)

    def _raw(self, t: float) -> _Raw:
        sampler = self._sampler()
        rotations, root_local = sampler.at(self._frame_at(t, sampler))
        joints = self.skeleton.joint_count
        body, clip_feet = rotations[:joints], rotations[joints:].tolist()
        mm_per_clip_m = self.finger_mm / sampler.leg
        (x, y), heading = self._path_at(self._root_arc(t))
        # the clip's +X is its left (live_steps.left_of the heading)
        root = np.array([x + heading[1] * root_local[0] * mm_per_clip_m, y - heading[0] * root_local[0] * mm_per_clip_m,
                         root_local[1] * mm_per_clip_m])
        yaw = self._facing(heading)
        feet, planted, foot_rotations, grounded = {}, {}, [], []
        for i, side in enumerate(SIDES):
            state = self.steps.foot(side, t, sampler.swing_height_fl)
            feet[side], planted[side] = state.position, state.planted
            rotation, on_table = self._foot_rotation(sampler, i, state, t, yaw, clip_feet[i])
            foot_rotations.append(rotation)
            grounded.append(on_table)
        return _Raw(root, yaw, feet, planted, body, foot_rotations, (grounded[0], grounded[1]))

    @staticmethod
    def _facing(heading: tuple[float, float]) -> float:
        """The body's yaw for a path heading (unit x, y on the table)."""
        return math.atan2(heading[0], heading[1])

    def _foot_rotation(self, sampler: GaitSampler, index: int, state: FootState, t: float, yaw: float,
                       clip_rotation: pose1.Quat) -> tuple[pose1.Quat, float]:
        """(rotation, how much of it keeps its heading on the table). A planted foot keeps
        the heading it landed with and the clip's flat stance rotation (a turning or
        pitching foot would slide its toe); a swinging one takes the clip's rotation,
        turning over ``FOOT_TURN_S`` after lift-off and only as it rises (a foot that
        pitched on the ground would slide its toe), flat again as it comes down."""
        plant = state.plant
        if plant is None:  # standing beside the first footprint
            return clip_rotation, 1.0
        flat = self._flat_foot(sampler, index, plant.yaw - yaw)
        if state.planted or plant.t_up is None:
            return flat, 1.0
        flat = self._swing_flat(sampler, index, plant, t, flat)
        height = float(state.position[2])
        w = min(max((t - plant.t_up) / FOOT_TURN_S, 0.0), 1.0, height / (FOOT_TURN_HEIGHT_FL * self.finger_mm))
        w, rotation = self._toe_clear(index, flat, clip_rotation, w * w * (3.0 - 2.0 * w), height)
        return rotation, 1.0 - w

    def _swing_flat(self, sampler: GaitSampler, index: int, plant: Plant, t: float, lifted: pose1.Quat) -> pose1.Quat:
        """The flat rotation a swinging foot rises from and comes down to: its footprint's
        heading at lift-off, turning in the air to the body's facing by the landing due,
        the heading it is planted with (turned on the table, its toe would slide)."""
        assert plant.t_up is not None
        _, t_land = self.steps.predict(plant.side)
        u = min(max((t - plant.t_up) / max(t_land - plant.t_up, MIN_SWING_S), 0.0), 1.0)
        if u <= 0.0:
            return lifted
        return pose1.slerp(lifted, sampler.stance_floats[index], u * u * (3.0 - 2.0 * u))

    def _toe_clear(self, index: int, flat: pose1.Quat, clip_rotation: pose1.Quat, w: float,
                   height_mm: float) -> tuple[float, pose1.Quat]:
        """The largest part (up to ``w``) of a lifting foot's turn from flat to the clip's
        rotation that keeps its toe off the table, and the rotation that far: the foot rises
        flat until its ankle is ``TOE_CLEAR_FL`` high, and its toe comes no lower than that
        as it turns (turning or pitching down about an ankle still low, the toe would swing
        along the table)."""
        clear_mm = TOE_CLEAR_FL * self.finger_mm
        if height_mm < clear_mm:
            return 0.0, pose1.slerp(flat, clip_rotation, 0.0)
        toe = self._offsets[self._legs[SIDES[index]].toe]
        flat_y = pose1.qrot(flat, toe)[1]
        floor = (clear_mm - height_mm) / 1000.0

        def clear(rotation: pose1.Quat) -> bool:
            return pose1.qrot(rotation, toe)[1] - flat_y >= floor

        turned = pose1.slerp(flat, clip_rotation, w)
        if w <= 0.0 or clear(turned):
            return w, turned
        low, high = 0.0, w
        for _ in range(TOE_CLEAR_STEPS):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if clear(pose1.slerp(flat, clip_rotation, mid)) else (low, mid)
        return low, pose1.slerp(flat, clip_rotation, low)

    def _flat_foot(self, sampler: GaitSampler, index: int, turn: float) -> pose1.Quat:
        """The clip's stance rotation of foot ``index`` turned by ``turn`` about the vertical
        (the same for every pose while the foot is down and the root path holds)."""
        key = (sampler.locomotion_type, index, turn)
        kept = self._flat_feet.get(index)
        if kept is None or kept[0] != key:
            stance = sampler.stance_floats[index]
            kept = self._flat_feet[index] = (key, pose1.qmul(pose1.axis_angle(UP, turn), stance))
        return kept[1]

    def _jump_frame(self, t: float, sampler: GaitSampler) -> float:
        """Jumps: the clip's crouch while the fingers are down before take-off, its flight
        while none is, its landing after one; frames follow the fingers' timing."""
        take_off, landing = sampler.flight
        fps = sampler.clip.fps
        plants = [p for p in self.steps.plants if p.t_down <= t]
        if not plants:
            return 0.0
        down = [p for p in plants if p.t_up is None or p.t_up > t]
        if not down:
            lifted = max(p.t_up for p in plants if p.t_up is not None)
            flight_s = (landing - take_off) / fps
            u = min((t - lifted) / flight_s, 1.0)
            return take_off + (landing - take_off) * u
        landed = min(p.t_down for p in down)
        before = [p for p in plants if p.t_down < landed]
        # every earlier finger had lifted before this landing: it ends a flight
        if before and all(p.t_up is not None and p.t_up <= landed for p in before):
            return min(landing + (t - landed) * fps, sampler.clip.frame_count - 1.0)
        first = plants[0].t_down
        return min((t - first) * fps, take_off - 1.0)

    def _estimate_path(self, footprints: Sequence[Footprint]) -> None:
        from fwd.analysis.path import estimate_path

        usable = [
            Footprint(f.x, f.y, f.t_down, f.t_up if math.isfinite(f.t_up) else f.t_down, f.touches, f.merged)
            for f in footprints
        ]
        usable.sort(key=lambda f: f.t_down)
        if len(usable) == 2:
            points, arcs = self._two_footprint_path(usable)
        else:
            estimate = estimate_path(usable)
            points, arcs = estimate.points, np.asarray(estimate.arc_lengths, dtype=float)
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1) if len(points) > 1 else np.zeros(0)
        cumulative = np.concatenate([[0.0], np.cumsum(steps)])
        times = np.array([f.t_down for f in usable])
        gaps = np.abs(np.diff(arcs))
        half = 0.5 * (float(np.median(gaps[gaps > 0.05 * self.finger_mm])) if np.any(gaps > 0.05 * self.finger_mm)
                      else self.steps.step_mm())
        if len(arcs) < 2:  # standing on the first footprint
            half = 0.0
        knot_s = np.concatenate([[arcs[0] - half], 0.5 * (arcs[1:] + arcs[:-1]), [arcs[-1] + half]])
        knot_t = np.concatenate([[times[0]], times[1:], [times[-1] + self.steps.period()]])
        knot_t = np.maximum.accumulate(knot_t)
        self._path = _Path(points, cumulative, knot_t, knot_s, self._beyond(points, cumulative))

    def _beyond(self, points: np.ndarray, cumulative: np.ndarray) -> np.ndarray | None:
        """Past the last footprint the root heads for the midpoint between it and the next
        one as the step model predicts it (a curve's strides turn on), not straight along
        the estimate's end: half a step on, by the next landing, is where it will be."""
        plants = self.steps.plants
        if len(plants) < 3 or len(points) < 2 or cumulative[-1] < 1e-6:
            return None
        last = plants[-1]
        ahead = 0.5 * (last.xy + self.steps.predict("right" if last.side == "left" else "left")[0]) - points[-1]
        norm = float(np.linalg.norm(ahead))
        end = _end_direction(points, cumulative, start=False)
        if norm < 1e-6 or float(np.dot(ahead, end)) <= 0.0:
            return None
        return ahead / norm

    def _two_footprint_path(self, footprints: Sequence[Footprint]) -> tuple[np.ndarray, np.ndarray]:
        """Two footprints of opposite feet: the line between the feet, along the heading the
        step model takes from them (a path through both would run diagonally across)."""
        a, b = (np.array([f.x, f.y]) for f in footprints)
        heading = self.steps.heading()
        centre = 0.5 * (a + b)
        along = np.array([np.dot(a - centre, heading), np.dot(b - centre, heading)])
        points = centre + np.outer(np.linspace(along.min(), along.max(), 2), heading)
        return points, along - along.min()

    def _stop(self, t: float) -> None:
        """The walk stopped: the root comes to rest between the feet's final places."""
        # no next landing to head for: past its end the path goes on along its own direction
        self._path.beyond = None
        s_now = self._root_arc(t)
        self.steps.stop(t)
        centre = self.steps.resting_centre()
        if centre is None or len(self._path.knot_t) == 0:
            return
        s_rest = self._arc_of(centre)
        path = self._path
        keep = path.knot_t < t
        self._path = _Path(path.points, path.cumulative, np.concatenate([path.knot_t[keep], [t, t + self.steps.period()]]),
                           np.concatenate([path.knot_s[keep], [s_now, s_rest]]))

    def _arc_of(self, xy: np.ndarray) -> float:
        """Arc length of the point of the root path nearest ``xy`` (beyond an end: along
        the end's direction)."""
        path = self._path
        if len(path.points) < 2 or path.cumulative[-1] < 1e-6:
            origin = path.points[0] if len(path.points) else xy
            return float(np.dot(xy - origin, self.steps.heading()))
        beyond = float(np.dot(xy - path.points[-1], self._beyond_end()))
        if beyond > 0.0:
            return float(path.cumulative[-1]) + beyond
        nearest = int(np.argmin(np.sum((path.points - xy) ** 2, axis=1)))
        return float(path.cumulative[nearest])

    def _beyond_end(self) -> np.ndarray:
        path = self._path
        return path.beyond if path.beyond is not None else _end_direction(path.points, path.cumulative, start=False)

    def _root_arc(self, t: float) -> float:
        path = self._path
        if len(path.knot_t) == 0:
            return 0.0
        floats = path.floats()
        return pose1.interp(t, floats.knot_t, floats.knot_s)

    def _path_at(self, s: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Point and unit heading of the root path at arc length ``s`` (continued straight
        beyond its ends)."""
        span = HEADING_SPAN_FL * self.finger_mm
        point, (ax, ay), (bx, by) = self._points((s, s + span, s - span))
        dx, dy = ax - bx, ay - by
        norm = math.sqrt(dx * dx + dy * dy)
        heading = (dx / norm, dy / norm) if norm > 1e-6 else _pair(self.steps.heading())
        return point, heading

    def _points(self, arcs: tuple[float, ...]) -> list[tuple[float, float]]:
        """The root path's points at arc lengths ``arcs`` (together: a pose asks for three)."""
        path = self._path
        if len(path.points) == 0:
            origin = self.steps.plants[0].xy if self.steps.plants else np.zeros(2)
            return [_pair(origin + self.steps.heading() * s) for s in arcs]
        if len(path.points) == 1 or path.cumulative[-1] < 1e-6:
            return [_pair(path.points[0] + self.steps.heading() * s) for s in arcs]
        floats = path.floats()
        cum, xs, ys = floats.cumulative, floats.xs, floats.ys
        (sx, sy), (ex, ey) = floats.start, floats.end if path.beyond is None else _pair(path.beyond)
        out = []
        for s in arcs:
            if s <= 0.0:
                out.append((xs[0] + sx * s, ys[0] + sy * s))
            elif s >= cum[-1]:
                out.append((xs[-1] + ex * (s - cum[-1]), ys[-1] + ey * (s - cum[-1])))
            else:
                out.append((pose1.interp(s, cum, xs), pose1.interp(s, cum, ys)))
        return out

    def _solve(self, t: float, root: np.ndarray, yaw: float, feet: dict[str, np.ndarray], body: np.ndarray,
               foot_rotations: list[pose1.Quat], planted: dict[str, bool]) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Joint rotations for the root and feet: FK, a smooth root drop where a foot is out
        of reach, two-bone IK per leg; returns (joints, root, feet) as reached."""
        sampler = self._sampler()
        sk = self.skeleton
        body = body[:sk.joint_count]
        facing = (math.cos(0.5 * yaw), 0.0, math.sin(0.5 * yaw), 0.0)
        rotations: list[pose1.Quat] = list(map(tuple, body.tolist()))
        rotations[0] = pose1.qmul(facing, rotations[0])
        offsets = self._offsets
        root_world = tuple(_to_world(root))
        global_rot, global_pos = pose1.forward(sk.parents, offsets, rotations, root_world, self._leg_joints)
        ankle_h = sampler.ankle_height * self._scale_of(sampler)
        targets = {}
        for side in SIDES:
            targets[side] = self._catch_up(side, _to_world(feet[side], ankle_h), planted[side])
        speed_limit = self._joint_speed_limit()
        drop = self._reach_drop(t, global_pos, targets)
        px, pz = self._reach_pull(t, global_pos, targets, planted, drop, speed_limit)
        if drop > 0.0 or px or pz:
            root_world = (root_world[0] + px, root_world[1] - drop, root_world[2] + pz)
            for j in self._leg_joints:
                p = global_pos[j]
                global_pos[j] = (p[0] + px, p[1] - drop, p[2] + pz)
        ankles = {}
        for i, side in enumerate(SIDES):
            leg = self._legs[side]
            foot = pose1.qmul(facing, foot_rotations[i])
            ankles[side] = pose1.solve_leg(rotations, sk.parents, leg.hip, leg.knee, leg.ankle, global_rot, global_pos,
                                           targets[side], foot)
        held = self._limit_speed(t, rotations, speed_limit)
        if held and not self._leg_joint_set.isdisjoint(held):
            # a leg (or the root) held back: the ankles are where its rotations take them
            _, reached = pose1.forward(sk.parents, offsets, rotations, root_world, self._leg_joints)
            ankles = {side: reached[self._legs[side].ankle] for side in SIDES}
        root_world, ankles = self._stand(t, root_world, ankles, targets, planted, ankle_h)
        out_feet = {}
        for side, (x, y, z) in ankles.items():
            out_feet[side] = _to_table((x, y - ankle_h, z))
        return self._joints_array(body, rotations, held), _to_table(root_world), out_feet

    def _joints_array(self, body: np.ndarray, rotations: list[pose1.Quat], held: list[int]) -> np.ndarray:
        """``rotations`` as a (J, 4) array: ``body``'s, with the joints the solve changed
        (the root's facing, the legs, the joints held back) written over, row by row (a copy
        and a few rows cost less than an array of every row, or one of those rows)."""
        joints = body.copy()
        for j in self._solved_joints + held:
            joints[j] = rotations[j]
        return joints

    def _stand(self, t: float, root: tuple[float, float, float], ankles: dict[str, tuple[float, float, float]],
               targets: dict[str, tuple[float, float, float]], planted: dict[str, bool],
               ankle_h: float) -> tuple[tuple[float, float, float], dict[str, tuple[float, float, float]]]:
        """Where the body stands (world root and ankles) once the speed limit has held its
        legs back: a planted foot that was on the same target at the last pose stays on it
        and the body is held back instead (a leg that cannot follow the body would drag its
        foot along the table); and a planted leg still catching up that has not come down
        as far as the body did lifts the body instead of going through the table (a foot
        that is down before one in the air: lifting the body for a swing leg that lags
        would take the stance foot off the table)."""
        near, moved = self._on_footprint_m
        was_on = self._on_footprint
        anchored = [side for side in SIDES if planted[side] and side in was_on and math.dist(was_on[side], targets[side]) < moved]
        # in floats: a handful of numbers, where numpy's cost per call outweighs the arithmetic
        if anchored:
            shift = _mean_shift(targets, ankles, anchored)
        else:  # the foot it stood on lifted (or was planted anew): the body comes back, not at once
            dt = t - self._last_t if math.isfinite(self._last_t) else 0.0
            k = math.exp(-dt / STAND_RELEASE_S)
            shift = [v * k for v in self._held_back]
        dx, dy, dz = [0.0 if abs(v) < STAND_ROUNDING_M else v for v in shift]  # legs that reached their targets: rounding
        self._held_back = (dx, dy, dz)
        bearing = [side for side in SIDES if planted[side]] or SIDES
        dy += max(0.0, -min([ankles[side][1] + dy - ankle_h for side in bearing]))
        ankles = {side: (a[0] + dx, a[1] + dy, a[2] + dz) for side, a in ankles.items()}
        self._on_footprint = {side: targets[side] for side in SIDES
                              if planted[side] and math.dist(ankles[side], targets[side]) < near}
        self._ankles = ankles
        return (root[0] + dx, root[1] + dy, root[2] + dz), ankles

    def _limit_speed(self, t: float, rotations: list[pose1.Quat], speed_limit: float) -> list[int]:
        """Hold every joint (in place) within ``speed_limit`` (:meth:`_joint_speed_limit`)
        of where it was at the last pose; returns the joints it held."""
        previous = self._last_joints
        self._last_joints = rotations
        self._held = False  # whether a joint is still catching up (then the pose cannot stand still)
        if previous is None or not math.isfinite(self._last_t):
            return []
        held = pose1.limit_turns(previous, rotations, speed_limit * (t - self._last_t), self._turning)
        self._held = bool(held)
        return held

    def _catch_up(self, side: str, target: list[float], planted: bool) -> tuple[float, float, float]:
        """The ankle's target: a planted foot's leg still catching up (the last pose's ankle
        away from it) aims above its footprint by a part of the distance left, so the foot
        comes down onto the footprint instead of sliding along the table to it."""
        last = self._ankles.get(side)
        if planted and last is not None:
            away = math.hypot(target[0] - last[0], target[2] - last[2])
            target[1] += CATCH_UP_RISE * max(away - CATCH_UP_FREE_FL * self.finger_mm / 1000.0, 0.0)
        return (float(target[0]), float(target[1]), float(target[2]))

    def _joint_speed_limit(self) -> float:
        """Radians per second no joint may exceed: ``JOINT_SPEED_MARGIN`` times the fastest
        turn of the clip of :meth:`speed_gait`."""
        return JOINT_SPEED_MARGIN * GaitSampler.of(self.speed_gait()).max_joint_speed

    def speed_gait(self) -> str:
        """The gait whose joint speed limit holds: the type's, but no faster gait's than the
        contact timing reads (a walk guessed a jog for a while turns no faster than a walk),
        and the timing's own while the type is the default of too few footprints for a guess
        and they had a flight between them (a run's second finger lands a leg's length away
        for a stance of a few frames, too far for a walk's legs). Jumps and a single
        footprint: the type's."""
        kind = self.locomotion_type
        if kind not in CADENCE_RANK or len(self.steps.plants) < 2:
            return kind
        period = self.steps.period()
        timing = "walk"
        for shorter, gait in CADENCE_GAITS:
            if period < shorter:
                timing = gait
                break
        faster, slower = CADENCE_RANK[kind] > CADENCE_RANK[timing], CADENCE_RANK[kind] < CADENCE_RANK[timing]
        return timing if faster or (slower and self._default_in_flight()) else kind

    def _default_in_flight(self) -> bool:
        """Too few footprints for a guess, and a flight between them: the first finger lifted
        before the next landed, as jogging and running fingers do (fingers that came down
        nearly together, or a walk's overlapping steps, say nothing faster)."""
        plants = self.steps.plants
        if len(plants) >= MIN_FOOTPRINTS:
            return False
        first_up = plants[0].t_up
        return first_up is not None and first_up <= plants[-1].t_down

    def _reach_pull(self, t: float, global_pos: list[tuple[float, float, float]],
                    targets: dict[str, tuple[float, float, float]], planted: dict[str, bool],
                    drop: float, speed_limit: float) -> tuple[float, float]:
        """How far (world x, z) the root must move toward a planted foot still out of reach
        once dropped (a finger that landed further than the body had come): the body is
        drawn after the foot, never the foot off its footprint; the pull follows the need
        as fast as a leg at the joint speed limit (``speed_limit``) moves and lets go as fast."""
        need_x = need_z = 0.0
        for side in SIDES:
            if not planted[side]:
                continue
            leg = self._legs[side]
            hip = global_pos[leg.hip]
            target = targets[side]
            dx, dz = target[0] - hip[0], target[2] - hip[2]
            horizontal = math.hypot(dx, dz)
            reach = self._reach[side]
            vertical = hip[1] - drop - target[1]
            allowed = math.sqrt(max(reach * reach - vertical * vertical, 0.0))
            if horizontal > allowed > 0.0:
                excess = (horizontal - allowed) / horizontal
                need_x, need_z = need_x + dx * excess, need_z + dz * excess
        dt = t - self._last_t if math.isfinite(self._last_t) else 0.0
        speed = speed_limit * self.finger_mm / 1000.0
        px, pz = self._pull
        ex, ez = need_x - px, need_z - pz
        gap = math.hypot(ex, ez)
        self._pulling = gap > speed * dt
        if self._pulling and gap > 0.0:
            k = speed * dt / gap
            ex, ez = ex * k, ez * k
        self._pull = (px + ex, pz + ez)
        return self._pull

    def _reach_drop(self, t: float, global_pos: list[tuple[float, float, float]],
                    targets: dict[str, tuple[float, float, float]]) -> float:
        """How far the root must come down for both feet to be in reach; the drop follows
        the need at once (the need changes smoothly) and recovers slowly."""
        need = 0.0
        for side in SIDES:
            leg = self._legs[side]
            hip = global_pos[leg.hip]
            target = targets[side]
            horizontal = math.hypot(target[0] - hip[0], target[2] - hip[2])
            reach = self._reach[side]
            allowed = math.sqrt(max(reach * reach - horizontal * horizontal, 0.0))
            need = max(need, (hip[1] - target[1]) - allowed)
        dt = t - self._last_t if math.isfinite(self._last_t) else 0.0
        need = min(need, MAX_DROP_FL * self.finger_mm / 1000.0)
        self._need = need
        self._drop = max(need, self._drop * math.exp(-dt / DROP_RELEASE_S))
        return self._drop


def _ancestors(parents: Sequence[int], joint: int) -> list[int]:
    chain = [joint]
    while parents[chain[-1]] >= 0:
        chain.append(parents[chain[-1]])
    return chain


def _end_direction(points: np.ndarray, cumulative: np.ndarray, start: bool) -> np.ndarray:
    """Unit direction of the path at one end (over its first or last 10 mm)."""
    if start:
        j = int(np.searchsorted(cumulative, min(10.0, cumulative[-1])))
        direction = points[min(j, len(points) - 1)] - points[0]
    else:
        j = int(np.searchsorted(cumulative, max(cumulative[-1] - 10.0, 0.0)))
        direction = points[-1] - points[max(j - 1, 0)]
    norm = float(np.linalg.norm(direction))
    return direction / norm if norm > 1e-9 else np.array([0.0, -1.0])


def _quats(rows: np.ndarray) -> tuple[pose1.Quat, ...]:
    return tuple(map(tuple, rows.tolist()))


def _mean_shift(targets: Mapping[str, Sequence[float]], reached: Mapping[str, Sequence[float]],
                sides: list[str]) -> list[float]:
    """The mean over ``sides`` of ``targets`` minus ``reached``, per coordinate (added up
    in ``sides`` order from zero, as ``sum()`` would)."""
    x = y = z = 0.0
    for side in sides:
        (ax, ay, az), (bx, by, bz) = targets[side], reached[side]
        x, y, z = x + (ax - bx), y + (ay - by), z + (az - bz)
    n = len(sides)
    return [x / n, y / n, z / n]


def _pair(xy: np.ndarray) -> tuple[float, float]:
    x, y = xy.tolist()
    return x, y


def _to_world(table_mm: np.ndarray, up: float = 0.0) -> list[float]:
    """Table mm (x, y, z up) -> animation world metres (X = x, Y up, Z = y), ``up`` metres
    higher (plain floats: a pose converts a handful of points, where numpy's cost per
    call outweighs the arithmetic)."""
    x, y, z = table_mm.tolist()
    return [x / 1000.0, z / 1000.0 + up, y / 1000.0]


def _to_table(world_m: Sequence[float]) -> np.ndarray:
    return np.array([world_m[0] * 1000.0, world_m[2] * 1000.0, world_m[1] * 1000.0])
