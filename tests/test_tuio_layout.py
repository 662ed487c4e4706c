"""A frame read by its layout (drivers/tuio/layout.py) is what reading it in full makes of it."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from test_tuio_wire import bundle, message, tuio1_frame

from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio import decoder as decoder_module
from fwd.drivers.tuio.layout import FrameLayout, learn
from fwd.drivers.tuio.osc import TuioDatagramError, parse_datagram
from fwd.drivers.tuio.protocol import FrameUpdate, updates_from
from fwd.errors import ParseError
from fwd.model import Frame

WIDTH, HEIGHT = 1000.0, 500.0


def walk(fseq: int, cursors: int = 10, y: float = 0.5, source: str | None = "walker@127.0.0.1") -> bytes:
    return tuio1_frame(fseq, {s: (0.05 + 0.09 * (s - 1), y) for s in range(1, cursors + 1)}, source=source)


def learned(data: bytes) -> FrameLayout:
    datagram = parse_datagram(data)
    layout = learn(data, datagram, *updates_from(datagram))
    assert layout is not None
    return layout


def in_full(data: bytes) -> FrameUpdate | None:
    """The full reader's update of ``data`` when it is one clean frame, else None."""
    try:
        updates, issues = updates_from(parse_datagram(data))
    except TuioDatagramError:
        return None
    return updates[0] if len(updates) == 1 and not issues else None


def decode(datagrams: list[bytes], monkeypatch: pytest.MonkeyPatch | None = None) -> tuple[list[Frame], dict, int]:
    """Frames and counters of a decoder fed ``datagrams``; with ``monkeypatch``, one that learns no layout."""
    if monkeypatch is not None:
        monkeypatch.setattr(decoder_module, "learn", lambda *args: None)
    decoder, frames = TuioDecoder(WIDTH, HEIGHT), []
    for k, data in enumerate(datagrams):
        try:
            frames += decoder.feed(k / 60, data)
        except ParseError:
            frames.append(Frame(k / 60, "refused", ()))
    if monkeypatch is not None:
        monkeypatch.undo()
    return frames, dict(decoder.counters), decoder.layout_reads


def test_frames_of_one_layout_are_read_by_it_until_a_finger_lands() -> None:
    stream = [walk(k, y=0.1 + k / 100) for k in range(1, 11)] + [walk(k, cursors=11) for k in range(11, 16)]
    frames, _, layout_reads = decode(stream)
    assert layout_reads == 9 + 4  # all but the first of each layout
    assert [len(f.contacts) for f in frames] == [10] * 10 + [11] * 5
    assert [round(c.y, 1) for c in frames[9].contacts] == [100.0] * 10  # y = 0.2 of 500 mm


def test_a_learned_layout_reads_only_what_the_full_reader_reads_alike() -> None:
    template = walk(1)
    layout = learned(template)
    rng = random.Random(7)
    matched = 0
    for _ in range(3000):
        data = bytearray(template)
        for _ in range(rng.choice((1, 2, 4))):
            data[rng.randrange(16, len(data))] = rng.randrange(256)
        data = bytes(data)
        read = layout.read(data)
        if read is not None:
            matched += 1
            assert read == in_full(data)
    assert matched > 300  # most single changes land in a value the layout reads


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -0.5, 1.5])
def test_a_position_the_full_reader_repairs_is_left_to_it(value: float) -> None:
    layout = learned(walk(1))
    data = tuio1_frame(2, {1: (value, 0.5), **{s: (0.05 * s, 0.5) for s in range(2, 11)}}, source="walker@127.0.0.1")
    assert len(data) == layout.length and layout.read(data) is None


def test_no_layout_is_learned_from_frames_it_could_not_read_alike() -> None:
    address = "/tuio/2Dcur"
    others = [
        tuio1_frame(1, {1: (0.5, 0.5), 2: (0.5, 0.5)}, alive=[1, 2, 2], source="s"),  # alive duplicates: fine
        bundle(message(address, "alive", 1), message(address, "set", 1, 0.5, 0.5, 0.0, 0.0, 0.0),
               message("/tuio/2Dobj", "alive"), message(address, "fseq", 3)),  # another profile
        bundle(message(address, "alive", 1), message(address, "set", 1, 0.5, 0.5, 0.0, 0.0),  # short set
               message(address, "fseq", 4)),
        bundle(message(address, "alive", 1), message(address, "set", 1, 2.0, 0.5, 0.0, 0.0, 0.0),
               message(address, "fseq", 5)),  # out of range: repaired
        bundle(message(address, "alive", 1), message(address, "fseq", 6)),  # no set
        bundle(bundle(message(address, "alive", 1), message(address, "set", 1, 0.5, 0.5, 0.0, 0.0, 0.0),
                      message(address, "fseq", 7))),  # nested
    ]
    verdicts = []
    for data in others:
        datagram = parse_datagram(data)
        verdicts.append(learn(data, datagram, *updates_from(datagram)) is not None)
    assert verdicts == [True, False, False, False, False, False]


def test_decoding_with_layouts_equals_decoding_in_full(corpus: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    datagrams = [path.read_bytes() for path in sorted((corpus / "tuio" / "packets").glob("*/*.bin"))]
    rng = random.Random(11)
    walked = [walk(k, cursors=2 + k // 40, y=rng.random()) for k in range(200)]
    mutated = []
    for k in range(600):  # each after an unchanged frame of its layout, so the layout is there to match
        data = walked[k % len(walked)]
        raw = bytearray(data)
        for _ in range(rng.choice((1, 1, 2, 3))):
            at = rng.randrange(len(raw))
            raw[at] = raw[at] ^ (1 << rng.randrange(8)) if rng.random() < 0.7 else rng.randrange(256)
        mutated += [data, bytes(raw)]
    stream = datagrams + walked + mutated
    with_layouts = decode(stream)
    assert with_layouts[2] > 600
    assert decode(stream, monkeypatch)[:2] == with_layouts[:2]
