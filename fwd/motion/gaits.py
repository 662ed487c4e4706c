"""Canonical clips: a procedural gait generator on a standard humanoid skeleton.

fwd ships no third-party motion capture. Each locomotion type is generated from a small
set of figures (cadence, speed, duty factor, bounce, knee lift, crouch, arm swing, jump
flight time and distance) taken from measured human motion: the corpus' CMU/SNU clips
(`derived/clip_stats.csv`, FACTS.md) and the biomechanics literature (see docs/motion.md).
Feet are placed first (planted exactly during stance), the pelvis follows, and two-bone
IK makes the legs reach; arms, spine and head are driven by phase-locked oscillators.
A cyclic clip holds one gait cycle plus the first frame of the next one
(``meta["loop"] = (0, N)``), so repeating it is seamless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.ik import solve_leg
from fwd.motion.skeleton import Clip, Skeleton, find_legs, forward_kinematics
from fwd.model import CYCLIC_TYPES, JUMP_TYPES, LOCOMOTION_TYPES

__all__ = ["CYCLIC_TYPES", "JUMP_TYPES", "LOCOMOTION_TYPES", "canonical_clip", "standard_skeleton"]

FPS = 60.0
GRAVITY = 9.81
ANKLE_HEIGHT = 0.08
LEG = 0.82  # hip->knee + knee->ankle (CMU subject 16: 0.82 m)
X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])

# name, parent, offset (metres); the character faces +Z, its left is +X
_BONES: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("Hips", None, (0.0, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (0.09, -0.05, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -0.42, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -0.40, 0.0)),
    ("LeftToe", "LeftFoot", (0.0, -0.07, 0.13)),
    ("LeftToe_End", "LeftToe", (0.0, 0.0, 0.06)),
    ("RightUpLeg", "Hips", (-0.09, -0.05, 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -0.42, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -0.40, 0.0)),
    ("RightToe", "RightFoot", (0.0, -0.07, 0.13)),
    ("RightToe_End", "RightToe", (0.0, 0.0, 0.06)),
    ("Spine", "Hips", (0.0, 0.10, 0.0)),
    ("Chest", "Spine", (0.0, 0.20, 0.0)),
    ("Neck", "Chest", (0.0, 0.22, 0.0)),
    ("Head", "Neck", (0.0, 0.10, 0.0)),
    ("Head_End", "Head", (0.0, 0.18, 0.0)),
    ("LeftArm", "Chest", (0.17, 0.18, 0.0)),
    ("LeftForeArm", "LeftArm", (0.0, -0.28, 0.0)),
    ("LeftHand", "LeftForeArm", (0.0, -0.26, 0.0)),
    ("LeftHand_End", "LeftHand", (0.0, -0.08, 0.0)),
    ("RightArm", "Chest", (-0.17, 0.18, 0.0)),
    ("RightForeArm", "RightArm", (0.0, -0.28, 0.0)),
    ("RightHand", "RightForeArm", (0.0, -0.26, 0.0)),
    ("RightHand_End", "RightHand", (0.0, -0.08, 0.0)),
)
_ROOT_CHANNELS = ("xposition", "yposition", "zposition", "zrotation", "xrotation", "yrotation")
_JOINT_CHANNELS = ("zrotation", "xrotation", "yrotation")


def standard_skeleton() -> Skeleton:
    names = tuple(b[0] for b in _BONES)
    parents = tuple(-1 if b[1] is None else names.index(b[1]) for b in _BONES)
    end = tuple(n.endswith("_End") for n in names)
    channels = tuple(
        _ROOT_CHANNELS if p < 0 else (() if e else _JOINT_CHANNELS) for p, e in zip(parents, end)
    )
    return Skeleton(names, parents, np.array([b[2] for b in _BONES]), channels, end)


# per side: ankle positions (F, 3), foot rotations (F, 4), stance flags (F,)
FootTracks = dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class GaitParams:
    """One cyclic gait; lengths in leg lengths, times in seconds, angles in degrees."""

    steps_per_s: float
    speed_leg_s: float
    duty: float  # fraction of the cycle each foot is on the ground
    bounce: float  # pelvis vertical amplitude (half peak-to-peak)
    running: bool  # pelvis lowest at mid-stance (spring-mass) instead of highest
    crouch: float  # pelvis lowered below the reachable height
    swing_height: float  # peak ankle lift in swing
    knee_lift: float  # forward thigh raise: ankle pulled up and forward early in swing
    step_width: float  # lateral distance of each foot from the centre line
    sway: float  # pelvis lateral amplitude
    trunk_lean: float
    arm_swing: float
    elbow: float
    arm_forward: float  # constant forward arm angle (sneak: hands in front)

    @property
    def cycle_s(self) -> float:
        return 2.0 / self.steps_per_s

    @property
    def stride(self) -> float:
        return self.speed_leg_s * self.cycle_s


# Cadence and speed: the corpus' straight clips (clip_stats.csv): walk (CMU 16_15/16_32:
# 1.7-1.78 steps/s, 1.0-1.16 m/s), jog (16_35/16_36: 2.5-2.57 steps/s, 2.8-2.9 m/s), run
# (16_45/16_55: 2.86-3.1 steps/s, 3.2-4.1 m/s), sneak (120_08: 0.83 steps/s, 0.59 m/s),
# march (SNU WalkSoldier: 1.38 steps/s, 0.42 m/s). Duty factor: walking stance is about
# 60 % of the gait cycle (Perry & Burnfield, Gait Analysis, 2010); running has flight
# phases and stance well under 50 % (Novacheck 1998); the corpus has no foot down 39 % (jog)
# and 46 % (run) of the time (FACTS.md). Pelvis: highest at mid-stance when walking
# (inverted pendulum), lowest when running (spring-mass, Cavagna et al. 1976); corpus
# peak-to-peak 4 cm walking, 7-10 cm jogging/running.
GAITS: dict[str, GaitParams] = {
    "walk": GaitParams(1.75, 1.32, 0.62, 0.022, False, 0.0, 0.10, 0.05, 0.075, 0.025, 3, 18, 15, 0),
    "jog": GaitParams(2.55, 3.45, 0.32, 0.06, True, 0.0, 0.22, 0.10, 0.05, 0.015, 8, 28, 80, 0),
    "run": GaitParams(3.0, 4.6, 0.27, 0.050, True, 0.0, 0.32, 0.14, 0.04, 0.012, 12, 40, 90, 0),
    "sneak": GaitParams(0.9, 0.75, 0.76, 0.012, False, 0.12, 0.12, 0.12, 0.10, 0.03, 28, 8, 70, 35),
    "march": GaitParams(1.4, 0.55, 0.6, 0.02, False, 0.0, 0.30, 0.45, 0.08, 0.02, -2, 50, 10, 0),
}


@dataclass(frozen=True)
class JumpParams:
    """A two-footed jump; lengths in leg lengths, times in seconds."""

    distance: float  # feet travel from take-off to landing
    flight_s: float
    crouch: float  # countermovement depth of the pelvis
    lean: float  # pelvis ahead of the feet at take-off (behind at landing)
    arm_reach: float  # forward/up arm swing at take-off, degrees


# Corpus jumps (clip_stats.csv and derived flights): flights of 0.40-0.60 s; distances
# 1.1-1.2 m (short) and 1.3-2.0 m (long) for 0.82-0.87 m legs; the pelvis drops 0.15-0.25 m
# below standing in the countermovement and rises 0.3-0.5 m at the apex.
JUMPS: dict[str, JumpParams] = {
    "jump_up": JumpParams(0.0, 0.45, 0.30, 0.0, 150),
    "jump_short": JumpParams(1.4, 0.42, 0.30, 0.12, 80),
    "jump_long": JumpParams(2.1, 0.55, 0.34, 0.20, 100),
}


def canonical_clip(locomotion_type: str) -> Clip:
    """The shipped canonical clip of a type (walk, jog, run, sneak, march, jump_up,
    jump_short, jump_long), at human scale (leg 0.82 m), facing and travelling +Z."""
    if locomotion_type in GAITS:
        return _cyclic_clip(locomotion_type, GAITS[locomotion_type])
    if locomotion_type in JUMPS:
        return _jump_clip(locomotion_type, JUMPS[locomotion_type])
    raise MotionError(
        f"unknown locomotion type {locomotion_type!r}; known: {', '.join(LOCOMOTION_TYPES)}"
    )


def _smoothstep5(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def _rot(axis: np.ndarray, degrees: np.ndarray | float) -> np.ndarray:
    return quat.from_axis_angle(axis, np.radians(np.asarray(degrees, dtype=float)))


def _cyclic_clip(name: str, p: GaitParams) -> Clip:
    frames = int(round(p.cycle_s * FPS))
    phase = np.arange(frames + 1) / frames  # frame `frames` starts the next cycle
    t = phase * p.cycle_s
    stride = p.stride * LEG
    speed = stride / p.cycle_s
    stance_travel = speed * p.duty * p.cycle_s

    feet = {}
    for side, sign, offset in (("left", 1.0, 0.0), ("right", -1.0, 0.5)):
        feet[side] = _foot_track(phase, offset, p, stride, stance_travel, sign)
    pelvis_z = speed * t
    mid = p.duty / 2.0
    wave = np.cos(4.0 * math.pi * (phase - mid))
    bounce = (-wave if p.running else wave) * p.bounce * LEG
    sway = p.sway * LEG * np.cos(2.0 * math.pi * (phase - mid))
    pelvis = np.stack([sway, bounce, pelvis_z], axis=1)
    twist = 4.0 * (1.0 if p.running else 1.5) * np.cos(2.0 * math.pi * phase)
    pelvis_rot = quat.multiply(_rot(Y, -twist), _rot(X, p.trunk_lean * 0.3 * np.ones_like(phase)))

    clip = _blank_clip(len(phase), name)
    height = _reachable_height(clip, pelvis, pelvis_rot, feet, margin=0.975) - p.crouch * LEG
    pelvis[:, 1] += height
    _pose_body(clip, pelvis, pelvis_rot, phase, p)
    _solve_feet(clip, feet)
    clip.meta.update({"loop": (0, frames), "cyclic": True, "generator": "fwd.motion.gaits", "stride_m": stride})
    return clip


def _foot_track(
    phase: np.ndarray, offset: float, p: GaitParams, stride: float, stance_travel: float, sign: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ankle positions, foot rotations and stance flags of one foot: planted during stance
    (the pelvis passes over it at mid-stance), a smooth swing (with knee lift) to the next."""
    local = (phase - offset) % 1.0
    strike_cycle = np.floor(phase - offset) + offset  # when this foot last struck, in cycles
    plant = strike_cycle * stride + stance_travel / 2.0
    stance = local < p.duty
    u = np.clip((local - p.duty) / (1.0 - p.duty), 0.0, 1.0)
    z = np.where(stance, plant, plant + stride * _smoothstep5(u))
    # runners pick the foot up at once; walkers roll off the toe first
    lift = p.swing_height * LEG * np.sin(math.pi * u) ** (0.7 if p.running else 1.5)
    # knee lift: early-swing extra height, the foot hangs below a raised thigh
    lift += p.knee_lift * LEG * np.sin(math.pi * np.clip(u * 1.25, 0.0, 1.0)) ** 2
    y = np.where(stance, ANKLE_HEIGHT, ANKLE_HEIGHT + lift)
    x = np.full_like(phase, sign * p.step_width * LEG)
    pitch = np.where(stance, 0.0, 35.0 * np.sin(math.pi * u) * (1.0 - u) - 10.0 * np.sin(math.pi * u) * u)
    rot = _rot(X, pitch)
    return np.stack([x, y, z], axis=1), rot, stance


def _blank_clip(frames: int, name: str) -> Clip:
    sk = standard_skeleton()
    rotations = quat.identity((frames, sk.joint_count))
    positions = np.broadcast_to(sk.offsets, (frames, sk.joint_count, 3)).copy()
    legs = find_legs(sk)
    for leg in legs.values():
        # a slight knee bend fixes the plane IK bends the leg in: knees forward
        rotations[:, leg.knee] = _rot(X, 12.0)
        rotations[:, leg.hip] = _rot(X, -6.0)
        rotations[:, leg.ankle] = _rot(X, -6.0)
    return Clip(sk, FPS, rotations, positions, name=name)


def _reachable_height(
    clip: Clip, pelvis: np.ndarray, pelvis_rot: np.ndarray, feet: FootTracks, margin: float
) -> float:
    """Largest pelvis height offset at which both ankles stay within ``margin`` of full reach."""
    sk = clip.skeleton
    legs = find_legs(sk)
    limit = margin * LEG
    best = math.inf
    for side, leg in legs.items():
        ankle = feet[side][0]
        hip = pelvis + quat.rotate(pelvis_rot, np.broadcast_to(sk.offsets[leg.hip], pelvis.shape))
        horizontal = np.linalg.norm((ankle - hip)[:, [0, 2]], axis=1)
        if np.any(horizontal >= limit):
            raise MotionError("gait parameters put a foot out of reach")
        best = min(best, float(np.min(ankle[:, 1] + np.sqrt(limit**2 - horizontal**2) - hip[:, 1])))
    return best


def _pose_body(clip: Clip, pelvis: np.ndarray, pelvis_rot: np.ndarray, phase: np.ndarray, p: GaitParams) -> None:
    sk = clip.skeleton
    idx = sk.index
    clip.positions[:, 0] = pelvis
    clip.rotations[:, 0] = pelvis_rot
    swing = np.cos(2.0 * math.pi * phase)
    lean = p.trunk_lean * 0.7
    clip.rotations[:, idx("Spine")] = quat.multiply(_rot(Y, 6.0 * swing), _rot(X, lean * 0.5 * np.ones_like(phase)))
    clip.rotations[:, idx("Chest")] = _rot(X, lean * 0.5 * np.ones_like(phase))
    clip.rotations[:, idx("Neck")] = _rot(X, -p.trunk_lean * 0.6 * np.ones_like(phase))
    bob = np.cos(4.0 * math.pi * phase)
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        arm = p.arm_swing * swing * sign - p.arm_forward
        clip.rotations[:, idx(f"{side}Arm")] = quat.multiply(_rot(Z, sign * 8.0), _rot(X, arm))
        elbow = p.elbow + 0.15 * p.arm_swing * (1.0 - sign * swing) + 2.0 * bob
        clip.rotations[:, idx(f"{side}ForeArm")] = _rot(X, -elbow)


def _solve_feet(clip: Clip, feet: FootTracks) -> None:
    legs = find_legs(clip.skeleton)
    everything = np.arange(clip.frame_count)
    rot, pos = forward_kinematics(clip)
    for side, leg in legs.items():
        ankle, foot_rot, _ = feet[side]
        solve_leg(clip, leg, rot, pos, ankle, foot_rot, everything)


def _jump_clip(name: str, p: JumpParams) -> Clip:
    stand, crouch_s, push_s, land_s, recover_s, settle_s = 0.3, 0.45, 0.18, 0.28, 0.45, 0.3
    flight = p.flight_s
    marks = np.cumsum([0.0, stand, crouch_s, push_s, flight, land_s, recover_s, settle_s])
    t = np.arange(int(round(marks[-1] * FPS)) + 1) / FPS
    distance = p.distance * LEG
    lean = p.lean * LEG
    take_off, landing = marks[3], marks[4]
    up = _phase(t, marks[1], marks[2])  # crouch progress
    push = _phase(t, marks[2], marks[3])
    air = np.clip((t - take_off) / flight, 0.0, 1.0)
    absorb = _phase(t, marks[4], marks[5])
    recover = _phase(t, marks[5], marks[6])

    extended = math.sqrt((0.985 * LEG) ** 2 - lean**2) + ANKLE_HEIGHT + 0.05
    standing = math.sqrt((0.975 * LEG) ** 2) + ANKLE_HEIGHT + 0.05
    depth = p.crouch * LEG
    y = standing - depth * np.sin(math.pi * 0.5 * up) ** 2 * (1 - push)
    y = np.where(t >= marks[2], (standing - depth) + (extended - standing + depth) * _smoothstep5(push), y)
    in_air = (t > take_off) & (t < landing)
    vy = GRAVITY * flight / 2.0
    ballistic = extended + vy * (t - take_off) - 0.5 * GRAVITY * (t - take_off) ** 2
    y = np.where(in_air, ballistic, y)
    land_depth = depth * 0.8
    after = t >= landing
    y = np.where(after, extended - (extended - standing + land_depth) * np.sin(math.pi * 0.5 * absorb), y)
    y = np.where(t >= marks[5], (standing - land_depth) + land_depth * _smoothstep5(recover), y)

    z = lean * _smoothstep5(up * 0.5 + push * 0.5)
    z = np.where(in_air, lean + (distance - 2 * lean) * air, z)
    z = np.where(after, distance - lean + lean * _smoothstep5(absorb * 0.4 + recover * 0.6), z)
    pelvis = np.stack([np.zeros_like(t), y, z], axis=1)
    trunk = 30.0 * np.sin(math.pi * 0.5 * up) * (1 - push) + 8.0 * in_air + 25.0 * np.sin(math.pi * absorb) * (1 - recover)
    pelvis_rot = _rot(X, trunk * 0.5)

    feet = {}
    tuck = np.sin(math.pi * air) * (0.18 * LEG)
    foot_z = distance * _smoothstep5(air)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        ankle = np.stack([np.full_like(t, sign * 0.08 * LEG), ANKLE_HEIGHT + tuck, foot_z], axis=1)
        pitch = np.where(in_air, 25.0 * np.sin(math.pi * air), 0.0)
        feet[side] = (ankle, _rot(X, pitch), ~in_air)
    clip = _blank_clip(len(t), name)
    clip.positions[:, 0] = pelvis
    clip.rotations[:, 0] = pelvis_rot
    sk = clip.skeleton
    clip.rotations[:, sk.index("Chest")] = _rot(X, trunk * 0.5)
    clip.rotations[:, sk.index("Neck")] = _rot(X, -trunk * 0.6)
    arm = 50.0 * np.sin(math.pi * 0.5 * up) * (1 - push) - p.arm_reach * _smoothstep5(push) * (1 - _smoothstep5(absorb))
    arm = arm - 20.0 * np.sin(math.pi * absorb) * (1 - recover)
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        clip.rotations[:, sk.index(f"{side}Arm")] = quat.multiply(_rot(Z, sign * 10.0), _rot(X, arm))
        clip.rotations[:, sk.index(f"{side}ForeArm")] = _rot(X, -20.0 * np.ones_like(t))
    _solve_feet(clip, feet)
    clip.meta.update({"cyclic": False, "take_off_s": take_off, "landing_s": landing, "generator": "fwd.motion.gaits"})
    return clip


def _phase(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return np.clip((t - a) / (b - a), 0.0, 1.0)
