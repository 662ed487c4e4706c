"""Feeding a live character timed finger events, as the live stage does, for the tests."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from fwd.model import Footprint
from fwd.motion.live import LiveCharacter, LivePose


def play(character: LiveCharacter, events: list[tuple], times: Iterable[float]) -> Iterator[LivePose]:
    """The character's pose at each of ``times`` (ascending), after the (t, kind, touch, x, y)
    events due by then: a ``land`` puts a footprint down, anything else lifts its touch."""
    landed: list[Footprint] = []
    i = 0
    for t in times:
        while i < len(events) and events[i][0] <= t:
            te, kind, touch, x, y = events[i]
            if kind == "land":
                landed.append(Footprint(x, y, te, te, (touch,)))
                character.land(touch, x, y, te, landed)
            else:
                character.lift(touch, te)
            i += 1
        yield character.pose(t)
