"""OSC datagrams to flat message lists, read with ``struct`` straight from the datagram.

Written here rather than parsed with python-osc, which builds an object per message and
per argument and runs about a fifth the speed (bench/tuio_decode.py), and which trusts the
element sizes inside a bundle: a negative size walks backwards and loops forever, an
oversized one is silently cut short, and deep nesting overflows the Python stack. So the
bundle framing is checked (sizes, alignment, depth), every read is bounded by its own
element, and the arguments of each distinct type tag string are read by one precompiled
plan (runs of fixed-size arguments are one ``struct`` call). Arguments decode to exactly
what python-osc's ``OscMessage`` returns (the tests compare the two on the corpus and on
random and mutated bundles); the one difference is that a negative blob size is refused
where python-osc reads garbage.
"""

from __future__ import annotations

import struct
from datetime import datetime, timedelta
from typing import Any, NamedTuple

from fwd.errors import DatagramError

BUNDLE_PREFIX = b"#bundle\x00"
BUNDLE_HEADER = len(BUNDLE_PREFIX) + 8  # prefix + 64-bit time tag
#: deeper nesting than this is refused (TUIO senders do not nest at all)
MAX_NESTING = 8
#: OSC argument type tags decoded; anything else is refused (python-osc would skip it silently)
SUPPORTED_TAGS = frozenset("ihfdsbrmtTFN[]")
#: distinct address + type tag pairs whose reading plan is kept (a hostile sender cannot grow it)
MAX_HEADERS = 512
_INT32 = struct.Struct(">i")
_UINT32 = struct.Struct(">I")
_UINT64 = struct.Struct(">Q")
NTP_FRACTION = 2.0**-32
_NTP_EPOCH = datetime(1900, 1, 1)  # time tag arguments are naive UTC datetimes, as python-osc's
_COMMA = ord(",")
_SLASH = ord("/")
#: fixed-size argument tags and their struct codes
_FIXED_CODES = {"i": "i", "h": "q", "f": "f", "d": "d", "r": "I"}
_CONSTANTS: dict[str, Any] = {"T": True, "F": False, "N": None}


class TuioDatagramError(DatagramError):
    """A datagram that is not well-formed OSC/TUIO; ``kind`` names the problem."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


class OscItem(NamedTuple):
    """One OSC message: its address and decoded arguments."""

    address: str
    args: tuple[Any, ...]


_new_item = tuple.__new__  # builds a named tuple without its Python-level __new__


class OscDatagram(NamedTuple):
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
        nesting = _walk_bundle(data, 0, len(data), 0, messages)
        return _new_item(OscDatagram, (tuple(messages), _time_tag(data), nesting))
    if data[0] == _SLASH:
        return OscDatagram((_read_message(data, 0, len(data)),), None, 0)
    raise TuioDatagramError("osc_not_osc", f"datagram starts with {data[:8]!r}, not an OSC packet")


def ntp_seconds(tag: Any) -> float | None:
    """An OSC time tag argument ((datetime, fraction), as decoded) -> NTP seconds."""
    try:
        moment, fraction = tag
        seconds = (moment - _NTP_EPOCH).total_seconds()
    except (TypeError, ValueError, AttributeError):
        return None
    if seconds < 1.0:  # 0 / "immediately": no time given
        return None
    return seconds + fraction * NTP_FRACTION


# -- bundles ------------------------------------------------------------------------------
def _walk_bundle(data: bytes, start: int, end: int, depth: int, out: list[OscItem]) -> int:
    """Append the messages of the bundle in ``data[start:end]``; the deepest nesting seen."""
    if depth >= MAX_NESTING:
        raise TuioDatagramError("osc_nesting", f"bundles nested deeper than {MAX_NESTING} levels")
    if end - start < BUNDLE_HEADER:
        raise TuioDatagramError("osc_truncated", f"bundle of {end - start} bytes has no time tag")
    deepest = depth
    index = start + BUNDLE_HEADER
    unpack_size = _INT32.unpack_from
    append = out.append
    find = data.find
    headers = _HEADERS
    previous: _Header | None = None
    while index < end:
        if index + 4 > end:
            raise TuioDatagramError("osc_truncated", f"bundle element size cut off at byte {index - start}")
        (size,) = unpack_size(data, index)
        index += 4
        if size <= 0 or size % 4:
            raise TuioDatagramError(
                "osc_framing", f"bundle element at byte {index - 4 - start} has impossible size {size}"
            )
        stop = index + size
        if stop > end:
            raise TuioDatagramError(
                "osc_truncated",
                f"bundle element at byte {index - 4 - start} claims {size} bytes; {end - index} remain",
            )
        if data[index] == _SLASH:
            # the fast paths for what TUIO senders send over and over, under a header seen
            # before: fixed-size arguments; the same leading string as last time and then
            # fixed-size arguments; or the very message of last time. All in bounds.
            # Messages in a row mostly share their header (ten "set"s): test that one first.
            header = previous
            if header is None or not data.startswith(header.key, index, stop):
                nul = find(b"\x00", index, stop)
                tags_at = nul - (nul - index) % 4 + 4
                tags_end = find(b"\x00", tags_at, stop) if nul >= 0 and tags_at < stop else -1
                header = headers.get(data[index:tags_end]) if tags_end > 0 else None
            if header is not None:
                previous = header
                at = index + header.args_offset
                layout = header.fixed
                last = header.last_string
                if layout is not None:
                    if at + layout.size <= stop:
                        append(_new_item(OscItem, (header.address, layout.unpack_from(data, at))))
                        index = stop
                        continue
                elif last is not None:
                    command, command_text, args_at = last[0], last[1], at + last[2]
                    layout = header.after_string
                    if args_at + layout.size <= stop and data.startswith(command, at):
                        args = (command_text, *layout.unpack_from(data, args_at))
                        append(_new_item(OscItem, (header.address, args)))
                        index = stop
                        continue
                else:
                    same = header.last_message
                    if same is not None and len(same[0]) == stop - index and data.startswith(same[0], index):
                        append(same[1])
                        index = stop
                        continue
            append(_read_message(data, index, stop))
        elif data.startswith(BUNDLE_PREFIX, index):
            deepest = max(deepest, _walk_bundle(data, index, stop, depth + 1, out))
        else:
            raise TuioDatagramError("osc_framing", f"bundle element starts with {data[index:index + 8]!r}")
        index = stop
    return deepest


def _time_tag(bundle: bytes) -> float | None:
    (raw,) = _UINT64.unpack_from(bundle, len(BUNDLE_PREFIX))
    if raw <= 1:  # 1 = "immediately"
        return None
    return (raw >> 32) + (raw & 0xFFFFFFFF) * NTP_FRACTION


# -- messages -----------------------------------------------------------------------------
def _read_message(data: bytes, start: int, end: int) -> OscItem:
    """The message in ``data[start:end]`` (``start`` 4-aligned, ``end - start`` a multiple of 4)."""
    nul = data.find(b"\x00", start, end)
    if nul < 0:
        raise TuioDatagramError("osc_message", "OSC address is not NUL-terminated")
    tags_at = nul - (nul - start) % 4 + 4
    if tags_at >= end:
        return OscItem(_text(data, start, nul, "address"), ())
    tags_end = data.find(b"\x00", tags_at, end)
    if tags_end < 0 or data[tags_at] != _COMMA:
        raise TuioDatagramError("osc_type_tag", "OSC type tag string does not start with ',' or is not NUL-terminated")
    # senders repeat a few address + type tag pairs: one look-up replaces decoding both
    header = _HEADERS.get(data[start:tags_end])
    if header is None:
        header = _header(data, start, nul, tags_at, tags_end)
    address, after_string, plan = header.address, header.after_string, header.plan
    index = tags_end - (tags_end - tags_at) % 4 + 4
    if after_string is not None:  # a string, then fixed-size arguments: TUIO's every message
        nul = data.find(b"\x00", index, end)
        if nul >= 0:
            at = nul - (nul - index) % 4 + 4
            if at + after_string.size <= end:
                command = _text(data, index, nul, "string")
                header.last_string = (data[index : nul + 1], command, at - index)  # one store: threads share it
                return OscItem(address, (command, *after_string.unpack_from(data, at)))
    if plan.__class__ is str:  # arrays: the general reader (its lists are not shared)
        return OscItem(address, tuple(_read_general(data, index, end, plan)))
    item = _read_planned(data, index, end, address, plan)
    if after_string is None and header.fixed is None:
        header.last_message = (data[start:end], item)  # immutable: it can be handed out again
    return item


def _read_planned(data: bytes, index: int, end: int, address: str, plan: Plan) -> OscItem:
    args: list[Any] = []
    for code, layout in plan:
        if code is None:  # a run of fixed-size arguments
            stop = index + layout.size
            if stop > end:  # python-osc reads a float missing at the end as 0.0: the general reader
                return OscItem(address, tuple(_read_general(data, index, end, layout.text, args)))
            args += layout.unpack_from(data, index)
            index = stop
        elif code == "s":
            nul = data.find(b"\x00", index, end)
            if nul < 0:
                raise _message_error("string argument is not NUL-terminated")
            args.append(_text(data, index, nul, "string"))
            index = nul - (nul - index) % 4 + 4
        else:
            value, index = _special(code, data, index, end)
            args.append(value)
    return OscItem(address, tuple(args))


class _Run(struct.Struct):
    """A run of fixed-size arguments, with every tag of the message (to resume tag by tag)."""

    text: str


class _Header:
    """What one address + type tag string means, and the leading string last seen with it."""

    __slots__ = ("address", "key", "args_offset", "fixed", "after_string", "plan", "last_string", "last_message")

    def __init__(self, address: str, key: bytes, args_offset: int, text: str, plan: Plan | str) -> None:
        self.address = address
        #: the message's bytes up to its type tags' NUL (address, padding, tags)
        self.key = key
        #: where the arguments start, from the start of the message
        self.args_offset = args_offset
        self.plan = plan
        #: the layout of the arguments when every one is fixed-size (TUIO 2.0's ptr, bnd)
        self.fixed: struct.Struct | None = None
        #: the layout after a leading string, when the rest is fixed-size (TUIO 1.1's messages)
        self.after_string: struct.Struct | None = None
        if text and all(tag in _FIXED_CODES for tag in text):
            self.fixed = struct.Struct(">" + "".join(_FIXED_CODES[tag] for tag in text))
        elif text[:1] == "s" and all(tag in _FIXED_CODES for tag in text[1:]):
            self.after_string = struct.Struct(">" + "".join(_FIXED_CODES[tag] for tag in text[1:]))
        #: (the leading string's bytes with their NUL, its text, its size with padding)
        self.last_string: tuple[bytes, str, int] | None = None
        #: any other message: the last one's bytes and what they decoded to
        self.last_message: tuple[bytes, OscItem] | None = None


_HEADERS: dict[bytes, _Header] = {}


def _header(data: bytes, start: int, nul: int, tags_at: int, tags_end: int) -> _Header:
    text = _tag_text(data[tags_at + 1 : tags_end])
    plan = _plan(text)  # refuses bad type tags before the address is decoded
    args_offset = tags_end - (tags_end - tags_at) % 4 + 4 - start
    header = _Header(_text(data, start, nul, "address"), data[start : tags_end + 1], args_offset, text, plan)
    if len(_HEADERS) < MAX_HEADERS:
        _HEADERS[data[start:tags_end]] = header
    return header


Plan = tuple[tuple[str | None, Any], ...]


def _plan(text: str) -> Plan | str:
    """How to read the arguments of type tags ``text``; ``text`` itself for those with arrays."""
    unsupported = set(text) - SUPPORTED_TAGS
    if unsupported:
        raise TuioDatagramError("osc_type_tag", f"unsupported OSC type tag(s) {''.join(sorted(unsupported))!r}")
    if "[" in text or "]" in text:
        return text
    steps: list[tuple[str | None, Any]] = []
    run = ""
    for tag in text + " ":
        if tag in _FIXED_CODES:
            run += _FIXED_CODES[tag]
            continue
        if run:
            layout = _Run(">" + run)
            layout.text = text
            steps.append((None, layout))
            run = ""
        if tag != " ":
            steps.append((tag, None))
    return tuple(steps)


def _tag_text(tags: bytes) -> str:
    return tags.decode("ascii", errors="replace")


def _read_general(data: bytes, index: int, end: int, text: str, done: list[Any] | None = None) -> list[Any]:
    """Tag by tag, as python-osc does: arrays nest, a float missing at the end reads as 0.0.

    With ``done``, continue a planned read (no arrays) that ran short: ``done`` holds the
    arguments already read, and reading resumes at ``index`` with the first tag not yet read.
    """
    params: list[Any] = [] if done is None else done
    stack = [params]
    skip = len(params)
    for tag in text:
        if skip and tag not in "[]":
            skip -= 1
            continue
        if tag == "[":
            array: list[Any] = []
            stack[-1].append(array)
            stack.append(array)
            continue
        if tag == "]":
            if len(stack) < 2:
                raise _message_error(f"unexpected ']' in type tags {text!r}")
            stack.pop()
            continue
        if tag in _FIXED_CODES:
            value, index = _fixed(tag, data, index, end)
        elif tag == "s":
            value, index = _string(data, index, end)
        else:
            value, index = _special(tag, data, index, end)
        stack[-1].append(value)
    if len(stack) != 1:
        raise _message_error(f"missing ']' in type tags {text!r}")
    return params


_FIXED_LAYOUTS = {tag: struct.Struct(">" + code) for tag, code in _FIXED_CODES.items()}


def _fixed(tag: str, data: bytes, index: int, end: int) -> tuple[Any, int]:
    layout = _FIXED_LAYOUTS[tag]
    stop = index + layout.size
    if stop > end:
        if tag == "f" and index == end:  # python-osc pads one float missing at the very end
            return 0.0, index + 4
        raise _message_error(f"argument '{tag}' cut off at byte {index}")
    return layout.unpack_from(data, index)[0], stop


def _string(data: bytes, index: int, end: int) -> tuple[str, int]:
    nul = data.find(b"\x00", index, end)
    if nul < 0:
        raise _message_error("string argument is not NUL-terminated")
    return _text(data, index, nul, "string"), nul - (nul - index) % 4 + 4


def _special(tag: str, data: bytes, index: int, end: int) -> tuple[Any, int]:
    """T F N (no bytes), b (blob), m (MIDI), t (time tag)."""
    if tag in _CONSTANTS:
        return _CONSTANTS[tag], index
    if index + 4 > end or (tag == "t" and index + 8 > end):
        raise _message_error(f"argument '{tag}' cut off at byte {index}")
    if tag == "m":
        return tuple(data[index : index + 4]), index + 4
    if tag == "t":
        (raw,) = _UINT64.unpack_from(data, index)
        return (_NTP_EPOCH + timedelta(seconds=raw >> 32), raw & 0xFFFFFFFF), index + 8
    (size,) = _INT32.unpack_from(data, index)  # "b"
    if size < 0 or index + 4 + size > end:
        raise _message_error(f"blob of {size} bytes at byte {index} does not fit its message")
    return data[index + 4 : index + 4 + size], index + 4 + size + (-size % 4)


def _text(data: bytes, start: int, stop: int, what: str) -> str:
    try:
        return data[start:stop].decode()
    except UnicodeDecodeError as exc:
        raise _message_error(f"{what} is not UTF-8 ({exc.reason} at byte {start + exc.start})") from None


def _message_error(problem: str) -> TuioDatagramError:
    return TuioDatagramError("osc_message", f"malformed OSC message: {problem}")
