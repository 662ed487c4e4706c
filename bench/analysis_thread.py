"""What analysing performances beside the daemon's work loop costs the loop, by GIL switch interval.

The work loop (fwd.daemon.Daemon, in this process) serves a simulated walker paced in real
time through its reader thread, as for any device but a lone TUIO socket, and hands each
frame's contacts to a sink. Beside it a thread analyses performances back to back with the
daemon's hook (path, features, classification, motion editing): the worst case, an analysis
always under way. Each contact message's lateness is its host time above the earliest
(message host time minus its stream time, less the smallest such offset of the round).
Rows: no analysis; analysis beside the loop at switch intervals of 5 ms (Python's default),
1 ms (what the daemon sets while it analyses) and 0.5 ms; and "on the loop", the stall one analysis caused when it ran on the loop
(its wall time, measured in the same rounds). Variants take turns round by round, so a load
change on the machine hits them alike.

Run: python bench/analysis_thread.py [--seconds S] [--rounds N]
Figures on a shared machine are noisy: compare the rows within one run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from fwd.analysis_thread import AnalysisThread
from fwd.analyzing import make_analyzer
from fwd.daemon import Daemon
from fwd.drivers.registry import open_driver
from fwd.model import Performance
from fwd.pipeline import performances_from_driver

WALKER = "sim:?type=walk&count=0&realtime=1&seed=4"
SWITCH_INTERVALS = (None, 0.005, 0.001, 0.0005)  # None: no analysis beside the loop


@dataclass
class Row:
    lateness: list[float] = field(default_factory=list)  # seconds
    analyses: int = 0
    analysis_s: list[float] = field(default_factory=list)  # wall time of each analysis
    seconds: float = 0.0

    def percentile(self, q: float) -> float:
        ordered = sorted(self.lateness)
        return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))] if ordered else float("nan")


def sample_performance() -> Performance:
    return performances_from_driver(open_driver("sim:?type=walk&count=1&seed=1"))[0]


def analyse_back_to_back(sample: Performance, stop: threading.Event, row: Row) -> None:
    """The daemon's own analysis thread, fed a new performance whenever it is done."""
    done = threading.Event()
    thread = AnalysisThread(make_analyzer(animate=True), 1, done.set, switch_interval=None)  # the round's own
    while not stop.is_set():
        done.clear()
        start = time.monotonic()
        thread.submit(sample)
        done.wait()
        row.analysis_s.append(time.monotonic() - start)
        row.analyses += 1
    thread.close()


def run_round(seconds: float, switch: float | None, sample: Performance, row: Row) -> None:
    offsets: list[float] = []

    def sink(kind: str, device: str, body: dict[str, Any]) -> None:
        if kind == "contact":
            offsets.append(time.monotonic() - body["t"])

    stop = threading.Event()
    previous = sys.getswitchinterval()
    worker = None
    if switch is not None:
        sys.setswitchinterval(switch)
        worker = threading.Thread(target=analyse_back_to_back, args=(sample, stop, row), daemon=True)
        worker.start()
    daemon = Daemon([WALKER], None, on_event=sink)
    try:
        daemon.start()
        daemon.run(seconds)
    finally:
        stop.set()
        if worker is not None:
            worker.join()
        sys.setswitchinterval(previous)
    fastest = min(offsets)
    row.lateness += [o - fastest for o in offsets]
    row.seconds += seconds


def label(switch: float | None) -> str:
    return "no analysis" if switch is None else f"beside, {switch * 1e3:g} ms"


def print_table(rows: dict[float | None, Row]) -> None:
    print(f"{'analysis':<20}{'p50 ms':>8}{'p99 ms':>8}{'p99.9 ms':>10}{'max ms':>8}{'analyses/s':>12}")
    for switch, row in rows.items():
        rate = f"{row.analyses / row.seconds:12.1f}" if switch is not None else f"{'-':>12}"
        print(f"{label(switch):<20}{row.percentile(50) * 1e3:8.2f}{row.percentile(99) * 1e3:8.2f}"
              f"{row.percentile(99.9) * 1e3:10.2f}{max(row.lateness) * 1e3:8.1f}{rate}")
    stalls = sorted(s for row in rows.values() for s in row.analysis_s)
    if stalls:
        print(f"{'on the loop':<20}{'':>8}{'':>8}{'':>10}{statistics.median(stalls) * 1e3:8.1f}"
              f"{'':>12}   (one analysis's wall time, median of {len(stalls)}: the loop's stall per ended performance)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per round (default 5)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds per variant (alternating; default 3)")
    args = parser.parse_args(argv)
    sample = sample_performance()
    make_analyzer(animate=True)(sample_performance())  # imports and first-call set-up, outside the rounds
    rows: dict[float | None, Row] = {switch: Row() for switch in SWITCH_INTERVALS}
    for number in range(args.rounds):
        order = SWITCH_INTERVALS if number % 2 == 0 else SWITCH_INTERVALS[::-1]
        for switch in order:
            run_round(args.seconds, switch, sample, rows[switch])
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; "
          f"{args.rounds} alternating rounds of {args.seconds:g} s; lateness of contact messages of a "
          f"paced walker ({WALKER}) above the earliest")
    print_table(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
