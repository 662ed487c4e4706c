"""End-of-performance analysis runs beside the work loop, not on it.

An injected analysis that blocks on an Event stands for a slow one; host clocks are injected
and still. Every test asserts what the daemon decided (what it published, in which order,
what it counted), never how long anything took.
"""

from __future__ import annotations

import logging
import threading
from functools import cache
from typing import Any

import pytest

from fwd import wire
from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.live import LiveStage
from fwd.model import Analysis, DeviceInfo, Frame, Performance
from fwd.publish import Publisher
from fwd.service.notify import WatchdogPinger

Event = tuple[str, str, dict[str, Any]]
WAIT = 60.0  # an upper bound for a loaded machine, never a timing assertion
HELD = "sim:?type=walk&count=2&seed=3"  # read faster than real time, can wait: held while analysed
SCRIPT = "sim:?type=walk&count=3&seed=2"


def analysed(perf: Performance) -> None:
    """A stand-in analysis: what it decides depends on the performance alone."""
    perf.analysis = Analysis(type="walk", probabilities={"walk": 1.0})
    perf.finger_mm = 70.0 + len(perf.footprints)


class Blocking:
    """The stand-in analysis, which waits for ``release`` on the performances in ``hold``."""

    def __init__(self, hold: set[int]) -> None:
        self.hold = hold
        self.started = threading.Event()
        self.release = threading.Event()
        self.calls: list[int] = []

    def __call__(self, perf: Performance) -> None:
        self.calls.append(perf.index)
        if perf.index in self.hold:
            self.started.set()
            assert self.release.wait(WAIT), "the test never released the analysis"
        analysed(perf)


@cache
def script_frames(uri: str) -> tuple[Frame, ...]:
    with open_driver(uri) as driver:
        return tuple(iter(lambda: driver.read(None), None))


class Scripted(Driver):
    """A simulator's frames served as a paced source (a live table, a paced replay): the
    daemon does not hold it while it analyses. It can wait, so no frame is ever dropped."""

    scheme = "scripted"
    releases_contacts = True

    def __init__(self, frames: tuple[Frame, ...]) -> None:
        super().__init__(DeviceURI.parse("scripted:"))
        self.frames = list(frames)
        self.served = 0

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("sim", "scripted:", width_mm=600.0, height_mm=400.0)

    @property
    def device_id(self) -> str:
        return self.frames[0].device

    @property
    def can_wait(self) -> bool:
        return True

    @property
    def exhausted(self) -> bool:
        return self.served >= len(self.frames)

    def _read_internal(self, timeout: float | None) -> Frame | None:
        self.served += 1
        return self.frames[self.served - 1]


def scripted_daemon(hook: Any, events: list[Event], **options: Any) -> Daemon:
    """A daemon on the scripted walks, on a host clock that never moves: performances end by
    the frames' own times alone."""
    frames = script_frames(SCRIPT)
    daemon = Daemon(["scripted:"], None, on_performance=hook, driver_factory=lambda uri: Scripted(frames),
                    clock=lambda: 0.0, on_event=lambda k, d, b: events.append((k, d, b)), **options)
    daemon.start()
    return daemon


def step_until(daemon: Daemon, done: Any, limit: int = 100_000) -> None:
    for _ in range(limit):
        if done():
            return
        daemon.step(0.01)
    raise AssertionError("the daemon never got there")


def ends(events: list[Event]) -> list[dict[str, Any]]:
    return [b for k, _, b in events if k == "performance" and b["state"] == "end"]


def begins(events: list[Event]) -> list[int]:
    return [b["performance"] for k, _, b in events if k == "performance" and b["state"] == "begin"]


def without_stats(events: list[Event]) -> list[Event]:
    return [(k, d, {key: v for key, v in b.items() if key != "stats"} if k == "device" else b) for k, d, b in events]


class Beats(Publisher):
    """A publisher that counts the heartbeats the loop sends."""

    beats = 0

    def heartbeat(self, devices: int, stats: dict[str, dict[str, Any]] | None = None) -> bool:
        self.beats += 1
        return super().heartbeat(devices, stats)


class Pings:
    """A notifier that counts watchdog pings."""

    pings = 0

    def watchdog(self) -> bool:
        self.pings += 1
        return True


def test_a_held_source_waits_for_its_analysis_while_the_loop_beats_and_then_says_what_it_would_have(
    zmq_context: Any,
) -> None:
    reference: list[Event] = []
    Daemon([HELD], None, on_performance=analysed, clock=lambda: 0.0,
           on_event=lambda k, d, b: reference.append((k, d, b))).run()
    assert [e["performance"] for e in ends(reference)] == [0, 1]

    now = [0.0]

    def host() -> float:  # moves only when the test moves it, by a heartbeat and a ping interval
        return now[0]

    publisher = Beats("inproc://off-loop-beats", context=zmq_context, clock=host, heartbeat_s=1.0)
    pinger = WatchdogPinger(Pings(), 2.0, host)  # type: ignore[arg-type]  # a ping every second
    blocking, events = Blocking({0}), []
    daemon = Daemon([HELD], publisher, on_performance=blocking, clock=lambda: 0.0,
                    on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    step_until(daemon, blocking.started.is_set)
    said, beats, pings = len(events), publisher.beats, pinger.pings
    for _ in range(30):  # what the service's work loop does: a step, then the watchdog
        now[0] += 1.0
        daemon.step(0.01)
        pinger.alive()
    assert not blocking.release.is_set() and blocking.calls == [0]  # still analysing the first
    assert (publisher.beats - beats, pinger.pings - pings) == (30, 30)  # one of each per pass
    assert len(events) == said and not ends(events)  # the held source said nothing meanwhile
    assert daemon.slots["sim"].parked  # its frames wait, keeping their backlog places
    blocking.release.set()
    step_until(daemon, lambda: daemon.slots["sim"].state == "closed")
    daemon.shutdown()
    publisher.close()
    # the same messages, in the same order, with the same times (a device message's stats
    # count what the reader thread had read by then, so they are left out)
    assert without_stats(events) == without_stats(reference)


def test_a_paced_source_goes_on_while_analysed_and_its_ends_keep_their_order_and_time() -> None:
    blocking, events = Blocking({0}), []
    daemon = scripted_daemon(blocking, events)
    step_until(daemon, lambda: daemon.finished == 2)  # the second ended too, the first still analysed
    assert blocking.started.wait(WAIT) and not ends(events)
    assert begins(events) == [0, 1, 2]  # its frames went on through the pipeline meanwhile
    assert daemon.unpublished == 2
    step_until(daemon, lambda: daemon.finished == 3)  # the source ended, and with it the last one
    assert daemon.slots["sim"].state == "open"  # its end waits behind theirs, as do the ends
    assert [b["state"] for k, _, b in events if k == "device"] == ["open"] and not ends(events)
    blocking.release.set()
    step_until(daemon, lambda: daemon.slots["sim"].state == "closed")
    daemon.shutdown()
    assert [e["performance"] for e in ends(events)] == [0, 1, 2]
    assert all(e["type"] == "walk" and "unanalysed" not in e for e in ends(events))
    times = [b["t"] for k, _, b in events if k != "device"]
    assert times == sorted(times)  # a device's messages never go back in time
    first_end = next(i for i, (k, _, b) in enumerate(events) if k == "performance" and b["state"] == "end")
    assert events[first_end + 1][0] == "class" and events[first_end + 1][2]["performance"] == 0
    assert [b["state"] for k, _, b in events if k == "device"] == ["open", "closed"]
    assert events[-1][0] == "device"  # closed after every performance's messages


def test_the_live_character_of_a_performance_being_analysed_poses_no_more_until_its_final_pose() -> None:
    blocking, events = Blocking({0}), []
    daemon = scripted_daemon(blocking, events, live=LiveStage(60.0))
    step_until(daemon, lambda: daemon.finished == 2)
    begun = next(i for i, (k, _, b) in enumerate(events) if k == "performance" and b.get("performance") == 1)
    assert not [b for k, _, b in events[begun:] if k == "pose" and b["performance"] == 0]
    assert [b for k, _, b in events[begun:] if k == "pose" and b["performance"] == 1]  # the next one poses
    blocking.release.set()
    step_until(daemon, lambda: daemon.slots["sim"].state == "closed")
    daemon.shutdown()
    end = next(i for i, (k, _, b) in enumerate(events) if k == "performance" and b["state"] == "end")
    last_word = events[end + 1]
    assert last_word[0] == "pose" and last_word[2]["performance"] == 0 and not last_word[2]["provisional"]
    assert last_word[2]["type"] == "walk"


def test_analyses_past_the_bound_are_published_unanalysed_and_counted() -> None:
    blocking, events = Blocking({0}), []
    daemon = scripted_daemon(blocking, events, analysis_queue=1)
    step_until(daemon, lambda: daemon.finished == 3)
    blocking.release.set()
    step_until(daemon, lambda: daemon.slots["sim"].state == "closed")
    daemon.shutdown()
    assert blocking.calls == [0]  # the others never went to the thread
    assert [(e["performance"], e.get("unanalysed")) for e in ends(events)] == [(0, None), (1, "overload"), (2, "overload")]
    assert "type" in ends(events)[0] and not {"type", "path"} & set(ends(events)[1])
    assert daemon.unanalysed == {"overload": 2}
    closed = [b for k, _, b in events if k == "device"][-1]
    assert closed["state"] == "closed" and closed["stats"]["unanalysed"] == {"overload": 2}
    assert not [b for k, _, b in events if k == "class" and b["performance"] != 0]


def test_shutdown_waits_for_the_analysis_under_way() -> None:
    blocking, events = Blocking({0}), []
    daemon = Daemon([HELD], None, on_performance=blocking, clock=lambda: 0.0, analysis_wait_s=WAIT,
                    on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    step_until(daemon, blocking.started.is_set)
    stopping = threading.Thread(target=daemon.shutdown)
    stopping.start()
    assert stopping.is_alive() and not ends(events)  # it cannot finish before the analysis does
    blocking.release.set()
    stopping.join(WAIT)
    assert not stopping.is_alive()
    first = ends(events)[0]
    assert (first["performance"], first["type"], first["ended_by"]) == (0, "walk", "idle")
    assert daemon.begun == daemon.finished == len(ends(events))  # and what began after it ended too
    assert [b["state"] for k, _, b in events if k == "device"] == ["open", "closed"]
    assert events[-1][0] == "device"


def test_shutdown_waits_only_so_long_then_publishes_the_end_unfinished(caplog: pytest.LogCaptureFixture) -> None:
    blocking, events = Blocking({0}), []
    daemon = Daemon([HELD], None, on_performance=blocking, clock=lambda: 0.0, analysis_wait_s=0.0,
                    on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    step_until(daemon, blocking.started.is_set)
    with caplog.at_level(logging.WARNING, logger="fwd.daemon"):
        daemon.shutdown()
    blocking.release.set()
    end = ends(events)[0]  # (the frame that ended it began the next, cut short by the shutdown)
    assert (end["performance"], end["unanalysed"]) == (0, "unfinished") and "type" not in end
    assert daemon.unanalysed == {"unfinished": 1}
    assert "performance 0 published unanalysed" in caplog.text
    assert [b["state"] for k, _, b in events if k == "device"] == ["open", "closed"]


def test_an_analysis_that_crashes_is_logged_published_as_failed_and_the_next_is_analysed(
    caplog: pytest.LogCaptureFixture,
) -> None:
    def crashes_first(perf: Performance) -> None:
        if perf.index == 0:
            perf.analysis = Analysis(type="walk", probabilities={"walk": 1.0})  # what it made before the bug
            raise ZeroDivisionError("a bug")
        analysed(perf)

    events: list[Event] = []
    with caplog.at_level(logging.ERROR, logger="fwd.daemon"):
        Daemon([HELD], None, on_performance=crashes_first, on_event=lambda k, d, b: events.append((k, d, b))).run()
    first, second = ends(events)
    assert (first["unanalysed"], first["type"]) == ("failed", "walk")
    assert "unanalysed" not in second and second["type"] == "walk"
    assert "analysis of performance 0 crashed" in caplog.text and "ZeroDivisionError" in caplog.text


def test_every_unanalysed_reason_is_a_wire_reason() -> None:
    perf = Performance(0, "sim", 0.0, 1.0)
    for reason in wire.UNANALYSED_REASONS:
        assert wire.ended_bodies(perf, 1.0, "idle", reason)[0][1]["unanalysed"] == reason
    assert "unanalysed" not in wire.ended_bodies(perf, 1.0, "idle")[0][1]


def test_fwd_run_prints_why_an_end_has_no_analysis() -> None:
    from fwd.cli.run import performance_outcome

    body = {"footprints": [{}, {}], "ended_by": "idle", "unanalysed": "overload"}
    assert performance_outcome(body) == "end (2 footprints) unanalysed=overload"
    assert performance_outcome({**body, "unanalysed": "failed", "type": "walk"}) == "end (2 footprints) type=walk unanalysed=failed"


def test_the_analysis_thread_keeps_its_bound_fills_a_copy_and_lowers_the_switch_interval() -> None:
    import sys

    from fwd.analysis_thread import SWITCH_INTERVAL_S, AnalysisThread

    previous = sys.getswitchinterval()
    blocking = Blocking({0})
    thread = AnalysisThread(blocking, 1)
    try:
        sys.setswitchinterval(0.005)
        perf = Performance(0, "sim", 0.0, 1.0)
        job = thread.submit(perf)
        assert job is not None and sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL_S)
        assert thread.submit(Performance(1, "sim", 0.0, 1.0)) is None  # the bound: one under way
        waiting = thread.submit(Performance(2, "sim", 0.0, 1.0), beyond_capacity=True)
        assert waiting is not None and thread.open == 2
        blocking.release.set()
        assert job.done.wait(WAIT) and waiting.done.wait(WAIT)
        assert perf.analysis.type is None  # the hook filled the copy; the loop takes it when done
        job.apply()
        assert (perf.analysis.type, perf.finger_mm, thread.open) == ("walk", 70.0, 0)
        sys.setswitchinterval(0.005)
        untouched = AnalysisThread(analysed, 1, switch_interval=None)
        assert untouched.submit(Performance(3, "sim", 0.0, 1.0)) is not None
        assert sys.getswitchinterval() == pytest.approx(0.005)
        untouched.close()
    finally:
        blocking.release.set()
        thread.close()
        sys.setswitchinterval(previous)
