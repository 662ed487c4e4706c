"""The hidraw backend against a fake operating system fed from a corpus recording."""

from __future__ import annotations

import errno
import struct
from pathlib import Path

import pytest

from driver_contract import DriverContract
from fwd.drivers.hid import hidraw as H
from fwd.drivers.hid.hidraw import HidrawDriver
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, read_hid_recording
from fwd.drivers.hid.sysfs import scan_hidraw
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, DriverError

RECORDINGS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
ELAN = "multitouch/win8/elan_04f3_0125.hid"


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class FakeHidraw:
    """A /dev/hidrawN that plays a recording, then unplugs (ENODEV) when ``unplug``."""

    def __init__(self, device: RecordedHidDevice, clock: FakeClock, *, unplug: bool = False, bus: int = 3) -> None:
        self.device = device
        self.clock = clock
        self.reports = list(device.reports)
        self.unplug = unplug
        self.bus = bus
        self.features: list[bytes] = []
        self.opened: list[str] = []
        self.closed = 0

    def open(self, path: str) -> int:
        self.opened.append(path)
        return 7

    def close(self, fd: int) -> None:
        self.closed += 1

    def wait_readable(self, fd: int, timeout: float | None) -> bool:
        if self.reports or self.unplug:
            return True
        self.clock.now += timeout or 0.0
        return False

    def read(self, fd: int, size: int) -> bytes:
        if not self.reports:
            raise OSError(errno.ENODEV, "No such device")
        t, report = self.reports.pop(0)
        self.clock.now = 100.0 + t - self.device.reports[0][0]
        return report[:size]

    def ioctl(self, fd: int, request: int, buffer: bytearray) -> int:
        descriptor = self.device.descriptor
        if request == H.HIDIOCGRDESCSIZE:
            buffer[:4] = struct.pack("<I", len(descriptor))
        elif request == H.HIDIOCGRDESC:
            buffer[4 : 4 + len(descriptor)] = descriptor
        elif request == H.HIDIOCGRAWINFO:
            info = self.device.info
            buffer[:8] = struct.pack("<IHH", self.bus, info.vendor_id, info.product_id)
        elif request == H.HIDIOCGRAWNAME(len(buffer)):
            name = self.device.info.name.encode()
            buffer[: len(name)] = name
            return len(name)
        elif request == H.HIDIOCSFEATURE(len(buffer)):
            self.features.append(bytes(buffer))
            return len(buffer)
        else:
            raise OSError(errno.EINVAL, f"unexpected ioctl 0x{request:x}")
        return 0


@pytest.fixture(scope="module")
def elan(corpus: Path) -> RecordedHidDevice:
    return read_hid_recording(RECORDINGS / ELAN)[0]


def make(device: RecordedHidDevice, query: str = "", **fake_options: bool) -> tuple[HidrawDriver, FakeHidraw]:
    clock = FakeClock()
    fake = FakeHidraw(device, clock, **fake_options)
    driver = HidrawDriver(DeviceURI.parse("hidraw:/dev/hidraw3" + query), clock=clock, system=fake)
    return driver, fake


class TestHidrawContract(DriverContract):
    min_frames = 20

    def make_driver(self) -> HidrawDriver:
        if not RECORDINGS.is_dir():
            pytest.skip("shared corpus not found")
        return make(read_hid_recording(RECORDINGS / ELAN)[0])[0]


def test_descriptor_ids_and_name_come_from_ioctls(elan: RecordedHidDevice) -> None:
    driver, fake = make(elan)
    with driver:
        assert driver.hid_descriptor == elan.descriptor
        assert (driver.info.vendor_id, driver.info.product_id) == (0x04F3, 0x0125)
        assert driver.info.bus == "usb" and driver.info.node == "/dev/hidraw3"
        assert driver.info.name == "ELAN Touchscreen"
        assert driver.info.width_mm == pytest.approx(344.0)
    assert fake.opened == ["/dev/hidraw3"] and fake.closed == 1


def test_every_report_is_a_raw_record_and_frames_follow(elan: RecordedHidDevice) -> None:
    driver, _ = make(elan, unplug=True)
    raw: list[bytes] = []
    driver.raw_sink = lambda t, kind, data: raw.append(data) if kind == "hid" else None
    frames = []
    with driver:
        with pytest.raises(DeviceGone):
            while True:
                frame = driver.read(1.0)
                if frame is not None:
                    frames.append(frame)
    assert raw == [r for _, r in elan.reports]
    assert max(len(f.contacts) for f in frames) == 10
    assert driver.stats.reports == len(elan.reports)


def test_unplug_raises_device_gone(elan: RecordedHidDevice) -> None:
    short = RecordedHidDevice(elan.info, elan.descriptor, elan.reports[:5])
    driver, _ = make(short, unplug=True)
    with driver, pytest.raises(DeviceGone, match="disappeared"):
        for _ in range(10):
            driver.read(0.5)


def test_silence_returns_none_and_releases_by_timeout(elan: RecordedHidDevice) -> None:
    short = RecordedHidDevice(elan.info, elan.descriptor, elan.reports[:400])
    driver, fake = make(short)
    with driver:
        last = None
        while fake.reports:
            last = driver.read(0.5) or last
        assert last is not None and last.contacts
        released = driver.read(0.5)  # no report for 0.5 s: the Win8 release timer fires
        assert released is not None and released.contacts == ()
        assert driver.read(0.0) is None


def test_input_mode_feature_is_sent_on_request(corpus: Path) -> None:
    device = read_hid_recording(RECORDINGS / "multitouch/win7/3m_0596_0500.hid")[0]
    driver, fake = make(device, "?input_mode=1")
    with driver:
        pass
    digitizer = driver.decoder.digitizer
    ref = digitizer.input_mode
    assert ref is not None and len(fake.features) == 1
    feature = fake.features[0]
    assert feature[0] == ref.report_id and len(feature) == ref.report_size_bytes
    payload = int.from_bytes(feature[1:], "little")
    assert ref.value.read(payload) == 2  # touch screen mode


def test_malformed_reports_are_counted_not_fatal(elan: RecordedHidDevice) -> None:
    bad = RecordedHidDevice(elan.info, elan.descriptor, [(0.0, bytes([elan.reports[0][1][0], 1])), *elan.reports[:50]])
    driver, _ = make(bad)
    with driver:
        frames = [driver.read(0.1) for _ in range(10)]
    assert driver.stats.parse_errors["report"] == 1
    assert any(f is not None and f.contacts for f in frames)


def test_permission_denied_names_the_fix(elan: RecordedHidDevice) -> None:
    driver, fake = make(elan)

    def refuse(path: str) -> int:
        raise PermissionError(errno.EACCES, "Permission denied")

    fake.open = refuse  # type: ignore[method-assign]
    with pytest.raises(DriverError, match="70-fwd.rules"):
        driver.open()


def test_bad_query_parameter_is_rejected() -> None:
    from fwd.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match="bogus"):
        HidrawDriver(DeviceURI.parse("hidraw:/dev/hidraw0?bogus=1"))


def test_sysfs_scan_finds_digitizers_only(tmp_path: Path, elan: RecordedHidDevice) -> None:
    keyboard = bytes.fromhex("05010906a101050719e029e71500250175019508810295067508150025650500190029658100c0")
    for index, (descriptor, hid_id, name) in enumerate(
        [(keyboard, "0003:0000046D:0000C31C", "Logitech Keyboard"), (elan.descriptor, "0003:000004F3:00000125", "ELAN Touchscreen")]
    ):
        device = tmp_path / "sys" / "class" / "hidraw" / f"hidraw{index}" / "device"
        device.mkdir(parents=True)
        (device / "report_descriptor").write_bytes(descriptor)
        (device / "uevent").write_text(f"DRIVER=hid-multitouch\nHID_ID={hid_id}\nHID_NAME={name}\n")
    found = scan_hidraw(tmp_path)
    assert [(d.name, d.node, d.vendor_id, d.product_id) for d in found] == [("ELAN Touchscreen", "/dev/hidraw1", 0x04F3, 0x0125)]
    assert found[0].uri == "hidraw:/dev/hidraw1" and found[0].max_contacts == 10
    assert "hidraw" in found[0].backends


def test_feature_reports_go_through_the_ioctls(elan: RecordedHidDevice) -> None:
    driver, fake = make(elan)
    with pytest.raises(DriverError, match="not open"):
        driver.send_feature(b"\x0a\x05")
    with driver:
        driver.send_feature(b"\x0a\x05")
    assert fake.features == [b"\x0a\x05"]
