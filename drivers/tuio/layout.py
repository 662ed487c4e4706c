"""A TUIO 1.1 cursor frame laid out as the one before it: only what changes is read.

While the same fingers stay down a tracker sends the same bundle layout frame after frame:
the same ``source`` and ``alive`` messages, one ``/tuio/2Dcur set`` per cursor, an ``fseq``.
Once the full reader (osc.py, protocol.py) has read such a frame cleanly, its layout is
kept: every byte but the time tag, the sets' session ids and values and the frame id must
come again, at the same places in a datagram of the same length. A datagram that matches
is read with one ``struct`` call into the update the full reader would make of it; any
other (a finger landed or lifted, a value the full reader would repair) goes to the full
reader, which may learn its layout in turn.

Every read returns the layout's own update, its samples and frame id written over: the
decoder applies an update before it reads the next datagram, and the stream copies what it
needs.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from fwd.drivers.tuio.osc import BUNDLE_HEADER, BUNDLE_PREFIX, OscDatagram
from fwd.drivers.tuio.protocol import CURSOR_ADDRESS, FrameUpdate, Sample

_INT32 = struct.Struct(">i")


def _osc_string(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return raw + b"\x00" * (-len(raw) % 4)


#: a 2Dcur ``set s x y X Y m`` up to its arguments, and the size of those
SET_HEAD = _osc_string(CURSOR_ADDRESS) + _osc_string(",sifffff") + _osc_string("set")
SET_ARGS = 24
#: ``fseq f_id`` up to its argument
FSEQ_HEAD = _osc_string(CURSOR_ADDRESS) + _osc_string(",si") + _osc_string("fseq")
#: commands that may come before the sets: the frame's source and its alive list
LEADING = ("source", "alive")
#: how one set's arguments are read: session id, x, y; the velocities and acceleration
#: (X, Y, m) are skipped, as the full reader's update leaves them out too
_SET_VALUES = "iff12x"


class FrameLayout:
    """The layout of one clean TUIO 1.1 cursor frame; :meth:`read` a datagram laid out alike."""

    def __init__(self, length: int, fixed: Sequence[tuple[int, bytes]], values: str, learned: FrameUpdate,
                 set_offsets: Sequence[int], fseq_offset: int) -> None:
        self.length = length
        #: (offset, bytes) that must be the same in every datagram of this layout
        self.fixed = tuple(fixed)
        #: the same read in one call, each part as bytes: one comparison of the tuple it
        #: makes checks them all (memcmp each, where a pattern would step through every byte)
        self._fixed_parts = _fixed_parts(self.fixed)
        self._fixed_bytes = tuple(chunk for _, chunk in self.fixed)
        #: from the end of the bundle header: fixed bytes skipped, sets' values and the frame id read
        self.values = struct.Struct(">" + values)
        #: where each set's arguments begin (session id, x, y, as ``_SET_VALUES`` reads them), and the frame id
        self.set_offsets = tuple(set_offsets)
        self.fseq_offset = fseq_offset
        self.cursors = cursors = len(self.set_offsets)
        # the sets repeat no session (see learn): the duplicates counted are the alive list's
        self._update = FrameUpdate("tuio", learned.source, -1, None, dict(learned.alive), {"cursor": {}, "blob": {}},
                                   0, learned.duplicate_ids, 0)
        self._samples = [Sample(0.0, 0.0) for _ in range(cursors)]

    def read(self, data: bytes) -> FrameUpdate | None:
        """The update of ``data`` if it has this layout and nothing the full reader would repair."""
        if len(data) != self.length or self._fixed_parts.unpack_from(data) != self._fixed_bytes:
            return None  # another length, or other fixed bytes
        values = self.values.unpack_from(data, BUNDLE_HEADER)
        update = self._update
        cursors = update.samples["cursor"]
        cursors.clear()
        k = 0
        for sample in self._samples:
            x, y = values[k + 1], values[k + 2]
            if not (0.0 <= x <= 1.0 and 0.0 <= y <= 1.0):
                return None  # the full reader counts and clamps it
            sample.x, sample.y = x, y
            cursors[values[k]] = sample
            k += 3
        if len(cursors) != self.cursors:
            return None  # a session set twice: the full reader counts it
        update.fseq = values[-1]
        return update


def learn(data: bytes, datagram: OscDatagram, updates: Sequence[FrameUpdate], issues: Sequence[object]) -> FrameLayout | None:
    """The layout of ``data`` if the full reader found in it one clean TUIO 1.1 cursor frame
    (``datagram`` and ``updates`` are what it made of ``data``): a bundle, not nested, of
    source / alive messages, then one 2Dcur set per cursor, then the fseq."""
    if issues or len(updates) != 1 or datagram.nesting or not data.startswith(BUNDLE_PREFIX):
        return None
    update = updates[0]
    if update.protocol != "tuio" or update.ignored or update.out_of_range or update.samples["blob"]:
        return None
    elements = _elements(data)
    if elements is None or len(elements) != len(datagram.messages):
        return None
    commands = [item.args[0] if item.address == CURSOR_ADDRESS and item.args else None for item in datagram.messages]
    sets = commands.count("set")
    leading = len(commands) - sets - 1
    if not (sets and commands[-1] == "fseq" and all(c in LEADING for c in commands[:leading])
            and commands[leading:-1] == ["set"] * sets and sets == len(update.samples["cursor"])):
        return None
    fixed: list[tuple[int, bytes]] = [(0, BUNDLE_PREFIX)]
    values = ""
    set_offsets: list[int] = []
    for k, (start, stop) in enumerate(elements):
        head, read = (b"", "") if k < leading else (SET_HEAD, _SET_VALUES) if k < len(elements) - 1 else (FSEQ_HEAD, "i")
        if head and not (data.startswith(head, start) and stop - start == len(head) + struct.calcsize(">" + read)):
            return None  # other argument types than TUIO's own: the full reader's alone
        end = start + len(head) if head else stop
        fixed.append((start - 4, data[start - 4 : end]))
        values += f"{end - start + 4}x{read}"
        if head is SET_HEAD:
            set_offsets.append(end)
    return FrameLayout(len(data), fixed, values, update, set_offsets, end)


def _fixed_parts(fixed: Sequence[tuple[int, bytes]]) -> struct.Struct:
    """Reads ``fixed`` ((offset, bytes), in order, apart) as bytes objects, skipping what is between."""
    fields, end = [], 0
    for offset, chunk in fixed:
        fields.append(f"{offset - end}x{len(chunk)}s")
        end = offset + len(chunk)
    return struct.Struct(">" + "".join(fields))


def _elements(data: bytes) -> list[tuple[int, int]] | None:
    """(start, stop) of each element of the bundle ``data`` (already read without error)."""
    elements, index = [], BUNDLE_HEADER
    while index + 4 <= len(data):
        (size,) = _INT32.unpack_from(data, index)
        if size <= 0:
            return None
        elements.append((index + 4, index + 4 + size))
        index += 4 + size
    return elements if index == len(data) else None
