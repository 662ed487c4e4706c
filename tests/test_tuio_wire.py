"""TUIO wire builders shared by the tuio test modules, and tests of TCP stream framing.

Builders use python-osc's message builder, so the bytes come from a foreign encoder.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence

import pytest
from pythonosc.osc_message_builder import OscMessageBuilder

from fwd.drivers.tuio.osc import TuioDatagramError
from fwd.drivers.tuio.stream import FIRST_CONTACT_ID
from fwd.drivers.tuio.transport import LengthPrefixedStream, frame_tcp_packet
from fwd.model import Frame

IMMEDIATELY = 1


def message(address: str, *args: object) -> bytes:
    builder = OscMessageBuilder(address=address)
    for arg in args:
        if isinstance(arg, tuple):  # (value, type tag) for explicit typing
            builder.add_arg(arg[0], arg[1])
        else:
            builder.add_arg(arg)
    return builder.build().dgram


def bundle(*contents: bytes, time_tag: int = IMMEDIATELY) -> bytes:
    body = b"".join(struct.pack(">i", len(c)) + c for c in contents)
    return b"#bundle\x00" + struct.pack(">Q", time_tag) + body


def tuio1_frame(
    fseq: int,
    cursors: Mapping[int, tuple[float, float]],
    *,
    alive: Sequence[int] | None = None,
    source: str | None = None,
    profile: str = "2Dcur",
) -> bytes:
    """A TUIO 1.1 cursor bundle: [source] alive set... fseq (velocities zero)."""
    address = f"/tuio/{profile}"
    parts = [message(address, "source", source)] if source else []
    parts.append(message(address, "alive", *(alive if alive is not None else cursors)))
    for session, (x, y) in cursors.items():
        parts.append(message(address, "set", session, float(x), float(y), 0.0, 0.0, 0.0))
    parts.append(message(address, "fseq", fseq))
    return bundle(*parts)


def blob_set(session: int, x: float, y: float, angle: float, width: float, height: float) -> bytes:
    return message(
        "/tuio/2Dblb", "set", session, x, y, angle, width, height, width * height, 0.0, 0.0, 0.0, 0.0, 0.0
    )


def tuio2_frame(
    frame_id: int,
    pointers: Mapping[int, tuple[float, float]],
    *,
    alive: Sequence[int] | None = None,
    source: str = "tracker2",
    sender_time: float | None = None,
    press: float = 0.5,
    radius: float = 0.01,
    extra: Iterable[bytes] = (),
) -> bytes:
    """A TUIO 2.0 bundle: frm, ptr..., extra..., alv. ``sender_time`` in NTP seconds."""
    tag = IMMEDIATELY if sender_time is None else int(sender_time * 2**32)
    frm = _frm(frame_id, tag, source)
    ptrs = [
        message("/tuio2/ptr", s, 0, s, float(x), float(y), 0.0, 0.0, radius, press, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s, (x, y) in pointers.items()
    ]
    alv = message("/tuio2/alv", *(alive if alive is not None else pointers))
    return bundle(frm, *ptrs, *extra, alv)


def _frm(frame_id: int, tag: int, source: str) -> bytes:
    # python-osc's builder has no time-tag argument type: write ",itis" by hand
    def padded(text: bytes) -> bytes:
        return text + b"\x00" * (4 - len(text) % 4)

    return (
        padded(b"/tuio2/frm")
        + padded(b",itis")
        + struct.pack(">iQi", frame_id, tag, (1920 << 16) | 1080)
        + padded(source.encode())
    )


def touches(frames: Iterable[Frame]) -> tuple[dict[tuple[str, int], list[tuple[float, float, float]]], list[str]]:
    """Frames -> {(device, contact number): [(t, x, y)...]} and the down/up event order; a
    contact's number is its id counted from its source's first (0 for the first contact)."""
    samples: dict[tuple[str, int], list[tuple[float, float, float]]] = {}
    order: list[str] = []
    live: dict[str, set[int]] = {}
    for frame in frames:
        now = {c.id - FIRST_CONTACT_ID for c in frame.contacts}
        before = live.get(frame.device, set())
        order += [f"up{i}" for i in sorted(before - now)]
        order += [f"down{i}" for i in sorted(now - before)]
        live[frame.device] = now
        for c in frame.contacts:
            samples.setdefault((frame.device, c.id - FIRST_CONTACT_ID), []).append((c.t, c.x, c.y))
    return samples, order


# -- TCP framing ------------------------------------------------------------------------
def test_stream_reassembles_packets_split_at_any_byte() -> None:
    packets = [tuio1_frame(i, {1: (0.1 * i, 0.5)}) for i in range(5)]
    wire = b"".join(frame_tcp_packet(p) for p in packets)
    for chunk_size in (1, 3, 7, 64, len(wire)):
        stream = LengthPrefixedStream()
        received: list[bytes] = []
        for start in range(0, len(wire), chunk_size):
            received += stream.feed(wire[start : start + chunk_size])
        assert received == packets
        assert stream.pending_bytes == 0


def test_stream_skips_empty_packets_and_keeps_partial_tail() -> None:
    stream = LengthPrefixedStream()
    packet = tuio1_frame(1, {})
    out = stream.feed(frame_tcp_packet(b"") + frame_tcp_packet(packet) + frame_tcp_packet(packet)[:6])
    assert out == [packet]
    assert stream.pending_bytes == 6


@pytest.mark.parametrize("length", [-1, (1 << 20) + 4])
def test_stream_rejects_impossible_length_prefix(length: int) -> None:
    stream = LengthPrefixedStream()
    with pytest.raises(TuioDatagramError) as info:
        stream.feed(struct.pack(">i", length) + b"\x00" * 8)
    assert info.value.kind == "tcp_framing"
    assert stream.pending_bytes == 0
    assert stream.feed(frame_tcp_packet(b"/ok\x00")) == [b"/ok\x00"]
