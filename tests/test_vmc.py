"""VMC frames of fwd's character, read back by an independent receiver (python-osc)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pythonosc", reason="python-osc (test extra) is the independent VMC receiver")

from fwd.engines.vmc import HUMAN_BONES, MAX_DATAGRAM, VmcEncoder, VmcRig, human_bone_of  # noqa: E402
from fwd.errors import MotionError  # noqa: E402
from fwd.motion.edit import animate_along_path  # noqa: E402
from fwd.motion.gaits import standard_skeleton  # noqa: E402
from fwd.motion.skeleton import forward_kinematics  # noqa: E402
from vmc_receiver import VmcReceiver  # noqa: E402

TURN = np.r_[np.c_[np.full(15, 250.0), np.linspace(450.0, 250.0, 15)],
             np.c_[np.linspace(265.0, 450.0, 13), np.full(13, 235.0)]]
FWD_OF = {"LeftUpperLeg": "LeftUpLeg", "LeftLowerLeg": "LeftLeg", "LeftToes": "LeftToe", "LeftUpperArm": "LeftArm",
          "LeftLowerArm": "LeftForeArm"}


def _fwd_name(bone: str) -> str:
    for side in ("Left", "Right"):
        if bone.startswith(side):
            return FWD_OF.get("Left" + bone[len(side):], "Left" + bone[len(side):]).replace("Left", side, 1)
    return bone


@pytest.fixture(scope="module")
def walk_clip():
    return animate_along_path(TURN, "walk", 75.0).world_clip()  # human scale


@pytest.fixture(scope="module")
def received(walk_clip) -> VmcReceiver:
    encoder = VmcEncoder(VmcRig(walk_clip.skeleton))
    receiver = VmcReceiver()
    for f in range(walk_clip.frame_count):
        for datagram in encoder.frame(f / walk_clip.fps, walk_clip.positions[f, 0], walk_clip.rotations[f]):
            receiver.feed(bytes(datagram))
    return receiver


def test_every_frame_carries_every_bone_within_one_ethernet_frame(received, walk_clip) -> None:
    assert len(received.frames) == walk_clip.frame_count
    assert max(received.datagram_sizes) <= MAX_DATAGRAM
    assert len(received.datagram_sizes) == 2 * walk_clip.frame_count  # 21 bones: two bundles a frame
    for frame in received.frames:
        assert frame.ok == 1 and frame.root is not None
        assert sorted(frame.bones) == sorted(HUMAN_BONES)
    times = [f.t for f in received.frames]
    assert times == pytest.approx(np.arange(walk_clip.frame_count) / walk_clip.fps, abs=1e-6)


def test_the_receiver_rebuilds_every_joint_where_fwd_puts_it(received, walk_clip) -> None:
    _, expected = forward_kinematics(walk_clip)
    names = walk_clip.skeleton.names
    worst = 0.0
    for f, frame in enumerate(received.frames):
        world = frame.world()
        for bone, position in world.items():
            if bone.endswith("Shoulder"):
                continue  # fwd has none: made up on the chest
            fwd = expected[f, names.index(_fwd_name(bone))]
            unity = np.array([-fwd[0], fwd[1], fwd[2]])  # Unity is fwd mirrored in X
            worst = max(worst, float(np.abs(position - unity).max()))
    assert worst < 1e-4  # metres: float32 on the wire, a walk metres long


def test_root_is_the_ground_point_of_the_hips_turned_to_the_heading(received, walk_clip) -> None:
    frame = received.frames[0]
    position, rotation = frame.root
    hips_local = frame.bones["Hips"][0]
    assert position[1] == 0.0 and hips_local[0] == 0.0 and hips_local[2] == 0.0
    assert 0.8 < hips_local[1] < 1.0  # a person's hips, metres
    # the walk starts up the table (toward -y): fwd -Z, Unity -Z: a half turn about Y
    assert abs(rotation[1]) > 0.99 and abs(rotation[0]) < 1e-6 and abs(rotation[2]) < 1e-6
    end_position, end_rotation = received.frames[-1].root
    # after the turn it walks toward +x on the table: Unity -X, heading -90 degrees
    assert end_position[0] < position[0] - 1.5
    assert 2 * np.degrees(np.arctan2(end_rotation[1], end_rotation[3])) == pytest.approx(-90.0, abs=15.0)


def test_rest_offsets_are_a_t_pose_facing_z(walk_clip) -> None:
    encoder = VmcEncoder(VmcRig(walk_clip.skeleton))
    receiver = VmcReceiver()
    for datagram in encoder.frame(0.0, walk_clip.positions[0, 0], walk_clip.rotations[0]):
        receiver.feed(bytes(datagram))
    bones = receiver.frames[0].bones
    # with identity rotations a receiver's model stands in a T-pose: arms out along X, the
    # character's left at -X (Unity), legs down, toes forward (+Z)
    assert bones["LeftLowerArm"][0] == pytest.approx([-0.28, 0.0, 0.0], abs=1e-6)
    assert bones["RightHand"][0] == pytest.approx([0.26, 0.0, 0.0], abs=1e-6)
    assert bones["LeftUpperLeg"][0] == pytest.approx([-0.09, -0.05, 0.0], abs=1e-6)
    assert bones["LeftLowerLeg"][0] == pytest.approx([0.0, -0.42, 0.0], abs=1e-6)
    assert bones["RightToes"][0][2] > 0.1
    assert bones["LeftShoulder"][1] == pytest.approx([0.0, 0.0, 0.0, 1.0])


def test_joint_names_map_to_human_bones() -> None:
    assert [human_bone_of(n) for n in ("Hips", "LeftUpLeg", "RightLeg", "LeftToeBase", "RightForeArm",
                                       "LeftArm", "Spine1", "left_shoulder", "Head_End")] == [
        "Hips", "LeftUpperLeg", "RightLowerLeg", "LeftToes", "RightLowerArm", "LeftUpperArm", "Chest",
        "LeftShoulder", None]
    rig = VmcRig(standard_skeleton())
    assert rig.missing == () and [b.name for b in rig.bones] == list(HUMAN_BONES)


def test_a_skeleton_without_hips_at_its_root_is_refused() -> None:
    sk = standard_skeleton()
    renamed = type(sk)(("Pelvis0",) + sk.names[1:], sk.parents, sk.offsets, sk.channels, sk.end_sites)
    with pytest.raises(MotionError, match="root joint to be the hips"):
        VmcRig(renamed)
