"""The live pose's plain-float and table kernels agree with the vectorised forms they stand in for."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fwd.live import _rounded, _rounded_point
from fwd.motion import ik, pose1, quat
from fwd.motion.blend import RotationOffset
from fwd.motion.gaits import canonical_clip
from fwd.motion.skeleton import find_legs, forward_kinematics


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _tuples(a: np.ndarray) -> list[tuple[float, ...]]:
    return [tuple(row) for row in a.tolist()]


def _rotation_gap(a: np.ndarray, b: np.ndarray) -> float:
    """Largest component difference, row by row (a quaternion and its negative are one rotation)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return float(np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1)).max())


def test_forward_kinematics_of_one_frame_is_the_clips() -> None:
    clip = canonical_clip("walk")
    sk = clip.skeleton
    want_rot, want_pos = forward_kinematics(clip)
    frame = 17
    root = tuple(clip.positions[frame, 0].tolist())
    rot, pos = pose1.forward(sk.parents, _tuples(clip.positions[frame]), _tuples(clip.rotations[frame]), root)
    assert np.abs(np.array(rot) - want_rot[frame]).max() < 1e-12
    assert np.abs(np.array(pos) - want_pos[frame]).max() < 1e-12
    legs = find_legs(sk)
    only = sorted({legs["left"].hip, legs["left"].knee, legs["left"].ankle, 0})
    rot, pos = pose1.forward(sk.parents, _tuples(clip.positions[frame]), _tuples(clip.rotations[frame]), root, only)
    assert [j for j, p in enumerate(pos) if p is not None] == only
    assert np.abs(np.array([pos[j] for j in only]) - want_pos[frame, only]).max() < 1e-12


@pytest.mark.parametrize("reach", [0.6, 0.95, 1.4])  # bent, nearly straight, out of reach
def test_solve_leg_is_the_vectorised_construction(reach: float) -> None:
    clip = canonical_clip("walk")
    sk, leg, frame = clip.skeleton, find_legs(clip.skeleton)["left"], 9
    global_rot, global_pos = forward_kinematics(clip)
    hip = global_pos[frame, leg.hip]
    length = np.linalg.norm(global_pos[frame, leg.knee] - hip) + np.linalg.norm(
        global_pos[frame, leg.ankle] - global_pos[frame, leg.knee])
    target = hip + reach * length * np.array([0.2, -0.95, 0.24]) / np.linalg.norm([0.2, -0.95, 0.24])
    foot = quat.normalize(np.array([0.9, 0.1, -0.3, 0.2]))
    edited = replace(clip, rotations=clip.rotations.copy())
    ik.solve_leg(edited, leg, global_rot, global_pos, target[None], foot[None], np.array([frame]))
    rotations = _tuples(clip.rotations[frame])
    reached = pose1.solve_leg(rotations, sk.parents, leg.hip, leg.knee, leg.ankle, _tuples(global_rot[frame]),
                              _tuples(global_pos[frame]), tuple(target.tolist()), tuple(foot.tolist()))
    for j in (leg.hip, leg.knee, leg.ankle):
        assert _rotation_gap(np.array(rotations[j]), edited.rotations[frame, j]) < 1e-9
    _, positions = pose1.forward(sk.parents, _tuples(clip.positions[frame]), rotations, tuple(global_pos[frame, 0]))
    assert np.abs(np.subtract(reached, positions[leg.ankle])).max() < 1e-12
    if reach < 1.0:
        assert np.abs(np.subtract(reached, target)).max() < 1e-12


def test_the_product_with_a_conjugate_is_qmul_of_qconj_to_the_last_bit() -> None:
    rng = np.random.default_rng(13)
    for a, b in zip(_tuples(_unit(rng, 100)), _tuples(_unit(rng, 100))):
        assert pose1.qmul_conj(a, b) == pose1.qmul(pose1.qconj(a), b)


def test_limit_turns_decides_as_limit_turn_for_every_joint() -> None:
    rng = np.random.default_rng(3)
    previous = _unit(rng, 200)
    axes = rng.normal(size=(200, 3))
    turns = quat.from_axis_angle(axes / np.linalg.norm(axes, axis=1, keepdims=True), rng.uniform(0.0, 0.4, 200))
    targets = quat.multiply(previous, turns)
    targets[::7] *= -1.0  # the same rotation, the other hemisphere
    for step in (0.0, 0.1, 0.2, 0.39, 3.5, 7.0):
        old, new = _tuples(previous), _tuples(targets)
        want = [pose1.limit_turn(a, b, step) for a, b in zip(old, new)]
        got = list(new)
        held = pose1.limit_turns(old, got, step, range(len(new)))
        assert np.abs(np.array(got) - np.array(want)).max() < 1e-12, step
        assert held == [j for j, (w, b) in enumerate(zip(want, new)) if w is not b], step


def test_a_slerp_table_is_slerp_at_every_weight() -> None:
    rng = np.random.default_rng(5)
    a, b = _unit(rng, 6), _unit(rng, 6)
    b[0] = a[0]  # identical: the lerp
    b[1] = -a[1]  # the same rotation, negated
    b[2] = quat.normalize(a[2] + 1e-8)  # nearly identical
    table = quat.SlerpTable.of(a, b)
    for w in (0.0, 0.25, 0.5, 0.999, 1.0):
        assert np.abs(table.at(w) - quat.slerp(a, b, np.full(6, w))).max() < 1e-12
        for i in range(6):
            assert np.abs(np.subtract(pose1.slerp(tuple(a[i]), tuple(b[i]), w), quat.slerp(a[i], b[i], np.array(w)))).max() < 1e-12
    assert np.abs(table[3].at(0.3) - quat.slerp(a[3], b[3], np.array(0.3))).max() < 1e-12


def test_a_left_matrix_product_is_the_quaternion_product() -> None:
    rng = np.random.default_rng(17)
    q, r = _unit(rng, 24), _unit(rng, 24)
    matrices = quat.left_matrix(q)
    assert matrices.shape == (24, 4, 4) and matrices.flags.c_contiguous  # the layout a stack gives
    assert np.abs(np.matmul(matrices, r[..., None])[..., 0] - quat.multiply(q, r)).max() < 1e-15


def test_a_rotation_offset_applies_its_slerp_before_the_rotations() -> None:
    rng = np.random.default_rng(7)
    offset = RotationOffset(5)
    before, after = _unit(rng, 5), _unit(rng, 5)
    offset.fold(1.0, before, after, 0.3)
    assert _rotation_gap(offset.apply(1.0, after), before) < 1e-12  # the output kept where it was
    offset.clear(2)
    assert _rotation_gap(offset.apply(1.0, after)[2], after[2]) < 1e-12
    rotations = _unit(rng, 5)
    for t in (1.0, 1.1, 1.25):
        assert np.abs(offset.apply(t, rotations) - quat.multiply(offset.at(t), rotations)).max() < 1e-12
    assert offset.moves(1.25) and not offset.moves(1.3)
    assert offset.apply(1.3, rotations) is rotations  # faded out
    offset.fold(2.0, rotations, rotations.copy(), 0.3)  # a revision that changed nothing
    assert offset.active(2.1) and offset.apply(2.1, after) is after and not offset.moves(2.1)


@pytest.mark.parametrize("x", [-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
def test_interp_is_numpys(x: float) -> None:
    xp, fp = [0.0, 1.0, 1.0, 2.0, 3.0, 3.0], [5.0, 6.0, 8.0, 9.5, 7.0, 1.0]  # repeated knots too
    assert pose1.interp(x, xp, fp) == float(np.interp(x, xp, fp))


def test_a_pose_messages_points_round_as_its_arrays() -> None:
    rng = np.random.default_rng(11)
    points = rng.normal(size=(3000, 3)) * np.array([1.0, 300.0, 2e5])
    points[::3] = np.round(points[::3], 3) + 0.005  # at a tie, or a rounding away from one
    points[5] = [-0.001, -0.0, 0.0]  # no negative zero
    assert [_rounded_point(p, 2) for p in points] == _rounded(points, 2)
    assert str(_rounded_point(np.array([np.nan, np.inf, -np.inf]), 2)) == "[nan, inf, -inf]"
