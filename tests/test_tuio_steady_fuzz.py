"""The compiled steady reader (drivers/tuio/_steadyframe.c) at its edges: what a decoder with
it says, step by step, is what the Python path says (frames, floats by repr, ``next_release()``,
the counters and ``layout_reads``), and it holds what it uses while Python may run.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from test_tuio_wire import tuio1_frame

from fwd.drivers.tuio import TuioDecoder
from fwd.drivers.tuio import steady as steady_module
from fwd.model import Frame

pytestmark = pytest.mark.skipif(not steady_module.AVAILABLE, reason="the compiled steady reader "
                                "(drivers/tuio/_steadyframe.c) is not built here: `pip install -e .` builds it")

WIDTH, HEIGHT = 1000.0, 500.0
#: a power of two, so that times stepped by it and its fractions meet it exactly
TIMEOUT = 0.25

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


def steady_walk(source: str | None, fseqs: list[int], times: list[object], cursors: int = 2) -> list[Event]:
    """One source's fingers walking, a frame per (fseq, t)."""
    return [("feed", t, tuio1_frame(f, {s: (s / (cursors + 1), 0.01 * (k % 90)) for s in range(1, cursors + 1)},
                                    source=source))
            for k, (f, t) in enumerate(zip(fseqs, times))]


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
