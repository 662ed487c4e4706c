"""``.fwdrec`` recordings (DESIGN §10): JSON lines, a header then one record per line.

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
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from fwd.errors import RecordingError
from fwd.model import Contact, DeviceInfo, Frame, json_value, nan_if_none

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


def contact_from_json(data: dict[str, Any], t: float) -> Contact:
    if not (math.isfinite(float(data["x"])) and math.isfinite(float(data["y"]))):
        raise ValueError("contact position is not finite")
    return Contact(
        id=int(data["id"]), t=t, x=float(data["x"]), y=float(data["y"]),
        major=nan_if_none(data.get("major")), minor=nan_if_none(data.get("minor")),
        angle=nan_if_none(data.get("angle")), pressure=nan_if_none(data.get("pressure")),
        confidence=bool(data.get("confidence", True)), kind=data.get("kind", "finger"),
    )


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
    if data["fwdrec"] != FORMAT_VERSION:
        raise RecordingError(path, 1, f"unsupported .fwdrec version {data['fwdrec']!r} (this fwd reads {FORMAT_VERSION})")
    try:
        device = DeviceInfo.from_json(data.get("device") or {"name": "recording", "uri": path})
        descriptor = data.get("hid_descriptor")
        return RecordingHeader(
            driver=str(data.get("driver", "")), device=device, labels=dict(data.get("labels") or {}),
            hid_descriptor=bytes.fromhex(descriptor) if descriptor else None,
            decoder=dict(data.get("decoder") or {}),
        )
    except (TypeError, ValueError) as exc:
        raise RecordingError(path, 1, f"bad header: {exc}") from None


def _parse_record(path: str, number: int, line: str) -> Frame | RawRecord:
    try:
        data = json.loads(line)
        t = float(data["t"])
        if not math.isfinite(t):
            raise ValueError("time is not finite")
        if "contacts" in data:
            device = data.get("device") or ""
            if not isinstance(device, str):
                raise ValueError(f"'device' must be a name, got {device!r}")
            return Frame(t, device, tuple(contact_from_json(c, t) for c in data["contacts"]))
        for kind in RAW_KINDS:
            if kind in data:
                return RawRecord(t, kind, bytes.fromhex(data[kind]))
        raise ValueError("record has none of 'contacts', 'hid', 'osc', 'evdev'")
    except json.JSONDecodeError as exc:
        raise RecordingError(path, number, f"not JSON ({exc.msg} at column {exc.colno})") from None
    except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
        what = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise RecordingError(path, number, f"bad record: {what}") from None


class RecordingReader:
    """Reads a recording lazily. ``strict`` raises on a malformed line; otherwise it is
    counted in ``errors`` and skipped. A torn last line is always only a warning."""

    def __init__(self, path: str | Path, strict: bool = True) -> None:
        self.path = str(path)
        self.strict = strict
        self.errors: list[RecordingError] = []
        self.torn_last_line = False
        try:
            self._file: IO[str] = open(self.path, encoding="utf-8")
        except OSError as exc:
            raise RecordingError(self.path, None, f"cannot open: {exc.strerror}") from None
        first = self._file.readline()
        if not first.strip():
            raise RecordingError(self.path, 1, "empty file: no header")
        self.header = _parse_header(self.path, first)

    def records(self) -> Iterator[Frame | RawRecord]:
        number = 1
        line = self._file.readline()
        while line:
            number += 1
            following = self._file.readline()
            if line.strip():
                try:
                    yield _parse_record(self.path, number, line)
                except RecordingError as exc:
                    if not following and not line.endswith("\n"):
                        self.torn_last_line = True
                        log.warning("%s:%d: ignoring a torn last line (the recorder was interrupted)", self.path, number)
                    elif self.strict:
                        raise
                    else:
                        self.errors.append(exc)
            line = following

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
