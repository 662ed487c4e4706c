"""``hidapi:PATH`` or ``hidapi:VID:PID`` — cython-hidapi's ``hidraw`` module.

The device object is injected (``device_factory``) so tests can pass a fake
``hidraw.device`` fed from recordings; by default it is ``hidraw.device`` itself.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from fwd.drivers.base import Clock
from fwd.drivers.hid.backend import HidDriverBase
from fwd.drivers.hid.decoder import hid_device_info
from fwd.drivers.uri import DeviceURI
from fwd.errors import DeviceGone, DriverError, DriverUnavailable
from fwd.model import DeviceInfo

MAX_REPORT = 16384


def _default_factory() -> Any:
    try:
        import hidraw  # cython-hidapi, extra "hid"
    except ImportError as exc:
        raise DriverUnavailable("hidapi", "hid", str(exc)) from None
    return hidraw.device()


def parse_vid_pid(text: str) -> tuple[int, int] | None:
    parts = text.split(":")
    if len(parts) != 2 or not all(parts):
        return None
    try:
        return int(parts[0], 16), int(parts[1], 16)
    except ValueError:
        return None


class HidapiDriver(HidDriverBase):
    scheme = "hidapi"
    extra = "hid"

    def __init__(
        self, uri: DeviceURI, *, clock: Clock = time.monotonic, device_factory: Callable[[], Any] | None = None
    ) -> None:
        super().__init__(uri, clock=clock)
        if not uri.target:
            raise DriverError(f"{uri.text}: hidapi needs a path or VID:PID, e.g. hidapi:04f3:0125")
        self.device_factory = device_factory or _default_factory
        self._device: Any = None

    def _open_device(self) -> tuple[bytes, DeviceInfo]:
        device = self.device_factory()
        target = self.uri.target
        ids = parse_vid_pid(target)
        try:
            if ids is not None:
                device.open(ids[0], ids[1])
            else:
                device.open_path(target.encode())
            descriptor = bytes(device.get_report_descriptor())
            name = device.get_product_string() or target
        except (OSError, ValueError) as exc:
            raise DeviceGone(f"{target}: cannot open with hidapi: {exc}") from None
        self._device = device
        vendor, product = ids if ids is not None else (0, 0)
        info = hid_device_info(
            descriptor, name=name, uri=self.uri.text, vendor_id=vendor, product_id=product,
            node=None if ids else target, backends=("hidapi",), overrides=self.overrides,
        )
        return descriptor, info

    def _read_report(self, timeout: float | None) -> bytes | None:
        if self._device is None:
            raise DeviceGone(f"{self.uri.target}: not open")
        timeout_ms = -1 if timeout is None else max(0, int(timeout * 1000))
        try:
            data = self._device.read(MAX_REPORT, timeout_ms)
        except (OSError, ValueError) as exc:
            raise DeviceGone(f"{self.uri.target}: device disappeared ({exc})") from None
        return bytes(data) if data else None

    def _send_feature(self, report: bytes) -> None:
        self._device.send_feature_report(list(report))

    def _close_device(self) -> None:
        if self._device is not None:
            device, self._device = self._device, None
            try:
                device.close()
            except (OSError, ValueError):
                pass

    @classmethod
    def detect(cls) -> list[DeviceInfo]:
        try:
            import hidraw
        except ImportError:
            return []
        found: list[DeviceInfo] = []
        for entry in hidraw.enumerate():
            if entry.get("usage_page") != 0x0D or entry.get("usage") not in (0x04, 0x05):
                continue
            path = entry.get("path", b"")
            path_text = path.decode() if isinstance(path, bytes) else str(path)
            found.append(
                DeviceInfo(
                    name=entry.get("product_string") or path_text, uri=f"hidapi:{path_text}",
                    vendor_id=entry.get("vendor_id", 0), product_id=entry.get("product_id", 0),
                    node=path_text, backends=("hidapi",),
                )
            )
        return found
