"""BVH reading/writing and forward kinematics against the corpus ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fwd.errors import BVHError
from fwd.motion.bvh import read_bvh, write_bvh
from fwd.motion.skeleton import find_legs, forward_kinematics, leg_length

MINIMAL = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 XPOSITION YPOSITION ZPOSITION ZROTATION XROTATION YROTATION
  JOINT leftUpLeg
  {
    OFFSET 10 0 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT leftLeg
    {
      OFFSET 0 -40 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT leftFoot
      {
        OFFSET 0 -40 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        End Site
        {
          OFFSET 0 -5 12
        }
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0 0 0 0 0 0 0
5 91 2 10 20 30 -30 0 0 45 0 0 0 10 0
"""


def corpus_clips(corpus: Path) -> list[dict]:
    return json.loads((corpus / "mocap" / "manifest.json").read_text())


def test_every_corpus_bvh_loads_and_feet_match_derived_within_1mm(corpus: Path) -> None:
    mocap = corpus / "mocap"
    entries = corpus_clips(corpus)
    assert len(entries) >= 30
    for entry in entries:
        clip = read_bvh(mocap / entry["file"])
        assert clip.meta["unit_to_m"] == pytest.approx(entry["units_to_metres"]), entry["file"]
        derived = np.load(mocap / entry["derived"])
        names = [str(n) for n in derived["joint_names"]]
        legs = find_legs(clip.skeleton)
        found = [clip.skeleton.names[getattr(legs[s], k)] for s in ("left", "right") for k in ("ankle", "toe")]
        assert found == names[1:], entry["file"]
        _, positions = forward_kinematics(clip)
        feet = positions[:, [clip.skeleton.index(n) for n in names[1:]]]
        assert feet.shape == derived["feet_pos"].shape
        assert np.abs(feet - derived["feet_pos"]).max() < 1e-3, entry["file"]
        root = positions[:, clip.skeleton.index(names[0])]
        assert np.abs(root - derived["root_pos"]).max() < 1e-3, entry["file"]
        assert leg_length(clip.skeleton, legs) == pytest.approx(float(derived["leg_length_m"]), abs=1e-3)
        assert clip.fps == pytest.approx(entry["fps"], rel=1e-4)


def test_write_then_read_round_trips(corpus: Path) -> None:
    for name in ("sneak__cmu120_08_win.bvh", "march__snu_wd2_WalkSoldier00.bvh", "jog__cmu16_35.bvh"):
        clip = read_bvh(corpus / "mocap" / "bvh" / name)
        text = write_bvh(clip)
        again = read_bvh(text, unit_to_m=1.0)
        assert write_bvh(again) == text  # textual fixed point
        assert again.skeleton.names == clip.skeleton.names
        assert again.skeleton.channels == clip.skeleton.channels
        assert np.abs(again.skeleton.offsets - clip.skeleton.offsets).max() < 1e-6
        a, b = forward_kinematics(clip)[1], forward_kinematics(again)[1]
        assert np.abs(a - b).max() < 1e-5  # micrometre precision of the written numbers


def test_minimal_text_channels_case_insensitive_order_per_joint_and_end_site() -> None:
    clip = read_bvh(MINIMAL, name="minimal")
    assert clip.meta["unit_to_m"] == 0.01  # 80-unit legs are centimetres
    assert clip.skeleton.names[-1] == "leftFoot_End"
    assert clip.skeleton.rotation_order(1) == "XYZ"
    assert clip.skeleton.rotation_order(2) == "ZXY"
    _, pos = forward_kinematics(clip)
    assert pos[0, 0] == pytest.approx([0.0, 0.9, 0.0])
    assert pos[0, 3] == pytest.approx([0.1, 0.1, 0.0])  # foot 80 cm below the hip joint
    assert pos[1, 0] == pytest.approx([0.05, 0.91, 0.02])
    # frame 1: knee bent 45 degrees about X moves the foot forward (+z) and up
    knee_to_foot = pos[1, 3] - pos[1, 2]
    assert np.linalg.norm(knee_to_foot) == pytest.approx(0.4)


def test_syntax_error_names_line() -> None:
    broken = MINIMAL.replace("OFFSET 0 -40 0\n      CHANNELS 3 Zrotation", "OFFSET 0 -40 zero\n      CHANNELS 3 Zrotation", 1)
    with pytest.raises(BVHError, match=r"broken:12: expected OFFSET value, found 'zero'"):
        read_bvh(broken, name="broken")
    with pytest.raises(BVHError, match=r":5: unknown channel 'WROTATION'"):
        read_bvh(MINIMAL.replace("YROTATION", "WROTATION"), name="x")
    with pytest.raises(BVHError, match=r"bad motion value 'nan!'"):
        read_bvh(MINIMAL.replace("0 10 0\n", "0 nan! 0\n"), name="x")
    with pytest.raises(BVHError, match=r"x:30: .Frames: 3. declared but only 2 complete frames"):
        read_bvh(MINIMAL.replace("Frames: 2", "Frames: 3"), name="x")


def test_file_error_names_path(tmp_path: Path) -> None:
    path = tmp_path / "bad.bvh"
    path.write_text(MINIMAL.replace("{\n  OFFSET 0 0 0", "[\n  OFFSET 0 0 0", 1))
    with pytest.raises(BVHError, match=rf"{path}:3: expected '{{'"):
        read_bvh(path)


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    missing = tmp_path / "nope.bvh"
    with pytest.raises(BVHError, match=rf"{missing}: cannot read"):
        read_bvh(str(missing))


def test_zero_frames_gives_an_empty_clip_that_round_trips() -> None:
    text = MINIMAL.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.0333333\n"
    clip = read_bvh(text)
    assert clip.frame_count == 0
    assert clip.rotations.shape == (0, 5, 4)
    again = read_bvh(write_bvh(clip), unit_to_m=1.0)
    assert again.frame_count == 0
    assert again.skeleton.names == clip.skeleton.names


def test_written_bvh_agrees_with_an_independent_parser(tmp_path: Path) -> None:
    bvhio = pytest.importorskip("bvhio")
    from fwd.motion.gaits import canonical_clip

    for kind in ("walk", "jump_long"):
        clip = canonical_clip(kind)
        path = tmp_path / f"{kind}.bvh"
        path.write_text(write_bvh(clip))
        hierarchy = bvhio.readAsHierarchy(str(path))
        joints = {joint.Name: joint for joint, _, _ in hierarchy.layout()}
        _, positions = forward_kinematics(clip)
        for frame in (0, clip.frame_count // 3, clip.frame_count - 1):
            hierarchy.loadPose(frame)
            for name, joint in joints.items():
                ours = positions[frame, clip.skeleton.index(name)]
                assert np.abs(np.array(joint.PositionWorld) - ours).max() < 1e-5, (kind, frame, name)


def test_position_channels_on_a_child_joint_replace_its_offset_and_crlf_is_fine() -> None:
    text = """HIERARCHY\r
ROOT joint_Root\r
{\r
  OFFSET 0 0 0\r
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r
  JOINT Hips\r
  {\r
    OFFSET 0 0 0\r
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r
    End site\r
    {\r
      OFFSET 0 10 0\r
    }\r
  }\r
}\r
MOTION\r
Frames: 1\r
Frame Time: 0.0166667\r
0 0 0 0 0 0 12 95 -3 0 90 0\r
"""
    clip = read_bvh(text, unit_to_m=0.01)
    _, pos = forward_kinematics(clip)
    assert pos[0, 1] == pytest.approx([0.12, 0.95, -0.03])  # the Hips position channels, not OFFSET
    assert pos[0, 2] == pytest.approx([0.12, 1.05, -0.03])  # End Site above, yaw does not move it
    assert clip.fps == pytest.approx(60.0, rel=1e-4)
    again = read_bvh(write_bvh(clip), unit_to_m=1.0)
    assert np.abs(forward_kinematics(again)[1] - pos).max() < 1e-6
