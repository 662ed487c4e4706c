"""Frames/s through tracker + segmenter + publisher, from a recording of the simulator.

    python bench/pipeline_throughput.py [--performances 40]

Prints a table: each stage added in turn, on the same frames (read into memory first so the
file reader is not measured), with the publisher bound on loopback and one subscriber.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import zmq

from fwd import wire
from fwd.cli import main as fwd_main
from fwd.drivers.registry import open_driver
from fwd.model import Frame
from fwd.pipeline import Pipeline
from fwd.publish import Publisher


def load_frames(path: Path) -> list[Frame]:
    frames = []
    with open_driver(f"replay:{path}") as driver:
        while (frame := driver.read(None)) is not None:
            frames.append(frame)
    return frames


def run_stages(frames: list[Frame], publisher: Publisher | None, segment: bool) -> float:
    pipeline = Pipeline()
    start = time.perf_counter()
    for frame in frames:
        if not segment:
            pipeline.tracker.feed(frame)
            continue
        step = pipeline.feed(frame)
        if publisher is not None and step.touch_events:
            publisher.publish("contact", "sim", wire.contact_body(frame.t, step.touch_events))
            for event in step.segment_events:
                if event.kind == "footprint_final":
                    publisher.publish("footprint", "sim", wire.footprint_body(event.performance, event.footprint, True))
                elif event.kind in ("begin", "update", "end"):
                    publisher.publish("performance", "sim", wire.performance_body(event.performance, event.kind))
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--performances", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.fwdrec"
        fwd_main(["record", f"sim:?type=walk&path=curve&count={args.performances}&seed=1", "-o", str(path)])
        frames = load_frames(path)
    contacts = sum(len(f.contacts) for f in frames)
    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(publisher.bound_endpoint)
    time.sleep(0.3)
    publisher.pump()
    rows = [
        ("tracker", None, False),
        ("tracker + segmenter", None, True),
        ("tracker + segmenter + publisher (tcp loopback)", publisher, True),
    ]
    print(f"{len(frames)} frames, {contacts} contacts ({args.performances} simulated walks), best and median of {args.repeat}\n")
    print(f"{'stages':<48} {'frames/s (best)':>16} {'frames/s (median)':>18} {'us/frame':>9}")
    print("-" * 94)
    for name, pub, segment in rows:
        times = [run_stages(frames, pub, segment) for _ in range(args.repeat)]
        best, median = min(times), statistics.median(times)
        print(f"{name:<48} {len(frames) / best:>16,.0f} {len(frames) / median:>18,.0f} {1e6 * best / len(frames):>9.1f}")
    sub.close(0)
    publisher.close()
    context.term()


if __name__ == "__main__":
    main()
