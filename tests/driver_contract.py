"""The contract every driver keeps. Each driver's test module subclasses
:class:`DriverContract` and implements ``make_driver``; pytest collects the subclass.

``make_driver`` must return an unopened driver that yields at least ``min_frames`` frames
within ``read_timeout`` seconds of reading. It should give the driver ``self.clock`` (a
:class:`VirtualClock`, new for every test) as its clock, and ``self.clock.sleep`` as its
sleep where it takes one; a subclass whose driver only ever waits through that clock and
sleep sets ``virtual_time``, and the contract then checks on the clock that no read waits
past its timeout. Every driver is checked on what it asks its backend to wait for.
"""

from __future__ import annotations

import math

import pytest

from fwd.drivers.base import Driver
from fwd.model import DeviceInfo, Frame


class VirtualClock:
    """A clock that only moves when something sleeps on it (or a fake device says so)."""

    def __init__(self, start: float = 0.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(0.0, seconds)


class DriverContract:
    min_frames = 5
    read_timeout = 2.0
    #: the driver waits only through ``self.clock``: time spent in a read is measured on it
    virtual_time = False

    @pytest.fixture(autouse=True)
    def _virtual_clock(self) -> None:
        self.clock = VirtualClock()

    def make_driver(self) -> Driver:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError

    def _frames(self, driver: Driver, count: int) -> list[Frame]:
        frames: list[Frame] = []
        while len(frames) < count:
            frame = driver.read(self.read_timeout)
            if frame is None:
                break
            frames.append(frame)
        return frames

    def test_info_is_device_info(self) -> None:
        driver = self.make_driver()
        with driver:
            info = driver.info
            assert isinstance(info, DeviceInfo)
            assert info.uri
            assert info.max_contacts >= 1
            assert driver.device_id and " " not in driver.device_id

    def test_frames_are_timestamped_and_ordered(self) -> None:
        with self.make_driver() as driver:
            frames = self._frames(driver, self.min_frames)
        assert len(frames) >= self.min_frames
        times = [f.t for f in frames]
        assert all(math.isfinite(t) for t in times)
        assert times == sorted(times)
        for frame in frames:
            ids = [c.id for c in frame.contacts]
            assert len(ids) == len(set(ids)), "contact ids unique within a frame"
            for contact in frame.contacts:
                # the model's rule: a contact carries the time it was last sampled, never
                # later than its frame (a frame holds every live contact, reported or not)
                assert math.isfinite(contact.t) and contact.t <= frame.t
                assert math.isfinite(contact.x) and math.isfinite(contact.y)

    def test_statistics_count_frames(self) -> None:
        with self.make_driver() as driver:
            frames = self._frames(driver, self.min_frames)
            assert driver.stats.frames == len(frames)

    def test_close_is_idempotent(self) -> None:
        driver = self.make_driver()
        driver.open()
        driver.close()
        driver.close()

    def test_context_manager_closes(self) -> None:
        driver = self.make_driver()
        with driver as opened:
            assert opened is driver
        assert driver._closed

    def test_reads_wait_no_longer_than_their_timeout(self) -> None:
        """A read asks its backend to wait at most what is left of its timeout, and (on a
        virtual clock) returns within it; reading to the end never waits without a reason."""
        with self.make_driver() as driver:
            asked: list[float | None] = []
            backend = driver._read_internal

            def recording(timeout: float | None) -> Frame | None:
                asked.append(timeout)
                return backend(timeout)

            driver._read_internal = recording  # type: ignore[method-assign]
            for timeout in (0.0, 0.0, 0.05, 0.0):
                asked.clear()
                started = self.clock()
                result = driver.read(timeout)
                assert result is None or isinstance(result, Frame)
                assert asked and all(wait is not None and 0.0 <= wait <= timeout for wait in asked), asked
                if self.virtual_time:
                    assert self.clock() - started <= timeout

    def test_detect_returns_device_infos(self) -> None:
        found = type(self.make_driver()).detect()
        assert isinstance(found, list)
        assert all(isinstance(d, DeviceInfo) for d in found)


__all__ = ["DriverContract", "VirtualClock", "pytest"]
