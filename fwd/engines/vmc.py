"""VMC protocol frames of fwd's character (pure: bones in, datagrams out).

VMC (protocol.vmc.info) streams a humanoid as OSC over UDP: ``/VMC/Ext/Root/Pos "root"``
is the model root's pose, ``/VMC/Ext/Bone/Pos name`` each bone's local pose, named after
Unity's ``HumanBodyBones``, position then quaternion, in Unity's axes (left-handed, Y up,
metres). Receivers (EVMC4U, VMC4B, VMC4UE, Warudo, ...) set those local poses on a model
whose bones have identity rotations in a T-pose facing +Z (a VRM model), so fwd's bones
are re-expressed against that rest pose:

- fwd's axes (right-handed, Y up, the character facing +Z with its left at +X) become
  Unity's by mirroring X: position (x, y, z) -> (-x, y, z), quaternion (w, x, y, z) ->
  (w, x, -y, -z). The character then faces +Z with its left at -X, as Unity's humanoids do.
- fwd's rest pose has the arms hanging; a VMC rest pose holds them out sideways. Each arm
  bone's rotation is corrected by the rotation between the two rest directions (C): the
  local rotation sent is C(parent)^-1 * fwd local * C(bone), the local position
  C(parent)^-1 * fwd offset.
- fwd has no shoulder joints: a Shoulder bone is added on the chest, a third of the way to
  the upper arm, and never rotates.
- The root is the hips' ground point, turned to the character's heading (the hips'
  forward direction about Y); the Hips bone is the rest of the hips' pose, straight above it.

The spec asks for bundles of at most 1500 bytes; 21 bones do not fit one, so a frame is
two bundles, each within one Ethernet frame: the first with ``/VMC/Ext/T`` (the frame's
stream time), ``/VMC/Ext/OK 1``, the root and the first bones, the next with
``/VMC/Ext/T`` again (the same time, so a receiver can tell the frame) and the rest. Only the numbers change from frame to
frame: the datagrams are encoded once as templates and each frame writes its floats into
them through one numpy view.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import chain
from dataclasses import dataclass
from typing import Any

import numpy as np

from fwd.engines import oscwire
from fwd.engines.performers import Character, Key, Performers, heading
from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.skeleton import Skeleton

DEFAULT_PORT = 39539  # a VMC receiver ("Marionette") listens here
#: UDP payload that fits one Ethernet frame (1500 bytes less the IP and UDP headers)
MAX_DATAGRAM = 1472
_SIDES = ("Left", "Right")
_LIMBS = ("UpperLeg", "LowerLeg", "Foot", "Shoulder", "UpperArm", "LowerArm", "Hand", "Toes")
#: the bones sent, in Unity's HumanBodyBones order
HUMAN_BONES: tuple[str, ...] = (
    "Hips", "LeftUpperLeg", "RightUpperLeg", "LeftLowerLeg", "RightLowerLeg", "LeftFoot", "RightFoot",
    "Spine", "Chest", "Neck", "Head", "LeftShoulder", "RightShoulder", "LeftUpperArm", "RightUpperArm",
    "LeftLowerArm", "RightLowerArm", "LeftHand", "RightHand", "LeftToes", "RightToes",
)
# fwd (and common BVH) joint names, lower-cased, per HumanBodyBones name of a side's limb
_LIMB_ALIASES = {
    "UpperLeg": ("upleg", "upperleg", "thigh", "hip"),
    "LowerLeg": ("leg", "lowerleg", "shin", "knee"),
    "Foot": ("foot", "ankle"),
    "Toes": ("toe", "toes", "toebase"),
    "Shoulder": ("shoulder", "collar", "clavicle"),
    "UpperArm": ("arm", "upperarm"),
    "LowerArm": ("forearm", "lowerarm", "elbow"),
    "Hand": ("hand", "wrist"),
}
_TRUNK_ALIASES = {
    "hips": "Hips", "pelvis": "Hips", "spine": "Spine", "chest": "Chest", "spine1": "Chest",
    "neck": "Neck", "head": "Head",
}
_ARM_BONES = ("UpperArm", "LowerArm", "Hand")
SHOULDER_FRACTION = 1.0 / 3.0  # of the chest-to-upper-arm offset, where a made-up shoulder sits


def human_bone_of(joint: str) -> str | None:
    """The HumanBodyBones name of an fwd / BVH joint name, or None."""
    lowered = joint.lower().replace("_", "").replace(".", "")
    if lowered in _TRUNK_ALIASES:
        return _TRUNK_ALIASES[lowered]
    for side in _SIDES:
        prefix = side.lower()
        if lowered.startswith(prefix):
            rest = lowered[len(prefix):]
            for limb, aliases in _LIMB_ALIASES.items():
                if rest in aliases:
                    return side + limb
    return None


# -- quaternions as 4x4 matrices on (w, x, y, z), so constant products fold into one map --
def _left(a: np.ndarray) -> np.ndarray:
    """M with M @ q == a * q."""
    w, x, y, z = a
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _right(b: np.ndarray) -> np.ndarray:
    """M with M @ q == q * b."""
    w, x, y, z = b
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


#: fwd (w, x, y, z) -> Unity (x, y, z, w) mirrored in X: (x, -y, -z, w)
_TO_UNITY = np.array([[0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, -1], [1, 0, 0, 0]], dtype=float)


def unity_position(p: Sequence[float]) -> tuple[float, float, float]:
    return (-float(p[0]), float(p[1]), float(p[2]))


def unity_rotation(q: Sequence[float]) -> tuple[float, float, float, float]:
    """fwd (w, x, y, z) -> Unity (x, y, z, w)."""
    w, x, y, z = (float(v) for v in q)
    return (x, -y, -z, w)


@dataclass(frozen=True)
class _Bone:
    name: str
    joint: int  # fwd joint, -1 for a made-up shoulder
    parent: str  # VMC parent bone ("" for Hips)
    offset: np.ndarray  # local position, fwd axes, in the parent's corrected frame
    rest_fix: np.ndarray  # C: fwd rest direction from the T-pose one


class VmcRig:
    """How one fwd skeleton (offsets in output metres) maps onto HumanBodyBones."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        joints: dict[str, int] = {}
        for j, name in enumerate(skeleton.names):
            bone = human_bone_of(name)
            if bone is not None and not skeleton.end_sites[j] and bone not in joints:
                joints[bone] = j
        if joints.get("Hips") != 0:
            raise MotionError("VMC needs the skeleton's root joint to be the hips (a joint named 'Hips')")
        self.bones = self._bones(joints)
        missing = [b for b in HUMAN_BONES if b not in {bone.name for bone in self.bones}]
        self.missing = tuple(missing)

    def _bones(self, joints: dict[str, int]) -> tuple[_Bone, ...]:
        sk = self.skeleton
        owner = {j: bone for bone, j in joints.items()}
        fixes = {bone: self._rest_fix(bone, joints) for bone in joints}
        bones: dict[str, _Bone] = {}
        for name in HUMAN_BONES:
            j = joints.get(name)
            if j is None:
                shoulder = self._made_up_shoulder(name, joints, owner)
                if shoulder is not None:
                    bones[name] = shoulder
                continue
            if j == 0:
                bones[name] = _Bone(name, 0, "", np.zeros(3), quat.identity())
                continue
            parent_joint = sk.parents[j]
            parent = owner.get(parent_joint)
            if parent is None:
                raise MotionError(f"joint {sk.names[j]!r}: its parent {sk.names[parent_joint]!r} is not a VMC bone")
            offset = sk.offsets[j]
            side_shoulder = name.replace("UpperArm", "Shoulder")
            if name.endswith("UpperArm") and side_shoulder not in joints and side_shoulder in bones:
                parent = side_shoulder
                offset = offset * (1.0 - SHOULDER_FRACTION)
            parent_fix = fixes.get(parent, quat.identity())
            bones[name] = _Bone(name, j, parent, quat.rotate(quat.conjugate(parent_fix), offset), fixes[name])
        return tuple(bones[n] for n in HUMAN_BONES if n in bones)

    def _made_up_shoulder(self, name: str, joints: dict[str, int], owner: dict[int, str]) -> _Bone | None:
        if not name.endswith("Shoulder"):
            return None
        arm = joints.get(name.replace("Shoulder", "UpperArm"))
        if arm is None or owner.get(self.skeleton.parents[arm]) not in ("Chest", "Spine"):
            return None
        parent = owner[self.skeleton.parents[arm]]
        return _Bone(name, -1, parent, self.skeleton.offsets[arm] * SHOULDER_FRACTION, quat.identity())

    def _rest_fix(self, bone: str, joints: dict[str, int]) -> np.ndarray:
        """For arm bones: the rotation from the T-pose direction (sideways) to fwd's rest one."""
        side = next((s for s in _SIDES if bone.startswith(s)), None)
        if side is None or bone[len(side):] not in _ARM_BONES:
            return quat.identity()
        rest = self.skeleton.rest_positions()
        upper, lower = joints.get(side + "UpperArm"), joints.get(side + "LowerArm")
        if upper is None or lower is None:
            return quat.identity()
        hanging = rest[lower] - rest[upper]
        sideways = np.array([1.0 if side == "Left" else -1.0, 0.0, 0.0])  # fwd: the character's left is +X
        return quat.between(sideways, hanging)


class VmcEncoder:
    """Datagrams of VMC frames for one rig; :meth:`frame` fills them in place."""

    def __init__(self, rig: VmcRig, max_datagram: int = MAX_DATAGRAM) -> None:
        self.rig = rig
        self.joint_count = rig.skeleton.joint_count
        moving = [b for b in rig.bones if b.joint > 0]
        fixes = {b.name: b.rest_fix for b in rig.bones}
        # every moving bone's Unity rotation is a fixed linear map of its fwd local rotation:
        # one (4 bones, 4 joints) block matrix maps all joints' quaternions at once
        self._map = np.zeros((4 * len(moving), 4 * self.joint_count))
        for row, bone in enumerate(moving):
            block = _TO_UNITY @ _left(quat.conjugate(fixes[bone.parent])) @ _right(bone.rest_fix)
            self._map[4 * row:4 * row + 4, 4 * bone.joint:4 * bone.joint + 4] = block
        self._build(max_datagram, moving)

    def _build(self, max_datagram: int, moving: list[_Bone]) -> None:
        builder = _TemplateBuilder(max_datagram)
        builder.start_bundle()
        builder.add("t", "/VMC/Ext/T", 0.0)
        builder.add("ok", "/VMC/Ext/OK", 1)
        builder.add("root", "/VMC/Ext/Root/Pos", "root", *([0.0] * 7))
        for bone in self.rig.bones:
            # offsets never change (the hips' is written per frame), nor a made-up shoulder's rotation
            values = (*unity_position(bone.offset), 0.0, 0.0, 0.0, 1.0)
            builder.add(bone.name, "/VMC/Ext/Bone/Pos", bone.name, *values, restart=("t", "/VMC/Ext/T", 0.0))
        self.buffer, self.datagrams, fields = builder.finish()
        self._words = np.frombuffer(self.buffer, dtype=">f4")
        times = [w for (w,) in fields["t"]]
        # the words written per frame, in the order :meth:`frame` lays its values out
        self._times = len(times)
        self._targets = np.array(
            times + fields["root"][0] + fields["Hips"][0] + [w for b in moving for w in fields[b.name][0][3:]],
            dtype=int,
        )
        self._values = np.zeros(len(self._targets))
        self.bone_count = len(self.rig.bones)

    def frame(self, t: float, hips: Sequence[float], rotations: np.ndarray) -> list[memoryview]:
        """The datagrams of one frame: ``hips`` the hips' world position (fwd axes, metres),
        ``rotations`` every fwd joint's local rotation (w, x, y, z), (J, 4) or flat (4 J)."""
        flat = np.ravel(rotations)
        if flat.shape != (4 * self.joint_count,):
            raise MotionError(f"a frame needs {self.joint_count} joint rotations, got {flat.size / 4:g}")
        gw, gx, gy, gz = flat[:4].tolist()
        facing = heading(gw, gx, gy, gz)
        c, s = math.cos(0.5 * facing), math.sin(0.5 * facing)
        n = self._times
        values = self._values
        values[:n] = t
        # root: the hips' ground point turned to the heading; Hips: heading^-1 * hips rotation
        hw, hx, hy, hz = c * gw + s * gy, c * gx - s * gz, c * gy - s * gw, c * gz + s * gx
        values[n:n + 14] = (-float(hips[0]), 0.0, float(hips[2]), 0.0, -s, 0.0, c,
                            0.0, float(hips[1]), 0.0, hx, -hy, -hz, hw)
        values[n + 14:] = self._map @ flat
        self._words[self._targets] = values
        return self.datagrams


class _TemplateBuilder:
    """Lays messages out in bundles of at most ``max_datagram`` bytes, recording where each
    message's float arguments sit (as indices of 4-byte words of the whole buffer)."""

    def __init__(self, max_datagram: int) -> None:
        self.max_datagram = max_datagram
        self.bundles: list[list[tuple[str, bytes, list[int]]]] = []
        self.sizes: list[int] = []

    def start_bundle(self) -> None:
        self.bundles.append([])
        self.sizes.append(len(oscwire.BUNDLE_PREFIX) + len(oscwire.IMMEDIATELY))

    def add(self, key: str, address: str, *args: oscwire.Argument,
            restart: tuple[str, str, float] | None = None) -> None:
        encoded = oscwire.message(address, *args)
        if self.sizes[-1] + 4 + len(encoded) > self.max_datagram:
            if not self.bundles[-1] or restart is None:
                raise MotionError(f"a VMC message of {len(encoded)} bytes does not fit a {self.max_datagram}-byte datagram")
            self.start_bundle()
            self.add(*restart)
        self.bundles[-1].append((key, encoded, _float_words(address, args)))
        self.sizes[-1] += 4 + len(encoded)

    def finish(self) -> tuple[bytearray, list[memoryview], dict[str, list[list[int]]]]:
        buffer = bytearray()
        spans = []
        fields: dict[str, list[list[int]]] = {}
        for elements in self.bundles:
            start = len(buffer)
            buffer += oscwire.BUNDLE_PREFIX + oscwire.IMMEDIATELY
            for key, encoded, words in elements:
                buffer += len(encoded).to_bytes(4, "big")
                base = len(buffer) // 4
                fields.setdefault(key, []).append([base + w for w in words])
                buffer += encoded
            spans.append((start, len(buffer)))
        view = memoryview(buffer)
        return buffer, [view[a:b] for a, b in spans], fields


def _float_words(address: str, args: Sequence[oscwire.Argument]) -> list[int]:
    """Word indices, within the encoded message, of its float arguments."""
    offset = len(oscwire.osc_string(address)) + len(oscwire.osc_string(oscwire.type_tags(args)))
    words = []
    for arg in args:
        if isinstance(arg, float):
            words.append(offset // 4)
            offset += 4
        elif isinstance(arg, bool):
            continue
        elif isinstance(arg, int):
            offset += 4
        else:
            offset += len(oscwire.osc_string(str(arg)))
    return words


class VmcStream:
    """The followed performer's poses as VMC datagrams (one encoder per character)."""

    def __init__(self, performers: Performers, max_datagram: int = MAX_DATAGRAM) -> None:
        self.performers = performers
        self.max_datagram = max_datagram
        self._encoders: dict[Key, VmcEncoder] = {}
        self.frames = 0
        #: /VMC/Ext/T counts from the first frame sent: a float32 keeps a stream clock that
        #: has run for days (a device's uptime) only to about 10 ms, too coarse for 60 Hz
        self.t0: float | None = None

    def pose(self, character: Character, body: dict[str, Any]) -> list[memoryview]:
        """Datagrams of one ``pose`` message, or none when another performer is followed."""
        if self.performers.followed() is not character:
            return []
        key = (character.device, character.performance)
        encoder = self._encoders.get(key)
        if encoder is None or encoder.rig.skeleton is not character.skeleton:  # new, or a new skeleton
            self._encoders = {k: e for k, e in self._encoders.items() if k in self.performers.characters}
            encoder = self._encoders[key] = VmcEncoder(VmcRig(character.skeleton), self.max_datagram)
        joints = body["joints"]
        if len(joints) != encoder.joint_count:
            raise MotionError(f"{character.device}: pose of performance {character.performance} has "
                              f"{len(joints)} joints, its skeleton {encoder.joint_count}")
        # straight from the JSON lists: three times faster than np.asarray of nested lists
        flat = np.fromiter(chain.from_iterable(joints), dtype=float, count=4 * encoder.joint_count)
        self.frames += 1
        t = float(body["t"])
        if self.t0 is None:
            self.t0 = t
        return encoder.frame(t - self.t0, character.hips(body["root"]), flat)
