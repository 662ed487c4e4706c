"""What one live pose costs: ``LiveCharacter.pose``, and a daemon ``pose`` message.

Character rows feed a :class:`fwd.motion.live.LiveCharacter` timed finger events (as the
daemon's live stage does) and time its ``pose`` calls alone, at 60 poses a second:

  walk straight   a walk of 40 steps in a straight line
  walk curve      the same turning 0.05 rad a step
  run curve       a run of 40 quicker, longer steps turning 0.15 rad a step
  jump            eight two-finger jumps (both fingers down, up together, down further on)

Message rows run the daemon on a simulated performance (``sim:``, a still host clock:
every frame of the performance, paced by stream time) and split each ``pose`` message's
cost into the character's pose, the rest of building the message (rounding, the body),
and encoding it as the publisher does (``fwd.wire.encode`` of the body with its header).
Figures are µs of CPU time (the thread's own: on a loaded machine it varies far less than
wall time) per pose, the best of five passes. Run: ``python bench/pose_cost.py``.
"""

from __future__ import annotations

import math
import platform
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import fwd
from fwd import wire
from fwd.daemon import Daemon
from fwd.live import LiveStage
from fwd.model import Footprint
from fwd.motion.live import LiveCharacter

PASSES = 5
RATE_HZ = 60.0
FINGER_MM = 75.0
Event = tuple[float, str, int, float, float]  # (t, "land" or "lift", touch, x, y)


def walk(steps: int, period: float, duty: float, step_mm: float, turn: float) -> list[Event]:
    """Alternating fingers 16 mm apart along a path turning by ``turn`` radians a step."""
    events: list[Event] = []
    x, y, heading = 100.0, 300.0, 0.0
    for i in range(steps):
        side = 1.0 if i % 2 == 0 else -1.0
        t = 1.0 + i * period
        px, py = x - side * 8.0 * math.sin(heading), y + side * 8.0 * math.cos(heading)
        events += [(t, "land", i, px, py), (t + duty * period, "lift", i, px, py)]
        x, y, heading = x + step_mm * math.cos(heading), y + step_mm * math.sin(heading), heading + turn
    return sorted(events, key=lambda e: (e[0], e[1] == "land"))


def jumps(count: int) -> list[Event]:
    """Both fingers come down 20 ms apart, stand 0.45 s, and are in the air 0.35 s."""
    events: list[Event] = []
    for i in range(count):
        t, y = 1.0 + 0.8 * i, 300.0 - 60.0 * i
        for k, dx in enumerate((-8.0, 8.0)):
            touch = 2 * i + k
            events += [(t + 0.02 * k, "land", touch, 100.0 + dx, y), (t + 0.45, "lift", touch, 100.0 + dx, y)]
    return sorted(events, key=lambda e: (e[0], e[1] == "land"))


CHARACTER_CASES: dict[str, tuple[str, list[Event]]] = {
    "walk straight": ("walk", walk(40, 0.5, 1.1, 40.0, 0.0)),
    "walk curve": ("walk", walk(40, 0.5, 1.1, 40.0, 0.05)),
    "run curve": ("run", walk(40, 0.22, 0.6, 60.0, 0.15)),
    "jump": ("jump_long", jumps(8)),
}
MESSAGE_CASES = {
    "sim walk turn90": "sim:?type=walk&path=turn90&count=1&seed=5",
    "sim run": "sim:?type=run&count=1&seed=3",
    "sim jump_long": "sim:?type=jump_long&count=1&seed=5",
}


def character_pass(locomotion_type: str, events: list[Event]) -> tuple[float, int]:
    """Seconds spent in ``pose`` over the performance and a second after it, and poses."""
    character = LiveCharacter(FINGER_MM, locomotion_type)
    landed: list[Footprint] = []
    pending = iter(events)
    upcoming = next(pending, None)
    spent, poses = 0.0, 0
    for t in frame_times(events[0][0], events[-1][0] + 1.0):
        while upcoming is not None and upcoming[0] <= t:
            te, kind, touch, x, y = upcoming
            if kind == "land":
                landed.append(Footprint(x, y, te, te, (touch,)))
                character.land(touch, x, y, te, landed)
            else:
                character.lift(touch, te)
            upcoming = next(pending, None)
        start = time.thread_time()
        character.pose(t)
        spent += time.thread_time() - start
        poses += 1
    return spent, poses


def frame_times(start: float, end: float) -> Iterator[float]:
    k = 0
    while start + k / RATE_HZ <= end:
        yield start + k / RATE_HZ
        k += 1


class Timed:
    """Replaces ``owner.name`` with a wrapper adding its calls' wall time to ``spent``."""

    def __init__(self, owner: type, name: str) -> None:
        self.owner, self.name, self.original = owner, name, getattr(owner, name)
        self.spent, self.calls = 0.0, 0

    def __enter__(self) -> Timed:
        original = self.original

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.thread_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.spent += time.thread_time() - start
                self.calls += 1
        setattr(self.owner, self.name, timed)
        return self

    def __exit__(self, *exc: object) -> None:
        setattr(self.owner, self.name, self.original)


def message_pass(uri: str) -> tuple[float, float, float, int]:
    """Seconds in poses, in the rest of the messages, in encoding them; and messages."""
    bodies: list[dict[str, Any]] = []

    def keep(kind: str, device: str, body: dict[str, Any]) -> None:
        if kind == "pose":
            bodies.append({"v": wire.MINOR, "seq": len(bodies) + 1, "device": device, **body})

    with Timed(LiveCharacter, "pose") as pose, Timed(LiveStage, "_pose_message") as message:
        Daemon([uri], None, live=LiveStage(RATE_HZ), on_event=keep, clock=lambda: 0.0).run()
    start = time.thread_time()
    for body in bodies:
        wire.encode(body)
    encoding = time.thread_time() - start
    return pose.spent, message.spent - pose.spent, encoding, message.calls


def best(run: Callable[[], tuple[float, ...]]) -> tuple[float, ...]:
    """Per-pose µs of each figure of ``run`` (its last item the pose count), best of passes."""
    passes = []
    for _ in range(PASSES):
        *spent, count = run()
        passes.append([s / count * 1e6 for s in spent] + [count])
    return tuple(min(p[i] for p in passes) for i in range(len(passes[0])))


def main() -> int:
    print(f"Python {platform.python_version()} on {platform.machine()}; fwd from {Path(fwd.__file__).parent.parent}; "
          f"CPU µs per pose, best of {PASSES} passes")
    print(f"\n{'LiveCharacter.pose':<20}{'type':<12}{'poses':>7}{'µs/pose':>10}")
    for name, (kind, events) in CHARACTER_CASES.items():
        us, count = best(lambda: character_pass(kind, events))
        print(f"{name:<20}{kind:<12}{count:>7.0f}{us:>10.1f}")
    print(f"\n{'pose message':<20}{'poses':>7}{'pose':>9}{'message':>9}{'encode':>9}{'total':>9}")
    for name, uri in MESSAGE_CASES.items():
        pose_us, message_us, encode_us, count = best(lambda: message_pass(uri))
        total = pose_us + message_us + encode_us
        print(f"{name:<20}{count:>7.0f}{pose_us:>9.1f}{message_us:>9.1f}{encode_us:>9.1f}{total:>9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
