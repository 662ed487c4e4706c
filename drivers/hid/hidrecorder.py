"""hid-recorder ``.hid`` files: read (including ``D:`` multi-device files) and write.

Format (hid-tools, man/hid-recorder.md): ``R: <len> <hex>`` report descriptor, ``N: name``,
``I: <bus> <vid> <pid>`` (hex), ``P: phys``, ``E: <sec.usec> <len> <hex>`` one report,
``D: <n>`` selects the device the following lines belong to, ``#`` comments.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

from fwd.drivers.hid.decoder import BUS_NAMES, bus_number, hid_device_info
from fwd.errors import FwdError, RecordingError
from fwd.model import DeviceInfo
from fwd.record import decode_line, open_recording

log = logging.getLogger(__name__)


@dataclass(slots=True)
class RecordedHidDevice:
    info: DeviceInfo
    descriptor: bytes
    reports: list[tuple[float, bytes]] = field(default_factory=list)


@dataclass(slots=True)
class _Pending:
    index: int
    name: str = ""
    bus: int = 3
    vendor_id: int = 0
    product_id: int = 0
    descriptor: bytes | None = None
    reports: list[tuple[float, bytes]] = field(default_factory=list)


def _hex_payload(path: str, line_no: int, fields: list[str], what: str) -> bytes:
    if not fields:
        raise RecordingError(path, line_no, f"{what} line has no length")
    try:
        length = int(fields[0])
        data = bytes(int(token, 16) for token in fields[1:])
    except ValueError as exc:
        raise RecordingError(path, line_no, f"{what} line is not '<len> <hex bytes>': {exc}") from None
    if any(len(token) > 2 for token in fields[1:]):
        raise RecordingError(path, line_no, f"{what} line has a token longer than one byte")
    if length != len(data):
        raise RecordingError(path, line_no, f"{what} line says {length} bytes but holds {len(data)}")
    return data


def _report(path: str, line_no: int, fields: list[str]) -> tuple[float, bytes]:
    """An ``E:`` line's time and report."""
    if len(fields) < 2:
        raise RecordingError(path, line_no, "E: line needs '<sec.usec> <len> <hex>'")
    try:
        t = float(fields[0])
    except ValueError:
        t = math.nan
    if not math.isfinite(t):
        raise RecordingError(path, line_no, f"bad timestamp {fields[0]!r}")
    return t, _hex_payload(path, line_no, fields[1:], "E:")


def _parse_lines(path: str, lines: list[str], torn_tail_ok: bool = False) -> list[_Pending]:
    """``torn_tail_ok``: a last line that does not end the file cleanly (the recorder was
    stopped mid-write) is dropped with a warning, as ``.fwdrec`` readers do."""
    devices: dict[int, _Pending] = {}
    current: _Pending | None = None
    for line_no, raw_line in enumerate(lines, start=1):
        line = raw_line.strip()
        if not line or line.startswith("#"):
            continue
        tag, _, rest = line.partition(":")
        fields = rest.split()
        if tag == "D":
            try:
                index = int(rest.strip())
            except ValueError:
                raise RecordingError(path, line_no, f"bad device selector {rest.strip()!r}") from None
            current = devices.setdefault(index, _Pending(index))
            continue
        if current is None:
            current = devices.setdefault(0, _Pending(0))
        if tag == "R":
            current.descriptor = _hex_payload(path, line_no, fields, "R:")
        elif tag == "N":
            current.name = rest.strip()
        elif tag == "I":
            if len(fields) < 3:
                raise RecordingError(path, line_no, "I: line needs '<bus> <vid> <pid>'")
            try:
                current.bus, current.vendor_id, current.product_id = (int(v, 16) for v in fields[:3])
            except ValueError:
                raise RecordingError(path, line_no, f"I: line has non-hex ids {rest.strip()!r}") from None
        elif tag == "E":
            if current.descriptor is None:
                raise RecordingError(path, line_no, "report before the device's R: descriptor line")
            try:
                current.reports.append(_report(path, line_no, fields))
            except RecordingError:
                if not (torn_tail_ok and line_no == len(lines)):
                    raise
                log.warning("%s:%d: ignoring a torn last line (the recorder was interrupted)", path, line_no)
        elif tag in ("P", "S", "A", "U"):
            continue  # phys path, strings and other metadata fwd does not use
        elif len(tag) == 1 and tag.isupper():
            raise RecordingError(path, line_no, f"unknown line type {tag!r}")
        # anything else is free text: hid-recorder users paste multi-line instructions
    return [devices[k] for k in sorted(devices)]


def read_hid_recording(path: str | Path) -> list[RecordedHidDevice]:
    """Every device of a hid-recorder file, with its reports in file order."""
    name = str(path)
    with open_recording(path) as file:
        data = file.read()
    lines = [decode_line(name, number, raw) for number, raw in enumerate(data.splitlines(), 1)]
    pending = _parse_lines(name, lines, torn_tail_ok=not data.endswith(b"\n"))
    if not pending:
        raise RecordingError(name, None, "no device in the file (no R: line)")
    devices: list[RecordedHidDevice] = []
    multi = len(pending) > 1
    for item in pending:
        if item.descriptor is None:
            raise RecordingError(name, None, f"device {item.index} has no R: descriptor line")
        uri = f"replay:{name}" + (f"?device={item.index}" if multi else "")
        try:
            info = hid_device_info(
                item.descriptor,
                name=item.name or f"{item.vendor_id:04x}:{item.product_id:04x}",
                uri=uri,
                bus=item.bus,
                vendor_id=item.vendor_id,
                product_id=item.product_id,
            )
        except FwdError as exc:
            raise RecordingError(name, None, f"device {item.index}: {exc}") from None
        devices.append(RecordedHidDevice(info, item.descriptor, item.reports))
    return devices


def _hex(data: bytes) -> str:
    return " ".join(f"{b:02x}" for b in data)


def format_hid_recording(devices: list[RecordedHidDevice]) -> str:
    """The text of a hid-recorder file holding ``devices`` (reports merged by time)."""
    multi = len(devices) > 1
    lines: list[str] = []
    for index, device in enumerate(devices):
        if multi:
            lines.append(f"D: {index}")
        lines.append(f"R: {len(device.descriptor)} {_hex(device.descriptor)}")
        lines.append(f"N: {device.info.name}")
        lines.append(f"I: {bus_number(device.info.bus):x} {device.info.vendor_id:04x} {device.info.product_id:04x}")
    events = sorted(
        ((t, index, report) for index, device in enumerate(devices) for t, report in device.reports),
        key=lambda item: (item[0], item[1]),
    )
    selected = -1
    for t, index, report in events:
        if multi and index != selected:
            lines.append(f"D: {index}")
            selected = index
        lines.append(event_line(t, report))
    return "\n".join(lines) + "\n"


def event_line(t: float, report: bytes) -> str:
    """One ``E:`` line: a report received at ``t`` seconds."""
    seconds = int(t)
    micros = int(round((t - seconds) * 1e6))
    if micros == 1_000_000:
        seconds, micros = seconds + 1, 0
    return f"E: {seconds:06d}.{micros:06d} {len(report)} {_hex(report)}"


def write_hid_recording(path: str | Path, devices: list[RecordedHidDevice]) -> None:
    """Write a hid-recorder file (what ``fwd record --format hid`` produces)."""
    Path(path).write_text(format_hid_recording(devices), encoding="utf-8")


__all__ = ["BUS_NAMES", "RecordedHidDevice", "event_line", "format_hid_recording", "read_hid_recording", "write_hid_recording"]
