"""Adversarial streams for the compiled steady reader (drivers/tuio/_steadyframe.c): whatever
a sender and the caller do, a decoder with it says what the Python path says, step by step.

Each step's output (frames, floats by repr), ``next_release()``, the counters and
``layout_reads`` are compared, so a divergence is caught where it starts. The streams aim at
what the compiled reader decides on its own: the fixed bytes of a layout, session ids in
order, positions at the unit square's edges, frame ids at the int32 limits and going back,
the release timeout met exactly, time going back or given as an int, huge and infinite
times, datagrams of the same length from other sources, renames, more sources than the
decoder keeps, more layouts than it keeps, and data that is not ``bytes``.
"""

from __future__ import annotations

import math
import random
import struct
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_tuio_wire import blob_set, bundle, message, tuio1_frame, tuio2_frame

from fwd.drivers.decoding import MAX_CONTACTS
from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio import steady as steady_module
from fwd.drivers.tuio.decoder import DEFAULT_SOURCE, MAX_LAYOUTS, MAX_SOURCES, device_id
from fwd.model import Frame

pytestmark = pytest.mark.skipif(not steady_module.AVAILABLE, reason="the compiled steady reader "
                                "(drivers/tuio/_steadyframe.c) is not built here: `pip install -e .` builds it")

WIDTH, HEIGHT = 1000.0, 500.0
#: a power of two, so that times stepped by it and its fractions meet it exactly
TIMEOUT = 0.25
CURSOR = "/tuio/2Dcur"
INT32_MAX, INT32_MIN = 2**31 - 1, -(2**31)
#: float32 positions at and just past the unit square's edges, a subnormal, and non-finite ones
EDGE_POSITIONS = (0.0, -0.0, 1.0, 5e-45, 0.99999994, 1.0000001, -1e-45, math.nan, math.inf, -math.inf)
#: sources of the same length (so their datagrams are too), none, and the default by name
SOURCES = ("aa@10.0.0.1", "bb@10.0.0.1", None, "default", "cc@10.0.0.2")

Event = tuple[str, object, object]


def frame_key(frame: Frame) -> tuple:
    """Everything a frame says, floats by repr (NaN equals NaN, -0.0 is not 0.0, 1 is not 1.0)."""
    return (repr(frame.t), frame.device, tuple(
        (c.id, repr(c.t), repr(c.x), repr(c.y), repr(c.major), repr(c.minor), repr(c.angle), repr(c.pressure),
         c.confidence, c.kind) for c in frame.contacts))


def trace(events: list[Event], accelerate: bool, **options: object) -> tuple[list, int]:
    """What one decoder says after each event; and how many frames its compiled reader read."""
    decoder = TuioDecoder(WIDTH, HEIGHT, accelerate=accelerate, **options)  # type: ignore[arg-type]
    said: list = []
    for kind, t, value in events:
        try:
            if kind == "feed":
                out: object = [frame_key(f) for f in decoder.feed(t, value)]  # type: ignore[arg-type]
            elif kind == "tick":
                out = [frame_key(f) for f in decoder.tick(t)]  # type: ignore[arg-type]
            else:
                out = decoder.rename(*value)  # type: ignore[misc]
        except Exception as error:  # noqa: BLE001 - both paths must refuse alike
            out = ("raised", type(error).__name__, str(error))
        said.append((kind, out, repr(decoder.next_release()), dict(decoder.counters), decoder.layout_reads))
    return said, decoder.steady_reads


def assert_alike(events: list[Event], **options: object) -> int:
    """Asserts the compiled reader changes nothing that is said; how many frames it read."""
    compiled, steady_reads = trace(events, True, **options)
    python, none = trace(events, False, **options)
    assert none == 0
    for step, (ours, reference) in enumerate(zip(compiled, python)):
        assert ours == reference, f"step {step} ({events[step][0]} at t={events[step][1]!r}) differs"
    assert len(compiled) == len(python)
    return steady_reads


def as_buffer(data: bytes, kind: int) -> bytes:
    """``data`` as bytes, a bytearray or a memoryview: the decoder takes any of them."""
    return data if kind == 0 else bytearray(data) if kind == 1 else memoryview(data)  # type: ignore[return-value]


class Sender:
    """A TUIO 1.1 tracker whose frames go wrong in the ways the compiled reader must notice."""

    def __init__(self, rng: random.Random, source: str | None, first_session: int = 1) -> None:
        self.rng, self.source = rng, source
        self.fseq, self.next_session = rng.choice((0, 1, INT32_MAX - 40, -50)), first_session
        self.cursors: dict[int, tuple[float, float]] = {}
        for _ in range(rng.randint(1, 3)):
            self.land()

    def land(self) -> None:
        self.cursors[self.next_session] = (self.rng.random(), self.rng.random())
        self.next_session += self.rng.choice((1, 1, 1, 2**31 - 10))  # and ids near int32's limit
        if self.next_session > INT32_MAX:
            self.next_session = INT32_MIN + self.rng.randint(0, 5)

    def frame_id(self) -> int:
        rng, roll = self.rng, self.rng.random()
        if roll < 0.80:
            self.fseq = min(INT32_MAX, self.fseq + 1)
            return self.fseq
        if roll < 0.84:
            return self.fseq  # the same again
        if roll < 0.88:
            return self.fseq - rng.randint(1, 3)  # late
        if roll < 0.91:
            return rng.choice((-1, -2, INT32_MIN))  # negative: no order
        if roll < 0.94:
            self.fseq = rng.choice((INT32_MAX, INT32_MAX - 1, 0))  # a jump to a limit, or a restart
            return self.fseq
        if roll < 0.97:
            self.fseq += rng.randint(2, 200)
            return min(INT32_MAX, self.fseq)
        return self.fseq - rng.randint(101, 300)  # far back: a restart

    def frame(self) -> bytes:
        rng, roll = self.rng, self.rng.random()
        if roll < 0.03 and len(self.cursors) < 8:
            self.land()
        elif roll < 0.06 and len(self.cursors) > 1:
            del self.cursors[rng.choice(list(self.cursors))]
        for session in self.cursors:
            if rng.random() < 0.7:
                self.cursors[session] = (rng.random(), rng.random())
        cursors, alive = dict(self.cursors), None
        roll = rng.random()
        if roll < 0.05:  # a position at an edge, past it, or not a number
            session = rng.choice(list(cursors))
            x, y = cursors[session]
            edge = rng.choice(EDGE_POSITIONS)
            cursors[session] = (edge, y) if rng.random() < 0.5 else (x, edge)
        elif roll < 0.08:
            cursors = dict(reversed(list(cursors.items())))  # the same sessions, set in another order
        elif roll < 0.10:
            alive = [*cursors, *list(cursors)[:1]]  # an id twice in the alive list
        elif roll < 0.12:
            alive = [*cursors, 77]  # a session alive without a set
        elif roll < 0.13 and len(cursors) > 1:  # a set for another session than the alive list's
            first = next(iter(cursors))
            alive = list(cursors)
            cursors[first + 1000] = cursors.pop(first)
        data = tuio1_frame(self.frame_id(), cursors, alive=alive, source=self.source)
        if rng.random() < 0.02:  # a bit flipped anywhere
            flipped = bytearray(data)
            flipped[rng.randrange(len(flipped))] ^= 1 << rng.randrange(8)
            data = bytes(flipped)
        return data


class Clock:
    """The caller's time: mostly on, sometimes back, the release timeout met exactly, as an
    int, huge, or infinite."""

    def __init__(self, rng: random.Random) -> None:
        self.rng, self.t = rng, 0.0

    def next(self) -> object:
        rng, roll = self.rng, self.rng.random()
        if roll < 0.70:
            self.t += rng.choice((0.0, 1 / 64, 1 / 64, 1 / 32))
        elif roll < 0.78:
            self.t += rng.choice((TIMEOUT, TIMEOUT - 1 / 64, TIMEOUT + 1 / 64, 2 * TIMEOUT))
        elif roll < 0.86:
            self.t -= rng.choice((1 / 64, TIMEOUT, 3.0))  # back
        elif roll < 0.92:
            return int(self.t)  # an int, as the caller may give
        elif roll < 0.95:
            self.t = rng.choice((1e300, -1e300, 2.0**53, -(2.0**53), 1e-300, 0.0))  # a clock far off, or reset
        elif roll < 0.97:
            return rng.choice((math.inf, -math.inf, math.nan))
        return self.t


def adversarial(seed: int, length: int, sources: tuple[str | None, ...] = SOURCES) -> Iterator[Event]:
    rng = random.Random(seed)
    senders = [Sender(rng, source, 1 + 100 * k) for k, source in enumerate(sources[: rng.randint(2, len(sources))])]
    clock = Clock(rng)
    for _ in range(length):
        t, sender, roll = clock.next(), rng.choice(senders), rng.random()
        if roll < 0.03:
            yield "tick", t, None
        elif roll < 0.05:
            yield "rename", t, (device_id("tuio", sender.source or DEFAULT_SOURCE), f"named-{rng.randint(0, 99)}")
        elif roll < 0.06:  # a blob shapes a cursor: the stream is no longer steady
            session = rng.choice(list(sender.cursors))
            yield "feed", t, bundle(message(CURSOR, "source", sender.source or DEFAULT_SOURCE),
                                    message("/tuio/2Dblb", "alive", session),
                                    blob_set(session, 0.5, 0.5, 0.1, 0.02, 0.01),
                                    message("/tuio/2Dblb", "fseq", -1))
        elif roll < 0.07:
            yield "feed", t, tuio2_frame(rng.randint(1, 1000), {1: (rng.random(), rng.random())})
        else:
            yield "feed", t, as_buffer(sender.frame(), 0 if rng.random() < 0.9 else rng.randint(1, 2))


# -- seeded streams --------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(16))
def test_adversarial_streams_decode_alike(seed: int) -> None:
    assert assert_alike(list(adversarial(seed, 700)), release_timeout=TIMEOUT) > 20


@pytest.mark.parametrize("options", [{"flip_x": True, "flip_y": True}, {"source_filter": "bb"},
                                     {"source_filter": "default"}, {"release_timeout": 1}])
def test_adversarial_streams_decode_alike_with_other_settings(options: dict) -> None:
    options = {"release_timeout": TIMEOUT, **options}
    assert assert_alike(list(adversarial(50 + len(str(options)), 500)), **options) > 10


def steady_walk(source: str | None, fseqs: list[int], times: list[object], cursors: int = 2) -> list[Event]:
    """One source's fingers walking, a frame per (fseq, t)."""
    return [("feed", t, tuio1_frame(f, {s: (s / (cursors + 1), 0.01 * (k % 90)) for s in range(1, cursors + 1)},
                                    source=source))
            for k, (f, t) in enumerate(zip(fseqs, times))]


# -- the cases one at a time -----------------------------------------------------------------

def test_an_alive_list_naming_a_session_twice_is_counted_every_frame() -> None:
    events = [("feed", k / 64, tuio1_frame(k, {1: (0.5, 0.1), 2: (0.2, 0.01 * k)}, alive=[1, 1, 2], source="s"))
              for k in range(1, 9)]
    assert_alike(events)
    said, _ = trace(events, True)
    assert said[-1][3]["duplicate_ids"] == len(events)


def test_time_going_back_still_releases_on_time() -> None:
    times = [10.0, 10.0 + 1 / 64, 10.0 + 2 / 64, 5.0]
    events = [*steady_walk("s", [1, 2, 3, 4], times), ("tick", 5.0 + TIMEOUT, None), ("tick", 10.5, None)]
    assert assert_alike(events, release_timeout=TIMEOUT) >= 1
    said, _ = trace(events, True, release_timeout=TIMEOUT)
    # released at 5.25, silent for its timeout since 5.0 (at the time it said last: frames never go back)
    assert said[-2][1] == [(repr(10.0 + 2 / 64), "tuio-s", ())]


@pytest.mark.parametrize("times", [
    [2.0**53, 2.0**53, 2.0**53 + 4, 2**53 + 3],  # an int before the last frame's float time
    [2**53 - 10, 2**53 - 9, 2**53 + 3, 2**53 + 4],  # ints whose difference a double rounds
    [1, 2, 3, 4, 5, 6.0, 7, 7.5],  # small ints and floats mixed
])
def test_times_given_as_ints_decode_alike(times: list[object]) -> None:
    assert_alike(steady_walk("s", list(range(1, len(times) + 1)), times))


@pytest.mark.parametrize("boundary", [TIMEOUT, TIMEOUT - 2.0**-40, TIMEOUT + 2.0**-40])
def test_a_frame_at_the_release_timeout_exactly_decodes_alike(boundary: float) -> None:
    times = [0.0, 1 / 64, 2 / 64, 2 / 64 + boundary, 2 / 64 + boundary + 1 / 64]
    events = steady_walk("s", [1, 2, 3, 4, 5], times)
    assert_alike(events, release_timeout=TIMEOUT)
    said, _ = trace(events, True, release_timeout=TIMEOUT)
    released = said[3][3].get("timeout_releases", 0)
    assert released == (1 if boundary >= TIMEOUT else 0)


@pytest.mark.parametrize("fseqs", [
    [INT32_MAX - 2, INT32_MAX - 1, INT32_MAX, INT32_MAX, INT32_MIN, INT32_MAX, 0, 1],
    [-5, -4, -1, -1, 0, 1, -(2**31), 2, 3],
    [5, 6, 7, 6, 8, 9, 5, 4, 3, 2, 1, 0, -1, 10],  # late frames, then a run of them: a restart
])
def test_frame_ids_at_the_limits_and_going_back_decode_alike(fseqs: list[int]) -> None:
    assert assert_alike(steady_walk("s", fseqs, [k / 64 for k in range(len(fseqs))])) >= 1


@pytest.mark.parametrize("t", [1e300, -1e300, math.inf, -math.inf, math.nan, 2.0**1023, -0.0, 5e-324])
def test_huge_and_infinite_times_decode_alike(t: float) -> None:
    times: list[object] = [0.0, 1 / 64, 2 / 64, t, t, 3 / 64, t]
    events = [*steady_walk("s", list(range(1, 8)), times), ("tick", t, None), ("tick", 1.0, None)]
    assert_alike(events, release_timeout=TIMEOUT)


def test_sessions_set_in_another_order_decode_alike() -> None:
    orders = [(1, 2, 3), (1, 2, 3), (1, 2, 3), (3, 2, 1), (3, 2, 1), (3, 2, 1), (2, 3, 1), (1, 2, 3)]
    events = [("feed", k / 64, tuio1_frame(k + 1, {s: (0.1 * s, 0.01 * k) for s in order}, source="s"))
              for k, order in enumerate(orders)]
    assert assert_alike(events) >= 2


def test_sources_whose_datagrams_have_the_same_length_decode_alike() -> None:
    times = [k / 64 for k in range(40)]
    first, second = (steady_walk(source, list(range(1, 41)), times) for source in ("aa@1", "bb@1"))
    assert len(first[0][2]) == len(second[0][2])  # type: ignore[arg-type]
    # runs of one then the other (each steady a while), then strictly alternating
    events = [*first[:10], *second[:10], *first[10:20], *second[10:20]]
    events += [e for pair in zip(first[20:], second[20:]) for e in pair]
    events = [("feed", k / 128, data) for k, (_, _, data) in enumerate(events)]
    assert assert_alike(events) > 10


def test_renames_between_steady_frames_decode_alike() -> None:
    events: list[Event] = []
    for k, event in enumerate(steady_walk("s", list(range(1, 30)), [j / 64 for j in range(29)])):
        events.append(event)
        if k % 4 == 2:
            events.append(("rename", k / 64, ("tuio-s", "".join(("named-", str(k))))))
        if k % 7 == 3:
            events.append(("rename", k / 64, ("tuio-elsewhere", "x")))
    said, _ = trace(events, True)
    assert said[-1][1][0][1] == "named-26"
    assert assert_alike(events) > 10


def test_more_sources_than_the_decoder_keeps_decode_alike() -> None:
    rng = random.Random(7)
    names = [f"src{k:03d}" for k in range(MAX_SOURCES + 12)]
    events: list[Event] = []
    t, fseq = 0.0, dict.fromkeys(names, 0)
    for rounds in range(6):
        for name in names:  # every source down a few frames, some lifting: the idle are forgotten
            for _ in range(rng.randint(1, 3)):
                t += 1 / 256
                fseq[name] += 1
                lifted = rounds % 2 == 1 and rng.random() < 0.5
                cursors = {} if lifted else {1: (rng.random(), rng.random())}
                events.append(("feed", t, tuio1_frame(fseq[name], cursors, source=name)))
    steady_reads = assert_alike(events)
    said, _ = trace(events, True)
    assert said[-1][3].get("too_many_sources", 0) > 0
    assert steady_reads > 50


def test_more_layouts_than_the_decoder_keeps_decode_alike() -> None:
    # sources of names as long as each other's or not, with 1 to 3 fingers: more lengths than MAX_LAYOUTS
    sources = [f"s{'x' * k}" for k in range(0, 28, 4)] + ["t", "u"]
    walks = [steady_walk(source, list(range(1, 13)), [0.0] * 12, cursors)
             for source in sources for cursors in (1, 2, 3)]
    lengths = {len(walk[0][2]) for walk in walks}  # type: ignore[arg-type]
    assert len(lengths) > MAX_LAYOUTS
    rng = random.Random(3)
    events, at = [], [0] * len(walks)
    for k in range(1200):
        w = rng.randrange(len(walks)) if rng.random() < 0.3 else k // 40 % len(walks)
        if at[w] < len(walks[w]):
            events.append(("feed", k / 256, walks[w][at[w]][2]))
            at[w] += 1
    assert assert_alike(events) > 20


@pytest.mark.parametrize("fingers", [MAX_CONTACTS - 1, MAX_CONTACTS, MAX_CONTACTS + 1])
def test_as_many_fingers_as_a_frame_holds_and_one_more_decode_alike(fingers: int) -> None:
    events = steady_walk("s", list(range(1, 9)), [k / 64 for k in range(8)], fingers)
    assert (assert_alike(events) > 0) == (fingers <= MAX_CONTACTS)  # more are cut by Python alone


@pytest.mark.parametrize("kind", [1, 2])
def test_data_not_bytes_decodes_alike(kind: int) -> None:
    walk = steady_walk("s", list(range(1, 13)), [k / 64 for k in range(12)])
    events = [("feed", t, as_buffer(data, kind if k % 3 else 0))  # type: ignore[arg-type]
              for k, (_, t, data) in enumerate(walk)]
    assert assert_alike(events) >= 1


# -- generated streams -----------------------------------------------------------------------

def _build(ops: list[tuple[int, int, float, int, int]]) -> list[Event]:
    """Events from generated ops: (source, what, a position or time step, an id, a buffer kind)."""
    fseq = [0, 0, 0]
    cursors: list[dict[int, tuple[float, float]]] = [{1: (0.5, 0.5)}, {1: (0.5, 0.5)}, {7: (0.2, 0.3), 8: (0.4, 0.6)}]
    sources = ("aa", "bb", None)
    t: object = 0.0
    events: list[Event] = []
    for source, what, value, number, buffer in ops:
        mine = cursors[source]
        if what == 0:  # time: on, back, or as given
            t = value if buffer == 2 or not isinstance(t, float) else t + value
            if buffer == 1 and math.isfinite(value):
                t = int(value)
            continue
        if what == 1:  # a finger moves
            session = list(mine)[number % len(mine)]
            mine[session] = (value, mine[session][1]) if number % 2 else (mine[session][0], value)
        elif what == 2 and len(mine) < 5:
            mine[number] = (0.5, 0.5)
        elif what == 3 and len(mine) > 1:
            del mine[list(mine)[number % len(mine)]]
        elif what == 4:
            cursors[source] = dict(reversed(list(mine.items())))
        elif what == 5:
            fseq[source] = number
        elif what == 6:
            events.append(("tick", t, None))
            continue
        elif what == 7:
            events.append(("rename", t, (device_id("tuio", sources[source] or DEFAULT_SOURCE), f"n{number}")))
            continue
        fseq[source] = max(INT32_MIN, min(INT32_MAX, fseq[source] + 1))
        data = tuio1_frame(fseq[source], cursors[source], source=sources[source])
        events.append(("feed", t, as_buffer(data, buffer)))
    return events


_POSITION = st.one_of(st.floats(0.0, 1.0, width=32), st.floats(0.0, 1.0, width=32), st.sampled_from(EDGE_POSITIONS))
_STEP = st.one_of(st.sampled_from((0.0, 1 / 64, 1 / 64, TIMEOUT, -1 / 64)),
                  st.sampled_from((-TIMEOUT, 2 * TIMEOUT, 1e300, -math.inf, math.nan)), st.floats(-2.0, 2.0))
_ID = st.one_of(st.integers(0, 20), st.sampled_from((INT32_MAX, INT32_MAX - 1, INT32_MIN, -1, 2**31 - 2)),
                st.integers(INT32_MIN, INT32_MAX))
_MOVE = st.tuples(st.sampled_from((0, 0, 0, 1, 2)), st.just(1), _POSITION, st.integers(0, 9),
                  st.sampled_from((0, 0, 0, 0, 1, 2)))
_OP = st.one_of(
    _MOVE, _MOVE, _MOVE,  # mostly fingers moving: the frames the compiled reader reads
    st.tuples(st.integers(0, 2), st.integers(2, 7), _POSITION, _ID, st.just(0)),
    st.tuples(st.just(0), st.just(0), _STEP, st.just(0), st.integers(0, 2)),
)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True,
          database=None)
@given(st.lists(_OP, min_size=8, max_size=100))
def test_generated_streams_decode_alike(ops: list) -> None:
    assert_alike(_build(ops), release_timeout=TIMEOUT)


def test_the_generated_streams_reach_the_compiled_reader() -> None:
    """The ops above can make steady frames at all (else the property would test nothing)."""
    ops = [(0, 1, 0.25 + k / 100, 0, 0) for k in range(10)] + [(0, 0, 1 / 64, 0, 0), (0, 1, 0.5, 1, 0)]
    assert assert_alike(_build(ops), release_timeout=TIMEOUT) >= 5


def _float32(value: float) -> float:
    return struct.unpack(">f", struct.pack(">f", value))[0]


def test_positions_are_the_python_paths_to_the_bit() -> None:
    rng = random.Random(11)
    values = [_float32(rng.random()) for _ in range(200)] + [0.0, -0.0, 1.0, 5e-45, 0.99999994]
    events = [("feed", k / 64, tuio1_frame(k + 1, {1: (x, values[-1 - k])}, source="s")) for k, x in enumerate(values)]
    for options in ({}, {"flip_x": True}, {"flip_y": True}):
        assert assert_alike(events, **options) > 150
    said, _ = trace(events, True)
    assert said[5][1][0][2][0][2] == repr(values[5] * WIDTH)


_RENAMED_BY_THE_COLLECTOR = """
import gc, sys
sys.path.insert(0, sys.argv[1])
from test_tuio_wire import tuio1_frame
from fwd.drivers.tuio import TuioDecoder
for cursors in (1, 2):
    for threshold in (1, 2):
        decoder, renames = TuioDecoder(1000.0, 500.0), [0]
        def rename(phase, info):  # a name held by the stream alone, so the one it replaces is freed
            if phase == "start":
                renames[0] += 1
                decoder.rename("tuio-s", "".join(("renamed-", str(renames[0]))))
        datagrams = [tuio1_frame(k, {s: (0.5, 0.001 * k) for s in range(1, cursors + 1)}, source="s")
                     for k in range(1, 300)]
        frames = []
        for k, data in enumerate(datagrams):
            if k == 3:
                gc.callbacks.append(rename)
                gc.set_threshold(threshold)
            frames.extend(decoder.feed(k / 1000, data))
        gc.callbacks.remove(rename)
        gc.set_threshold(700)
        assert decoder.steady_reads > 150, decoder.steady_reads
        assert renames[0] > 100, renames
        assert all(type(f.device) is str and f.device.startswith(("tuio-s", "renamed-")) for f in frames)
print("ok")
"""


def run_child(code: str) -> str:
    """What ``code`` printed, run in a child with the allocator's debug hooks (where an object
    used after it was freed crashes it, which would take pytest along in this process)."""
    tests = Path(__file__).resolve().parent
    done = subprocess.run([sys.executable, "-X", "dev", "-c", code, str(tests)],
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip()


def test_a_stream_renamed_while_its_frame_is_made_keeps_its_name_alive() -> None:
    """Garbage collected while the compiled reader makes a frame may run Python (here a gc
    callback) that renames the stream: the name the frame takes must still be held."""
    assert run_child(_RENAMED_BY_THE_COLLECTOR) == "ok"


_HALF_MADE = """
from fwd.drivers.tuio._steadyframe import SteadyReader
reader = SteadyReader.__new__(SteadyReader)
spec = {"length": 64, "fseq_offset": 60, "fixed": [(0, b"#bundle\\x00")], "set_offsets": [20], "session_ids": [1],
        "contacts": [(0, 1, object())]}  # no flip_x and the rest: refused half way
for attempt in range(2):
    try:
        reader.__init__(spec)
    except (KeyError, RuntimeError) as error:
        print(type(error).__name__)
try:
    reader.read(bytes(64), 0.0)
except RuntimeError as error:
    print(error)
"""


def test_a_reader_whose_init_failed_reads_nothing() -> None:
    assert run_child(_HALF_MADE).splitlines() == ["KeyError", "RuntimeError", "steady reader: not initialised"]
