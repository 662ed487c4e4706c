"""When the daemon's live stage sends poses: decisions on an injected clock, never on timing."""

from __future__ import annotations

from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.live import LiveStage
from fwd.model import Contact, DeviceInfo, Frame

RATE = 60.0
STALL = (0.5, 2.0)  # stream seconds with no frame between them


class StalledFingers(Driver):
    """A live (paced) source: two fingers held down, its frames stalled for 1.5 s."""

    scheme = "stalled"

    def __init__(self, uri: DeviceURI) -> None:
        super().__init__(uri)
        times = [k / RATE for k in range(int(2.5 * RATE)) if not STALL[0] < k / RATE < STALL[1]]
        self._frames = iter(Frame(t, "stalled", (Contact(1, t, 100.0, 300.0), Contact(2, t, 130.0, 300.0)))
                            for t in times)
        self._done = False

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("stalled", "stalled:", width_mm=500.0, height_mm=400.0)

    @property
    def device_id(self) -> str:
        return "stalled"

    @property
    def exhausted(self) -> bool:
        return self._done

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frame = next(self._frames, None)
        self._done = frame is None
        return frame


def test_a_live_source_after_a_stall_gets_the_poses_due_now_not_the_stale_ones() -> None:
    poses: list[dict] = []
    daemon = Daemon(["stalled:"], None, live=LiveStage(RATE), clock=lambda: 0.0,
                    driver_factory=lambda uri: StalledFingers(DeviceURI.parse(uri)),
                    on_event=lambda kind, device, body: poses.append(body) if kind == "pose" else None)
    daemon.run(seconds=30)
    times = [p["t"] for p in poses if p["provisional"]]
    frames = [p["frame"] for p in poses if p["provisional"]]
    assert times == sorted(times) and frames == sorted(set(frames))
    assert times[0] == 0.0 and max(t for t in times if t < STALL[1]) <= STALL[0] + 0.5 / RATE
    stale = [t for t in times if STALL[0] + 4 / RATE < t < STALL[1] - 4 / RATE]
    assert stale == []  # skipped, not worked off ahead of the frame at the stall's end
    gap = next(i for i, t in enumerate(times) if t > STALL[0] + 0.5 / RATE)
    assert frames[gap] - frames[gap - 1] > 60  # the skipped frame numbers show the gap
    assert times[-1] >= 2.4


def test_poses_skipped_while_the_loop_is_behind_resume_past_the_gap() -> None:
    from fwd.pipeline import Pipeline

    stage, pipeline = LiveStage(RATE), Pipeline()
    for k in range(30):  # two fingers down for half a second
        t = k / RATE
        frame = Frame(t, "held", (Contact(1, t, 100.0, 300.0), Contact(2, t, 130.0, 300.0)))
        stage.observe("slot", {}, pipeline.feed(frame))
    assert [body["frame"] for _, _, body in stage.due("slot", 0.5)] == list(range(31))
    stage.skip("slot", 1.5)  # frames were waiting from 0.5 s to 1.5 s: none of their poses
    assert stage.due("slot", 1.5 - 0.5 / RATE) == []
    (kind, _, body), = stage.due("slot", 1.5)
    assert kind == "pose" and body["frame"] == 90 and body["t"] == 1.5
