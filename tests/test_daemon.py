"""The daemon keeps the devices one driver carries apart (e.g. TUIO sources on one socket)."""

from __future__ import annotations

from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.model import Contact, DeviceInfo, Frame


class TwoSources(Driver):
    """Two hands on two trackers behind one socket: devices 'left' and 'right'."""

    scheme = "two"

    def __init__(self, uri: DeviceURI) -> None:
        super().__init__(uri)
        self._frames = iter(self._script())
        self._done = False

    @staticmethod
    def _script() -> list[Frame]:
        frames = []
        for step in range(6):  # alternating steps, 0.4 s each, on both devices
            for k in range(12):
                t = step * 0.4 + k / 30
                for device, x0 in (("left", 100.0), ("right", 600.0)):
                    c = Contact(step % 2, t, x0 + 30 * step, 100.0 + 15 * (step % 2))
                    frames.append(Frame(t, device, (c,)))
        return frames

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("two", "two:")

    @property
    def device_id(self) -> str:
        return "two"

    @property
    def exhausted(self) -> bool:
        return self._done

    def _read_internal(self, timeout):
        frame = next(self._frames, None)
        if frame is None:
            self._done = True
        return frame


def test_each_device_of_a_driver_has_its_own_topics_and_performances() -> None:
    seen: list[tuple[str, str, dict]] = []
    daemon = Daemon(["two:"], None, driver_factory=lambda uri: TwoSources(DeviceURI.parse(uri)),
                    on_event=lambda kind, device, body: seen.append((kind, device, body)))
    daemon.start()
    daemon.run(seconds=10)
    contact_devices = {device for kind, device, _ in seen if kind == "contact"}
    assert contact_devices == {"left", "right"}
    ends = [(device, body) for kind, device, body in seen if kind == "performance" and body["state"] == "end"]
    assert sorted(device for device, _ in ends) == ["left", "right"]
    for device, body in ends:
        xs = [f["x"] for f in body["footprints"]]
        assert len(xs) == 6 and all((x < 400) == (device == "left") for x in xs)
    assert len({body["performance"] for _, body in ends}) == 2  # numbered apart
    assert any(kind == "device" and device == "two" for kind, device, _ in seen)


def test_a_frames_contacts_go_out_before_the_segmenter_sees_them() -> None:
    """A renderer of contacts waits for the tracker alone: when a frame's ``contact`` message
    is published, that frame has not been through the segmenter yet (its footprints follow)."""
    segmented: list[float] = []  # the frames' times, as the segmenter takes them
    seen_then: list[int] = []  # how many frames were segmented when each contact message went out
    daemon = Daemon(["two:"], None, driver_factory=lambda uri: TwoSources(DeviceURI.parse(uri)),
                    on_event=lambda kind, device, body: kind == "contact" and seen_then.append(len(segmented)))
    daemon.start()
    pipeline = daemon.slots["two"].pipeline
    segment = pipeline.segment

    def watched(frame, touch_events):  # type: ignore[no-untyped-def]
        segmented.append(frame.t)
        return segment(frame, touch_events)

    pipeline.segment = watched  # type: ignore[method-assign]
    daemon.run(seconds=10)
    frames = 6 * 12 * 2
    assert len(segmented) == frames
    # one contact message per frame, the n-th when the n frames before it were segmented; then
    # the lifts at the end of the stream (no frame of their own)
    assert seen_then[:frames] == list(range(frames))
    assert seen_then[frames:] and set(seen_then[frames:]) == {frames}
