"""Compiled value extraction for HID reports (pure).

A group of values that sit close together in a report (one contact slot, or a report's
Contact Count and Scan Time) is compiled once into a reader: one ``struct.unpack_from``
of little-endian byte-aligned containers. A value that is a whole container is read as
it comes out; any other (a 12-bit X, a 6-bit Contact Identifier) is shifted and masked
once, in the reader, and appended to the tuple, so every value is one index away. Flags
stay masked containers: their truth is all that matters. Values whose containers would
overlap, exceed 64 bits or run past the report fall back to one ``int.from_bytes`` of
the group's bytes, with every value shifted and masked; callers cannot tell the two apart.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from fwd.drivers.hid.digitizer import Value

#: where a decoded value sits in the reader's tuple
ValueIndex = int
#: index in the reader's tuple and the bits to test (for switches: only truth matters)
FlagSpec = tuple[int, int]
Read = Callable[[bytes, int], tuple[int, ...]]
_Fix = tuple[int, int, int, int]  # container index, shift, mask, sign bit

_CODES = {1: "B", 2: "H", 4: "I", 8: "Q"}
_SIGNED_CODES = {1: "b", 2: "h", 4: "i", 8: "q"}


@dataclass(frozen=True, slots=True)
class Reader:
    """Reads a group of values: ``read(report, offset)`` gives a tuple holding every value
    (at ``values[name]``) and the containers of the flags (tested with ``flags[name]``)."""

    read: Read
    offset: int  # byte offset in the report, the report id byte included
    values: Mapping[str, ValueIndex]
    flags: Mapping[str, FlagSpec]


@dataclass(slots=True)
class _Container:
    start: int  # byte offset in the payload
    stop: int
    names: list[str]


def compile_reader(
    values: Mapping[str, Value], flags: Mapping[str, Value], payload_bytes: int, id_bytes: int
) -> Reader:
    """A reader for ``values`` (read as integers) and ``flags`` (read for truth only)."""
    every = {**values, **flags}
    containers = _containers(every, payload_bytes)
    if containers is None:
        return _int_reader(values, flags, id_bytes)
    layout = "<"
    position = containers[0].start
    indices: dict[str, ValueIndex] = {}
    flag_specs: dict[str, FlagSpec] = {}
    fixes: list[_Fix] = []
    for index, box in enumerate(containers):
        size = _rounded(box.stop - box.start)
        layout += "x" * (box.start - position)
        whole = [name for name in box.names if _is_whole(every[name], box.start, size)]
        signed = len(whole) == 1 and len(box.names) == 1 and every[whole[0]].signed
        layout += _SIGNED_CODES[size] if signed else _CODES[size]
        position = box.start + size
        for name in box.names:
            v = every[name]
            shift = v.bit - 8 * box.start
            if name in flags:
                flag_specs[name] = (index, v.mask << shift)
            elif name in whole and (signed or not v.signed):
                indices[name] = index
            else:
                indices[name] = len(containers) + len(fixes)
                fixes.append((index, shift, v.mask, _sign_bit(v)))
    unpack = struct.Struct(layout).unpack_from
    return Reader(_fixed(unpack, fixes), id_bytes + containers[0].start, indices, flag_specs)


def _fixed(read: Read, fixes: list[_Fix]) -> Read:
    """``read`` followed by the values that are not whole containers (appended)."""
    if not fixes:
        return read
    steps = tuple(fixes)

    def read_and_fix(report: bytes, offset: int) -> tuple[int, ...]:
        raw = read(report, offset)
        decoded = []
        for index, shift, mask, sign in steps:
            v = (raw[index] >> shift) & mask
            if sign and v & sign:
                v -= sign << 1
            decoded.append(v)
        return raw + tuple(decoded)

    return read_and_fix


def _containers(every: Mapping[str, Value], payload_bytes: int) -> list[_Container] | None:
    """Byte-aligned containers of at most 8 bytes, in order, not overlapping; None if the
    values do not fit that scheme."""
    boxes: list[_Container] = []
    for name, v in sorted(every.items(), key=lambda item: item[1].bit):
        if v.size == 0:
            return None
        start, stop = v.bit // 8, (v.bit + v.size + 7) // 8
        if boxes and start < boxes[-1].start + _rounded(boxes[-1].stop - boxes[-1].start):
            last = boxes[-1]
            last.stop = max(last.stop, stop)
            last.names.append(name)
        else:
            boxes.append(_Container(start, stop, [name]))
        if boxes[-1].stop - boxes[-1].start > 8:
            return None
    for box in boxes:
        if box.start + _rounded(box.stop - box.start) > payload_bytes:
            return None
    for before, after in zip(boxes, boxes[1:], strict=False):
        if before.start + _rounded(before.stop - before.start) > after.start:
            return None
    return boxes or None


def _rounded(size: int) -> int:
    return 1 if size <= 1 else 2 if size == 2 else 4 if size <= 4 else 8


def _is_whole(v: Value, start: int, size: int) -> bool:
    return v.bit == 8 * start and v.size == 8 * size


def _sign_bit(v: Value) -> int:
    return 1 << (v.size - 1) if v.signed and v.size else 0


def _int_reader(values: Mapping[str, Value], flags: Mapping[str, Value], id_bytes: int) -> Reader:
    """The fallback: the group's bytes as one little-endian integer (index 0)."""
    every = {**values, **flags}
    start = min(v.bit for v in every.values()) // 8
    stop = max((v.bit + v.size + 7) // 8 for v in every.values())
    length = stop - start

    def read(report: bytes, offset: int, _from_bytes: Callable[..., int] = int.from_bytes) -> tuple[int, ...]:
        return (_from_bytes(report[offset : offset + length], "little"),)

    # a zero-size value has mask 0: always 0, as hid-core reads it
    fixes = [(0, v.bit - 8 * start, v.mask, _sign_bit(v)) for v in values.values()]
    indices = {name: 1 + k for k, name in enumerate(values)}
    flag_specs = {name: (0, v.mask << (v.bit - 8 * start)) for name, v in flags.items()}
    return Reader(_fixed(read, fixes), id_bytes + start, indices, flag_specs)
