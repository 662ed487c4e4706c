"""evemu text files (``evemu-describe`` / ``evemu-record`` output), parsed purely.

``N:`` name, ``I:`` bus vendor product version (hex), ``A:`` absinfo
``code min max fuzz flat [resolution]`` (hex code, decimal values), ``E:`` events
``sec.usec type code value`` (hex type and code). ``#`` lines are comments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fwd.errors import RecordingError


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


def parse_evemu(text: str, path: str = "<evemu>") -> EvemuDevice:
    device = EvemuDevice()
    for number, raw in enumerate(text.splitlines(), 1):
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
                code = int(fields[0], 16)
                resolution = int(fields[5]) if len(fields) > 5 else 0
                device.absinfo[code] = AbsInfo(int(fields[1]), int(fields[2]), resolution)
            elif tag == "E":
                device.events.append((float(fields[0]), int(fields[1], 16), int(fields[2], 16), int(fields[3])))
        except (ValueError, IndexError):
            raise RecordingError(path, number, f"malformed evemu {tag!r} line: {raw.strip()[:60]!r}") from None
    return device


def read_evemu(path: str | Path) -> EvemuDevice:
    """An evemu recording; its description may sit in a sibling ``.desc`` file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RecordingError(str(path), None, f"cannot read: {exc.strerror}") from None
    device = parse_evemu(text, str(path))
    if not device.absinfo:
        desc = path.with_name(path.name.split(".")[0] + ".desc")
        if desc.is_file():
            described = parse_evemu(desc.read_text(encoding="utf-8", errors="replace"), str(desc))
            described.events = device.events
            device = described
    if not device.absinfo:
        raise RecordingError(str(path), None, "no absinfo (A: lines) here or in a sibling .desc file")
    return device
