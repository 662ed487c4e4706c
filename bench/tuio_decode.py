"""Datagrams per second through fwd's TUIO path next to python-osc's bare packet parse.

Rows are datagram streams; columns are
  python-osc   ``pythonosc.osc_packet.OscPacket(datagram)`` only (no TUIO meaning),
  fwd OSC      ``fwd.drivers.tuio.osc.parse_datagram`` (the same, with the hardening),
  ×            fwd OSC's rate over python-osc's,
  decode       ``TuioDecoder.feed`` (OSC, TUIO frame assembly, mm conversion; a frame laid out
               like one read in full before is read by its layout, and a steady source's
               frames by the compiled steady reader where it is built),
  Python       the same with ``accelerate=False``: every frame decoded in Python,
  +track       decode plus ``fwd.tracker.Tracker.feed`` (down/move/up events),
  driver       ``TuioDriver.read`` on a datagram socket fed by a sender thread, plus tracking.
Each figure is the best of three passes; the two OSC columns are the best of 15 short
alternating runs, so their ratio holds on a loaded machine. Run: ``python bench/tuio_decode.py``.
"""

from __future__ import annotations

import math
import platform
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.osc_packet import OscPacket

from fwd.drivers.tuio import TuioDecoder, TuioDriver
from fwd.drivers.tuio.osc import parse_datagram
from fwd.drivers.uri import DeviceURI

CORPUS = Path(__file__).resolve().parents[2] / "shared" / "corpus" / "tuio" / "packets"
FRAMES = 10_000
PASSES = 3
STEP = 1 / 60


def message(address: str, *args: object) -> bytes:
    builder = OscMessageBuilder(address=address)
    for arg in args:
        builder.add_arg(arg)
    return builder.build().dgram


def bundle(parts: Iterable[bytes]) -> bytes:
    body = b"".join(struct.pack(">i", len(p)) + p for p in parts)
    return b"#bundle\x00" + struct.pack(">Q", 1) + body


def walk(frame: int) -> dict[int, tuple[float, float]]:
    """Two fingers alternating with a short double stance, new session per landing."""
    step, phase = divmod(frame, 24)
    fingers = {step: (0.2 + 0.01 * (frame % 400) / 4, 0.48 + 0.04 * (step % 2))}
    if phase >= 21:
        fingers[step + 1] = (0.25 + 0.01 * (frame % 400) / 4, 0.48 + 0.04 * ((step + 1) % 2))
    return fingers


def tuio11_stream(count: int) -> list[bytes]:
    address = "/tuio/2Dcur"
    out = []
    for f in range(count):
        cursors = walk(f)
        parts = [message(address, "source", "bench@127.0.0.1"), message(address, "alive", *cursors)]
        parts += [message(address, "set", s, x, y, 0.1, 0.0, 0.0) for s, (x, y) in cursors.items()]
        parts.append(message(address, "fseq", f))
        out.append(bundle(parts))
    return out


def tuio11_ten_cursors(count: int) -> list[bytes]:
    """A busy table: ten cursors, every one set in every frame (13 messages, 724 bytes)."""
    address = "/tuio/2Dcur"
    out = []
    for f in range(count):
        parts = [message(address, "source", "bench@127.0.0.1"), message(address, "alive", *range(10))]
        parts += [message(address, "set", s, 0.05 + 0.09 * s, 0.5 + 0.0001 * (f % 1000), 0.1, 0.0, 0.0)
                  for s in range(10)]
        parts.append(message(address, "fseq", f))
        out.append(bundle(parts))
    return out


def tuio20_stream(count: int) -> list[bytes]:
    out = []
    for f in range(count):
        pointers = walk(f)
        frm = (
            b"/tuio2/frm\x00\x00,itis\x00\x00\x00"
            + struct.pack(">iQi", f, int((3.9e9 + f * STEP) * 2**32), (1920 << 16) | 1080)
            + b"bench\x00\x00\x00"
        )
        ptrs = [
            message("/tuio2/ptr", s, 0, s, x, y, 0.0, 0.0, 0.01, 0.5, 0.1, 0.0, 0.0, 0.0, 0.0)
            for s, (x, y) in pointers.items()
        ]
        out.append(bundle([frm, *ptrs, message("/tuio2/alv", *pointers)]))
    return out


def corpus_stream() -> list[list[bytes]]:
    if not CORPUS.is_dir():
        return []
    return [[p.read_bytes() for p in sorted(d.glob("*.bin"))] for d in sorted(CORPUS.iterdir()) if d.is_dir()]


def best_rate(run: Callable[[], int]) -> float:
    best = math.inf
    count = 0
    for _ in range(PASSES):
        start = time.perf_counter()
        count = run()
        best = min(best, time.perf_counter() - start)
    return count / best


def paired_rates(
    first: Callable[[list[list[bytes]]], int], second: Callable[[list[list[bytes]]], int],
    sets: list[list[bytes]], chunk: int = 500, rounds: int = 15,
) -> tuple[float, float]:
    """Both rates from short alternating runs (best of each), so that a load change on a
    shared machine hits both alike and their ratio holds."""
    sample = [datagrams[:chunk] for datagrams in sets]
    best = [math.inf, math.inf]
    count = sum(map(len, sample))
    for _ in range(rounds):
        for slot, run in enumerate((first, second)):
            start = time.perf_counter()
            run(sample)
            best[slot] = min(best[slot], time.perf_counter() - start)
    return count / best[0], count / best[1]


def osc_only(sets: list[list[bytes]]) -> int:
    for datagrams in sets:
        for data in datagrams:
            OscPacket(data)
    return sum(map(len, sets))


def fwd_osc(sets: list[list[bytes]]) -> int:
    for datagrams in sets:
        for data in datagrams:
            parse_datagram(data)
    return sum(map(len, sets))


def decode(sets: list[list[bytes]], track: bool, accelerate: bool = True) -> int:
    tracker_cls = _tracker()
    for datagrams in sets:
        decoder = TuioDecoder(600.0, 340.0, accelerate=accelerate)
        tracker = tracker_cls() if track and tracker_cls else None
        for i, data in enumerate(datagrams):
            for frame in decoder.feed(i * STEP, data):
                if tracker is not None:
                    tracker.feed(frame)
    return sum(map(len, sets))


def through_driver(datagrams: list[bytes]) -> int:
    tracker_cls = _tracker()
    receiver, sender = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    driver = TuioDriver(DeviceURI.parse("tuio:udp://127.0.0.1:0"), sock=receiver)
    tracker = tracker_cls() if tracker_cls else None
    done = threading.Event()

    def send() -> None:
        for data in datagrams:
            sender.send(data)  # blocks when the buffer is full: nothing is dropped
        done.set()

    with driver:
        thread = threading.Thread(target=send, daemon=True)
        thread.start()
        while driver.stats.reports < len(datagrams):
            frame = driver.read(0.5)
            if frame is not None and tracker is not None:
                tracker.feed(frame)
            elif frame is None and done.is_set() and driver.stats.reports >= len(datagrams):
                break
        thread.join()
    sender.close()
    return driver.stats.reports


def _tracker() -> Callable[[], object] | None:
    try:
        from fwd.tracker import Tracker
    except ImportError:
        return None
    return Tracker


def main() -> int:
    rows: list[tuple[str, int, list[list[bytes]]]] = [
        ("TUIO 1.1 walk, reference layout", FRAMES, [tuio11_stream(FRAMES)]),
        ("TUIO 1.1 ten cursors", FRAMES, [tuio11_ten_cursors(FRAMES)]),
        ("TUIO 2.0 walk, frm/ptr/alv", FRAMES, [tuio20_stream(FRAMES)]),
    ]
    corpus = corpus_stream()
    if corpus:
        rows.append(("corpus packets/ (4 sets) x50", sum(map(len, corpus)) * 50, corpus * 50))
    tracking = _tracker() is not None
    print(f"python {platform.python_version()} on {platform.machine()}, best of {PASSES} passes")
    print(f"{'datagrams':34} {'count':>7} {'python-osc/s':>13} {'fwd OSC/s':>10} {'×':>5} {'decode/s':>10} "
          f"{'Python/s':>10} {'+track/s':>10} {'driver/s':>10}")
    for name, count, sets in rows:
        bare, ours = paired_rates(osc_only, fwd_osc, sets)
        fwd = best_rate(lambda: decode(sets, track=False))
        in_python = best_rate(lambda: decode(sets, track=False, accelerate=False))
        tracked = best_rate(lambda: decode(sets, track=True)) if tracking else math.nan
        driven = best_rate(lambda: through_driver(sets[0])) if len(sets) == 1 else math.nan
        print(f"{name:34} {count:7d} {bare:13,.0f} {ours:10,.0f} {ours / bare:5.1f} {fwd:10,.0f} "
              f"{in_python:10,.0f} {tracked:10,.0f} {driven:10,.0f}")
    if not tracking:
        print("(fwd.tracker not importable: +track column is nan)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
