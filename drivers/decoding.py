"""The pure decoder contract shared by live drivers and replay.

A live driver reads raw records (HID reports, OSC datagrams) from its device and feeds them
to a decoder; ``replay:`` feeds the same decoder from a recording, so both paths decode
identically. Decoders hold no sockets, files or clocks: time comes in as ``t``.
"""

from __future__ import annotations

from typing import Protocol

from fwd.model import Frame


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
