"""Digitizers present on this machine, from every source fwd knows (for ``fwd devices``)."""

from __future__ import annotations

from pathlib import Path

from fwd.drivers.hid.sysfs import scan_hidraw
from fwd.model import DeviceInfo


def find_digitizers(root: str | Path = "/", *, include_libraries: bool = True) -> list[DeviceInfo]:
    """sysfs first (it has descriptors); hidapi and USB add devices sysfs does not show."""
    found = scan_hidraw(root)
    if include_libraries:
        seen = {(d.vendor_id, d.product_id) for d in found}
        for extra in _library_devices():
            if (extra.vendor_id, extra.product_id) not in seen:
                seen.add((extra.vendor_id, extra.product_id))
                found.append(extra)
    return found


def _library_devices() -> list[DeviceInfo]:
    devices: list[DeviceInfo] = []
    from fwd.drivers.hid.hidapi import HidapiDriver
    from fwd.drivers.hid.usb import UsbDriver

    for driver in (HidapiDriver, UsbDriver):
        devices.extend(driver.detect())
    return devices
