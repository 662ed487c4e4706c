"""``.fwdrec`` recordings: JSON lines, a header then one record per line.

Header: ``{"fwdrec": 1, "driver": ..., "device": {DeviceInfo}, "labels": {...},
"hid_descriptor": "hex"}``; records: ``{"t", "contacts": [...]}`` (a whole frame),
``{"t", "hid": "hex"}``, ``{"t", "osc": "hex"}`` or ``{"t", "evdev": "hex"}`` (one packed
input event: type u16, code u16, value s32, little-endian) — raw source records.

Writing is line-buffered and flushed per record, so a crash loses at most the line being
written; reading ignores a torn last line with a warning.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from fwd.errors import RecordingError
from fwd.model import Contact, DeviceInfo, Frame, json_value

FORMAT_VERSION = 1
RAW_KINDS = ("hid", "osc", "evdev")
log = logging.getLogger(__name__)


@dataclass(slots=True)
class RecordingHeader:
    driver: str
    device: DeviceInfo
    labels: dict[str, Any] = field(default_factory=dict)
    hid_descriptor: bytes | None = None
    decoder: dict[str, Any] = field(default_factory=dict)  # decoder settings (e.g. TUIO table size)

    def to_json(self) -> dict[str, Any]:
        data: dict[str, Any] = {
            "fwdrec": FORMAT_VERSION,
            "driver": self.driver,
            "device": self.device.to_json(),
        }
        if self.labels:
            data["labels"] = self.labels
        if self.hid_descriptor is not None:
            data["hid_descriptor"] = self.hid_descriptor.hex()
        if self.decoder:
            data["decoder"] = self.decoder
        return data


@dataclass(frozen=True, slots=True)
class RawRecord:
    t: float
    kind: str  # "hid" or "osc"
    data: bytes


def contact_to_json(c: Contact) -> dict[str, Any]:
    data = {
        "id": c.id, "x": c.x, "y": c.y, "major": json_value(c.major), "minor": json_value(c.minor),
        "angle": json_value(c.angle), "pressure": json_value(c.pressure),
    }
    if not c.confidence:
        data["confidence"] = False
    if c.kind != "finger":
        data["kind"] = c.kind
    return data


def contact_from_json(data: Any, t: float, where: str = "contact") -> Contact:
    """A contact of a ``contacts`` record; a wrong field raises ValueError naming it."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be an object, got {json_kind(data)}")
    x = _finite(data, "x", where)
    y = _finite(data, "y", where)
    kind = data.get("kind", "finger")
    if kind not in CONTACT_KINDS:
        raise ValueError(f"{where}.kind must be one of {', '.join(CONTACT_KINDS)}, got {kind!r}")
    return Contact(
        id=_integer(data, "id", where, minimum=None), t=t, x=x, y=y,
        major=_optional_number(data, "major", where), minor=_optional_number(data, "minor", where),
        angle=_optional_number(data, "angle", where), pressure=_optional_number(data, "pressure", where),
        confidence=_boolean(data, "confidence", where, True), kind=kind,
    )


# -- typed JSON fields: a wrong value is named by its key, never by a Python message ---------
CONTACT_KINDS = ("finger", "pen", "mouse")


def json_kind(value: Any) -> str:
    """How JSON would call ``value``: a string, a number, true/false, null, an array, an object."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true/false"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the string {value[:40]!r}"
    return "an array" if isinstance(value, list) else "an object" if isinstance(value, dict) else type(value).__name__


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


#: record times are seconds of a host or device clock (since boot, or since 1970): beyond
#: 2106 is not a recording, and such numbers overflow the arithmetic on times
MAX_RECORD_TIME_S = 2.0**32


def _finite(data: dict[str, Any], key: str, where: str) -> float:
    if key not in data:
        raise KeyError(f"{where}.{key}")
    value = data[key]
    if not (is_number(value) and math.isfinite(value)):
        raise ValueError(f"{where}.{key} must be a finite number, got {json_kind(value)}")
    return float(value)


def _optional_number(data: dict[str, Any], key: str, where: str) -> float:
    value = data.get(key)
    if value is None:
        return math.nan
    if not is_number(value):
        raise ValueError(f"{where}.{key} must be a number or null, got {json_kind(value)}")
    return float(value)


def _integer(data: dict[str, Any], key: str, where: str, default: int | None = None, minimum: int | None = 0) -> int:
    if key not in data and default is not None:
        return default
    if key not in data:
        raise KeyError(f"{where}.{key}")
    value = data[key]
    if not (isinstance(value, int) and not isinstance(value, bool) and (minimum is None or value >= minimum)):
        floor = "" if minimum is None else f" >= {minimum}"
        raise ValueError(f"{where}.{key} must be a whole number{floor}, got {json_kind(value)}")
    return value


def _boolean(data: dict[str, Any], key: str, where: str, default: bool) -> bool:
    value = data.get(key, default)
    if not isinstance(value, bool):
        raise ValueError(f"{where}.{key} must be true or false, got {json_kind(value)}")
    return value


def _text(data: dict[str, Any], key: str, where: str, default: str | None = None) -> str | None:
    value = data.get(key, default)
    if value is not None and not isinstance(value, str):
        raise ValueError(f"{where}.{key} must be a string, got {json_kind(value)}")
    return value


def _size(data: dict[str, Any], key: str, where: str) -> float:
    """A size or rate: a positive number, or null / absent for unknown."""
    value = data.get(key)
    if value is None:
        return math.nan
    if not (is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{where}.{key} must be a positive number (or null when unknown), got {json_kind(value)}")
    return float(value)


class RecordingWriter:
    """Writes one recording; every record is flushed (and the header fsynced) at once."""

    def __init__(self, path: str | Path, header: RecordingHeader) -> None:
        self.path = Path(path)
        self.records = 0
        self._file: IO[str] = open(self.path, "w", encoding="utf-8", buffering=1)
        self._write(header.to_json())
        os.fsync(self._file.fileno())

    def write_frame(self, frame: Frame, device: str | None = None) -> None:
        """One frame; ``device`` names a further source the recorded driver carried."""
        record: dict[str, Any] = {"t": frame.t, "contacts": [contact_to_json(c) for c in frame.contacts]}
        if device:
            record["device"] = device
        self._write(record)

    def write_raw(self, t: float, kind: str, data: bytes) -> None:
        if kind not in RAW_KINDS:
            raise ValueError(f"unknown raw record kind {kind!r}")
        self._write({"t": t, kind: data.hex()})

    def _write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n")
        self.records += 1

    def close(self) -> None:
        if not self._file.closed:
            try:
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()

    def abandon(self) -> None:
        """Close after a write failed (e.g. a full disk): what reached the disk stays, a torn
        last line included, which readers skip; nothing more is tried."""
        try:
            self._file.close()
        except OSError:
            pass  # the buffered rest cannot be written either

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _parse_header(path: str, line: str) -> RecordingHeader:
    try:
        data = json.loads(line)
    except json.JSONDecodeError as exc:
        raise RecordingError(path, 1, f"header is not JSON ({exc.msg})") from None
    if not isinstance(data, dict) or "fwdrec" not in data:
        raise RecordingError(path, 1, "not a .fwdrec file (the header has no 'fwdrec' key)")
    if data["fwdrec"] != FORMAT_VERSION or isinstance(data["fwdrec"], bool):
        raise RecordingError(path, 1, f"unsupported .fwdrec version {data['fwdrec']!r} (this fwd reads {FORMAT_VERSION})")
    try:
        return _header_fields(data, path)
    except KeyError as exc:
        raise RecordingError(path, 1, f"bad header: '{exc.args[0]}' is required") from None
    except ValueError as exc:
        raise RecordingError(path, 1, f"bad header: {exc}") from None


def _header_fields(data: dict[str, Any], path: str) -> RecordingHeader:
    device = DeviceInfo.from_json(data["device"], default_uri=f"replay:{path}") if "device" in data else \
        DeviceInfo(name=Path(path).stem or "recording", uri=f"replay:{path}")
    labels = data.get("labels") or {}
    decoder = data.get("decoder") or {}
    for key, value in (("labels", labels), ("decoder", decoder)):
        if not isinstance(value, dict):
            raise ValueError(f"'{key}' must be an object, got {json_kind(value)}")
    if "finger_mm" in labels:
        _size(labels, "finger_mm", "labels")
    descriptor = data.get("hid_descriptor")
    if descriptor is not None and not isinstance(descriptor, str):
        raise ValueError(f"'hid_descriptor' must be a hex string, got {json_kind(descriptor)}")
    try:
        raw_descriptor = bytes.fromhex(descriptor) if descriptor else None
    except ValueError:
        raise ValueError("'hid_descriptor' is not hex (pairs of 0-9a-f)") from None
    return RecordingHeader(driver=_text(data, "driver", "header", "") or "", device=device, labels=dict(labels),
                           hid_descriptor=raw_descriptor, decoder=dict(decoder))


def _parse_record(path: str, number: int, line: str) -> Frame | RawRecord:
    try:
        data = json.loads(line)
        if not isinstance(data, dict):
            raise ValueError(f"a record must be an object, got {json_kind(data)}")
        t = _finite(data, "t", "record")
        if not -MAX_RECORD_TIME_S <= t <= MAX_RECORD_TIME_S:
            raise ValueError(f"record.t {t:g} is out of range (at most {MAX_RECORD_TIME_S:.0f} s either way)")
        if "contacts" in data:
            device = data.get("device") or ""
            if not isinstance(device, str):
                raise ValueError(f"'device' must be a name, got {json_kind(device)}")
            contacts = data["contacts"]
            if not isinstance(contacts, list):
                raise ValueError(f"'contacts' must be an array, got {json_kind(contacts)}")
            return Frame(t, device, tuple(contact_from_json(c, t, f"contacts[{i}]") for i, c in enumerate(contacts)))
        for kind in RAW_KINDS:
            if kind in data:
                return RawRecord(t, kind, _hex_field(data, kind))
        raise ValueError("record has none of 'contacts', 'hid', 'osc', 'evdev'")
    except json.JSONDecodeError as exc:
        raise RecordingError(path, number, f"not JSON ({exc.msg} at column {exc.colno})") from None
    except KeyError as exc:
        raise RecordingError(path, number, f"bad record: missing key '{exc.args[0].split('.')[-1]}'") from None
    except ValueError as exc:
        raise RecordingError(path, number, f"bad record: {exc}") from None


def _hex_field(data: dict[str, Any], kind: str) -> bytes:
    value = data[kind]
    if not isinstance(value, str):
        raise ValueError(f"'{kind}' must be a hex string, got {json_kind(value)}")
    try:
        return bytes.fromhex(value)
    except ValueError:
        raise ValueError(f"'{kind}' is not hex (pairs of 0-9a-f)") from None


#: what each suffix of a recording is read as (anything else is refused, naming these)
RECORDING_KINDS = {".fwdrec": "fwd recording", ".jsonl": "fwd recording", ".hid": "hid-recorder",
                   ".events": "evemu", ".ev": "evemu"}


def open_recording(path: str | Path) -> IO[bytes]:
    """Open a recording for reading; a missing file, a directory or a permission problem
    is one line naming the file (never a raw ``[Errno N]`` text)."""
    name = str(path)
    target = Path(path)
    if target.is_dir():
        raise RecordingError(name, None, "is a directory, not a recording file")
    try:
        return open(target, "rb")
    except FileNotFoundError:
        raise RecordingError(name, None, "no such file") from None
    except OSError as exc:
        raise RecordingError(name, None, f"cannot open: {(exc.strerror or str(exc)).lower()}") from None


def read_text_lines(path: str | Path) -> list[str]:
    """Every line of a text recording (hid-recorder, evemu), decoded strictly."""
    with open_recording(path) as file:
        return [decode_line(str(path), number, raw) for number, raw in enumerate(file.read().splitlines(), 1)]


def decode_line(path: str, number: int, raw: bytes) -> str:
    """One line of a text recording; bytes that are not UTF-8 are an error naming the line."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RecordingError(path, number, f"not a text file: byte 0x{raw[exc.start]:02x} at column {exc.start + 1} "
                             "is not UTF-8 (is this a binary file?)") from None


class RecordingReader:
    """Reads a recording lazily. ``strict`` raises on a malformed line; otherwise it is
    skipped and given to ``on_skip`` (kept in ``errors`` without one). A torn last line
    is always only a warning."""

    def __init__(
        self, path: str | Path, strict: bool = True, on_skip: Callable[[RecordingError], None] | None = None
    ) -> None:
        self.path = str(path)
        self.strict = strict
        self.errors: list[RecordingError] = []
        self.on_skip = on_skip if on_skip is not None else self.errors.append
        self.torn_last_line = False
        self._file: IO[bytes] = open_recording(self.path)
        try:
            first = decode_line(self.path, 1, self._file.readline())
            if not first.strip():
                raise RecordingError(self.path, 1, "empty file: no header")
            self.header = _parse_header(self.path, first)
        except RecordingError:
            self._file.close()
            raise

    def records(self) -> Iterator[Frame | RawRecord]:
        number = 1
        line = self._file.readline()
        while line:
            number += 1
            following = self._file.readline()
            if line.strip():
                try:
                    yield _parse_record(self.path, number, decode_line(self.path, number, line))
                except RecordingError as exc:
                    if not following and not line.endswith(b"\n"):
                        self.torn_last_line = True
                        log.warning("%s:%d: ignoring a torn last line (the recorder was interrupted)", self.path, number)
                    elif self.strict:
                        raise
                    else:
                        self.on_skip(exc)
            line = following

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
