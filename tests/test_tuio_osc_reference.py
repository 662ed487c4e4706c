"""fwd's OSC reader against python-osc, the reference: the same messages and arguments, or
the same kind of error, on every corpus datagram and on random and mutated bundles.

The reference walks bundle framing with the hardening rules (python-osc alone loops forever
on a negative element size) and hands every message element to python-osc's ``OscMessage``.
"""

from __future__ import annotations

import random
import struct
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pythonosc.osc_message import OscMessage
from pythonosc.osc_message import ParseError as OscMessageError
from pythonosc.parsing import osc_types

from fwd.drivers.tuio.osc import MAX_NESTING, SUPPORTED_TAGS, TuioDatagramError, parse_datagram

Outcome = tuple[str, Any]  # ("ok", messages) or ("error", kind)


def reference(data: bytes) -> Outcome:
    try:
        if not data:
            return "error", "osc_empty"
        if len(data) % 4:
            return "error", "osc_truncated"
        if data.startswith(b"#bundle\x00"):
            messages: list[tuple[str, list[Any]]] = []
            _reference_bundle(data, 0, messages)
            return "ok", messages
        if data.startswith(b"/"):
            return "ok", [_reference_message(data)]
        return "error", "osc_not_osc"
    except _Refused as refused:
        return "error", refused.kind


class _Refused(Exception):
    def __init__(self, kind: str) -> None:
        self.kind = kind


def _reference_bundle(data: bytes, depth: int, out: list) -> None:
    if depth >= MAX_NESTING:
        raise _Refused("osc_nesting")
    if len(data) < 16:
        raise _Refused("osc_truncated")
    index = 16
    while index < len(data):
        if index + 4 > len(data):
            raise _Refused("osc_truncated")
        (size,) = struct.unpack_from(">i", data, index)
        index += 4
        if size <= 0 or size % 4:
            raise _Refused("osc_framing")
        if index + size > len(data):
            raise _Refused("osc_truncated")
        element = data[index : index + size]
        index += size
        if element.startswith(b"#bundle\x00"):
            _reference_bundle(element, depth + 1, out)
        elif element.startswith(b"/"):
            out.append(_reference_message(element))
        else:
            raise _Refused("osc_framing")


def _reference_message(element: bytes) -> tuple[str, list[Any]]:
    end = element.find(b"\x00")
    if end < 0:
        raise _Refused("osc_message")
    start = (end // 4 + 1) * 4
    if start < len(element):
        if element[start : start + 1] != b",":
            raise _Refused("osc_type_tag")
        stop = element.find(b"\x00", start)
        if stop < 0:
            raise _Refused("osc_type_tag")
        if set(element[start + 1 : stop].decode("ascii", errors="replace")) - SUPPORTED_TAGS:
            raise _Refused("osc_type_tag")
    try:
        message = OscMessage(element)
    except (OscMessageError, osc_types.ParseError, IndexError, ValueError):
        raise _Refused("osc_message") from None
    return message.address, message.params


def ours(data: bytes) -> Outcome:
    try:
        datagram = parse_datagram(data)
    except TuioDatagramError as error:
        return "error", error.kind
    return "ok", [(item.address, list(item.args)) for item in datagram.messages]


def comparable(value: Any) -> Any:
    """Floats by their bits (NaN equals NaN), containers element by element, types kept."""
    if isinstance(value, float):
        return "float", struct.pack(">d", value)
    if isinstance(value, (list, tuple)):
        return type(value).__name__, [comparable(v) for v in value]
    return type(value).__name__, value


def refused_negative_blob(data: bytes) -> bool:
    """python-osc reads a blob of negative size as garbage where fwd refuses it."""
    try:
        parse_datagram(data)
    except TuioDatagramError as error:
        return error.kind == "osc_message" and "blob of -" in str(error)
    return False


def assert_same(data: bytes) -> None:
    expected, got = reference(data), ours(data)
    # what python-osc says after a blob of negative size (read as garbage), "ok" or an error
    # further on, is not comparable with fwd's refusal of that blob
    if got[0] == "error" and refused_negative_blob(data):
        return
    assert comparable(got) == comparable(expected), data


def corpus_datagrams(corpus: Path) -> list[Path]:
    return sorted((corpus / "tuio").rglob("*.bin"))


def test_every_corpus_datagram_reads_as_python_osc_reads_it(corpus: Path) -> None:
    paths = corpus_datagrams(corpus)
    assert len(paths) >= 100
    for path in paths:
        data = path.read_bytes()
        expected = reference(data)
        assert expected[0] == "ok", path
        assert comparable(ours(data)) == comparable(expected), path


def test_every_corruption_of_corpus_datagrams_reads_as_python_osc_reads_it(corpus: Path) -> None:
    rng = random.Random(14)
    for path in corpus_datagrams(corpus):
        data = path.read_bytes()
        for _ in range(20):
            mutated = bytearray(data)
            for _ in range(rng.randint(1, 4)):
                mutated[rng.randrange(len(mutated))] = rng.randrange(256)
            assert_same(bytes(mutated))
        for cut in range(0, len(data), 4):
            assert_same(data[:cut])


# -- generated messages with every argument type -------------------------------------------
ATOMS = st.one_of(
    st.integers(-(2**31), 2**31 - 1).map(lambda v: ("i", v)),
    st.integers(-(2**63), 2**63 - 1).map(lambda v: ("h", v)),
    st.floats(width=32).map(lambda v: ("f", v)),
    st.floats().map(lambda v: ("d", v)),
    st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12).map(lambda v: ("s", v)),
    st.binary(min_size=1, max_size=12).map(lambda v: ("b", v)),
    st.integers(0, 2**32 - 1).map(lambda v: ("r", v)),
    st.tuples(*[st.integers(0, 255)] * 4).map(lambda v: ("m", v)),
    st.integers(0, 2**64 - 1).map(lambda v: ("t", v)),
    st.sampled_from([("T", True), ("F", False), ("N", None)]),
)
ARGS = st.lists(st.one_of(ATOMS, st.lists(ATOMS, max_size=3).map(lambda v: ("[", v))), max_size=8)
ADDRESSES = st.sampled_from(["/tuio/2Dcur", "/tuio2/ptr", "/tuio2/frm", "/x", "/été/ü"])


def osc_message(address: str, args: list[tuple[str, Any]]) -> bytes:
    """Written here (python-osc's builder has no time tag argument); python-osc only reads."""
    tags, payload = ",", b""
    for tag, value in args:
        if tag == "[":
            inner_tags, inner = _encode(value)
            tags, payload = tags + "[" + inner_tags + "]", payload + inner
        else:
            inner_tags, inner = _encode([(tag, value)])
            tags, payload = tags + inner_tags, payload + inner
    return _padded(address.encode()) + _padded(tags.encode()) + payload


def _encode(args: list[tuple[str, Any]]) -> tuple[str, bytes]:
    layouts = {"i": ">i", "h": ">q", "f": ">f", "d": ">d", "r": ">I", "t": ">Q"}
    tags, out = "", b""
    for tag, value in args:
        tags += tag
        if tag in layouts:
            out += struct.pack(layouts[tag], value)
        elif tag == "s":
            out += _padded(value.encode())
        elif tag == "b":
            out += struct.pack(">i", len(value)) + value + b"\x00" * (-len(value) % 4)
        elif tag == "m":
            out += bytes(value)
    return tags, out


def _padded(raw: bytes) -> bytes:
    return raw + b"\x00" * (4 - len(raw) % 4)


def osc_bundle(*elements: bytes) -> bytes:
    return b"#bundle\x00" + struct.pack(">Q", 1) + b"".join(struct.pack(">i", len(e)) + e for e in elements)


MESSAGES = st.builds(osc_message, ADDRESSES, ARGS)


@settings(max_examples=300, deadline=None)
@given(st.lists(MESSAGES, min_size=1, max_size=5))
def test_generated_bundles_read_as_python_osc_reads_them(messages: list[bytes]) -> None:
    data = osc_bundle(*messages)
    expected = reference(data)
    assert expected[0] == "ok"
    assert comparable(ours(data)) == comparable(expected)


@settings(max_examples=500, deadline=None)
@given(st.lists(MESSAGES, min_size=1, max_size=3), st.data())
def test_mutated_bundles_read_as_python_osc_reads_them(messages: list[bytes], data: st.DataObject) -> None:
    raw = bytearray(osc_bundle(*messages))
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(raw) - 1))
        raw[at] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw) // 4)) * 4
    assert_same(bytes(raw[: len(raw) - cut]))


def test_time_tags_and_blobs_decode_to_python_osc_values() -> None:
    data = osc_message("/x", [("t", (3_900_000_000 << 32) | (1 << 31)), ("b", b"\x01\x02\x03"), ("m", (1, 2, 3, 4))])
    ((address, (tag, blob, midi)),) = ours(data)[1]
    assert tag == (datetime(2023, 8, 2, 21, 20), 1 << 31) and blob == b"\x01\x02\x03" and midi == (1, 2, 3, 4)
    assert comparable(ours(data)) == comparable(reference(data))


def test_one_float_missing_at_the_end_reads_as_zero_like_python_osc() -> None:
    full = osc_message("/tuio/2Dcur", [("s", "set"), ("i", 1), ("f", 0.5), ("f", 0.25)])
    one_short, two_short = full[:-4], full[:-8]  # the type tags still name both floats
    assert ours(one_short) == ("ok", [("/tuio/2Dcur", ["set", 1, 0.5, 0.0])])
    assert comparable(ours(one_short)) == comparable(reference(one_short))
    assert ours(two_short) == reference(two_short) == ("error", "osc_message")


def test_negative_blob_size_is_refused() -> None:
    data = b"/x\x00\x00,b\x00\x00" + struct.pack(">i", -8) + b"\x00" * 8
    assert reference(data)[0] == "ok"  # python-osc reads something from before the blob
    assert ours(data) == ("error", "osc_message")


@pytest.mark.parametrize("tags", [b",[i", b",i]", b",[[i]"])
def test_unbalanced_arrays_are_malformed_messages(tags: bytes) -> None:
    data = b"/x\x00\x00" + tags + b"\x00" * (4 - len(tags) % 4) + b"\x00\x00\x00\x01"
    assert ours(data) == reference(data) == ("error", "osc_message")


def test_non_utf8_address_is_a_malformed_message() -> None:
    data = b"/\xff\xfe\x00,i\x00\x00\x00\x00\x00\x01"
    assert ours(data) == reference(data) == ("error", "osc_message")
