"""Malformed input is counted by kind and never breaks the decoder or the driver."""

from __future__ import annotations

import random
import socket
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_tuio_wire import bundle, message, tuio1_frame

from fwd.drivers.registry import open_driver
from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio.osc import TuioDatagramError
from fwd.errors import DatagramError, ParseError
from fwd.model import Frame

GOOD = tuio1_frame(1, {1: (0.5, 0.5)}, source="tracker")


def nested(depth: int, inner: bytes) -> bytes:
    for _ in range(depth):
        inner = bundle(inner)
    return inner


def with_type_tags(tags: bytes, payload: bytes) -> bytes:
    """/tuio/2Dcur with a hand-written type tag string (python-osc would not write it)."""
    return bundle(b"/tuio/2Dcur\x00" + tags + b"\x00" * (4 - len(tags) % 4) + payload)


MALFORMED: dict[str, tuple[bytes, str]] = {
    "truncated inside a message": (GOOD[:-8], "osc_truncated"),
    "truncated, not 4-aligned": (GOOD[:-3], "osc_truncated"),
    "zero element size": (GOOD[:16] + b"\x00\x00\x00\x00", "osc_framing"),
    "element size beyond the end": (GOOD[:16] + struct.pack(">i", 4096) + GOOD[20:], "osc_truncated"),
    "message cut inside its arguments": (bundle(message("/tuio/2Dcur", "fseq", 5)[:-4]), "osc_message"),
    # python-osc alone loops forever on a negative element size
    "negative element size": (GOOD[:16] + struct.pack(">i", -4) + GOOD[20:], "osc_framing"),
    "type tags without comma": (with_type_tags(b"si", b"alive\x00\x00\x00" + b"\x00\x00\x00\x01"), "osc_type_tag"),
    "unsupported type tag": (with_type_tags(b",sX", b"alive\x00\x00\x00"), "osc_type_tag"),
    "bundles 1000 deep": (nested(1000, GOOD), "osc_nesting"),
    "64 KiB element claiming more": (GOOD[:16] + struct.pack(">i", 65536) + b"\x00" * (65536 - 20), "osc_truncated"),
    "64 KiB non-TUIO message": (bundle(message("/video/frame", b"\x01" * 65400)), "tuio_not_tuio"),
    "non-TUIO OSC message": (message("/foo/bar", 1, 2.0, "x"), "tuio_not_tuio"),
    "empty bundle": (bundle(), "tuio_not_tuio"),
    "not OSC at all": (b"GET / HTTP/1.1\r\n\r\n\x00\x00", "osc_not_osc"),
    "empty datagram": (b"", "osc_empty"),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_datagram_raises_its_kind_and_decoder_stays_usable(name: str) -> None:
    data, kind = MALFORMED[name]
    decoder = TuioDecoder(100.0, 100.0)
    with pytest.raises(TuioDatagramError) as info:
        decoder.feed(0.0, data)
    assert info.value.kind == kind
    assert isinstance(info.value, DatagramError)
    assert decoder.counters[f"malformed:{kind}"] == 1
    (frame,) = decoder.feed(0.1, GOOD)
    assert [(c.x, c.y) for c in frame.contacts] == [(50.0, 50.0)]


def test_nesting_within_the_limit_is_decoded() -> None:
    (frame,) = TuioDecoder(100.0, 100.0).feed(0.0, nested(7, GOOD))
    assert len(frame.contacts) == 1


@pytest.mark.parametrize(
    "bad",
    [
        message("/tuio/2Dcur", "set", 1.5, 0.5, 0.5, 0.0, 0.0, 0.0),  # float session id
        message("/tuio/2Dcur", "set", 1, "x", 0.5),  # string coordinate
        message("/tuio/2Dcur", "set", 1),  # too short
        message("/tuio/2Dcur", 42),  # no command string
        message("/tuio/2Dcur", "alive", 1, "two"),
        message("/tuio/2Dcur", "jump", 1),  # unknown command
    ],
)
def test_bad_tuio_message_is_counted_and_rest_of_frame_used(bad: bytes) -> None:
    seen: list[ParseError] = []
    decoder = TuioDecoder(100.0, 100.0, on_error=seen.append)
    address = "/tuio/2Dcur"
    data = bundle(
        message(address, "alive", 1),
        bad,
        message(address, "set", 1, 0.25, 0.5, 0.0, 0.0, 0.0),
        message(address, "fseq", 3),
    )
    (frame,) = decoder.feed(0.0, data)
    assert [(c.x, c.y) for c in frame.contacts] == [(25.0, 50.0)]
    assert len(seen) == 1 and seen[0].kind in ("tuio_args", "tuio_command")
    assert sum(v for k, v in decoder.counters.items() if k.startswith("malformed:")) == 1


def test_every_truncation_of_a_valid_bundle_is_handled() -> None:
    decoder = TuioDecoder(100.0, 100.0)
    data = tuio1_frame(9, {1: (0.1, 0.2), 2: (0.3, 0.4)}, source="tracker@127.0.0.1")
    for cut in range(len(data)):
        try:
            decoder.feed(cut * 0.001, data[:cut])
        except ParseError:
            pass
    frames = decoder.feed(10.0, tuio1_frame(10, {1: (0.1, 0.2)}, source="tracker@127.0.0.1"))
    assert [len(f.contacts) for f in frames][-1] == 1


def test_random_bytes_only_ever_raise_parse_errors() -> None:
    rng = random.Random(4)
    decoder = TuioDecoder(100.0, 100.0)
    for i in range(2000):
        size = rng.choice([4, 8, 16, 20, 64, 256])
        prefix = rng.choice([b"", b"#bundle\x00", b"/tuio/2Dcur\x00"])
        data = prefix + rng.randbytes(size)
        try:
            decoder.feed(i * 0.001, data[: len(data) // 4 * 4])
        except ParseError:
            pass


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.integers(min_value=0, max_value=len(GOOD)))
def test_mutated_bundles_only_ever_raise_parse_errors(noise: bytes, at: int) -> None:
    data = GOOD[:at] + noise + GOOD[at:]
    try:
        frames = TuioDecoder(100.0, 100.0).feed(0.0, data)
    except ParseError:
        return
    assert all(isinstance(f, Frame) for f in frames)


def test_live_driver_counts_malformed_datagrams_and_keeps_decoding() -> None:
    driver = open_driver("tuio:udp://127.0.0.1:0?width_mm=100&height_mm=100")
    records: list[tuple[str, bytes]] = []
    driver.raw_sink = lambda t, kind, data: records.append((kind, data))
    with driver, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        bad = [MALFORMED[name][0] for name in sorted(MALFORMED) if len(MALFORMED[name][0]) <= 65507]
        bad.append(bundle(message("/video/frame", b"\x01" * (65507 - 64))))  # largest UDP datagram
        for index, data in enumerate(bad):
            sender.sendto(data, driver.address)
            sender.sendto(tuio1_frame(index + 1, {1: (0.5, 0.01 * index)}, source="tracker"), driver.address)
        frames = [driver.read(2.0) for _ in bad]
    assert all(f is not None for f in frames)
    assert [round(f.contacts[0].y, 2) for f in frames if f] == [round(i, 2) for i in range(len(bad))]
    sent_bad_kinds = {MALFORMED[n][1] for n in MALFORMED if len(MALFORMED[n][0]) <= 65507}
    assert sent_bad_kinds <= set(driver.stats.parse_errors)
    assert sum(driver.stats.parse_errors.values()) == len(bad)
    assert driver.stats.reports == 2 * len(bad) == len(records)
    assert all(kind == "osc" for kind, _ in records)
    assert driver.stats.last_error
