"""``sim:`` — the simulated finger-walking device (the test and demo source).

``sim:?type=run&path=turn90&finger_mm=80&seed=7&count=3`` — see :mod:`fwd.drivers.simgen`
for what it models. ``count=0`` repeats performances without end; ``realtime=1`` paces
frames on the clock (otherwise as fast as they are read); ``performers=2`` has two hands
walking at once, one on each side of the table (two performers, each its own performance).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

from fwd.drivers.base import Clock, Driver
from fwd.drivers.pacing import Pacer
from fwd.drivers.simgen import (
    LOCOMOTION_TYPES,
    PATH_SHAPES,
    SimPerformance,
    SimSettings,
    frame_contacts,
    simulate_performance,
    simulate_side_by_side,
)
from fwd.drivers.uri import DeviceURI, boolean, choice, positive, take_params
from fwd.model import Contact, DeviceInfo, Frame

import numpy as np


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise ValueError(f"expected a whole number >= 0, got {text!r}")
    return value


PARAMS: dict[str, Callable[[str], Any]] = {
    "type": choice(*LOCOMOTION_TYPES),
    "path": choice(*PATH_SHAPES),
    "finger_mm": positive(float),
    "speed": positive(float),
    "seed": int,
    "subject": str,
    "count": _non_negative_int,
    "gap": positive(float),
    "hz": positive(float),
    "width_mm": positive(float),
    "height_mm": positive(float),
    "noise_mm": float,
    "palm": float,
    "stray": float,
    "steps": _non_negative_int,
    "realtime": boolean,
    "name": str,
    "performers": choice("1", "2"),
}
DEFAULTS: dict[str, Any] = {"count": 1, "gap": 1.5, "realtime": False, "name": "sim", "performers": "1"}


class SimDriver(Driver):
    scheme = "sim"
    releases_contacts = True  # an empty frame follows every lift

    def __init__(
        self,
        uri: DeviceURI,
        *,
        clock: Clock = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        super().__init__(uri, clock=clock)
        values = take_params(uri, PARAMS, DEFAULTS)
        self.count: int = values.pop("count")
        self.gap: float = values.pop("gap")
        self.realtime: bool = values.pop("realtime")
        self.name: str = values.pop("name")
        self.performers: int = int(values.pop("performers"))
        self.settings = SimSettings(**values)
        self.performances: list[SimPerformance] = []  # ground truth of what was generated
        self._pacer = Pacer(clock, sleep) if self.realtime else None
        self._frames: Iterator[Frame] = iter(())
        self._pending: Frame | None = None
        self._done = False
        self._origin = 0.0

    @property
    def info(self) -> DeviceInfo:
        s = self.settings
        return DeviceInfo(
            name=self.name, uri=self.uri.text, bus="virtual", width_mm=s.width_mm,
            height_mm=s.height_mm, max_contacts=10, report_rate_hz=s.hz,
        )

    @property
    def labels(self) -> dict[str, Any]:
        s = self.settings
        return {"type": s.type, "subject": s.subject, "finger_mm": s.finger_mm, "path": s.path}

    @property
    def can_wait(self) -> bool:
        return True

    @property
    def paced(self) -> bool:
        return self.realtime

    @property
    def exhausted(self) -> bool:
        return self._done and self._pending is None

    def _open(self) -> None:
        self._origin = self.clock() if self.realtime else 0.0
        if self._pacer is not None:
            # stream time 0 is now, as the frames are stamped (the pacer would otherwise
            # start its clock at the first frame, 0.5 s in, and frames would run early)
            self._pacer.host_time(0.0)
        self._frames = self._generate()

    def _generate(self) -> Iterator[Frame]:
        rng = np.random.default_rng(self.settings.seed)
        counter = itertools.count() if self.count == 0 else range(self.count)
        t = 0.5
        for _ in counter:
            if self.performers == 2:
                performances = simulate_side_by_side(self.settings, t, rng)
            else:
                performances = [simulate_performance(self.settings, t, rng)]
            self.performances += performances
            for ft, contacts in frame_contacts(performances, self.settings.hz):
                yield Frame(self._origin + ft, self.device_id, self._shift(contacts))
            t = max(perf.t_end for perf in performances) + self.gap
            t = math.ceil(t * self.settings.hz) / self.settings.hz

    def _shift(self, contacts: list[Contact]) -> tuple[Contact, ...]:
        if not self._origin:
            return tuple(contacts)
        return tuple(
            Contact(c.id, self._origin + c.t, c.x, c.y, c.major, c.minor, c.angle, c.pressure, c.confidence)
            for c in contacts
        )

    def _read_internal(self, timeout: float | None) -> Frame | None:
        if self._pending is None:
            self._pending = next(self._frames, None)
            if self._pending is None:
                self._done = True
                return None
        if self._pacer is not None and not self._pacer.wait(self._pending.t - self._origin, timeout):
            return None
        frame, self._pending = self._pending, None
        return frame
