"""evdev: MT protocol A/B decoding, evemu recordings from the corpus, the live driver on a fake."""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import pytest

from driver_contract import DriverContract, VirtualClock
from fwd.cli._common import StopFlag
from fwd.cli.record import record_fwdrec
from fwd.drivers.evdev import codes as c
from fwd.drivers.evdev.decoder import EvdevDecoder
from fwd.drivers.evdev.driver import EvdevDriver
from fwd.drivers.evdev.evemu import AbsInfo, parse_evemu, read_evemu
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.errors import RecordingError
from fwd.tracker import Tracker

EVEMU = "evdev/evemu-devices_touchscreens"
# file -> touches a person made in it (from the file names and the kernel's own tracking ids)
EXPECTED_TOUCHES = {
    "Atmel maXTouch Touchscreen.1-finger-drag-up-down.events": 1,
    "Atmel maXTouch Touchscreen.1-finger-fast-taps.events": 9,
    "Atmel maXTouch Touchscreen.2-fingers-touch-release.events": 2,
    "Atmel maXTouch Touchscreen.4-finger-drag-down.events": 4,
    "EP0430M09.2-fingers-touch-release.events": 2,
    "EP0430M09.4-finger-drag-down.events": 4,
    "N-Trig MultiTouch.1-finger-drag-NW-SE.events": 1,  # protocol A: ids by matching
    "N-Trig MultiTouch.2-fingers-touch-release.events": 2,
}


def touches_of(uri: str) -> tuple[Counter, int, list]:
    tracker = Tracker()
    events = []
    with open_driver(uri) as driver:
        while (frame := driver.read(None)) is not None:
            events += tracker.feed(frame)
    events += tracker.flush()
    kinds = Counter(e.kind for e in events)
    return kinds, len({e.contact.id for e in events}), events


@pytest.mark.parametrize("name, expected", sorted(EXPECTED_TOUCHES.items()))
def test_corpus_recordings_decode_to_the_touches_made(corpus: Path, name: str, expected: int) -> None:
    kinds, touches, _ = touches_of(f"replay:{corpus / EVEMU / name}")
    assert touches == expected
    assert kinds["down"] == kinds["up"] == expected


def test_every_corpus_recording_replays_inside_its_area(corpus: Path) -> None:
    files = sorted((corpus / EVEMU).glob("*.events")) + sorted((corpus / "hid/recordings/expected_evemu_3.10.x").glob("*.ev"))
    assert len(files) >= 20
    for path in files:
        device = read_evemu(path)
        decoder = EvdevDecoder(device.absinfo)
        width, height = decoder.size_mm
        kinds, touches, events = touches_of(f"replay:{path}")
        assert touches >= 1 and kinds["down"] == kinds["up"], path.name
        for event in events:
            assert -1e-6 <= event.contact.x <= width + 1e-6 and -1e-6 <= event.contact.y <= height + 1e-6, path.name


def test_resolution_gives_millimetres() -> None:
    absinfo = {c.ABS_MT_SLOT: AbsInfo(0, 9), c.ABS_MT_TRACKING_ID: AbsInfo(0, 65535),
               c.ABS_MT_POSITION_X: AbsInfo(0, 4000, 10), c.ABS_MT_POSITION_Y: AbsInfo(0, 3000, 10),
               c.ABS_MT_TOOL_TYPE: AbsInfo(0, 2)}
    decoder = EvdevDecoder(absinfo)
    assert decoder.units_known and decoder.size_mm == (400.0, 300.0)
    script = [
        (c.EV_ABS, c.ABS_MT_SLOT, 0), (c.EV_ABS, c.ABS_MT_TRACKING_ID, 7),
        (c.EV_ABS, c.ABS_MT_POSITION_X, 1000), (c.EV_ABS, c.ABS_MT_POSITION_Y, 500), (c.EV_SYN, 0, 0),
        (c.EV_ABS, c.ABS_MT_SLOT, 1), (c.EV_ABS, c.ABS_MT_TRACKING_ID, 8), (c.EV_ABS, c.ABS_MT_TOOL_TYPE, c.MT_TOOL_PALM),
        (c.EV_ABS, c.ABS_MT_POSITION_X, 2000), (c.EV_ABS, c.ABS_MT_POSITION_Y, 600),
        (c.EV_ABS, c.ABS_MT_SLOT, 0), (c.EV_ABS, c.ABS_MT_POSITION_X, 1010), (c.EV_SYN, 0, 0),
        (c.EV_ABS, c.ABS_MT_TRACKING_ID, -1), (c.EV_SYN, 0, 0),
    ]
    frames = [f for i, e in enumerate(script) for f in decoder.feed_event(i * 0.01, *e)]
    assert [[(k.id, k.x, k.y, k.confidence) for k in f.contacts] for f in frames] == [
        [(7, 100.0, 50.0, True)],
        [(7, 101.0, 50.0, True), (8, 200.0, 60.0, False)],  # only X changed in slot 0; slot 1 is a palm
        [(8, 200.0, 60.0, False)],
    ]


def test_syn_dropped_discards_until_the_next_report() -> None:
    absinfo = {c.ABS_MT_SLOT: AbsInfo(0, 9), c.ABS_MT_TRACKING_ID: AbsInfo(0, 65535),
               c.ABS_MT_POSITION_X: AbsInfo(0, 100), c.ABS_MT_POSITION_Y: AbsInfo(0, 100)}
    decoder = EvdevDecoder(absinfo)
    out = []
    for e in [(c.EV_ABS, c.ABS_MT_TRACKING_ID, 1), (c.EV_ABS, c.ABS_MT_POSITION_X, 5), (c.EV_SYN, c.SYN_DROPPED, 0),
              (c.EV_ABS, c.ABS_MT_POSITION_X, 99), (c.EV_SYN, c.SYN_REPORT, 0),
              (c.EV_ABS, c.ABS_MT_POSITION_Y, 7), (c.EV_SYN, c.SYN_REPORT, 0)]:
        out += decoder.feed_event(0.0, *e)
    assert len(out) == 1 and decoder.dropped_reports == 1
    assert (out[0].contacts[0].x, out[0].contacts[0].y) == (5.0, 7.0)


def test_malformed_evemu_line_names_file_and_line() -> None:
    with pytest.raises(RecordingError, match=r"x\.events:3: malformed evemu 'E' line"):
        parse_evemu("N: dev\nA: 35 0 100 0 0 0\nE: 0.1 0003 zz 4\n", "x.events")


@dataclass
class _Event:
    sec: int
    usec: int
    type: int
    code: int
    value: int


@dataclass
class _Info:
    bus: int = 3
    vendor: int = 0x1B96
    product: int = 1


class FakeInputDevice:
    """python-evdev's InputDevice at the OS boundary: a real fd for select, events from evemu."""

    def __init__(self, path: Path, batch: int = 12) -> None:
        device = read_evemu(path)
        self.name, self.info, self.path = device.name, _Info(), str(path)
        self._absinfo = device.absinfo
        self._events = [_Event(int(t), round((t % 1) * 1e6), ty, code, value) for t, ty, code, value in device.events]
        self._batch = batch
        self._r, self._w = os.pipe()
        os.write(self._w, b"x")

    @property
    def fd(self) -> int:
        return self._r

    def capabilities(self, absinfo: bool = True) -> dict:
        infos = [(code, type("AbsInfo", (), {"min": a.minimum, "max": a.maximum, "resolution": a.resolution}))
                 for code, a in self._absinfo.items()]
        return {c.EV_ABS: infos}

    def read(self) -> list[_Event]:
        if not self._events:
            raise OSError(19, "No such device")
        batch, self._events = self._events[: self._batch], self._events[self._batch:]
        return batch

    def close(self) -> None:
        os.close(self._r)
        os.close(self._w)


def _fake_driver(corpus: Path) -> EvdevDriver:
    path = corpus / EVEMU / "Atmel maXTouch Touchscreen.4-finger-drag-down.events"
    return EvdevDriver(DeviceURI.parse("evdev:/dev/input/event9"), opener=lambda _: FakeInputDevice(path))


class VirtualInputDevice(FakeInputDevice):
    """The fake input device on a :class:`VirtualClock`: each batch of events is readable from
    its first event's time on, and waiting for it moves the clock (no fd, no scheduling)."""

    def __init__(self, path: Path, clock: VirtualClock, pause_after_first_s: float = 0.0) -> None:
        super().__init__(path)
        self.clock = clock
        first = self._events[0]
        for event in self._events[self._batch:]:  # shifted later: a read can wait in vain
            t = event.sec + event.usec / 1e6 + pause_after_first_s
            event.sec, event.usec = int(t), round((t % 1) * 1e6)
        self._origin = first.sec + first.usec / 1e6

    def wait(self, timeout: float | None) -> bool:
        if not self._events:
            return True  # readable: the read says the device is gone
        head = self._events[0]
        due = head.sec + head.usec / 1e6 - self._origin
        if timeout is not None and due > self.clock() + timeout:
            self.clock.sleep(timeout)
            return False
        self.clock.sleep(due - self.clock())
        return True


def _virtual_driver(corpus: Path, clock: VirtualClock, pause_after_first_s: float = 0.0,
                    wait=lambda device, timeout: device.wait(timeout)) -> EvdevDriver:  # type: ignore[no-untyped-def]
    path = corpus / EVEMU / "Atmel maXTouch Touchscreen.4-finger-drag-down.events"
    return EvdevDriver(DeviceURI.parse("evdev:/dev/input/event9"), clock=clock, wait=wait,
                       opener=lambda _: VirtualInputDevice(path, clock, pause_after_first_s))


class TestEvdevContract(DriverContract):
    virtual_time = True

    @pytest.fixture(autouse=True)
    def _corpus(self, corpus: Path) -> None:
        type(self).corpus_path = corpus

    def make_driver(self) -> EvdevDriver:
        return _virtual_driver(self.corpus_path, self.clock, pause_after_first_s=0.5)


def test_an_evdev_driver_that_waits_past_its_timeout_fails_the_contract(corpus: Path) -> None:
    def sluggish(device: VirtualInputDevice, timeout: float | None) -> bool:
        return device.wait(None)  # waits for the next events whatever the timeout

    class Contract(TestEvdevContract):
        def make_driver(self) -> EvdevDriver:
            return _virtual_driver(corpus, self.clock, pause_after_first_s=0.5, wait=sluggish)

    honest, slow = TestEvdevContract(), Contract()
    for contract in (honest, slow):
        contract.clock = VirtualClock()
        contract.corpus_path = corpus
    honest.test_reads_wait_no_longer_than_their_timeout()
    with pytest.raises(AssertionError):
        slow.test_reads_wait_no_longer_than_their_timeout()


def test_the_evdev_driver_waits_for_its_device_with_the_read_s_timeout(corpus: Path) -> None:
    clock = VirtualClock()
    asked: list[float | None] = []

    def recording(device: VirtualInputDevice, timeout: float | None) -> bool:
        asked.append(timeout)
        return device.wait(timeout)

    with _virtual_driver(corpus, clock, pause_after_first_s=0.5, wait=recording) as driver:
        first = driver.read(0.0)
        while driver.read(0.0) is not None:
            pass  # what the first batch made
        before = clock()
        assert driver.read(0.2) is None and clock() - before == pytest.approx(0.2)
        later = driver.read(1.0)
    assert first is not None and later is not None and later.t > first.t + 0.5
    assert asked and all(wait is not None and 0.0 <= wait <= 1.0 for wait in asked)


def test_unplug_is_device_gone_and_recording_replays_identically(corpus: Path, tmp_path: Path) -> None:
    from fwd.errors import DeviceGone

    driver = _fake_driver(corpus)
    out = tmp_path / "ev.fwdrec"
    with pytest.raises(DeviceGone):
        record_fwdrec(driver, out, {"subject": "x"}, StopFlag(), None)
    assert out.read_text().count('"evdev"') > 300  # raw events were stored, not frames
    live = touches_of_driver(_fake_driver(corpus))
    replayed, _, events = touches_of(f"replay:{out}")
    assert replayed == live == Counter({"down": 4, "up": 4, "move": replayed["move"]})


def touches_of_driver(driver: EvdevDriver) -> Counter:
    from fwd.errors import DeviceGone

    tracker = Tracker()
    events = []
    try:
        with driver:
            while (frame := driver.read(1.0)) is not None:
                events += tracker.feed(frame)
    except DeviceGone:
        pass
    events += tracker.flush()
    return Counter(e.kind for e in events)
