"""OSC datagrams to flat message lists, parsed with python-osc after a framing check.

python-osc trusts the element sizes inside a bundle: a negative size walks backwards and
loops forever, an oversized one is silently cut short, and deep nesting overflows the
Python stack. So the bundle framing is walked here first (sizes, alignment, depth) and
each message element is then parsed by ``pythonosc.osc_message.OscMessage``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from fwd.errors import DatagramError, DriverUnavailable

try:
    from pythonosc.osc_message import OscMessage
    from pythonosc.osc_message import ParseError as OscMessageError
    from pythonosc.parsing import osc_types
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise DriverUnavailable("tuio", "tuio", f"python-osc is not importable: {exc}") from exc

BUNDLE_PREFIX = b"#bundle\x00"
BUNDLE_HEADER = len(BUNDLE_PREFIX) + 8  # prefix + 64-bit time tag
#: deeper nesting than this is refused (TUIO senders do not nest at all)
MAX_NESTING = 8
#: OSC argument type tags python-osc decodes; anything else it would skip silently
SUPPORTED_TAGS = frozenset("ihfdsbrmtTFN[]")
_INT32 = struct.Struct(">i")
_UINT64 = struct.Struct(">Q")
NTP_FRACTION = 2.0**-32
_NTP_EPOCH = datetime(1900, 1, 1)  # python-osc returns naive UTC datetimes


class TuioDatagramError(DatagramError):
    """A datagram that is not well-formed OSC/TUIO; ``kind`` names the problem."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


@dataclass(frozen=True, slots=True)
class OscItem:
    """One OSC message: its address and decoded arguments."""

    address: str
    args: tuple[Any, ...]


@dataclass(frozen=True, slots=True)
class OscDatagram:
    """A parsed datagram: messages in wire order (nested bundles flattened)."""

    messages: tuple[OscItem, ...]
    #: the outer bundle's time tag in NTP seconds; None for "immediately" or a bare message
    time_tag: float | None
    nesting: int


def parse_datagram(data: bytes) -> OscDatagram:
    """Parse one OSC packet (bundle or message); raise TuioDatagramError when malformed."""
    if not data:
        raise TuioDatagramError("osc_empty", "empty datagram")
    if len(data) % 4:
        raise TuioDatagramError(
            "osc_truncated", f"datagram of {len(data)} bytes is not a multiple of 4 (truncated?)"
        )
    if data.startswith(BUNDLE_PREFIX):
        messages: list[OscItem] = []
        nesting = _walk_bundle(data, 0, messages)
        return OscDatagram(tuple(messages), _time_tag(data), nesting)
    if data.startswith(b"/"):
        return OscDatagram((_parse_message(data),), None, 0)
    raise TuioDatagramError("osc_not_osc", f"datagram starts with {data[:8]!r}, not an OSC packet")


def ntp_seconds(tag: Any) -> float | None:
    """An OSC time tag argument as python-osc returns it ((datetime, fraction)) -> NTP s."""
    try:
        moment, fraction = tag
        seconds = (moment - _NTP_EPOCH).total_seconds()
    except (TypeError, ValueError, AttributeError):
        return None
    if seconds < 1.0:  # 0 / "immediately": no time given
        return None
    return seconds + fraction * NTP_FRACTION


def _walk_bundle(data: bytes, depth: int, out: list[OscItem]) -> int:
    if depth >= MAX_NESTING:
        raise TuioDatagramError("osc_nesting", f"bundles nested deeper than {MAX_NESTING} levels")
    if len(data) < BUNDLE_HEADER:
        raise TuioDatagramError("osc_truncated", f"bundle of {len(data)} bytes has no time tag")
    deepest = depth
    index = BUNDLE_HEADER
    while index < len(data):
        if index + 4 > len(data):
            raise TuioDatagramError("osc_truncated", f"bundle element size cut off at byte {index}")
        (size,) = _INT32.unpack_from(data, index)
        index += 4
        if size <= 0 or size % 4:
            raise TuioDatagramError(
                "osc_framing", f"bundle element at byte {index - 4} has impossible size {size}"
            )
        if index + size > len(data):
            raise TuioDatagramError(
                "osc_truncated",
                f"bundle element at byte {index - 4} claims {size} bytes; {len(data) - index} remain",
            )
        element = data[index : index + size]
        index += size
        if element.startswith(BUNDLE_PREFIX):
            deepest = max(deepest, _walk_bundle(element, depth + 1, out))
        elif element.startswith(b"/"):
            out.append(_parse_message(element))
        else:
            raise TuioDatagramError("osc_framing", f"bundle element starts with {element[:8]!r}")
    return deepest


def _parse_message(element: bytes) -> OscItem:
    tags = _type_tags(element)
    unsupported = set(tags) - SUPPORTED_TAGS
    if unsupported:
        raise TuioDatagramError(
            "osc_type_tag", f"unsupported OSC type tag(s) {''.join(sorted(unsupported))!r}"
        )
    try:
        message = OscMessage(element)
    except (OscMessageError, osc_types.ParseError, IndexError, ValueError) as exc:
        raise TuioDatagramError("osc_message", f"malformed OSC message: {exc}") from None
    return OscItem(message.address, tuple(message.params))


def _type_tags(element: bytes) -> str:
    """The type tag string without its comma ('' if the message has none)."""
    end = element.find(b"\x00")
    if end < 0:
        raise TuioDatagramError("osc_message", "OSC address is not NUL-terminated")
    start = (end // 4 + 1) * 4
    if start >= len(element):
        return ""
    if element[start : start + 1] != b",":
        raise TuioDatagramError("osc_type_tag", "OSC type tag string does not start with ','")
    stop = element.find(b"\x00", start)
    if stop < 0:
        raise TuioDatagramError("osc_type_tag", "OSC type tag string is not NUL-terminated")
    return element[start + 1 : stop].decode("ascii", errors="replace")


def _time_tag(bundle: bytes) -> float | None:
    (raw,) = _UINT64.unpack_from(bundle, len(BUNDLE_PREFIX))
    if raw <= 1:  # 1 = "immediately"
        return None
    return (raw >> 32) + (raw & 0xFFFFFFFF) * NTP_FRACTION

