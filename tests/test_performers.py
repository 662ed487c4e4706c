"""Which live character the engine outputs follow, and where it lands in the world."""

from __future__ import annotations

from typing import Any

import pytest

from fwd import wire
from fwd.engines.performers import Performers
from fwd.motion.live import LiveCharacter
from fwd.motion.world import WorldScale


def _skeleton(performance: int, finger_mm: float = 75.0) -> dict[str, Any]:
    return wire.skeleton_body(0.0, performance, LiveCharacter(finger_mm).skeleton_json())


def _pose(performance: int, root: list[float], provisional: bool = True) -> dict[str, Any]:
    joints = [[1.0, 0.0, 0.0, 0.0]] * 24
    return wire.pose_body(0.5, performance, 0, "walk", 0.5, provisional, root,
                          {"left": root, "right": root}, joints)


def test_first_follows_the_earliest_under_way_latest_the_newest() -> None:
    for selection, expected in (("first", ("table", 1)), ("latest", ("side", 2))):
        performers = Performers(WorldScale(), selection)
        performers.observe("skeleton", "table", _skeleton(1))
        performers.observe("skeleton", "side", _skeleton(2))
        followed = performers.followed()
        assert (followed.device, followed.performance) == expected
    only_side = Performers(WorldScale(), "first", device="side")
    only_side.observe("skeleton", "table", _skeleton(1))
    assert only_side.followed() is None
    only_side.observe("skeleton", "side", _skeleton(2))
    assert only_side.followed().device == "side"


def test_a_character_ends_with_its_final_pose_or_its_discard() -> None:
    performers = Performers(WorldScale())
    performers.observe("skeleton", "table", _skeleton(1))
    performers.observe("skeleton", "table", _skeleton(2))
    final = _pose(1, [100.0, 200.0, 60.0], provisional=False)
    assert performers.observe("pose", "table", final) is performers.followed()
    performers.release("pose", "table", final)
    assert performers.followed().performance == 2  # the next one under way takes over
    performers.observe("performance", "table", {"state": "end", "performance": 2, "discarded": "stray tap"})
    assert performers.followed() is None


def test_a_pose_lands_at_human_scale_from_the_configured_origin() -> None:
    performers = Performers(WorldScale("human", human_leg_m=0.9, origin_mm=(100.0, 50.0)))
    performers.observe("skeleton", "table", _skeleton(1, finger_mm=90.0))
    character = performers.observe("pose", "table", _pose(1, [190.0, 250.0, 90.0]))
    assert character.metres_per_mm == pytest.approx(0.01)  # 0.9 m leg / 90 mm finger
    assert character.hips([190.0, 250.0, 90.0]) == pytest.approx((0.9, 0.9, 2.0))
    leg = character.skeleton.offsets[2:4]  # knee and ankle offsets: a 0.9 m leg
    assert float(abs(leg[:, 1]).sum()) == pytest.approx(0.9, rel=0.01)
    finger = Performers(WorldScale("finger"))
    finger.observe("skeleton", "table", _skeleton(1, finger_mm=90.0))
    assert finger.followed().metres_per_mm == pytest.approx(0.001)
