"""The contract every driver keeps (DESIGN §4). Each driver's test module subclasses
:class:`DriverContract` and implements ``make_driver``; pytest collects the subclass.

``make_driver`` must return an unopened driver that yields at least ``min_frames`` frames
within ``read_timeout`` seconds of reading.
"""

from __future__ import annotations

import math

import pytest

from fwd.drivers.base import Driver
from fwd.model import DeviceInfo, Frame


class DriverContract:
    min_frames = 5
    read_timeout = 2.0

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
                assert contact.t == frame.t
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

    def test_zero_timeout_returns_promptly(self) -> None:
        with self.make_driver() as driver:
            result = driver.read(0.0)
            assert result is None or isinstance(result, Frame)

    def test_detect_returns_device_infos(self) -> None:
        found = type(self.make_driver()).detect()
        assert isinstance(found, list)
        assert all(isinstance(d, DeviceInfo) for d in found)


__all__ = ["DriverContract", "pytest"]
