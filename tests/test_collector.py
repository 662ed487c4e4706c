"""Full garbage collections wait for the daemon's idle times (fwd/collector.py)."""

from __future__ import annotations

from typing import Any

from fwd.collector import DEFERRED_FULL, Collector
from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.model import Contact, DeviceInfo, Frame


class FakeGc:
    """A stand-in for :mod:`gc`: thresholds, a promotion count and the collections asked for."""

    def __init__(self) -> None:
        self.threshold: tuple[int, ...] = (700, 10, 10)
        self.promoted = 0  # young passes since the last full one (gc.get_count()[2])
        self.collections: list[int] = []  # what was said before each, by event count
        self.said = 0

    def get_threshold(self) -> tuple[int, ...]:
        return self.threshold

    def set_threshold(self, *threshold: int) -> None:
        self.threshold = threshold

    def get_count(self) -> tuple[int, int, int]:
        return (0, 0, self.promoted)

    def collect(self, generation: int = 2) -> int:
        self.collections.append(self.said)
        self.promoted = 0
        return 0


def test_applied_collectors_defer_full_passes_and_the_last_one_restores_them() -> None:
    fake = FakeGc()
    first, second = Collector(fake), Collector(fake)
    first.apply()
    assert fake.threshold == (700, 10, DEFERRED_FULL)
    second.apply()
    first.restore()
    assert fake.threshold == (700, 10, DEFERRED_FULL)  # the second daemon still runs
    second.restore()
    second.restore()
    assert fake.threshold == (700, 10, 10)


def test_an_idle_collection_runs_only_when_applied_and_enough_was_promoted() -> None:
    fake = FakeGc()
    collector = Collector(fake)
    fake.promoted = 10
    assert not collector.idle()  # not applied: the interpreter's own policy rules
    collector.apply()
    assert collector.idle() and fake.promoted == 0
    assert not collector.idle()  # nothing new since
    fake.promoted = 9
    assert not collector.idle()  # fewer young passes than the interpreter itself waits for
    assert collector.idle_collections == 1 and len(fake.collections) == 1


class TwoSteps:
    """Frames of two fingers stepping (down, up, down, up), due on an injected clock."""

    def __init__(self) -> None:
        self.now = 0.0
        self.frames = []
        for k in range(60):  # 1 s at 60 Hz: the index finger, then the middle finger
            t = k / 60
            finger = Contact(1, t, 100.0, 300.0 - 60 * t) if k < 30 else Contact(2, t, 130.0, 260.0 - 60 * t)
            self.frames.append(Frame(t, "steps", (finger,)))
        self.frames.append(Frame(1.0, "steps", ()))  # lifted; then silence


class Steps(Driver):
    scheme = "steps"
    releases_contacts = True

    def __init__(self, uri: DeviceURI, script: TwoSteps) -> None:
        super().__init__(uri, clock=lambda: script.now)
        self.script = script

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("steps", "steps:", width_mm=500.0, height_mm=400.0)

    @property
    def device_id(self) -> str:
        return "steps"

    @property
    def reads_from_a_buffer(self) -> bool:
        return True

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frames = self.script.frames
        if frames and frames[0].t <= self.script.now:
            return frames.pop(0)
        return None


def test_the_daemon_collects_only_while_no_performance_is_under_way() -> None:
    fake, script = FakeGc(), TwoSteps()
    events: list[tuple[str, dict[str, Any]]] = []

    def on_event(kind: str, device: str, body: dict[str, Any]) -> None:
        events.append((kind, body))
        fake.said = len(events)
        fake.promoted += 1  # saying something allocated: young passes promote

    daemon = Daemon(["steps:"], None, clock=lambda: script.now, on_event=on_event, collector=Collector(fake),
                    driver_factory=lambda uri: Steps(DeviceURI.parse(uri), script))
    daemon.start()
    assert fake.threshold[2] == DEFERRED_FULL
    while script.now < 3.0:
        daemon.step(0.0)
        script.now += 0.01
    daemon.shutdown()
    states = [(i + 1, body["state"]) for i, (kind, body) in enumerate(events) if kind == "performance"]
    begin = next(i for i, state in states if state == "begin")
    end = next(i for i, state in states if state == "end")
    assert fake.collections, "the idle daemon never collected"
    assert not [said for said in fake.collections if begin <= said < end]
    assert any(said >= end for said in fake.collections)
    assert fake.threshold == (700, 10, 10)
