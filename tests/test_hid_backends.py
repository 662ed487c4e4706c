"""The hidapi and pyusb backends against fakes of hidraw.device and usb.core.Device."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest
import usb.core

from driver_contract import DriverContract
from fwd.drivers.hid.backend import input_mode_report
from fwd.drivers.hid.hidapi import HidapiDriver
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, read_hid_recording
from fwd.drivers.hid.usb import UsbDriver
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, DriverError

RECORDINGS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
EGALAX = "multitouch/win8/egalax-capacitive_0eef_790a.hid"


def recorded() -> RecordedHidDevice:
    if not RECORDINGS.is_dir():
        pytest.skip("shared corpus not found")
    return read_hid_recording(RECORDINGS / EGALAX)[0]


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class FakeHidapiDevice:
    """cython-hidapi's hidraw.device playing a recording; unplugged after the last report."""

    def __init__(self, device: RecordedHidDevice, clock: Clock) -> None:
        self.device, self.clock = device, clock
        self.queue = list(device.reports)
        self.opened: tuple | None = None
        self.features: list[list[int]] = []
        self.closed = False

    def open(self, vendor_id: int, product_id: int) -> None:
        self.opened = ("ids", vendor_id, product_id)

    def open_path(self, path: bytes) -> None:
        self.opened = ("path", path)

    def get_report_descriptor(self) -> list[int]:
        return list(self.device.descriptor)

    def get_product_string(self) -> str:
        return self.device.info.name

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        if not self.queue:
            raise OSError("read error")
        t, report = self.queue.pop(0)
        self.clock.now = t
        return list(report[:max_length])

    def send_feature_report(self, data: list[int]) -> int:
        self.features.append(data)
        return len(data)

    def close(self) -> None:
        self.closed = True


class TestHidapiContract(DriverContract):
    min_frames = 20

    def make_driver(self) -> HidapiDriver:
        device = recorded()
        clock = Clock()
        return HidapiDriver(DeviceURI.parse("hidapi:0eef:790a"), clock=clock, device_factory=lambda: FakeHidapiDevice(device, clock))


def test_hidapi_opens_by_ids_or_path_and_reads_frames() -> None:
    device = recorded()
    clock = Clock()
    fakes: list[FakeHidapiDevice] = []

    def factory() -> FakeHidapiDevice:
        fakes.append(FakeHidapiDevice(device, clock))
        return fakes[-1]

    with HidapiDriver(DeviceURI.parse("hidapi:/dev/hidraw5"), clock=clock, device_factory=factory) as driver:
        assert driver.hid_descriptor == device.descriptor
        frames = []
        with pytest.raises(DeviceGone):
            while True:
                frame = driver.read(0.1)
                if frame is not None:
                    frames.append(frame)
    assert fakes[0].opened == ("path", b"/dev/hidraw5") and fakes[0].closed
    assert max(len(f.contacts) for f in frames) == 10
    with HidapiDriver(DeviceURI.parse("hidapi:0eef:790a"), clock=clock, device_factory=factory):
        assert fakes[1].opened == ("ids", 0x0EEF, 0x790A)


class FakeEndpoint:
    def __init__(self, queue: list[tuple[float, bytes]], clock: Clock) -> None:
        self.bEndpointAddress = 0x81
        self.bmAttributes = 0x03
        self.wMaxPacketSize = 64
        self.queue, self.clock = queue, clock
        self.unplugged = False

    def read(self, size: int, timeout: int) -> bytes:
        if self.unplugged:
            raise usb.core.USBError("No such device", errno=errno.ENODEV)
        if not self.queue:
            self.clock.now += timeout / 1000
            raise usb.core.USBTimeoutError("timeout", errno=errno.ETIMEDOUT)
        t, report = self.queue.pop(0)
        self.clock.now = t
        return report[:size]


class FakeInterface:
    def __init__(self, number: int, klass: int, endpoints: list[FakeEndpoint]) -> None:
        self.bInterfaceNumber, self.bInterfaceClass, self.endpoints = number, klass, endpoints

    def __iter__(self):
        return iter(self.endpoints)


class FakeUsbDevice:
    """A usb.core.Device with one vendor interface and one HID interface bound to usbhid."""

    def __init__(self, device: RecordedHidDevice, clock: Clock) -> None:
        self.recorded = device
        self.endpoint = FakeEndpoint(list(device.reports), clock)
        self.interfaces = [FakeInterface(0, 0xFF, []), FakeInterface(1, 3, [self.endpoint])]
        self.product = device.info.name
        self.kernel_driver = {1: True}
        self.control: list[tuple] = []
        self.events: list[str] = []

    def get_active_configuration(self) -> list[FakeInterface]:
        return self.interfaces

    def is_kernel_driver_active(self, number: int) -> bool:
        return self.kernel_driver.get(number, False)

    def detach_kernel_driver(self, number: int) -> None:
        self.kernel_driver[number] = False
        self.events.append(f"detach {number}")

    def attach_kernel_driver(self, number: int) -> None:
        self.kernel_driver[number] = True
        self.events.append(f"attach {number}")

    def ctrl_transfer(self, request_type: int, request: int, value: int, index: int, data_or_length) -> bytes | int:
        self.control.append((request_type, request, value, index, data_or_length))
        if request_type == 0x81 and request == 0x06 and value == 0x2200:
            return self.recorded.descriptor
        if request_type == 0x21 and request == 0x09:
            return len(data_or_length)
        raise usb.core.USBError("stall", errno=errno.EPIPE)


class FakeUtil:
    def __init__(self, device: FakeUsbDevice) -> None:
        self.device = device

    def claim_interface(self, device: FakeUsbDevice, number: int) -> None:
        device.events.append(f"claim {number}")

    def release_interface(self, device: FakeUsbDevice, number: int) -> None:
        device.events.append(f"release {number}")

    def dispose_resources(self, device: FakeUsbDevice) -> None:
        device.events.append("dispose")


def make_usb(query: str = "") -> tuple[UsbDriver, FakeUsbDevice]:
    device = recorded()
    clock = Clock()
    fake = FakeUsbDevice(device, clock)

    def finder(idVendor: int, idProduct: int) -> FakeUsbDevice | None:  # noqa: N803 - pyusb's names
        return fake if (idVendor, idProduct) == (0x0EEF, 0x790A) else None

    driver = UsbDriver(DeviceURI.parse("usb:0eef:790a" + query), clock=clock, finder=finder, util=FakeUtil(fake))
    return driver, fake


class TestUsbContract(DriverContract):
    min_frames = 20

    def make_driver(self) -> UsbDriver:
        return make_usb()[0]


def test_usb_claims_sets_input_mode_reads_and_gives_back() -> None:
    driver, fake = make_usb()
    with driver:
        assert driver.hid_descriptor == fake.recorded.descriptor
        frames = []
        while fake.endpoint.queue:
            frames.append(driver.read(0.05))
    assert fake.events == ["detach 1", "claim 1", "release 1", "attach 1", "dispose"]
    digitizer = driver.decoder.digitizer
    expected = input_mode_report(digitizer, digitizer.descriptor.uses_report_ids)
    assert expected is not None
    set_reports = [c for c in fake.control if c[0] == 0x21]
    assert set_reports == [(0x21, 0x09, 0x0300 | expected[0], 1, expected)]
    assert max(len(f.contacts) for f in frames if f is not None) == 10


def test_usb_unplug_is_device_gone_and_missing_device_too() -> None:
    driver, fake = make_usb()
    with driver:
        fake.endpoint.unplugged = True
        with pytest.raises(DeviceGone):
            driver.read(0.1)
    gone = UsbDriver(DeviceURI.parse("usb:1234:5678"), finder=lambda **_: None, util=FakeUtil(fake))
    with pytest.raises(DeviceGone, match="no USB device"):
        gone.open()


def test_usb_needs_vid_pid_and_an_existing_interface() -> None:
    with pytest.raises(DriverError, match="VID:PID"):
        UsbDriver(DeviceURI.parse("usb:nonsense"))
    driver, _ = make_usb("?interface=4")
    with pytest.raises(DriverError, match="no HID interface 4"):
        driver.open()


def test_usb_detect_lists_unbound_digitizers_only() -> None:
    device = recorded()
    bound = FakeUsbDevice(device, Clock())
    unbound = FakeUsbDevice(device, Clock())
    unbound.kernel_driver = {1: False}
    for fake in (bound, unbound):
        fake.idVendor, fake.idProduct = 0x0EEF, 0x790A

    def finder(find_all: bool = False) -> list[FakeUsbDevice]:
        assert find_all
        return [bound, unbound]

    (found,) = UsbDriver.detect(finder=finder)
    assert found.uri == "usb:0eef:790a" and found.backends == ("usb",)
    assert found.max_contacts == 10 and found.width_mm > 0


def test_a_recording_keeps_the_decoder_overrides(tmp_path: Path) -> None:
    from fwd.cli._common import StopFlag
    from fwd.cli.record import record_fwdrec
    from fwd.drivers.registry import open_driver

    device = recorded()

    def driver() -> HidapiDriver:
        clock = Clock()
        return HidapiDriver(DeviceURI.parse("hidapi:0eef:790a?width_mm=200&height_mm=100"), clock=clock,
                            device_factory=lambda: FakeHidapiDevice(device, clock))

    live = driver()
    path = tmp_path / "table.fwdrec"
    with pytest.raises(DeviceGone):  # the fake is unplugged after its last report
        record_fwdrec(live, path, {}, StopFlag(), None)
    frames = []
    with pytest.raises(DeviceGone), driver() as again:
        while True:
            if (frame := again.read(0.1)) is not None:
                frames.append(frame)
    replayed = []
    with open_driver(f"replay:{path}") as replay:
        while (frame := replay.read(None)) is not None:
            replayed.append(frame)
    xs = [c.x for f in frames for c in f.contacts]
    assert max(xs) <= 200.0 and xs == [c.x for f in replayed[: len(frames)] for c in f.contacts]
