"""Path editing quality (section 4.3): real clips and the canonical clips along paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.ndimage import uniform_filter1d

from fwd.errors import MotionError
from fwd.motion import quat
from fwd.motion.bvh import read_bvh
from fwd.motion.contacts import ClipGeometry, find_cycle
from fwd.motion.edit import animate_along_path
from fwd.motion.gaits import CYCLIC_TYPES, GAITS, JUMPS, LEG, LOCOMOTION_TYPES, canonical_clip
from fwd.motion.looping import cycle_clip
from fwd.motion.metrics import stance_slides, stride_lengths

HUMAN_FINGER_MM = LEG * 1000.0  # finger = leg: editing at human scale


def _arc(centre: tuple[float, float], radius: float, a0: float, a1: float, n: int = 60) -> np.ndarray:
    a = np.linspace(a0, a1, n)
    return np.c_[centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)]


def test_paths(leg: float = LEG) -> dict[str, np.ndarray]:
    """Straight, 90-degree, 180-degree and curved paths in table mm (walking up the table)."""
    lead = np.c_[np.zeros(20), -np.linspace(0, 2.5 * leg, 20)]
    r = 1.2 * leg
    turn90 = np.r_[
        lead,
        _arc((r, -2.5 * leg), r, np.pi, 1.5 * np.pi)[1:],
        np.c_[r + np.linspace(0, 2.5 * leg, 20)[1:], np.full(19, -2.5 * leg - r)],
    ]
    turn180 = np.r_[
        lead,
        _arc((r, -2.5 * leg), r, np.pi, 2 * np.pi)[1:],
        np.c_[np.full(19, 2 * r), -2.5 * leg + np.linspace(0, 2.5 * leg, 20)[1:]],
    ]
    y = -np.linspace(0, 7 * leg, 120)
    curve = np.c_[0.8 * leg * np.sin(y / (1.3 * leg)), y]
    straight = np.c_[np.zeros(50), -np.linspace(0, 6 * leg, 50)]
    return {k: v * 1000.0 for k, v in dict(straight=straight, turn90=turn90, turn180=turn180, curve=curve).items()}


test_paths.__test__ = False  # a helper, not a test


def _true_path(corpus: Path, name: str) -> tuple[np.ndarray, float]:
    derived = np.load(corpus / "mocap" / "derived" / f"{name}.npz")
    fps = float(derived["fps"])
    # the clip's travel path: its root track with the gait sway averaged out (~1.2 s)
    centre = uniform_filter1d(derived["root_xz"].astype(float), int(1.2 * fps), axis=0, mode="nearest")
    return centre * 1000.0, float(derived["leg_length_m"])


@pytest.fixture(scope="module")
def straight_walk(corpus: Path):
    clip = read_bvh(corpus / "mocap" / "bvh" / "walk__cmu16_15.bvh")
    return clip, ClipGeometry.of(clip)


TURNING = (
    "turn90R_walk__cmu16_19",
    "turn90L_walk__snu_walk_left_90degree",
    "turn45L_walk__cmu16_11",
    "turn90L_smooth_walk__cmu69_31",
    "curve_walk__snu_woddy2_spiral_ffffast_left",
)


@pytest.mark.parametrize("turning", TURNING)
def test_real_straight_walk_along_real_turning_path(corpus: Path, straight_walk, turning: str) -> None:
    clip, geometry = straight_walk
    path, _ = _true_path(corpus, turning)
    animation = animate_along_path(path, "walk", finger_mm=geometry.leg * 1000.0, clip=clip)
    summary = animation.summary()
    assert summary["path_adherence"]["mean_leg"] < 0.04
    original_stride = float(stride_lengths(geometry).mean())
    assert summary["stride_m_human"] == pytest.approx(original_stride, rel=0.05)
    assert summary["foot_skate"]["max_cm_human"] < 2.0
    # the real clip itself slides more than that: re-planting is doing work
    assert float(stance_slides(geometry).mean()) * 100 > 2.0
    # the animation covers the whole path
    end = animation.clip.positions[-1, 0, [0, 2]] * 1000.0
    assert np.linalg.norm(end - path[-1]) < 0.8 * geometry.leg * 1000.0


def test_without_replanting_the_same_edit_skates(corpus: Path, straight_walk, monkeypatch) -> None:
    import fwd.motion.edit as edit

    clip, geometry = straight_walk
    path, _ = _true_path(corpus, "turn90R_walk__cmu16_19")
    monkeypatch.setattr(edit, "_replant_feet", lambda *args, **kwargs: None)
    summary = edit.animate_along_path(path, "walk", finger_mm=geometry.leg * 1000.0, clip=clip).summary()
    assert summary["foot_skate"]["max_cm_human"] > 4.0


@pytest.mark.parametrize("kind", CYCLIC_TYPES)
def test_canonical_cyclic_clips_along_paths(kind: str) -> None:
    expected_stride = GAITS[kind].stride * LEG
    for name, path in test_paths().items():
        summary = animate_along_path(path, kind, finger_mm=HUMAN_FINGER_MM).summary()
        where = f"{kind} along {name}"
        assert summary["path_adherence"]["mean_leg"] < 0.04, where
        assert summary["stride_m_human"] == pytest.approx(expected_stride, rel=0.05), where
        if name in ("straight", "curve"):
            assert summary["stride_chord_m_human"] == pytest.approx(expected_stride, rel=0.05), where
        assert summary["foot_skate"]["max_cm_human"] < 2.0, where
        assert summary["foot_skate"]["stances"] >= 4, where


@pytest.mark.parametrize("kind", ("jump_up", "jump_short", "jump_long"))
def test_jumps_are_placed_not_cycled(kind: str) -> None:
    source = canonical_clip(kind)
    for name, path in test_paths().items():
        animation = animate_along_path(path, kind, finger_mm=HUMAN_FINGER_MM)
        summary = animation.summary()
        assert summary["frames"] == source.frame_count, name  # one jump, whole
        assert summary["foot_skate"]["max_cm_human"] < 2.0, name
        assert summary["path_adherence"]["mean_leg"] < 0.04, name
        root = animation.clip.positions[:, 0, [0, 2]] * 1000.0
        travel = np.linalg.norm(root[-1] - root[0])
        own = JUMPS[kind].distance * LEG * 1000.0
        assert travel == pytest.approx(own * 1.3 if own else 0.0, abs=0.1 * LEG * 1000.0)  # long paths: +30 % at most


@pytest.mark.parametrize("kind", ("jump_short", "jump_long"))
@pytest.mark.parametrize("ratio", (0.5, 0.9, 1.1, 2.0))
def test_jump_lands_where_the_path_ends_within_limits(kind: str, ratio: float) -> None:
    own = JUMPS[kind].distance * LEG * 1000.0
    path = np.array([[0.0, 0.0], [0.0, -ratio * own]])
    animation = animate_along_path(path, kind, finger_mm=HUMAN_FINGER_MM)
    geometry = animation.geometry
    feet = geometry.global_pos[:, geometry.legs["left"].ankle, [0, 2]] * 1000.0
    travel = np.linalg.norm(feet[-1] - feet[0])
    assert travel == pytest.approx(own * float(np.clip(ratio, 1 / 1.3, 1.3)), rel=0.03)
    summary = animation.summary()
    assert summary["foot_skate"]["max_cm_human"] < 2.0
    if 1 / 1.3 <= ratio <= 1.3:
        assert summary["path_adherence"]["max_leg"] < 0.3


def test_scale_is_finger_length_and_axes_map_table_to_ground() -> None:
    finger = 78.0
    path = np.c_[np.full(30, 300.0), np.linspace(400.0, 100.0, 30)]  # up the table, toward -y
    animation = animate_along_path(path, "walk", finger_mm=finger)
    geometry = animation.geometry
    assert geometry.leg * 1000.0 == pytest.approx(finger, rel=1e-6)
    root = animation.clip.positions[:, 0]
    assert root[0, 0] * 1000 == pytest.approx(300.0, abs=0.05 * finger)
    assert root[0, 2] * 1000 == pytest.approx(400.0, abs=0.3 * finger)
    assert root[-1, 2] < root[0, 2]  # table -y is BVH -Z
    heading = np.degrees(geometry.facing())
    assert np.all(np.abs(np.abs(heading) - 180.0) < 20.0)  # facing -Z, where it walks
    summary = animation.summary()
    assert summary["leg_mm"] == pytest.approx(finger)
    assert summary["path_adherence"]["mean_mm"] < 0.04 * finger


@pytest.mark.parametrize("kind", CYCLIC_TYPES)
def test_canonical_loop_seams_are_continuous(kind: str) -> None:
    clip = canonical_clip(kind)
    start, stop = clip.meta["loop"]
    looped = cycle_clip(clip, start, stop, 3)
    n = stop - start
    rel = quat.multiply(quat.conjugate(looped.rotations[:-1]), looped.rotations[1:])
    step_angle = quat.angle(rel).max(axis=1)  # largest joint change per frame
    velocity = np.diff(looped.positions[:, 0], axis=0)
    accel = np.linalg.norm(np.diff(velocity, axis=0), axis=1)
    seams = [n - 1, 2 * n - 1]
    inside = np.setdiff1d(np.arange(len(step_angle)), seams)
    assert step_angle[seams].max() <= step_angle[inside].max() + 1e-9
    seam_accel = [n - 2, n - 1, 2 * n - 2, 2 * n - 1]
    assert accel[seam_accel].max() <= np.delete(accel, seam_accel).max() + 1e-9


def test_real_clip_loop_found_and_seam_blended(straight_walk) -> None:
    clip, _ = straight_walk
    start, stop = find_cycle(clip)
    assert 28 <= stop - start <= 42  # one gait cycle at 1.7 steps/s, 30 fps
    looped = cycle_clip(clip, start, stop, 2)
    n = stop - start
    rel = quat.multiply(quat.conjugate(looped.rotations[:-1, 1:]), looped.rotations[1:, 1:])
    step = quat.angle(rel).max(axis=1)
    assert step[n - 1] <= np.delete(step, n - 1).max() + 1e-9


@pytest.mark.parametrize("kind", LOCOMOTION_TYPES)
def test_canonical_types_look_like_themselves(kind: str) -> None:
    from fwd.motion.contacts import flights, foot_contacts

    clip = canonical_clip(kind)
    geometry = ClipGeometry.of(clip)
    contacts = foot_contacts(geometry)
    both_down = float(np.mean(contacts["left"] & contacts["right"]))
    airborne = flights(contacts, clip.fps)
    hips = geometry.global_pos[:, 0, 1]
    if kind == "walk" or kind == "march" or kind == "sneak":
        assert both_down > 0.1 and not airborne  # double support, never in the air
    if kind in ("jog", "run"):
        assert both_down == 0.0 and airborne  # flight phases, no double support
    if kind.startswith("jump"):
        assert len(airborne) == 1
        a, b = airborne[0]
        assert 0.3 < (b - a) / clip.fps < 0.7
        assert hips.max() - hips.min() > 0.3  # crouch and flight
    if kind == "sneak":
        assert hips.mean() < canonical_clip("walk").positions[:, 0, 1].mean() - 0.05  # crouched
    if kind == "march":
        knee = geometry.global_pos[:, geometry.legs["left"].knee, 1]
        walk = ClipGeometry.of(canonical_clip("walk"))
        assert knee.max() > walk.global_pos[:, walk.legs["left"].knee, 1].max() + 0.1  # knee lift


def test_bad_input_gives_clear_errors() -> None:
    path = test_paths()["straight"]
    with pytest.raises(MotionError, match="unknown locomotion type 'moonwalk'"):
        animate_along_path(path, "moonwalk", finger_mm=80)
    with pytest.raises(MotionError, match="shorter than one step"):
        animate_along_path(np.array([[0.0, 0.0], [0.0, -10.0]]), "walk", finger_mm=80)
    with pytest.raises(MotionError, match="finger length"):
        animate_along_path(path, "walk", finger_mm=0)
    with pytest.raises(MotionError, match="non-finite"):
        animate_along_path(np.array([[0.0, np.nan], [0.0, -500.0]]), "walk", finger_mm=80)
    with pytest.raises(MotionError, match=r"\(N, 2\)"):
        animate_along_path(np.zeros((4, 3)), "walk", finger_mm=80)
    empty = canonical_clip("walk").frames(0, 0)
    with pytest.raises(MotionError, match="0 frames"):
        animate_along_path(path, "walk", finger_mm=80, clip=empty)


def test_jump_on_a_single_point_is_a_jump_in_place_up_the_table() -> None:
    animation = animate_along_path(np.array([[200.0, 300.0]]), "jump_up", finger_mm=80)
    root = animation.clip.positions[:, 0] * 1000
    assert np.abs(root[:, 0] - 200).max() < 10 and np.abs(root[:, 2] - 300).max() < 10
    assert np.abs(np.abs(np.degrees(animation.geometry.facing()[0])) - 180) < 5


def _measured(corpus: Path, kind: str) -> list[dict[str, str]]:
    """clip_stats.csv rows of one type: straight or in-place clips, no sessions or turns."""
    import csv

    with open(corpus / "mocap" / "derived" / "clip_stats.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["type"] == kind]
    return [r for r in rows if r["tags"].split()[0] in ("straight", "in_place") and "session" not in r["tags"]]


@pytest.mark.parametrize("kind", CYCLIC_TYPES)
def test_canonical_gait_figures_match_measured_human_motion(corpus: Path, kind: str) -> None:
    from fwd.motion.contacts import foot_contacts

    measured = _measured(corpus, kind)
    speeds = [float(r["mean_speed_mps"]) / float(r["leg_m"]) for r in measured]
    cadences = [float(r["footfalls_per_s"]) for r in measured]
    clip = canonical_clip(kind)
    geometry = ClipGeometry.of(clip)
    seconds = (clip.frame_count - 1) / clip.fps
    speed = float(np.linalg.norm(geometry.root_xz()[-1] - geometry.root_xz()[0])) / seconds / geometry.leg
    cadence = 2.0 / GAITS[kind].cycle_s
    assert min(speeds) * 0.85 <= speed <= max(speeds) * 1.15, (speed, speeds)
    assert min(cadences) * 0.85 <= cadence <= max(cadences) * 1.15, (cadence, cadences)
    contacts = foot_contacts(geometry)
    no_foot_down = float(np.mean(~contacts["left"] & ~contacts["right"]))
    expected = {"walk": 0.0, "jog": 0.39, "run": 0.46, "sneak": 0.0, "march": 0.0}[kind]  # FACTS.md
    assert no_foot_down == pytest.approx(expected, abs=0.1)


@pytest.mark.parametrize("kind", ("jump_up", "jump_short", "jump_long"))
def test_canonical_jump_figures_match_measured_jumps(corpus: Path, kind: str) -> None:
    from fwd.motion.contacts import flights, foot_contacts

    measured = _measured(corpus, kind)
    flight_s = [float(r["max_flight_s"]) for r in measured]
    distance_leg = [float(r["max_flight_dist_m"]) / float(r["leg_m"]) for r in measured]
    clip = canonical_clip(kind)
    geometry = ClipGeometry.of(clip)
    (a, b), = flights(foot_contacts(geometry), clip.fps)
    assert min(flight_s) * 0.85 <= (b - a) / clip.fps <= max(flight_s) * 1.15
    feet = geometry.global_pos[:, geometry.legs["left"].ankle, [0, 2]]
    jumped = float(np.linalg.norm(feet[b] - feet[a - 1])) / geometry.leg
    assert min(distance_leg) - 0.15 <= jumped <= max(distance_leg) * 1.15



@pytest.mark.parametrize("kind", ("walk", "run", "march"))
def test_a_reversal_on_the_spot_is_walked_as_a_narrow_loop(kind: str) -> None:
    out = np.c_[np.zeros(10), -np.linspace(0, 2000, 10)]
    path = np.r_[out, out[::-1][1:]]  # up the table and straight back: a cusp
    animation = animate_along_path(path, kind, finger_mm=HUMAN_FINGER_MM)
    summary = animation.summary()
    assert summary["foot_skate"]["max_cm_human"] < 2.0
    from fwd.motion.edit import _turn_radius

    radius_leg = _turn_radius(canonical_clip(kind), LEG) / LEG
    assert summary["path_adherence"]["max_leg"] < 3.0 * radius_leg  # a loop a few turn radii wide
    heading = animation.geometry.facing()
    speed = GAITS[kind].speed_leg_s * LEG
    turn_rate = speed / (radius_leg * LEG) / animation.clip.fps  # radians per frame on the loop
    assert np.abs(np.diff(heading)).max() < 2.0 * turn_rate + np.radians(3.0)  # no pivot
    assert abs(heading[-1] - heading[0]) == pytest.approx(np.pi, abs=0.5)  # once round, not circling


def _turning_path(leg: float, lead: float, radius: float, degrees: float, tail: float, rotation: float) -> np.ndarray:
    """Straight, an arc of ``degrees`` (signed) of ``radius``, straight; rotated; table mm."""
    first = np.c_[np.zeros(20), -np.linspace(0.0, lead, 20)]
    turn = np.radians(degrees)
    sign = 1.0 if turn >= 0 else -1.0
    centre = first[-1] + [sign * radius, 0.0]
    phi = np.linspace(0.0, abs(turn), 40)
    arc = np.c_[centre[0] - sign * radius * np.cos(phi), centre[1] - radius * np.sin(phi)]
    direction = np.array([sign * np.sin(abs(turn)), -np.cos(turn)])  # heading after the arc
    last = arc[-1] + np.outer(np.linspace(0.0, tail, 20)[1:], direction)
    c, s = np.cos(rotation), np.sin(rotation)
    return np.r_[first, arc[1:], last] @ np.array([[c, -s], [s, c]]).T + 500.0


@settings(max_examples=20, deadline=None, derandomize=True)
@given(
    kind=st.sampled_from(CYCLIC_TYPES),
    finger=st.floats(55.0, 100.0),
    lead=st.floats(1.0, 3.0),
    radius=st.floats(0.8, 3.0),
    degrees=st.floats(-180.0, 180.0),
    tail=st.floats(1.0, 3.0),
    rotation=st.floats(0.0, 2 * np.pi),
)
def test_any_turn_at_any_finger_length_keeps_feet_planted_and_on_the_path(
    kind: str, finger: float, lead: float, radius: float, degrees: float, tail: float, rotation: float
) -> None:
    path = _turning_path(finger, lead * finger, radius * finger, degrees, tail * finger, rotation)
    animation = animate_along_path(path, kind, finger_mm=finger)
    summary = animation.summary()
    assert summary["leg_mm"] == pytest.approx(finger)
    assert summary["foot_skate"]["max_cm_human"] < 2.0
    assert summary["path_adherence"]["mean_leg"] < 0.04
    assert np.all(np.isfinite(animation.clip.rotations)) and np.all(np.isfinite(animation.clip.positions))


def test_resample_interpolates_poses_in_time() -> None:
    from fwd.motion.skeleton import forward_kinematics, resample

    clip = canonical_clip("walk")
    half = resample(clip, np.arange(0, 2 * clip.frame_count - 1) / (2 * clip.fps))
    assert half.frame_count == 2 * clip.frame_count - 1
    assert np.allclose(half.rotations[::2], clip.rotations, atol=1e-9)
    _, a = forward_kinematics(clip)
    _, b = forward_kinematics(half)
    middle = 0.5 * (a[:-1] + a[1:])
    assert np.abs(b[1::2] - middle).max() < 0.01  # between two frames, about halfway
