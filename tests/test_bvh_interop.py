"""fwd's BVH as an independent parser (bvhio) reads it: the same joints, frames, frame time
and the same motion, at human scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fwd.cli import main
from fwd.motion.edit import animate_along_path
from fwd.motion.skeleton import forward_kinematics

bvhio = pytest.importorskip("bvhio", reason="bvhio (test extra) reads BVH independently of fwd")

# a walk that turns 90 degrees on the table (mm): the root's path is not a straight line
TURN = np.r_[np.c_[np.full(15, 250.0), np.linspace(450.0, 250.0, 15)],
             np.c_[np.linspace(265.0, 450.0, 13), np.full(13, 235.0)]]


@pytest.fixture(scope="module")
def turning_walk():
    return animate_along_path(TURN, "walk", finger_mm=75.0)


def _world_positions(hierarchy, names: list[str], frame: int) -> np.ndarray:
    hierarchy.loadPose(frame)
    joints = {joint.Name: joint for joint, *_ in hierarchy.layout()}
    return np.array([list(joints[n].PositionWorld) for n in names])


def test_bvhio_reads_joints_frames_frame_time_and_root_path(tmp_path: Path, turning_walk) -> None:
    out = tmp_path / "walk.bvh"
    out.write_text(turning_walk.to_bvh())
    container = bvhio.readAsBvh(str(out))
    world = turning_walk.world_clip()
    sk = world.skeleton
    joints = [n for n, end in zip(sk.names, sk.end_sites) if not end]
    assert container.FrameCount == world.frame_count
    assert container.FrameTime == pytest.approx(1.0 / world.fps, abs=1e-6)
    hierarchy = bvhio.readAsHierarchy(str(out))
    assert [joint.Name for joint, *_ in hierarchy.layout()] == joints
    assert len(joints) == 19
    _, expected = forward_kinematics(world)
    index = [sk.names.index(n) for n in joints]
    root_path = []
    for frame in range(0, world.frame_count, 7):
        positions = _world_positions(hierarchy, joints, frame)
        # every joint where fwd puts it: rotation orders, offsets and channels read alike
        assert np.abs(positions - expected[frame, index]).max() < 1e-5
        root_path.append(positions[0])
    root_path = np.array(root_path)
    # human scale: hips at a person's height, the walk metres long, the turn visible
    assert 0.8 < np.median(root_path[:, 1]) < 1.0
    assert np.ptp(root_path[:, 2]) > 1.5 and np.ptp(root_path[:, 0]) > 1.5


def test_fwd_animate_writes_a_person_sized_bvh_by_default(tmp_path: Path) -> None:
    human, finger = tmp_path / "human.bvh", tmp_path / "finger.bvh"
    uri = "sim:?type=walk&path=straight&seed=3"
    assert main(["animate", uri, "--finger-mm", "75", "-o", str(human)]) == 0
    assert main(["animate", uri, "--finger-mm", "75", "--scale", "finger", "-o", str(finger)]) == 0
    heights = []
    for path in (human, finger):
        hierarchy = bvhio.readAsHierarchy(str(path))
        hips = [_world_positions(hierarchy, ["Hips"], f)[0, 1] for f in (0, 10, 20)]
        heights.append(float(np.mean(hips)))
    assert 0.8 < heights[0] < 1.0  # metres: a person
    assert heights[0] / heights[1] == pytest.approx(0.82 / 0.075, rel=1e-3)
