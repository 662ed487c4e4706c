"""Digitizers present under /sys/class/hidraw (a root directory makes it testable)."""

from __future__ import annotations

from pathlib import Path

from fwd.drivers.hid.backend import is_digitizer
from fwd.drivers.hid.decoder import BUS_NAMES, hid_device_info
from fwd.errors import FwdError
from fwd.model import DeviceInfo


def _uevent(path: Path) -> dict[str, str]:
    values: dict[str, str] = {}
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return values
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep:
            values[key.strip()] = value.strip()
    return values


def _ids(hid_id: str) -> tuple[int, int, int]:
    """HID_ID=0003:00000596:00000500 -> (3, 0x596, 0x500)."""
    try:
        bus, vendor, product = (int(part, 16) for part in hid_id.split(":"))
    except ValueError:
        return 0, 0, 0
    return bus, vendor & 0xFFFF, product & 0xFFFF


def scan_hidraw(root: str | Path = "/") -> list[DeviceInfo]:
    """Every hidraw node whose report descriptor describes a touch or pen digitizer."""
    base = Path(root)
    class_dir = base / "sys" / "class" / "hidraw"
    found: list[DeviceInfo] = []
    if not class_dir.is_dir():
        return found
    for entry in sorted(class_dir.iterdir(), key=lambda p: (len(p.name), p.name)):
        device = entry / "device"
        try:
            descriptor = (device / "report_descriptor").read_bytes()
        except OSError:
            continue
        event = _uevent(device / "uevent")
        bus, vendor, product = _ids(event.get("HID_ID", ""))
        node = f"/dev/{entry.name}"
        try:
            info = hid_device_info(
                descriptor,
                name=event.get("HID_NAME", entry.name),
                uri=f"hidraw:{node}",
                bus=BUS_NAMES.get(bus, f"0x{bus:02x}"),
                vendor_id=vendor,
                product_id=product,
                node=node,
                backends=("hidraw", "hidapi", "usb") if bus == 0x03 else ("hidraw", "hidapi"),
            )
        except FwdError:
            continue
        if is_digitizer(descriptor):
            found.append(info)
    return found
