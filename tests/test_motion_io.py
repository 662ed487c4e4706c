"""Animation outputs: JSON clip, BVH, preview PNG, the user clip library and `fwd animate`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fwd.cli import main
from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.bvh import read_bvh
from fwd.motion.edit import animate_along_path
from fwd.motion.library import ClipLibrary
from fwd.motion.skeleton import forward_kinematics

PATH = np.c_[np.full(25, 250.0), np.linspace(450.0, 150.0, 25)]
FOOTPRINTS = {
    "footprints": [
        {"x": 300 + (12 if i % 2 else -12), "y": 500 - 30 * i, "t_down": 0.4 * i, "t_up": 0.4 * i + 0.5}
        for i in range(9)
    ]
}


@pytest.fixture(scope="module")
def walk():
    return animate_along_path(PATH, "walk", finger_mm=80.0)


def test_json_clip_rebuilds_the_same_pose(walk) -> None:
    data = json.loads(json.dumps(walk.to_json()))
    sk = data["skeleton"]
    assert sk["joints"][0] == "Hips" and sk["parents"][0] == -1
    assert data["fps"] == walk.clip.fps and len(data["frames"]) == walk.clip.frame_count
    frame = data["frames"][5]
    rotations = np.array(frame["rotations"])
    assert rotations.shape == (len(sk["joints"]), 4)
    # forward kinematics from the JSON alone gives the clip's joint positions
    offsets = np.array(sk["offsets"])
    pos = np.zeros((len(offsets), 3))
    rot = np.zeros((len(offsets), 4))
    for j, p in enumerate(sk["parents"]):
        if p < 0:
            pos[j], rot[j] = frame["root_position"], rotations[j]
        else:
            rot[j] = quat.multiply(rot[p], rotations[j])
            pos[j] = pos[p] + quat.rotate(rot[p], offsets[j])
    _, expected = forward_kinematics(walk.world_clip())
    assert np.abs(pos - expected[5]).max() < 1e-5


def test_bvh_output_reads_back_in_metres(walk) -> None:
    again = read_bvh(walk.to_bvh(), unit_to_m=1.0)
    assert again.frame_count == walk.clip.frame_count
    _, a = forward_kinematics(again)
    _, b = forward_kinematics(walk.world_clip())
    assert np.abs(a - b).max() < 1e-5


def test_outputs_are_at_human_scale_by_default(walk) -> None:
    from fwd.motion.skeleton import leg_length
    from fwd.motion.world import WorldScale

    data = walk.to_json()
    assert data["scale"] == "human" and data["leg_m"] == pytest.approx(0.82)
    assert data["metres_per_table_mm"] == pytest.approx(0.82 / 80.0)
    human = read_bvh(walk.to_bvh())  # unit detection sees a person in metres
    assert human.meta["unit_to_m"] == 1.0
    assert leg_length(human.skeleton) == pytest.approx(0.82, rel=1e-4)
    # the root travels the table path times leg / finger: 300 mm of table -> 3.075 m
    _, pos = forward_kinematics(human)
    travelled = np.ptp(pos[:, 0, 2])
    _, finger_pos = forward_kinematics(walk.clip)
    assert travelled == pytest.approx(np.ptp(finger_pos[:, 0, 2]) * 1000 * 0.82 / 80.0, rel=1e-4)
    assert 2.4 < travelled < 3.6
    centimetres = read_bvh(walk.to_bvh(unit="cm"), unit_to_m=0.01)
    assert np.abs(forward_kinematics(centimetres)[1] - pos).max() < 1e-5
    # finger scale is the table itself, in metres: the old output
    finger = walk.to_json(WorldScale("finger"))
    assert finger["scale"] == "finger" and finger["metres_per_table_mm"] == pytest.approx(0.001)
    assert np.allclose([f["root_position"] for f in finger["frames"]], walk.clip.positions[:, 0], atol=1e-6)
    # a chosen leg and origin: the table point (250, 450) lands on the world origin
    moved = walk.to_json(WorldScale("human", human_leg_m=1.0, origin_mm=(250.0, 450.0)))
    first = np.array(moved["frames"][0]["root_position"])
    assert moved["metres_per_table_mm"] == pytest.approx(1.0 / 80.0)
    expected_xz = (walk.clip.positions[0, 0, [0, 2]] * 1000 - [250.0, 450.0]) / 80.0
    assert first[[0, 2]] == pytest.approx(expected_xz, abs=1e-5)


def test_preview_png_is_written(tmp_path: Path, walk) -> None:
    pytest.importorskip("matplotlib")
    from fwd.model import Footprint
    from fwd.motion.preview import render_preview

    prints = [Footprint(250 + (10 if i % 2 else -10), 440 - 35 * i, i * 0.4, i * 0.4 + 0.5, (i,)) for i in range(8)]
    out = render_preview(walk, PATH, prints, tmp_path / "p.png", title="walk")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 10_000


def test_missing_matplotlib_names_the_extra(monkeypatch, walk, tmp_path: Path) -> None:
    import builtins

    from fwd.errors import ExtraMissing
    from fwd.motion import preview

    real_import = builtins.__import__

    def no_matplotlib(name, *args, **kwargs):
        if name.startswith("matplotlib"):
            raise ImportError("No module named 'matplotlib'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(ExtraMissing, match=r"fwd\[plot\]"):
        preview.render_preview(walk, PATH, [], tmp_path / "x.png")


def test_user_clip_library(tmp_path: Path, corpus: Path) -> None:
    source = corpus / "mocap" / "bvh" / "walk__cmu16_15.bvh"
    (tmp_path / "walk.bvh").write_text(source.read_text())
    (tmp_path / "clips.json").write_text(json.dumps({"clips": [{"type": "walk", "file": "walk.bvh", "loop": [64, 100]}]}))
    library = ClipLibrary.from_folder(tmp_path)
    clip = library.clip("walk")
    assert clip.meta["loop"] == (64, 100) and clip.frame_count == 117
    assert library.clip("run").meta.get("generator") == "fwd.motion.gaits"  # fallback
    animation = animate_along_path(PATH, "walk", 80.0, clip=clip)
    assert animation.summary()["foot_skate"]["max_cm_human"] < 2.0
    assert animation.clip.skeleton.names == clip.skeleton.names

    (tmp_path / "clips.json").write_text(json.dumps({"clips": [{"type": "skip", "file": "walk.bvh"}]}))
    with pytest.raises(MotionError, match=r"clips.json: clip 0: unknown type 'skip'"):
        ClipLibrary.from_folder(tmp_path)
    (tmp_path / "clips.json").write_text(json.dumps({"clips": [{"type": "walk", "file": "walk.bvh", "loop": [100, 500]}]}))
    with pytest.raises(MotionError, match=r"loop range \[100, 500\) must lie inside"):
        ClipLibrary.from_folder(tmp_path).clip("walk")
    (tmp_path / "clips.json").write_text("{\"clips\": [\n  oops]}")
    with pytest.raises(MotionError, match=r"clips.json:2: not valid JSON"):
        ClipLibrary.from_folder(tmp_path)


def test_retime_moves_toward_the_performance_duration_within_limits() -> None:
    from fwd.model import Footprint

    slow = [Footprint(250, 450 - 40 * i, 1.0 * i, 1.0 * i + 1.2, (i,)) for i in range(8)]
    natural = animate_along_path(PATH, "walk", 80.0)
    retimed = animate_along_path(PATH, "walk", 80.0, footprints=slow, retime=True)
    # the performance (8.2 s) is much slower than the walk: slowed down by the 30 % cap
    assert retimed.clip.duration == pytest.approx(natural.clip.duration * 1.3, rel=0.03)
    summary = retimed.summary()
    assert summary["stride_m_human"] == pytest.approx(natural.summary()["stride_m_human"], rel=0.02)
    assert summary["foot_skate"]["max_cm_human"] < 2.0
    jump = animate_along_path(PATH, "jump_long", 80.0, footprints=slow, retime=True)
    assert jump.clip.frame_count == animate_along_path(PATH, "jump_long", 80.0).clip.frame_count


def test_fwd_animate_footprints_json(tmp_path: Path, capsys) -> None:
    steps = tmp_path / "steps.json"
    steps.write_text(json.dumps(FOOTPRINTS))
    out = tmp_path / "walk.json"
    assert main(["animate", str(steps), "--type", "walk", "--finger-mm", "80", "-o", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["type"] == "walk" and report["animation"]["frames"] > 30
    assert report["animation"]["leg_mm"] == pytest.approx(80.0)
    clip = json.loads(out.read_text())
    assert len(clip["frames"]) == report["animation"]["frames"]
    bvh = tmp_path / "walk.bvh"
    assert main(["animate", str(steps), "--type", "march", "-o", str(bvh)]) == 0
    assert read_bvh(bvh, unit_to_m=1.0).frame_count > 30


def test_fwd_animate_errors(tmp_path: Path, capsys) -> None:
    steps = tmp_path / "steps.json"
    steps.write_text(json.dumps({"footprints": FOOTPRINTS["footprints"][:2]}))
    assert main(["animate", str(steps), "--type", "run", "-o", str(tmp_path / "a.bvh")]) == 1
    assert "shorter than one step" in capsys.readouterr().err
    assert main(["animate", str(steps), "--type", "walk", "-o", str(tmp_path / "a.txt")]) == 1
    assert "must end in .bvh or .json" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{\"footprints\": [\n{\"x\": 1,}]}")
    assert main(["animate", str(bad), "--type", "walk", "-o", str(tmp_path / "a.bvh")]) == 1
    assert "bad.json:2: not valid JSON" in capsys.readouterr().err


def test_fwd_animate_recording_from_the_simulator(tmp_path: Path) -> None:
    out = tmp_path / "sim.bvh"
    assert main(["animate", "sim:?type=walk&path=turn90", "--finger-mm", "80", "-o", str(out)]) == 0
    clip = read_bvh(out, unit_to_m=1.0)
    assert clip.frame_count > 30


def test_retime_factor_uses_duration_and_contact_rate() -> None:
    from fwd.model import Footprint
    from fwd.motion.retime import retime_factor

    prints = [Footprint(0, 0, 0.5 * i, 0.5 * i + 0.4, (i,)) for i in range(9)]  # 2 steps/s over 4.4 s
    assert retime_factor(4.4, prints, "walk") == pytest.approx(1.0)
    # same duration, clip stepping at 1.6/s: the performance's 2/s pulls it faster
    assert retime_factor(4.4, prints, "walk", clip_steps_per_s=1.6) == pytest.approx((2.0 / 1.6) ** 0.5)
    assert retime_factor(20.0, prints, "walk") == pytest.approx(1.3)  # capped
    assert retime_factor(1.0, prints, "walk") == pytest.approx(1 / 1.3)
    assert retime_factor(20.0, prints, "jump_long") == 1.0  # ballistic timing stays
