"""The driver contract can fail: drivers that break it are caught, on the contract's clock."""

from __future__ import annotations

import pytest

from driver_contract import DriverContract, VirtualClock
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.model import Contact, DeviceInfo, Frame


class _Ticking(Driver):
    """A frame every 0.1 s of its clock, which it waits on through ``sleep``."""

    scheme = "ticking"
    releases_contacts = True
    info = DeviceInfo("ticking", "ticking:")

    def __init__(self, clock, sleep) -> None:
        super().__init__(DeviceURI.parse("ticking:"), clock=clock)
        self.sleep = sleep
        self.due = 0.0

    def _read_internal(self, timeout: float | None) -> Frame | None:
        wait = self.due - self.clock()
        if timeout is not None and wait > timeout:
            self.sleep(timeout)
            return None
        self.sleep(max(0.0, wait))
        t, self.due = self.due, self.due + 0.1
        return Frame(t, "ticking", (Contact(1, t, 10.0, 20.0),))


class _Sluggish(_Ticking):
    """Waits for its next frame whatever the timeout says."""

    def _read_internal(self, timeout: float | None) -> Frame | None:
        return super()._read_internal(None)


class _Greedy(_Ticking):
    """Asks its backend to wait longer than the caller allows."""

    def read(self, timeout: float | None = None) -> Frame | None:
        return super().read(None if timeout is None else timeout + 1.0)


class _Stale(_Ticking):
    """Stamps its contacts after the frame's time."""

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frame = super()._read_internal(timeout)
        if frame is None:
            return None
        return Frame(frame.t, frame.device, tuple(c.restamped(c.id, frame.t + 0.01) for c in frame.contacts))


def _contract(driver_class: type[_Ticking]) -> DriverContract:
    class Contract(DriverContract):
        virtual_time = True

        def make_driver(self) -> Driver:
            return driver_class(self.clock, self.clock.sleep)

    contract = Contract()
    contract.clock = VirtualClock()  # what the contract's fixture gives each test
    return contract


class TestTickingContract(DriverContract):
    virtual_time = True

    def make_driver(self) -> Driver:
        return _Ticking(self.clock, self.clock.sleep)


@pytest.mark.parametrize("driver_class", [_Sluggish, _Greedy])
def test_a_driver_that_waits_past_its_timeout_fails_the_contract(driver_class: type[_Ticking]) -> None:
    contract = _contract(driver_class)
    with pytest.raises(AssertionError):
        contract.test_reads_wait_no_longer_than_their_timeout()


def test_a_contact_newer_than_its_frame_fails_the_contract() -> None:
    contract = _contract(_Stale)
    with pytest.raises(AssertionError):
        contract.test_frames_are_timestamped_and_ordered()
