"""``usb:VID:PID`` — pyusb for digitizers without a kernel HID driver.

Reads the report descriptor with a GET_DESCRIPTOR control transfer, detaches a kernel
driver if one is bound, claims the interface, sets the Input Mode feature (nobody else will),
reads the interrupt IN endpoint, and gives the interface back on close. ``finder`` (like
``usb.core.find``) and ``util`` (like ``usb.util``) are injected for tests.
"""

from __future__ import annotations

import errno
import time
from collections.abc import Callable
from typing import Any

from fwd.drivers.base import Clock
from fwd.drivers.hid.backend import HidDriverBase
from fwd.drivers.hid.decoder import hid_device_info
from fwd.drivers.hid.hidapi import parse_vid_pid
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, DriverError, DriverUnavailable
from fwd.model import DeviceInfo

try:
    import usb.core as usb_core
    import usb.util as usb_util
except ImportError:  # pragma: no cover - the extra "usb" is missing
    usb_core = None  # type: ignore[assignment]
    usb_util = None  # type: ignore[assignment]

HID_CLASS = 3
GET_DESCRIPTOR, SET_REPORT = 0x06, 0x09
REPORT_DESCRIPTOR_TYPE = 0x22
FEATURE_REPORT_TYPE = 3


class UsbDriver(HidDriverBase):
    scheme = "usb"
    extra = "usb"
    default_input_mode = True

    @classmethod
    def extra_params(cls) -> dict[str, Any]:
        return {"interface": int}

    def __init__(
        self,
        uri: DeviceURI,
        *,
        clock: Clock = time.monotonic,
        finder: Callable[..., Any] | None = None,
        util: Any = None,
    ) -> None:
        super().__init__(uri, clock=clock)
        if (finder is None or util is None) and usb_core is None:
            raise DriverUnavailable("usb", "usb", "pyusb is not installed")
        ids = parse_vid_pid(uri.target)
        if ids is None:
            raise DriverError(f"{uri.text}: usb needs VID:PID in hex, e.g. usb:0eef:790a")
        self.ids = ids
        self.finder = finder or usb_core.find
        self.util = util or usb_util
        self._device: Any = None
        self._interface = -1
        self._endpoint: Any = None
        self._detached = False

    def _hid_interface(self, device: Any) -> Any:
        wanted = self.backend_options.get("interface")
        for interface in device.get_active_configuration():
            if wanted is not None and interface.bInterfaceNumber != wanted:
                continue
            if interface.bInterfaceClass == HID_CLASS:
                return interface
        raise DriverError(f"{self.uri.text}: no HID interface" + (f" {wanted}" if wanted is not None else ""))

    def _open_device(self) -> tuple[bytes, DeviceInfo]:
        vendor, product = self.ids
        device = self.finder(idVendor=vendor, idProduct=product)
        if device is None:
            raise DeviceGone(f"{self.uri.text}: no USB device {vendor:04x}:{product:04x}")
        try:
            interface = self._hid_interface(device)
            number = interface.bInterfaceNumber
            if device.is_kernel_driver_active(number):
                device.detach_kernel_driver(number)
                self._detached = True
            self.util.claim_interface(device, number)
            self._device, self._interface = device, number
            descriptor = bytes(device.ctrl_transfer(0x81, GET_DESCRIPTOR, REPORT_DESCRIPTOR_TYPE << 8, number, 4096))
            self._endpoint = next(
                ep for ep in interface if ep.bEndpointAddress & 0x80 and ep.bmAttributes & 0x3 == 0x3
            )
        except StopIteration:
            self._close_device()
            raise DriverError(f"{self.uri.text}: the HID interface has no interrupt IN endpoint") from None
        except usb_core.USBError as exc:
            self._close_device()
            raise DriverError(f"{self.uri.text}: USB setup failed: {exc}") from None
        name = getattr(device, "product", None) or f"USB {vendor:04x}:{product:04x}"
        info = hid_device_info(
            descriptor, name=name, uri=self.uri.text, vendor_id=vendor, product_id=product,
            backends=("usb",), overrides=self.overrides,
        )
        return descriptor, info

    def _read_report(self, timeout: float | None) -> bytes | None:
        if self._endpoint is None:
            raise DeviceGone(f"{self.uri.text}: not open")
        timeout_ms = 0 if timeout is None else max(1, int(timeout * 1000))
        try:
            data = self._endpoint.read(self._endpoint.wMaxPacketSize, timeout_ms)
        except usb_core.USBTimeoutError:
            return None
        except usb_core.USBError as exc:
            if exc.errno in (errno.ENODEV, errno.EPIPE, errno.EIO) or exc.backend_error_code == -4:
                raise DeviceGone(f"{self.uri.text}: device disappeared ({exc})") from None
            raise DriverError(f"{self.uri.text}: USB read failed: {exc}") from None
        return bytes(data) if len(data) else None

    def _send_feature(self, report: bytes) -> None:
        report_id = report[0] if self._decoder and self._decoder.digitizer.descriptor.uses_report_ids else 0
        value = (FEATURE_REPORT_TYPE << 8) | report_id
        self._device.ctrl_transfer(0x21, SET_REPORT, value, self._interface, report)

    def _close_device(self) -> None:
        device, self._device = self._device, None
        if device is None:
            return
        try:
            self.util.release_interface(device, self._interface)
            if self._detached:
                device.attach_kernel_driver(self._interface)
            self.util.dispose_resources(device)
        except Exception:  # noqa: BLE001 - the device may be gone; closing must not fail
            pass
        self._endpoint = None

    @classmethod
    def detect(cls, finder: Callable[..., Any] | None = None) -> list[DeviceInfo]:
        """USB HID interfaces with no kernel driver bound whose descriptor is a digitizer
        (the ones only ``usb:`` can open; bound ones are listed through sysfs)."""
        find = finder or (usb_core.find if usb_core is not None else None)
        if find is None:
            return []
        found: list[DeviceInfo] = []
        try:
            devices = list(find(find_all=True))
        except Exception:  # noqa: BLE001 - no USB backend (libusb) on this machine
            return []
        for device in devices:
            info = _unbound_digitizer(device)
            if info is not None:
                found.append(info)
        return found


def _unbound_digitizer(device: Any) -> DeviceInfo | None:
    from fwd.drivers.hid.backend import is_digitizer

    try:
        for interface in device.get_active_configuration():
            number = interface.bInterfaceNumber
            if interface.bInterfaceClass != HID_CLASS or device.is_kernel_driver_active(number):
                continue
            descriptor = bytes(device.ctrl_transfer(0x81, GET_DESCRIPTOR, REPORT_DESCRIPTOR_TYPE << 8, number, 4096))
            if not is_digitizer(descriptor):
                continue
            vendor, product = device.idVendor, device.idProduct
            return hid_device_info(
                descriptor, name=getattr(device, "product", None) or f"USB {vendor:04x}:{product:04x}",
                uri=f"usb:{vendor:04x}:{product:04x}", vendor_id=vendor, product_id=product, backends=("usb",),
            )
    except Exception:  # noqa: BLE001 - no permission or the device went away: not listed
        return None
    return None
