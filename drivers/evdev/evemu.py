"""evemu text files (``evemu-describe`` / ``evemu-record`` output), parsed purely.

``N:`` name, ``I:`` bus vendor product version (hex), ``A:`` absinfo
``code min max fuzz flat [resolution]`` (hex code, decimal values), ``E:`` events
``sec.usec type code value`` (hex type and code). ``#`` lines are comments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fwd.errors import RecordingError
from fwd.record import MAX_RECORD_TIME_S, read_text_lines

#: what fits an input event (type and code u16, value s32) and an absinfo (s32 values)
U16_MAX = 0xFFFF
S32_MIN, S32_MAX = -(2**31), 2**31 - 1


@dataclass(frozen=True, slots=True)
class AbsInfo:
    minimum: int
    maximum: int
    resolution: int = 0  # units per mm (0: unknown)

    @property
    def extent(self) -> int:
        return max(1, self.maximum - self.minimum)


@dataclass(slots=True)
class EvemuDevice:
    name: str = ""
    bus: int = 0
    vendor: int = 0
    product: int = 0
    absinfo: dict[int, AbsInfo] = field(default_factory=dict)
    events: list[tuple[float, int, int, int]] = field(default_factory=list)


class _OutOfRange(ValueError):
    """A number that parses but cannot be what the field holds."""


def _in_range(value: int, low: int, high: int, what: str) -> int:
    if not low <= value <= high:
        raise _OutOfRange(f"{what} {value} is out of range {low}..{high}")
    return value


def _event(fields: list[str]) -> tuple[float, int, int, int]:
    t = float(fields[0])
    if not math.isfinite(t):
        raise _OutOfRange(f"time {fields[0]!r} is not a finite number")
    if not 0.0 <= t <= MAX_RECORD_TIME_S:
        raise _OutOfRange(f"time {fields[0]} is out of range 0..{MAX_RECORD_TIME_S:.0f} s")
    return (t, _in_range(int(fields[1], 16), 0, U16_MAX, "type"), _in_range(int(fields[2], 16), 0, U16_MAX, "code"),
            _in_range(int(fields[3]), S32_MIN, S32_MAX, "value"))


def _absinfo(fields: list[str]) -> tuple[int, AbsInfo]:
    code = _in_range(int(fields[0], 16), 0, U16_MAX, "code")
    values = [_in_range(int(v), S32_MIN, S32_MAX, "value") for v in fields[1:6]]
    resolution = values[4] if len(values) > 4 else 0
    return code, AbsInfo(values[0], values[1], resolution)


def parse_evemu(text: str | list[str], path: str = "<evemu>") -> EvemuDevice:
    """``text``: the file's text or its lines."""
    device = EvemuDevice()
    lines = text.splitlines() if isinstance(text, str) else text
    for number, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        tag, _, rest = line.partition(":")
        fields = rest.split("#", 1)[0].split()
        try:
            if tag == "N":
                device.name = rest.strip()
            elif tag == "I":
                device.bus, device.vendor, device.product = (int(v, 16) for v in fields[:3])
            elif tag == "A":
                code, info = _absinfo(fields)
                device.absinfo[code] = info
            elif tag == "E":
                event = _event(fields)
                if device.events and event[0] < device.events[-1][0]:
                    raise _OutOfRange(f"time goes back from {device.events[-1][0]:.6f} to {event[0]:.6f} s")
                device.events.append(event)
        except _OutOfRange as exc:
            raise RecordingError(path, number, f"malformed evemu {tag!r} line ({exc}): {raw.strip()[:60]!r}") from None
        except (ValueError, IndexError):
            raise RecordingError(path, number, f"malformed evemu {tag!r} line: {raw.strip()[:60]!r}") from None
    return device


def read_evemu(path: str | Path) -> EvemuDevice:
    """An evemu recording; its description may sit in a sibling ``.desc`` file."""
    path = Path(path)
    device = parse_evemu(read_text_lines(path), str(path))
    if not device.absinfo:
        desc = path.with_name(path.name.split(".")[0] + ".desc")
        if desc.is_file():
            described = parse_evemu(read_text_lines(desc), str(desc))
            described.events = device.events
            device = described
    if not device.absinfo:
        raise RecordingError(str(path), None, "no absinfo (A: lines) here or in a sibling .desc file")
    return device
