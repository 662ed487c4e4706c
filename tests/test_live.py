"""The live character and its pose stream: decisions checked on fed footprints and times."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from live_play import play

from fwd import wire
from fwd.analysis.provisional import provisional_type
from fwd.daemon import Daemon
from fwd.live import LiveStage
from fwd.model import Footprint, Performance
from fwd.motion import quat
from fwd.motion.contacts import ClipGeometry
from fwd.motion.live import JOINT_SPEED_MARGIN, TOE_CLEAR_FL, GaitSampler, LiveCharacter
from fwd.motion.live_measures import first_planted, pose_clip, stance_skate_cm
from fwd.motion.metrics import distance_to_polyline, joint_speeds

FINGER = 75.0
RATE = 60.0


def straight_walk(steps: int = 8, period: float = 0.5, duty: float = 1.1, step_mm: float = 40.0,
                  lateral_mm: float = 8.0, y: float = 300.0):
    """(t, kind, touch, x, y) events of fingers walking along +x: alternate sides."""
    events = []
    for i in range(steps):
        side = 1.0 if i % 2 == 0 else -1.0
        t_down = 1.0 + i * period
        x = 100.0 + i * step_mm
        events.append((t_down, "land", i, x, y + side * lateral_mm))
        events.append((t_down + duty * period, "lift", i, x, y + side * lateral_mm))
    return sorted(events, key=lambda e: (e[0], e[1] == "land"))


def run_character(events, character: LiveCharacter | None = None, until: float | None = None):
    character = character or LiveCharacter(FINGER)
    end = until if until is not None else events[-1][0] + 0.5
    return character, list(play(character, events, _frame_times(events[0][0], end)))


def _frame_times(t: float, end: float) -> Iterator[float]:
    while t <= end:
        yield t
        t += 1.0 / RATE


def test_a_landing_finger_plants_a_foot_on_its_footprint_by_the_next_pose() -> None:
    events = straight_walk()
    _, poses = run_character(events)
    times = np.array([p.t for p in poses])
    for t_down, kind, touch, x, y in events:
        if kind != "land":
            continue
        k = int(np.searchsorted(times, t_down - 1e-9))
        feet = poses[k].feet
        distance = min(math.hypot(f[0] - x, f[1] - y) for f in feet.values())
        nearest = min(feet.values(), key=lambda f: math.hypot(f[0] - x, f[1] - y))
        # within the benchmark's "planted" tolerances from the first pose at touch-down
        # or, when the prediction was off, within the correction's fade (at most 0.2 s)
        fade = int(np.searchsorted(times, t_down + 0.2))
        late = min(math.hypot(f[0] - x, f[1] - y) for f in poses[fade].feet.values())
        assert late < 0.1 * FINGER
        if touch >= 3:  # once cadence and stride are known the foot is there at once
            assert distance < 0.25 * FINGER and nearest[2] < 0.05 * FINGER


def test_feet_alternate_and_stay_planted_while_the_finger_is_down() -> None:
    events = straight_walk()
    character, poses = run_character(events)
    sides = [p.side for p in character.steps.plants]
    # walking +x with y toward the user, the first finger (larger y) is on the right
    assert sides == ["right", "left"] * 4
    plant = character.steps.plants[5]
    during = [p for p in poses if plant.t_down + 0.21 <= p.t < plant.t_up]
    assert during
    track = np.array([p.feet[plant.side] for p in during])
    assert np.abs(track[:, 0] - plant.x).max() < 0.5 and np.abs(track[:, 1] - plant.y).max() < 0.5
    assert track[:, 2].max() < 0.5


def test_no_joint_or_position_jumps_between_poses() -> None:
    character, poses = run_character(straight_walk())
    root = np.array([p.root for p in poses])
    feet = np.array([[p.feet["left"], p.feet["right"]] for p in poses])
    joints = np.array([p.joints for p in poses])
    assert np.linalg.norm(np.diff(root, axis=0), axis=1).max() < 0.1 * FINGER
    # a foot planted away from where it swung gets there fast, but within what its leg
    # turning at the speed limit can do in a frame
    assert np.linalg.norm(np.diff(feet, axis=0), axis=2).max() < 0.3 * FINGER
    fastest = joint_speeds(joints, RATE, character.skeleton.end_sites).max()
    assert fastest <= JOINT_SPEED_MARGIN * GaitSampler.of("walk").max_joint_speed * (1 + 1e-6)


def test_the_root_walks_the_path_between_the_feet() -> None:
    _, poses = run_character(straight_walk())
    # from the fourth footprint on (the first two say little of the direction)
    walking = [p for p in poses if 2.4 <= p.t <= 4.0]
    root = np.array([p.root for p in walking])
    assert np.abs(root[:, 1] - 300.0).max() < 0.1 * FINGER  # on the centre line
    assert np.all(np.diff(root[:, 0]) > -0.5)  # forward along +x
    facing = quat.yaw_angle(np.array([p.root_rotation for p in walking]))
    # +x in the table is +X in the animation world: heading +90 degrees
    assert np.degrees(np.abs(facing - math.pi / 2)).max() < 20.0
    assert 0.6 * FINGER < root[:, 2].mean() < 1.3 * FINGER  # hips at about a leg's height


def test_airborne_phases_keep_moving() -> None:
    # a run: each finger lifts before the other lands (duty 0.6)
    events = straight_walk(steps=10, period=0.22, duty=0.6, step_mm=60.0)
    character = LiveCharacter(FINGER, "run")
    character, poses = run_character(events, character)
    down = [(e[0], next(f[0] for f in events if f[1] == "lift" and f[2] == e[2])) for e in events if e[1] == "land"]
    airborne = [p for p in poses if 1.5 < p.t < 2.8 and not any(a <= p.t < b for a, b in down)]
    assert len(airborne) >= 5
    for p in airborne:
        before = min(poses, key=lambda q: abs(q.t - (p.t - 1 / RATE)))
        assert p.root[0] > before.root[0]  # the root travels through the flight
        assert not any(p.planted.values())


def test_a_type_change_fades_instead_of_cutting() -> None:
    events = straight_walk()
    cut_character, cut = run_character(events, until=2.5)
    character, poses = run_character(events, until=2.5)
    character.set_type("sneak", 0.7, 2.5)
    after = [character.pose(2.5 + k / RATE) for k in range(1, 40)]
    steps = [quat.angle(quat.multiply(quat.conjugate(a.joints), b.joints)).max()
             for a, b in zip([poses[-1]] + after, after)]
    sneak_now = LiveCharacter(FINGER, "sneak")
    _, direct = run_character(events, sneak_now, until=2.5)
    cut_jump = quat.angle(quat.multiply(quat.conjugate(poses[-1].joints), direct[-1].joints)).max()
    assert after[0].locomotion_type == "sneak" and after[0].confidence == 0.7
    assert max(steps) < 0.5 * cut_jump


def test_provisional_type_is_walk_with_no_confidence_until_three_footprints() -> None:
    perf = Performance(0, "sim", 1.0, 1.5)
    footprints = [Footprint(100, 300, 1.0, 1.5, (0,)), Footprint(140, 310, 1.5, 2.0, (1,))]
    guess = provisional_type(perf, footprints, 1.6, FINGER)
    assert (guess.locomotion_type, guess.confidence) == ("walk", 0.0)


def test_provisional_type_reads_footprints_whose_fingers_are_still_down() -> None:
    from fwd.pipeline import performances_from_source

    whole = performances_from_source("sim:?type=run&seed=3")[0]
    now = whole.footprints[5].t_down + 0.05
    so_far = Performance(whole.index, whole.device, whole.t_begin, now,
                         touches=[t for t in whole.touches if t.t_down <= now])
    landed = list(whole.footprints[:6])
    landed[-1] = Footprint(landed[-1].x, landed[-1].y, landed[-1].t_down, math.nan, landed[-1].touches)
    guess = provisional_type(so_far, landed, now, FINGER)
    assert guess.probability > 0.0 and guess.confidence > 0.0  # not the default for want of t_up
    assert guess.locomotion_type in ("run", "jog")


def test_pose_and_skeleton_bodies_follow_their_schemas() -> None:
    character = LiveCharacter(FINGER)
    character.land(0, 100.0, 300.0, 1.0)
    pose = character.pose(1.0)
    common = {"v": wire.MINOR, "seq": 1, "device": "sim"}
    body = wire.pose_body(1.0, 3, 0, pose.locomotion_type, 0.0, True, pose.root.tolist(),
                          {s: f.tolist() for s, f in pose.feet.items()}, pose.joints.tolist())
    assert wire.validate("pose", {**common, **body}) == []
    assert len(body["joints"]) == len(character.skeleton.names)
    skeleton = wire.skeleton_body(1.0, 3, character.skeleton_json())
    assert wire.validate("skeleton", {**common, **skeleton}) == []
    assert skeleton["scale_factor"] == pytest.approx(FINGER / 1000 / 0.82, rel=0.02)
    bad = {**common, **body, "feet": {"left": [1, 2]}, "confidence": 1.5, "scale": "giant"}
    problems = wire.validate("pose", bad)
    assert any("feet" in p for p in problems) and any("confidence" in p for p in problems)
    assert any("scale" in p for p in problems)
    broken = {**common, **skeleton, "parents": [0] + skeleton["parents"][1:]}
    assert any("parent" in p for p in wire.validate("skeleton", broken))


def _stream(uri: str) -> list[tuple[str, str, dict]]:
    """Everything a daemon with the live stage publishes for ``uri``, on a clock that never moves."""
    from fwd.analyzing import make_analyzer

    seen: list[tuple[str, str, dict]] = []
    daemon = Daemon([uri], None, live=LiveStage(RATE), on_performance=make_analyzer(animate=False),
                    clock=lambda: 0.0, on_event=lambda kind, device, body: seen.append((kind, device, body)))
    daemon.run()
    return seen


def test_the_daemon_streams_poses_for_each_performance_at_the_rate() -> None:
    seen = _stream("sim:?type=jog&count=2&seed=4")
    kinds = [k for k, _, _ in seen]
    classes = {b["performance"]: b["type"] for k, _, b in seen if k == "class"}
    assert len(classes) == 2
    for perf, final_type in classes.items():
        poses = [b for k, _, b in seen if k == "pose" and b["performance"] == perf]
        frames = [b["frame"] for b in poses]
        assert frames == list(range(len(frames)))  # every frame, from 0
        assert np.allclose(np.diff([b["t"] for b in poses]), 1.0 / RATE)
        assert all(b["provisional"] for b in poses[:-1]) and not poses[-1]["provisional"]
        assert poses[-1]["type"] == final_type
        assert poses[0]["type"] == "walk"  # the default with the first footprints
        skeleton_at = next(i for i, (k, _, b) in enumerate(seen) if k == "skeleton" and b["performance"] == perf)
        first_pose = next(i for i, (k, _, b) in enumerate(seen) if k == "pose" and b["performance"] == perf)
        assert skeleton_at < first_pose
    for kind, device, body in seen:
        assert wire.validate(kind, {"v": wire.MINOR, "seq": 1, "device": device, **body}) == []
    assert kinds.count("skeleton") == 2


def test_two_performers_at_once_have_a_character_each() -> None:
    seen = _stream("sim:?type=walk&count=1&seed=4&performers=2")
    poses: dict[int, list[dict]] = {}
    for kind, _, body in seen:
        if kind == "pose":
            poses.setdefault(body["performance"], []).append(body)
    assert len(poses) == 2
    (a, first), (b, second) = sorted(poses.items())
    assert a != b
    for stream in (first, second):
        assert [p["frame"] for p in stream] == list(range(len(stream)))
    # both walk at the same time, each on its own side of the table
    overlap = {round(p["t"], 3) for p in first} & {round(p["t"], 3) for p in second}
    assert len(overlap) > 60
    xs = [np.mean([p["root"][0] for p in stream]) for stream in (first, second)]
    assert abs(xs[0] - xs[1]) > 300


def _landings_and_poses(seen: list[tuple[str, str, dict]]) -> tuple[list[dict], dict[int, dict[str, np.ndarray]]]:
    landings = [b for k, _, b in seen if k == "footprint" and not b["final"] and not b["merged"]]
    streams: dict[int, list[dict]] = {}
    for kind, _, body in seen:
        if kind == "pose" and body["provisional"]:
            streams.setdefault(body["performance"], []).append(body)
    arrays = {perf: {"t": np.array([b["t"] for b in s]), "frame": np.array([b["frame"] for b in s]),
                     "feet": np.array([[b["feet"]["left"], b["feet"]["right"]] for b in s]),
                     "root": np.array([b["root"] for b in s]), "joints": np.array([b["joints"] for b in s]),
                     "type": [b["type"] for b in s]}
              for perf, s in streams.items()}
    return landings, arrays


@pytest.mark.parametrize(("kind", "seed"), [("walk", 11), ("sneak", 11), ("march", 11), ("jog", 12)])
def test_every_footprint_of_a_simulated_walk_is_planted_on_within_a_few_poses(kind: str, seed: int) -> None:
    # jog, seed 12: a finger lands further than the body has come (the body is drawn after it)
    frames = _frames_to_planted(_stream(f"sim:?type={kind}&count=1&seed={seed}&finger_mm={FINGER:g}"))
    assert len(frames) >= 7
    assert max(frames) <= 8 and np.median(frames) <= 3


def _frames_to_planted(seen: list[tuple[str, str, dict]]) -> list[int]:
    """Per footprint, the poses from its landing to the first with a foot planted on it
    (every footprint must get one)."""
    landings, poses = _landings_and_poses(seen)
    frames = []
    for landing in landings:
        a = poses[landing["performance"]]
        k = first_planted(a["t"], a["frame"], a["feet"], landing["x"], landing["y"], landing["t_down"], FINGER, 1.0)
        assert k is not None, f"footprint at t={landing['t_down']:.3f} never planted on"
        frames.append(round((a["t"][k] - landing["t_down"]) * RATE))
    return frames


def test_joints_stay_within_the_clips_speed_through_type_changes() -> None:
    seen = _stream(f"sim:?type=jog&count=1&seed=4&finger_mm={FINGER:g}")
    skeleton = next(b for k, _, b in seen if k == "skeleton")
    _, poses = _landings_and_poses(seen)
    (a,) = poses.values()
    assert len(set(a["type"])) >= 2  # the guess changed on the way (walk first)
    speeds = joint_speeds(a["joints"], RATE, skeleton["end_sites"])
    fastest_limit = JOINT_SPEED_MARGIN * max(GaitSampler.of(kind).max_joint_speed for kind in ("jog", "run", "walk"))
    assert speeds.max() <= fastest_limit * 1.01  # 5-decimal rounding
    assert speeds.max() <= 1.5 * GaitSampler.of("jog").max_joint_speed


@pytest.mark.parametrize(("kind", "seed"), [("jog", 6), ("sneak", 73), ("walk", 1)])
def test_a_faster_guess_than_the_steps_come_does_not_speed_up_the_joints(kind: str, seed: int) -> None:
    # a jog guessed a run for a while, a sneak a run: the contact timing holds the joints
    # to the final type's pace (they turned at the guess's limit, 1.9 and 2.0 times its clip);
    # a walk guessed a jog where two fingers came down nearly together twice running (its
    # steps read 0.26 s apart, and the joints turned at 2.1 times the walk's clip)
    seen = _stream(f"sim:?type={kind}&count=3&seed={seed}&finger_mm={FINGER:g}")
    skeleton = next(b for k, _, b in seen if k == "skeleton")
    _, poses = _landings_and_poses(seen)
    guessed = set().union(*(a["type"] for a in poses.values()))
    assert guessed - {kind, "walk"}, guessed  # a faster guess came on the way
    fastest = max(joint_speeds(a["joints"], RATE, skeleton["end_sites"]).max() for a in poses.values())
    assert fastest <= 1.5 * GaitSampler.of(kind).max_joint_speed


def test_the_joint_speed_limit_follows_the_contact_timing() -> None:
    character = LiveCharacter(FINGER)
    character.land(0, 100.0, 300.0, 1.0)
    assert character.speed_gait() == "walk"  # one footprint: no timing
    character.lift(0, 1.14)
    character.land(1, 160.0, 290.0, 1.22)  # after a flight, 0.22 s on: running fingers
    assert (character.locomotion_type, character.speed_gait()) == ("walk", "run")
    together = LiveCharacter(FINGER)
    together.land(0, 100.0, 300.0, 1.0)
    together.land(1, 103.0, 285.0, 1.18)  # the first still down: fingers put down together
    assert together.speed_gait() == "walk"
    walking = LiveCharacter(FINGER)
    for i, t in enumerate((1.0, 1.5, 2.0, 2.5)):
        walking.land(i, 100.0 + 40.0 * i, 300.0 + (8.0 if i % 2 else -8.0), t)
        walking.lift(i, t + 0.55)
    walking.set_type("jog", 0.3, 2.6)  # a walk's steps guessed a jog: a walk's speed
    assert walking.speed_gait() == "walk"
    walking.set_type("march", 0.3, 2.7)  # a gait of a walk's pace keeps its own
    assert walking.speed_gait() == "march"
    running = LiveCharacter(FINGER, "jog")
    running.confidence = 0.4
    for i in range(4):
        running.land(i, 100.0 + 60.0 * i, 300.0 + (8.0 if i % 2 else -8.0), 1.0 + 0.22 * i)
        running.lift(i, 1.14 + 0.22 * i)
    assert running.speed_gait() == "jog"  # a guess slower than the timing, past the default, holds


def test_touches_put_down_nearly_together_do_not_make_the_steps_read_faster() -> None:
    # a walk's steps 0.55 s apart; the second finger down, the first comes down beside it
    # 0.18 s later and the second again 0.25 s after that, before the walk goes on
    times = (7.233, 7.783, 7.967, 8.217, 8.767, 9.35)
    positions = ((613.6, 339.0), (566.1, 330.1), (567.0, 312.7), (552.9, 322.7), (517.9, 287.1), (464.2, 276.7))
    character = LiveCharacter(FINGER)
    periods = []
    for touch, (t, (x, y)) in enumerate(zip(times, positions)):
        character.land(touch, x, y, t)
        periods.append(character.steps.period())
        if touch == 3:
            character.set_type("jog", 0.6, t)  # the guess these footprints got
            assert character.speed_gait() == "walk"
    assert min(periods[1:]) >= 0.43  # a walk's, never a jog's or a run's
    assert periods[-1] == pytest.approx(0.55, abs=0.01)
    # a sneak's finger put down nearly together with the last: the next step follows it
    sneaking = LiveCharacter(FINGER, "sneak")
    for touch, t in enumerate((0.5, 1.667, 1.983, 3.017, 3.95, 4.3, 5.217)):
        sneaking.land(touch, 100.0 + 30.0 * touch, 300.0 + (8.0 if touch % 2 else -8.0), t)
    assert sneaking.steps.period() == pytest.approx(0.933, abs=0.005)  # 1.033, 0.933 and 0.917 s on
    # a landing that is a step of its own, after a gap shorter than the others, still counts
    running = LiveCharacter(FINGER, "run")
    for touch, t in enumerate((1.0, 1.22, 1.44, 1.62, 1.84, 2.06)):
        running.land(touch, 100.0 + 60.0 * touch, 300.0, t)
    assert running.steps.period() == pytest.approx(0.22, abs=0.005)


def test_a_planted_foot_does_not_skate() -> None:
    events = straight_walk()
    character, poses = run_character(events)
    times = np.array([p.t for p in poses])
    for plant in character.steps.plants[3:-1]:  # the feet are told apart from the third
        # once the leg has caught up (a few frames) until the finger lifts: not a hair's move
        during = (times >= plant.t_down + 0.1) & (times < plant.t_up)
        track = np.array([p.feet[plant.side] for p, d in zip(poses, during) if d])
        assert np.ptp(track, axis=0).max() < 0.01
        assert np.hypot(track[0, 0] - plant.x, track[0, 1] - plant.y) < 0.01
    # the measure the corpus motion capture gets (its walks skate ~4 cm), over the poses
    # from the third landing on: only the lift-off's toe is left
    walking = times >= character.steps.plants[2].t_down
    root = np.array([p.root for p in poses])[walking]
    joints = np.array([p.joints for p in poses])[walking]
    skate = stance_skate_cm(character.skeleton_json(), root, joints, RATE)
    assert len(skate) >= 6 and skate.max() < 1.5


def _run_from_standing() -> list[tuple]:
    # a run along +x (the default heading is up the table, -y): each finger lifts before
    # the other lands, so the second finger comes down far from the foot standing beside
    # the first, with nothing to have told the character which way it would go
    return straight_walk(steps=10, period=0.22, duty=0.6, step_mm=60.0)


def _simulated(uri: str) -> list[tuple]:
    """(t, kind, touch, x, y) events of the first simulated performance of ``uri``."""
    from fwd.pipeline import performances_from_source

    perf = performances_from_source(uri)[0]
    events = []
    for i, f in enumerate(perf.footprints):
        events += [(f.t_down, "land", i, f.x, f.y), (f.t_up, "lift", i, f.x, f.y)]
    return sorted(events, key=lambda e: (e[0], e[1] == "land"))


@pytest.mark.parametrize(("kind", "events"), [
    ("run", _run_from_standing()),
    ("run", _simulated(f"sim:?type=run&seed=13&finger_mm={FINGER:g}")),
    ("jog", _simulated(f"sim:?type=jog&seed=12&finger_mm={FINGER:g}")),
    ("walk", _simulated(f"sim:?type=walk&seed=5&performers=2&finger_mm={FINGER:g}")),
])
def test_a_planted_foot_never_goes_below_the_table(kind: str, events: list[tuple]) -> None:
    _, poses = run_character(events, LiveCharacter(FINGER, kind))
    planted = [float(p.feet[side][2]) for p in poses for side in p.feet if p.planted[side]]
    assert len(planted) > 50
    # a leg catching up under the speed limit lifts the body instead
    assert min(planted) >= -1e-9


@pytest.mark.parametrize("seed", [13, 42, 72])
def test_every_footprint_of_a_simulated_run_is_planted_on(seed: int) -> None:
    # the second finger of each performance lands about a leg's length from the foot that
    # stood beside the first, in a stance of a few frames (seeds 42 and 72: the walk's
    # joint speed limit of the default type left one of them unplanted)
    frames = _frames_to_planted(_stream(f"sim:?type=run&count=3&seed={seed}&finger_mm={FINGER:g}"))
    assert len(frames) >= 30 and np.median(frames) <= 3


@pytest.mark.parametrize(("kind", "seed", "mocap_cm"), [("jog", 41, 1.69), ("march", 6, 2.77), ("jump_long", 16, 4.45)])
def test_a_leg_catching_up_at_a_landing_does_not_slide_its_foot_along_the_table(kind: str, seed: int,
                                                                                 mocap_cm: float) -> None:
    # the corpus motion capture of the type skates mocap_cm on average; these performances'
    # feet slid along the table to their footprints while the legs caught up (1.98, 3.60, 8.57)
    skate = _live_skate(f"sim:?type={kind}&count=3&seed={seed}&finger_mm={FINGER:g}")
    assert len(skate) >= 10 and skate.mean() < mocap_cm


def _live_skate(uri: str) -> np.ndarray:
    """Skate (cm at human scale) of every stance of the daemon's poses for ``uri``."""
    seen = _stream(uri)
    skeleton = next(b for k, _, b in seen if k == "skeleton")
    _, poses = _landings_and_poses(seen)
    return np.concatenate([stance_skate_cm(skeleton, a["root"], a["joints"], RATE) for a in poses.values()])


@pytest.mark.parametrize(("kind", "seed", "mocap_cm"), [("jump_short", 46, 3.51), ("jump_long", 17, 4.45)])
def test_the_body_turning_round_does_not_drag_the_feet_on_the_table(kind: str, seed: int, mocap_cm: float) -> None:
    # a jump's fingers put down side by side turn the facing across them, and the landing
    # turns it back: at the fade's pace the legs of the feet on the table could not follow
    # (these performances skated 3.93 and 5.11 cm on average)
    skate = _live_skate(f"sim:?type={kind}&count=3&seed={seed}&finger_mm={FINGER:g}")
    assert len(skate) >= 10 and skate.mean() < mocap_cm


@pytest.mark.parametrize(("kind", "seed", "mocap_cm"), [("run", 6, 1.01), ("jump_up", 75, 5.62)])
def test_a_landing_foot_keeps_the_heading_it_comes_down_with(kind: str, seed: int, mocap_cm: float) -> None:
    # these performances' footprints head far from where the body faces at a landing (a
    # run's second finger, a jump's fingers put down side by side): planted with the
    # footprints' heading, the feet turned on the table over the stance (1.03 and 6.75 cm)
    skate = _live_skate(f"sim:?type={kind}&count=3&seed={seed}&finger_mm={FINGER:g}")
    assert len(skate) >= 10 and skate.mean() < mocap_cm


def _toe_tracks(character: LiveCharacter, poses: list) -> dict[str, np.ndarray]:
    """(N, 3) toe positions per side (finger-scale mm, Y up) of the poses."""
    root = np.array([p.root for p in poses])
    joints = np.array([p.joints for p in poses])
    geometry = ClipGeometry.of(pose_clip(character.skeleton_json(), root, joints, RATE))
    return {side: geometry.markers(side)[:, 1] * 1000.0 for side in ("left", "right")}


@pytest.mark.parametrize("events", [_run_from_standing(), _simulated(f"sim:?type=run&seed=3&finger_mm={FINGER:g}")])
def test_a_foot_lifting_off_while_the_facing_turns_does_not_sweep_its_toe(events: list[tuple]) -> None:
    # the character faces the default heading until the second footprint: the facing's
    # correction is still fading when the first feet lift (the foot turned by all of it
    # at once: its toe swept 3.2 and 0.8 mm along the table)
    character, poses = run_character(events, LiveCharacter(FINGER, "run"))
    times = np.array([p.t for p in poses])
    toes = _toe_tracks(character, poses)
    band = 0.015 / 0.82 * FINGER  # the skate measure's planted band (1.5 cm at human scale)
    sweeps = []
    for plant in character.steps.plants:
        k = int(np.searchsorted(times, plant.t_up - 1e-9))
        toe = toes[plant.side]
        floor = np.percentile(toe[:, 1], 3)
        if 0 < k < len(times) and max(toe[k - 1, 1], toe[k, 1]) < floor + band:
            sweeps.append(float(np.hypot(*(toe[k, [0, 2]] - toe[k - 1, [0, 2]]))))
    assert len(sweeps) >= 3 and max(sweeps) < 0.2


@pytest.mark.parametrize(("kind", "seed"), [("jog", 5), ("jump_short", 5), ("jump_up", 5)])
def test_a_lifting_foot_does_not_pitch_its_toe_down_along_the_table(kind: str, seed: int) -> None:
    # the clip's toe-off pitches the foot down about an ankle that has only begun to rise:
    # the toe, still on the table, swung along it (it came 0.12 to 0.53 mm lower than it
    # stood in these performances)
    character, poses = run_character(_simulated(f"sim:?type={kind}&seed={seed}&finger_mm={FINGER:g}"),
                                     LiveCharacter(FINGER, kind))
    times = np.array([p.t for p in poses])
    toes = _toe_tracks(character, poses)
    lifts = 0
    for plant in character.steps.plants:
        k = int(np.searchsorted(times, plant.t_up - 1e-9)) if plant.t_up is not None else 0
        if not 0 < k < len(times):
            continue
        stood = toes[plant.side][k - 1, 1]
        for pose, toe in zip(poses[k:k + 12], toes[plant.side][k:k + 12]):
            if pose.planted[plant.side]:
                break
            rise = min(float(pose.feet[plant.side][2]), TOE_CLEAR_FL * FINGER)  # as high as the ankle, up to that
            assert toe[1] - stood >= rise - 0.01
        lifts += 1
    assert lifts >= 2


@pytest.mark.parametrize(("kind", "seed"), [("run", 7), ("jog", 12), ("jump_long", 5)])
def test_a_planted_foot_stays_on_its_footprint_while_its_leg_is_held_back(kind: str, seed: int) -> None:
    # the body moved faster than the stance leg could follow under the joint speed limit
    # (a drop recovering, a pull letting go, the body turning): the leg dragged its foot
    # off the footprint, by up to 19, 23 and 8 mm in these performances
    uri = f"sim:?type={kind}&seed={seed}&finger_mm={FINGER:g}"
    character, poses = run_character(_simulated(uri), LiveCharacter(FINGER, kind))
    times = np.array([p.t for p in poses])
    checked = 0
    for plant in character.steps.plants:
        if plant.t_up is None:
            continue
        feet = np.array([p.feet[plant.side] for p in poses])
        off = np.hypot(feet[:, 0] - plant.x, feet[:, 1] - plant.y)
        stance = np.flatnonzero((times >= plant.t_down) & (times < plant.t_up))
        on = stance[(off[stance] < 0.01) & (feet[stance, 2] < 0.01)]
        if len(on):  # from the first pose it is down on its footprint until the finger lifts
            assert off[on[0]:stance[-1] + 1].max() < 0.02
            checked += 1
    assert checked >= 2


@pytest.mark.parametrize(("kind", "seed"), [("jog", 12), ("march", 15)])
def test_the_live_root_keeps_to_the_final_path(kind: str, seed: int) -> None:
    seen = _stream(f"sim:?type={kind}&count=2&seed={seed}&finger_mm={FINGER:g}")
    paths = {b["performance"]: np.asarray(b["points"], dtype=float).reshape(-1, 2) for k, _, b in seen if k == "path"}
    _, poses = _landings_and_poses(seen)
    distances = np.concatenate([distance_to_polyline(a["root"][:, :2], paths[perf]) for perf, a in poses.items()])
    assert np.median(distances) < 0.1 * FINGER


def test_a_run_that_stops_in_the_air_comes_to_rest_on_its_last_footprint() -> None:
    events = _run_from_standing()
    character, poses = run_character(events, LiveCharacter(FINGER, "run"), until=events[-1][0] + 2.0)
    last = character.steps.plants[-1]
    assert character.steps.stopped_at is not None
    rest = poses[-1]
    # no landing is made up a step beyond: one foot back on the last footprint, the other
    # beside it, the root between them
    assert math.hypot(rest.feet[last.side][0] - last.x, rest.feet[last.side][1] - last.y) < 0.05 * FINGER
    assert abs(rest.root[0] - last.x) < 0.1 * FINGER
    assert np.all(np.diff([p.root[0] for p in poses if p.t > last.t_down + 0.3]) < 1.0)  # settles, no stride on


def test_a_landing_a_step_after_the_last_goes_to_the_other_foot_on_a_tight_curve() -> None:
    from test_pose_pinned import _walk

    # jogging fingers (each lifts before the other lands) turning 0.15 rad a step: the
    # next landing lies off the recent strides' centre line, yet it came a step's time after
    # the last, so it is the other foot's, not a missed step
    character, _ = run_character(_walk(12, 0.45, 0.5, 50.0, 0.15), LiveCharacter(FINGER, "jog"))
    sides = [p.side for p in character.steps.plants]
    assert all(a != b for a, b in zip(sides, sides[1:])), sides


def test_a_missed_step_still_lands_the_same_foot_twice() -> None:
    events = [e for e in straight_walk(steps=9, period=0.45, duty=0.5, step_mm=40.0) if e[2] != 5]
    character, _ = run_character(events, LiveCharacter(FINGER, "jog"))
    sides = [p.side for p in character.steps.plants]
    assert sides[4] == sides[5] != sides[3]  # touch 6 comes two periods after touch 4, on its side


def test_a_first_foot_still_down_keeps_the_heading_it_landed_with() -> None:
    character = LiveCharacter(FINGER)
    character.land(0, 100.0, 308.0, 1.0)
    landed_yaw = character.steps.plants[0].yaw
    character.land(1, 140.0, 292.0, 1.5)  # the direction is known now, the first finger still down
    assert character.steps.plants[0].yaw == landed_yaw  # turning on the ground would slide its toe
    lifted = LiveCharacter(FINGER)
    lifted.land(0, 100.0, 308.0, 1.0)
    lifted.lift(0, 1.3)
    lifted.land(1, 140.0, 292.0, 1.5)
    assert lifted.steps.plants[0].yaw == pytest.approx(lifted.steps.plants[1].yaw)
