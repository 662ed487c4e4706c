"""``hidraw:/dev/hidrawN``: Linux hidraw with os.read and ioctl, no native dependency.

Reading hidraw works beside the kernel's hid-multitouch (hid-core hands every report to
both), which has already set Input Mode; ``?input_mode=1`` sets it anyway. The operating
system boundary is :class:`HidrawOS`; tests pass a fake one fed from recordings.
"""

from __future__ import annotations

import errno
import os
import select
import struct
import time
from pathlib import Path
from typing import Protocol

from fwd.drivers.base import Clock
from fwd.drivers.hid.backend import HidDriverBase
from fwd.drivers.hid.decoder import BUS_NAMES, hid_device_info
from fwd.drivers.hid.sysfs import scan_hidraw
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, DriverError
from fwd.model import DeviceInfo

_IOC_WRITE, _IOC_READ = 1, 2
HID_MAX_DESCRIPTOR_SIZE = 4096
MAX_REPORT = 16384
_GONE = {errno.ENODEV, errno.EIO, errno.ESHUTDOWN, errno.ENXIO, errno.EBADF}


def _ioc(direction: int, nr: int, size: int) -> int:
    return (direction << 30) | (size << 16) | (ord("H") << 8) | nr


HIDIOCGRDESCSIZE = _ioc(_IOC_READ, 0x01, 4)
HIDIOCGRDESC = _ioc(_IOC_READ, 0x02, 4 + HID_MAX_DESCRIPTOR_SIZE)
HIDIOCGRAWINFO = _ioc(_IOC_READ, 0x03, 8)


def HIDIOCGRAWNAME(length: int) -> int:  # noqa: N802 - the kernel's name
    return _ioc(_IOC_READ, 0x04, length)


def HIDIOCSFEATURE(length: int) -> int:  # noqa: N802
    return _ioc(_IOC_WRITE | _IOC_READ, 0x06, length)


def HIDIOCGFEATURE(length: int) -> int:  # noqa: N802
    return _ioc(_IOC_WRITE | _IOC_READ, 0x07, length)


class HidrawOS(Protocol):
    """The system calls the hidraw backend makes (injected, so tests can fake them)."""

    def open(self, path: str) -> int: ...
    def close(self, fd: int) -> None: ...
    def read(self, fd: int, size: int) -> bytes: ...
    def wait_readable(self, fd: int, timeout: float | None) -> bool: ...
    def ioctl(self, fd: int, request: int, buffer: bytearray) -> int: ...


class PosixHidraw:
    """The real thing: os.open/os.read/select/fcntl.ioctl."""

    def open(self, path: str) -> int:
        flags = os.O_NONBLOCK | os.O_CLOEXEC
        try:
            return os.open(path, os.O_RDWR | flags)
        except PermissionError:
            # reading reports needs only read access; feature reports will then fail
            return os.open(path, os.O_RDONLY | flags)

    def close(self, fd: int) -> None:
        os.close(fd)

    def read(self, fd: int, size: int) -> bytes:
        return os.read(fd, size)

    def wait_readable(self, fd: int, timeout: float | None) -> bool:
        readable, _, _ = select.select([fd], [], [], timeout)
        return bool(readable)

    def ioctl(self, fd: int, request: int, buffer: bytearray) -> int:
        import fcntl

        return fcntl.ioctl(fd, request, buffer, True)


def read_descriptor(system: HidrawOS, fd: int) -> bytes:
    size_buf = bytearray(4)
    system.ioctl(fd, HIDIOCGRDESCSIZE, size_buf)
    size = struct.unpack("<I", size_buf)[0]
    if not 0 < size <= HID_MAX_DESCRIPTOR_SIZE:
        raise DriverError(f"hidraw reports a descriptor of {size} bytes")
    buf = bytearray(struct.pack("<I", size) + bytes(HID_MAX_DESCRIPTOR_SIZE))
    system.ioctl(fd, HIDIOCGRDESC, buf)
    return bytes(buf[4 : 4 + size])


def read_raw_info(system: HidrawOS, fd: int) -> tuple[int, int, int]:
    buf = bytearray(8)
    system.ioctl(fd, HIDIOCGRAWINFO, buf)
    bus, vendor, product = struct.unpack("<Ihh", buf)
    return bus, vendor & 0xFFFF, product & 0xFFFF


def read_name(system: HidrawOS, fd: int) -> str:
    buf = bytearray(256)
    length = system.ioctl(fd, HIDIOCGRAWNAME(len(buf)), buf)
    end = length if 0 < length <= len(buf) else buf.find(0)
    return bytes(buf[: end if end >= 0 else len(buf)]).rstrip(b"\0").decode("utf-8", "replace")


class HidrawDriver(HidDriverBase):
    scheme = "hidraw"

    def __init__(self, uri: DeviceURI, *, clock: Clock = time.monotonic, system: HidrawOS | None = None) -> None:
        super().__init__(uri, clock=clock)
        if not uri.target:
            raise DriverError(f"{uri.text}: hidraw needs a device node, e.g. hidraw:/dev/hidraw0")
        self.system: HidrawOS = system or PosixHidraw()
        self._fd: int | None = None

    def _open_device(self) -> tuple[bytes, DeviceInfo]:
        path = self.uri.target
        try:
            self._fd = self.system.open(path)
        except FileNotFoundError:
            raise DeviceGone(f"{path}: no such device") from None
        except PermissionError:
            raise DriverError(
                f"{path}: permission denied; install systemd/70-fwd.rules or add yourself to its group"
            ) from None
        try:
            descriptor = read_descriptor(self.system, self._fd)
            bus, vendor, product = read_raw_info(self.system, self._fd)
            name = read_name(self.system, self._fd) or Path(path).name
        except OSError as exc:
            self._close_device()
            raise DriverError(f"{path}: hidraw ioctl failed: {exc.strerror or exc}") from None
        info = hid_device_info(
            descriptor,
            name=name,
            uri=self.uri.text,
            bus=BUS_NAMES.get(bus, f"0x{bus:02x}"),
            vendor_id=vendor,
            product_id=product,
            node=path,
            backends=("hidraw",),
            overrides=self.overrides,
        )
        return descriptor, info

    def _read_report(self, timeout: float | None) -> bytes | None:
        fd = self._fd
        if fd is None:
            raise DeviceGone(f"{self.uri.target}: not open")
        try:
            if not self.system.wait_readable(fd, timeout):
                return None
            data = self.system.read(fd, MAX_REPORT)
        except BlockingIOError:
            return None
        except OSError as exc:
            if exc.errno in _GONE:
                raise DeviceGone(f"{self.uri.target}: device disappeared ({exc.strerror})") from None
            raise
        if not data:
            raise DeviceGone(f"{self.uri.target}: device disappeared (end of file)")
        return data

    def _send_feature(self, report: bytes) -> None:
        assert self._fd is not None
        self.system.ioctl(self._fd, HIDIOCSFEATURE(len(report)), bytearray(report))

    def get_feature(self, report_id: int, length: int) -> bytes:
        """GET_FEATURE of ``length`` bytes (report id included)."""
        if self._fd is None:
            raise DriverError(f"{self.uri.text}: not open")
        buf = bytearray(length)
        buf[0] = report_id
        got = self.system.ioctl(self._fd, HIDIOCGFEATURE(length), buf)
        return bytes(buf[: got if 0 < got <= length else length])

    def _close_device(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                self.system.close(fd)
            except OSError:
                pass  # already gone with the device

    @classmethod
    def detect(cls) -> list[DeviceInfo]:
        return scan_hidraw("/")
