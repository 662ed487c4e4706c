"""The pure decoder contract shared by live drivers and replay.

A live driver reads raw records (HID reports, OSC datagrams) from its device and feeds them
to a decoder; ``replay:`` feeds the same decoder from a recording, so both paths decode
identically. Decoders hold no sockets, files or clocks: time comes in as ``t``.
"""

from __future__ import annotations

from typing import Protocol

from fwd.model import Frame

#: contacts a decoder keeps per frame and device; more is a broken or hostile sender (the
#: rest are counted as ``too_many_contacts``)
MAX_CONTACTS = 32


class RawDecoder(Protocol):
    def feed(self, t: float, data: bytes) -> list[Frame]:
        """Decode one raw record received at ``t``; return the frames it completes.

        Malformed data raises a :class:`fwd.errors.ParseError` subclass; the caller counts
        it and carries on (the decoder's state must stay usable).
        """
        ...

    def tick(self, t: float) -> list[Frame]:
        """Time ``t`` has passed with no data: return frames for contacts released by timeout."""
        ...

    def discards(self) -> dict[str, int]:
        """What was thrown away that was not malformed (malformed records raise), by
        reason; only the reasons that happened. The driver's stats publish it."""
        ...
