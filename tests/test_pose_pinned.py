"""Pinned live poses: what the live character sends for fixed inputs stays what it was.

Speed work on the pose stream (encoding, caching, cheaper arithmetic) must not move a pose:
these compare against poses recorded in ``tests/data/pinned_poses.json``. The character
itself (no rounding) must agree within 0.01 mm and 1e-6 per quaternion component; the
daemon's ``pose`` messages, rounded to 0.01 mm and 5 decimals, within one unit of the last
sent decimal (an arithmetic change far below it may still round the other way).

A deliberate change of the character's behaviour changes these poses: write them anew with
``python tests/test_pose_pinned.py --write`` and say why in the commit.
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from live_play import play

from fwd.daemon import Daemon
from fwd.live import LiveStage
from fwd.model import Footprint
from fwd.motion.live import LiveCharacter

PINNED = Path(__file__).parent / "data" / "pinned_poses.json"
FINGER = 75.0
RATE = 60.0
EVERY = 11  # pose frames kept of each stream
MESSAGE_MM, MESSAGE_Q = 0.0101, 1.01e-5  # one unit of the last decimal a pose message sends
CHARACTER_MM, CHARACTER_Q = 0.01, 1e-6


def _walk(steps: int, period: float, duty: float, step_mm: float, turn: float) -> list[tuple]:
    """(t, kind, touch, x, y) of fingers walking along a path that turns by ``turn`` per step."""
    events, heading, x, y = [], 0.0, 100.0, 300.0
    for i in range(steps):
        side = 1.0 if i % 2 == 0 else -1.0
        t_down = 1.0 + i * period
        px, py = x - side * 8.0 * np.sin(heading), y + side * 8.0 * np.cos(heading)
        events += [(t_down, "land", i, float(px), float(py)), (t_down + duty * period, "lift", i, float(px), float(py))]
        x, y, heading = x + step_mm * np.cos(heading), y + step_mm * np.sin(heading), heading + turn
    return sorted(events, key=lambda e: (e[0], e[1] == "land"))


CHARACTER_CASES: dict[str, tuple[str, list[tuple], float]] = {
    "walk_straight": ("walk", _walk(8, 0.5, 1.1, 40.0, 0.0), 1.5),
    "run_curve": ("run", _walk(12, 0.22, 0.6, 60.0, 0.15), 1.0),
    "stand_after_two": ("walk", _walk(2, 0.5, 8.0, 30.0, 0.0), 4.0),
}


def _character_poses(locomotion_type: str, events: list[tuple], tail: float) -> list[dict[str, Any]]:
    character = LiveCharacter(FINGER, locomotion_type)
    end = events[-1][0] + tail
    times = itertools.takewhile(lambda t: t <= end, (events[0][0] + k / RATE for k in itertools.count()))
    return [{"t": pose.t, "root": _kept(pose.root), "feet": {s: _kept(f) for s, f in pose.feet.items()},
             "joints": _kept(pose.joints), "type": pose.locomotion_type}
            for k, pose in enumerate(play(character, events, times)) if k % EVERY == 0]


def _kept(values: np.ndarray) -> list:
    """Stored to 1e-8: far below the tolerances, and a smaller file."""
    return (np.round(values, 8) + 0.0).tolist()


def _held_fingers(path: Path) -> str:
    """A recording of two fingers put down side by side and slid along for 3 s, then
    lifted: a performer who does not walk (the latency benchmark's load)."""
    lines = [{"fwdrec": 1, "driver": "replay", "device": {"name": "held", "uri": "held:", "width_mm": 1000.0,
                                                           "height_mm": 1000.0}}]
    frames = 180
    for k in range(frames):
        y = 50.0 + 900.0 * k / frames
        lines.append({"t": 10.0 + k / RATE, "contacts": [{"id": 1, "x": 50.0, "y": y}, {"id": 2, "x": 140.0, "y": y}]})
    lines.append({"t": 10.0 + frames / RATE, "contacts": []})
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return f"replay:{path}"


def _message_poses(uri: str) -> list[dict[str, Any]]:
    from fwd.analyzing import make_analyzer

    poses: list[dict[str, Any]] = []
    daemon = Daemon([uri], None, live=LiveStage(RATE), on_performance=make_analyzer(animate=False), clock=lambda: 0.0,
                    on_event=lambda kind, device, body: poses.append(body) if kind == "pose" else None)
    daemon.run()
    keys = ("t", "performance", "frame", "type", "confidence", "provisional", "root", "feet", "joints")
    return [{key: p[key] for key in keys} for p in poses if p["frame"] % EVERY == 0 or not p["provisional"]]


def _message_cases(tmp: Path) -> dict[str, str]:
    return {"sim_walk": "sim:?type=walk&count=1&seed=4", "sim_jump_long": "sim:?type=jump_long&count=1&seed=5",
            "held_fingers": _held_fingers(tmp / "held.fwdrec")}


def _record(tmp: Path) -> dict[str, Any]:
    return {"character": {name: _character_poses(*case) for name, case in CHARACTER_CASES.items()},
            "messages": {name: _message_poses(uri) for name, uri in _message_cases(tmp).items()}}


@pytest.fixture(scope="module")
def pinned() -> dict[str, Any]:
    return json.loads(PINNED.read_text())


def _assert_close(got: dict[str, Any], want: dict[str, Any], mm: float, q: float, where: str) -> None:
    assert got["type"] == want["type"], where
    assert got["t"] == pytest.approx(want["t"], abs=1e-9), where
    assert np.abs(np.subtract(got["root"], want["root"])).max() <= mm, f"{where}: root"
    for side in want["feet"]:
        assert np.abs(np.subtract(got["feet"][side], want["feet"][side])).max() <= mm, f"{where}: {side} foot"
    assert np.abs(np.subtract(got["joints"], want["joints"])).max() <= q, f"{where}: joints"


@pytest.mark.parametrize("name", sorted(CHARACTER_CASES))
def test_the_live_character_poses_are_the_pinned_ones(name: str, pinned: dict[str, Any]) -> None:
    got, want = _character_poses(*CHARACTER_CASES[name]), pinned["character"][name]
    assert len(got) == len(want) > 10
    for k, (a, b) in enumerate(zip(got, want)):
        _assert_close(a, b, CHARACTER_MM, CHARACTER_Q, f"{name} pose {k * EVERY}")


@pytest.mark.parametrize("name", ["sim_walk", "sim_jump_long", "held_fingers"])
def test_the_daemon_pose_messages_are_the_pinned_ones(name: str, pinned: dict[str, Any], tmp_path: Path) -> None:
    got, want = _message_poses(_message_cases(tmp_path)[name]), pinned["messages"][name]
    assert [(p["performance"], p["frame"], p["provisional"]) for p in got] == \
        [(p["performance"], p["frame"], p["provisional"]) for p in want]
    assert len(got) > 8
    for a, b in zip(got, want):
        assert a["confidence"] == pytest.approx(b["confidence"], abs=1e-4)
        _assert_close(a, b, MESSAGE_MM, MESSAGE_Q, f"{name} frame {b['frame']}")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_pose_pinned.py --write   (records the poses the code makes now)")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        PINNED.parent.mkdir(exist_ok=True)
        PINNED.write_text(json.dumps(_record(Path(tmp))) + "\n")
    print(f"wrote {PINNED}")


def test_a_character_standing_still_keeps_its_pose_without_solving_it_again() -> None:
    """Both feet down, nothing fading: the pose is sent again (the same arrays) while the
    gait phase and root drop stand still, and it is the pose a full computation gives."""
    _, events, tail = CHARACTER_CASES["stand_after_two"]
    kept, solved = LiveCharacter(FINGER), LiveCharacter(FINGER)
    for character in (kept, solved):
        for te, kind, touch, x, y in events:
            if kind == "land":
                character.land(touch, x, y, te, [Footprint(x, y, te, te, (touch,))])
    t_lift = max(e[0] for e in events)
    previous, shared = None, 0
    for k in range(int((t_lift - 1.0) * RATE)):
        t = 1.0 + k / RATE
        solved._still = None  # every pose computed in full
        a, b = kept.pose(t), solved.pose(t)
        shared += previous is not None and a.joints is previous.joints
        previous = a
        assert np.abs(a.joints - b.joints).max() <= CHARACTER_Q
        assert np.abs(a.root - b.root).max() <= 1e-6
        assert all(np.abs(a.feet[s] - b.feet[s]).max() <= 1e-6 for s in a.feet)
        assert a.t == b.t and a.planted == b.planted
    assert shared > 50  # once the root drop and the gait phase have settled
