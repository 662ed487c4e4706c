"""A steady source's frames read by compiled code (drivers/tuio/steady.py) are what Python makes of them."""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_tuio_wire import blob_set, bundle, message, tuio1_frame, tuio2_frame

from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio import steady as steady_module
from fwd.drivers.tuio.decoder import DEFAULT_SOURCE, device_id
from fwd.errors import ParseError
from fwd.model import Frame

pytestmark = pytest.mark.skipif(not steady_module.AVAILABLE, reason="the compiled steady reader "
                                "(drivers/tuio/_steadyframe.c) is not built here: `pip install -e .` builds it")

WIDTH, HEIGHT = 1000.0, 500.0
CURSOR = "/tuio/2Dcur"


def frame_key(frame: Frame) -> tuple:
    """Everything a frame says, floats by their repr (so NaN equals NaN and -0.0 is not 0.0)."""
    return (repr(frame.t), frame.device, tuple(
        (c.id, repr(c.t), repr(c.x), repr(c.y), repr(c.major), repr(c.minor), repr(c.angle), repr(c.pressure),
         c.confidence, c.kind) for c in frame.contacts))


def run(events: list[tuple], accelerate: bool, **settings: object) -> tuple[list, dict, int, int]:
    """Feeds, ticks and renames through one decoder: what came out, at each step, and its counters."""
    decoder = TuioDecoder(WIDTH, HEIGHT, accelerate=accelerate, **settings)  # type: ignore[arg-type]
    said: list = []
    for event in events:
        kind, t, value = event
        if kind == "feed":
            try:
                frames = decoder.feed(t, value)
            except ParseError as error:
                said.append(("refused", str(error)))
                continue
        elif kind == "tick":
            frames = decoder.tick(t)
        else:
            said.append(("renamed", decoder.rename(*value)))
            continue
        said.append([frame_key(f) for f in frames])
        said.append(repr(decoder.next_release()))
    return said, dict(decoder.counters), decoder.layout_reads, decoder.steady_reads


def same_either_way(events: list[tuple], **settings: object) -> int:
    """Asserts both decoders say the same; how many frames the compiled reader read."""
    compiled, python = run(events, True, **settings), run(events, False, **settings)
    assert compiled[:3] == python[:3]
    assert python[3] == 0
    return compiled[3]


class Table:
    """A TUIO 1.1 sender whose fingers wander, land and lift, and whose datagrams go astray."""

    def __init__(self, rng: random.Random, source: str | None) -> None:
        self.rng, self.source = rng, source
        self.fseq, self.next_session = 0, 1
        self.cursors: dict[int, tuple[float, float]] = {}
        for _ in range(rng.randint(1, 4)):
            self.land()

    def land(self) -> None:
        self.cursors[self.next_session] = (self.rng.random(), self.rng.random())
        self.next_session += 1

    def frame(self) -> bytes:
        rng = self.rng
        self.fseq += 1
        roll = rng.random()
        if roll < 0.03 and len(self.cursors) < 12:
            self.land()
        elif roll < 0.06 and len(self.cursors) > 1:
            del self.cursors[rng.choice(list(self.cursors))]
        for session, (x, y) in self.cursors.items():
            if rng.random() < 0.8:
                self.cursors[session] = (min(1.0, max(0.0, x + rng.uniform(-0.02, 0.02))),
                                         min(1.0, max(0.0, y + rng.uniform(-0.02, 0.02))))
        cursors, alive, fseq = dict(self.cursors), None, self.fseq
        roll = rng.random()
        if roll < 0.02:
            fseq = self.fseq - rng.randint(1, 3)  # late
        elif roll < 0.03:
            fseq = -1  # TUIO's "redundant"
        elif roll < 0.035:
            self.fseq = fseq = rng.randint(0, 5)  # a restart
        elif roll < 0.05:
            session = rng.choice(list(cursors))
            cursors[session] = (rng.choice((-0.1, 1.5, float("nan"))), 0.5)  # repaired by the full reader
        elif roll < 0.06:
            cursors = dict(reversed(list(cursors.items())))  # the same sessions, set in another order
        elif roll < 0.07:
            alive = [*cursors, 99]  # a session alive without a set
        elif roll < 0.08:
            data = bytearray(tuio1_frame(fseq, cursors, source=self.source))
            at = rng.randrange(len(data))
            data[at] ^= 1 << rng.randrange(8)
            return bytes(data)
        return tuio1_frame(fseq, cursors, alive=alive, source=self.source)


def scenario(seed: int, length: int = 1500) -> Iterator[tuple]:
    rng = random.Random(seed)
    tables = [Table(rng, source) for source in ("left@10.0.0.1", "right@10.0.0.2", None)[: rng.randint(1, 3)]]
    t = 0.0
    for _ in range(length):
        t += rng.choice((1 / 240, 1 / 60, 1 / 60, 0.0)) if rng.random() > 0.01 else rng.uniform(0.5, 2.5)
        table = rng.choice(tables)
        roll = rng.random()
        if roll < 0.01:
            yield "tick", t, None
        elif roll < 0.012:
            yield "rename", t, (device_id("tuio", table.source or DEFAULT_SOURCE), f"named-{rng.randint(0, 9)}")
        elif roll < 0.02:  # a blob shapes a cursor of the same source
            session = rng.choice(list(table.cursors))
            yield "feed", t, bundle(message(CURSOR, "source", table.source or "x"), message("/tuio/2Dblb", "alive", session),
                                    blob_set(session, 0.5, 0.5, 0.1, 0.02, 0.01), message("/tuio/2Dblb", "fseq", -1))
        elif roll < 0.025:
            yield "feed", t, tuio2_frame(rng.randint(1, 1000), {1: (rng.random(), rng.random())})
        else:
            yield "feed", t, table.frame()


@pytest.mark.parametrize("seed", range(12))
def test_random_tables_decode_alike_with_and_without_the_compiled_reader(seed: int) -> None:
    events = list(scenario(seed))
    assert same_either_way(events) > 300  # most frames are steady


@pytest.mark.parametrize("settings", [{"flip_x": True}, {"flip_y": True, "release_timeout": 0.25},
                                      {"source_filter": "left"}])
def test_settings_decode_alike_with_and_without_the_compiled_reader(settings: dict) -> None:
    events = list(scenario(100 + len(settings), 800))
    assert same_either_way(events, **settings) > 100


def test_steady_frames_are_read_by_the_compiled_reader_until_a_finger_lands() -> None:
    def walk(fseq: int, cursors: int, y: float) -> bytes:
        return tuio1_frame(fseq, {s: (0.05 + 0.09 * (s - 1), y) for s in range(1, cursors + 1)}, source="walker")

    stream = [walk(k, 10, 0.1 + k / 100) for k in range(1, 11)] + [walk(k, 11, 0.5) for k in range(11, 16)]
    events = [("feed", k / 60, data) for k, data in enumerate(stream)]
    # each layout: the first read in full, the next by the layout (then steady), the rest compiled
    assert same_either_way(events) == 8 + 3
    said = run(events, True)[0]
    assert [round(float(x), 3) for _, _, x, *_ in said[18][0][2]] == [round(50.0 + 90.0 * k, 3) for k in range(10)]


def test_a_source_silent_for_its_release_timeout_is_released_before_its_next_frame() -> None:
    frames = [tuio1_frame(k, {1: (0.5, 0.1 * k), 2: (0.2, 0.2)}, source="s") for k in range(1, 6)]
    events = [("feed", 0.1 * k, data) for k, data in enumerate(frames[:4])] + [("feed", 5.0, frames[4])]
    said, counters, _, steady_reads = run(events, True)
    assert steady_reads == 2 and counters["timeout_releases"] == 1
    assert [len(key[2]) for key in said[-2]] == [0, 2]  # released, then down again under new ids
    assert [c[0] for c in said[-2][1][2]] == [3, 4]
    assert same_either_way(events) == 2


def test_late_and_restarted_frames_are_judged_in_python() -> None:
    fseqs = [1, 2, 3, 4, 5, 3, 6, 7, 1000, 1, 2, 3, -1, -1, 4]
    events = [("feed", k / 60, tuio1_frame(f, {1: (0.5, k / 20)}, source="s")) for k, f in enumerate(fseqs)]
    said, counters, _, steady_reads = run(events, True)
    assert counters["late_frames"] == 1 and counters["restarts"] == 1
    assert steady_reads == same_either_way(events) > 5


def test_corpus_packets_decode_alike_with_and_without_the_compiled_reader(corpus: Path) -> None:
    packets = [path.read_bytes() for path in sorted((corpus / "tuio" / "packets").glob("*/*.bin"))]
    assert packets, "no TUIO packets in the corpus"
    events = [("feed", k / 60, data) for k, data in enumerate(packets + packets)]
    same_either_way(events)



@pytest.mark.parametrize("release_timeout", [10**400, "1", 0, -1.0, float("nan")])
def test_a_release_timeout_that_is_no_positive_float_is_refused(release_timeout: object) -> None:
    with pytest.raises(ValueError, match="release_timeout must be positive seconds"):
        TuioDecoder(WIDTH, HEIGHT, release_timeout=release_timeout)  # type: ignore[arg-type]
