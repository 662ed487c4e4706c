"""When the daemon's live stage sends poses: decisions on an injected clock, never on timing.

A live source here is read by the loop itself, as a TUIO socket is: its frames come as the
injected clock reaches their times, and a read that waits for one moves the clock on, so
every wake of the loop and the order of what it publishes follow from the code alone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.live import POSE_SLACK_S, LiveStage
from fwd.model import Contact, DeviceInfo, Frame
from fwd.pipeline import Pipeline

RATE = 60.0
STALL = (0.5, 2.0)  # the loop is held up between these stream times


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class LiveFingers(Driver):
    """A live source read from a buffer without a descriptor: a frame is there once the
    clock has reached its time; a read that waits moves the clock to the frame, or on by
    its whole timeout. ``idle_reads`` counts the waits that ended with no frame. ``stall``
    (from, to): the wait that would reach ``from`` ends at ``to`` instead, as if the loop had
    been held up meanwhile: the frames of that time wait for it in the buffer."""

    scheme = "fingers"
    releases_contacts = True

    def __init__(self, clock: Clock, frames: Sequence[Frame], stall: tuple[float, float] | None = None) -> None:
        super().__init__(DeviceURI.parse("fingers:"), clock=clock)
        self._clock = clock
        self._frames = list(frames)
        self._next = 0
        self._stall = stall
        self.idle_reads = 0

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("fingers", "fingers:", width_mm=1000.0, height_mm=1000.0)

    @property
    def device_id(self) -> str:
        return "fingers"

    @property
    def reads_from_a_buffer(self) -> bool:
        return True

    @property
    def exhausted(self) -> bool:
        return self._next >= len(self._frames)

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frame = self._frames[self._next]
        if frame.t > self._clock.now:
            if timeout is not None and self._clock.now + timeout < frame.t:
                self._clock.now += timeout
                self.idle_reads += timeout > 0.0
                return None
            self._clock.now = frame.t
            if self._stall is not None and frame.t >= self._stall[0]:
                self._clock.now, self._stall = self._stall[1], None
        self._next += 1
        return frame


def fingers(t: float, *xs: float) -> Frame:
    """Two fingers down at each of ``xs`` (a performer each, far enough apart)."""
    contacts = []
    for i, x in enumerate(xs):
        contacts += [Contact(2 * i + 1, t, x, 300.0 + 20.0 * t), Contact(2 * i + 2, t, x + 30.0, 300.0 + 20.0 * t)]
    return Frame(t, "fingers", tuple(contacts))


Event = tuple[str, float, float]  # (kind, the body's t, the clock when it was published)


def run_live(frames: Sequence[Frame], clock: Clock, on_event: Callable[[str, dict], None] = lambda kind, body: None,
             stall: tuple[float, float] | None = None) -> tuple[Daemon, LiveFingers, list[Event]]:
    """The daemon, its live stage at ``RATE``, on ``frames`` until the source ends."""
    driver = LiveFingers(clock, frames, stall)
    events: list[Event] = []

    def record(kind: str, device: str, body: dict) -> None:
        events.append((kind, body.get("t", 0.0), clock.now))
        on_event(kind, body)

    daemon = Daemon(["fingers:"], None, live=LiveStage(RATE), clock=clock, driver_factory=lambda uri: driver,
                    on_event=record)
    daemon.run()
    return daemon, driver, events


def poses(events: list[Event]) -> list[float]:
    """The times of the poses of the stream (a final pose may follow a performance's end)."""
    return [t for kind, t, _ in events if kind == "pose"]


def test_a_live_source_after_a_stall_gets_the_poses_due_now_not_the_stale_ones() -> None:
    frames = [fingers(k / RATE, 100.0) for k in range(int(2.5 * RATE))]
    _, _, events = run_live(frames, Clock(), stall=STALL)
    times = poses(events)
    assert times == sorted(times) and times[0] == 0.0
    assert max(t for t in times if t < STALL[1]) <= STALL[0] + POSE_SLACK_S
    assert [t for t in times if STALL[0] + 4 / RATE < t < STALL[1] - 4 / RATE] == []  # skipped, not worked off
    assert times[-1] >= 2.4
    at_the_stall = next(i for i, (kind, t, _) in enumerate(events) if kind == "pose" and t > STALL[0] + POSE_SLACK_S)
    contacts_before = [t for kind, t, _ in events[:at_the_stall] if kind == "contact"]
    assert contacts_before[-1] >= STALL[1] - 1 / RATE  # the frames that waited went first


def test_a_pose_due_near_a_frame_is_worked_out_in_its_wake() -> None:
    # frames at the pose rate, each a little before or after its pose's time (as a sender's
    # timing wobbles): every pose shares the wake of a frame, and keeps its own time
    clock = Clock()
    wobble = [0.0] + [0.8e-3 if k % 2 else -0.8e-3 for k in range(1, 120)]
    frames = [fingers(k / RATE + wobble[k], 100.0) for k in range(120)]
    daemon, driver, events = run_live(frames, clock)
    assert driver.idle_reads <= 2  # at the end of the stream: the performance's idle gap
    stream = [t for t in poses(events) if t < frames[-1].t]
    assert len(stream) == 119
    assert all(abs(t - k / RATE) < 1e-9 for k, t in enumerate(stream))
    for kind, t, at in events:  # none more than the slack before or after its time
        assert kind != "pose" or t - POSE_SLACK_S <= at <= t + POSE_SLACK_S or t >= frames[-1].t


def test_a_frame_waits_behind_one_pose_at_most() -> None:
    # three performers whose poses fall due together, a pose taking 3 ms, frames every 4 ms:
    # a frame that comes while poses are due is handled after the pose under way, not all
    clock = Clock()
    pose_s = 3e-3
    ended: list[tuple[float, float]] = []  # each pose's (start, end) on the clock

    def costly(kind: str, body: dict) -> None:
        if kind == "pose":
            ended.append((clock.now, clock.now + pose_s))
            clock.now += pose_s

    frames = [fingers(k * 4e-3, 100.0, 400.0, 700.0) for k in range(250)]
    _, _, events = run_live(frames, clock, costly)
    assert len(ended) > 150  # three performers at 60 Hz for a second
    spans = iter(ended)
    under_way: list[tuple[float, float]] = []  # poses published so far
    for kind, t, _ in events:
        if kind == "pose":
            under_way.append(next(spans))
        elif kind == "contact":  # t: when the frame came; behind poses that ended after that
            assert sum(end > t for _, end in under_way[-3:]) <= 1, t


def test_poses_come_one_at_a_time_earliest_first_and_skip_a_stale_backlog() -> None:
    stage, pipeline = LiveStage(RATE), Pipeline()
    sent = []
    for t in [0.0, 0.005] + [k / RATE for k in range(1, 30)]:  # a performer, and 5 ms later another
        stage.observe("slot", {}, pipeline.feed(fingers(t, 100.0) if t == 0.0 else fingers(t, 100.0, 700.0)))
        if t == 0.0:
            assert stage.next_due("slot") == POSE_SLACK_S  # the loop wakes a little after the first is due
        while (message := stage.next_pose("slot", t)) is not None:
            sent.append(message[2])
    times = [body["t"] for body in sent]
    assert times == sorted(times) and len(sent) == 30 + 29  # the second's 30th is due 5 ms after now
    first, second = sent[0]["performance"], sent[1]["performance"]
    assert first != second and [body["performance"] for body in sent[:4]] == [first, second, first, second]
    assert stage.next_due("slot") == 0.005 + 29 / RATE + POSE_SLACK_S
    early = stage.next_pose("slot", 0.005 + 29 / RATE - POSE_SLACK_S / 2)  # within the slack: worked out
    assert early is not None and early[2]["t"] == 0.005 + 29 / RATE  # now, with its own time
    assert stage.next_pose("slot", 0.49) is None  # the first's next is at 0.5
    late = stage.next_pose("slot", 1.5)  # the loop held up for a second: the pose due now, past the gap
    assert late is not None and late[2]["performance"] == first and (late[2]["frame"], late[2]["t"]) == (90, 1.5)
