"""OSC 1.0 encoding at the struct level: messages, bundles and their 4-byte alignment.

python-osc's builders would do, but they re-derive type tags and re-pad every string on
every call (about 20 times slower for a VMC frame, ``bench/vmc_encode.py``); fwd's outputs
send the same addresses over and over, so the constant parts are encoded once here and
only the numbers are packed per message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

BUNDLE_PREFIX = b"#bundle\x00"
#: the OSC time tag meaning "immediately" (seconds 0, fraction 1)
IMMEDIATELY = struct.pack(">Q", 1)
_INT = struct.Struct(">i")
_FLOAT = struct.Struct(">f")

Argument = int | float | str | bool


def osc_string(text: str) -> bytes:
    """UTF-8, NUL-terminated, padded to a multiple of 4 bytes."""
    raw = text.encode("utf-8")
    return raw + b"\x00" * (4 - len(raw) % 4)


def type_tags(args: Sequence[Argument]) -> str:
    tags = [","]
    for arg in args:
        if isinstance(arg, bool):
            tags.append("T" if arg else "F")
        elif isinstance(arg, int):
            tags.append("i")
        elif isinstance(arg, float):
            tags.append("f")
        elif isinstance(arg, str):
            tags.append("s")
        else:
            raise TypeError(f"OSC argument of type {type(arg).__name__} is not supported: {arg!r}")
    return "".join(tags)


def message(address: str, *args: Argument) -> bytes:
    """One OSC message: ``int`` as int32, ``float`` as float32, ``str``, ``bool`` as T/F."""
    parts = [osc_string(address), osc_string(type_tags(args))]
    for arg in args:
        if isinstance(arg, bool):
            continue  # T and F carry no data
        if isinstance(arg, int):
            parts.append(_INT.pack(arg))
        elif isinstance(arg, float):
            parts.append(_FLOAT.pack(arg))
        else:
            parts.append(osc_string(arg))
    return b"".join(parts)


def bundle(elements: Sequence[bytes], time_tag: bytes = IMMEDIATELY) -> bytes:
    """A bundle of encoded messages (or bundles), each preceded by its size."""
    parts = [BUNDLE_PREFIX, time_tag]
    for element in elements:
        parts.append(_INT.pack(len(element)))
        parts.append(element)
    return b"".join(parts)
