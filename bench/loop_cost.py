"""What the work loop costs per frame of a live TUIO source: wakes and CPU, on a simulated clock.

``fwd run``'s service loop (the real :class:`fwd.service.supervisor.Service`, TUIO driver on a
UDP socket and ZeroMQ publisher with a subscriber) runs on a clock of its own: where the loop
would sleep, the clock moves on to the next datagram's time (the datagram is sent then, so the
sleep finds it) or to the end of the sleep. Frames come at ``--hz`` with ``--cursors`` cursors
moving in a row, each a little late (a seeded 0-``--jitter-ms`` delay, as a sender's sleep is);
the live character's poses at 60 Hz are on or off. What is counted is then decided by the code
alone, not by the load on the machine:

  wakes     passes of the service loop per second of stream time (each one sleep that ended)
  own/s     of those, the sleeps that ended at a deadline of their own, nothing to read
  spins     sleeps of no time that found nothing to do (something said it was due, and was not)
  CPU       the loop thread's CPU time per frame (varies with the machine's load)

For instruction counts, which do not depend on the load at all, run it under callgrind with
two lengths and take the difference per frame (start-up cancels; what is left includes the
simulated sender's building and sending of each datagram and ZeroMQ's threads, the same for
any version of the loop, so compare versions, not with the floor)::

    valgrind --tool=callgrind --callgrind-out-file=/dev/null python bench/loop_cost.py --seconds 2
    valgrind --tool=callgrind --callgrind-out-file=/dev/null python bench/loop_cost.py --seconds 12

Run: ``python bench/loop_cost.py`` (poses on and off, 60 Hz x 2 and 240 Hz x 10).
"""

from __future__ import annotations

import argparse
import math
import random
import socket
import sys
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import zmq

sys.path.insert(0, str(Path(__file__).resolve().parent))
from latency import TABLE_MM, free_port, tuio_bundle, tuio_release  # noqa: E402

from fwd.drivers.tuio import TuioDriver  # noqa: E402
from fwd.drivers.uri import DeviceURI  # noqa: E402
from fwd.publish import Publisher  # noqa: E402
from fwd.service.config import PublishSettings, Settings  # noqa: E402
from fwd.service.supervisor import Service  # noqa: E402
from fwd.service.waiting import Waiter  # noqa: E402

#: stream seconds before the cursors land and after they lift (the performance ends in between)
LEAD_S, TAIL_S = 0.5, 1.5
#: how long a sleep of no time takes on the simulated clock
SPIN_S = 1e-6


class SimClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class Schedule:
    """The datagrams of one stroke, each at its (late) time on the simulated clock."""

    def __init__(self, hz: float, cursors: int, seconds: float, jitter_s: float, seed: int) -> None:
        rng = random.Random(seed)
        frames = int(hz * seconds)
        self.items = [(LEAD_S + k / hz + rng.uniform(0.0, jitter_s), tuio_bundle(k, frames, cursors))
                      for k in range(frames)]
        self.items.append((LEAD_S + frames / hz + rng.uniform(0.0, jitter_s), tuio_release(frames)))
        self.frames = frames
        self.next = 0
        self.t0 = math.nan  # simulated time of the schedule's zero, set when it starts

    def due(self) -> float:
        return self.t0 + self.items[self.next][0] if self.next < len(self.items) else math.inf


class SimWaiter(Waiter):
    """The loop's sleep on the simulated clock: it sends the datagram due by the sleep's end
    (the clock moves to its time) or lets the sleep's time pass; the real poll looks once."""

    def __init__(self, clock: SimClock, schedule: Schedule, target: tuple[str, int],
                 ready: threading.Event) -> None:
        super().__init__()
        self.clock, self.schedule, self.target, self.ready = clock, schedule, target, ready
        self.sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.wakes = 0  # sleeps on the simulated clock: one a pass of the loop
        self.timed_out = 0  # of them, those that ended at their own deadline, nothing to read
        self.cpu_at_start = 0.0
        self.spins = 0  # sleeps of no time that found nothing: something said it was due and was not

    def sleep(self, timeout: float, watch: tuple[int, ...] = ()) -> list[int]:
        if not self.ready.is_set():  # the reader thread is still opening the socket: real time
            return super().sleep(min(timeout, 0.01), watch)
        schedule = self.schedule
        if math.isnan(schedule.t0):
            schedule.t0, self.cpu_at_start = self.clock.now, time.thread_time()
        self.wakes += 1
        # poll's whole milliseconds, rounded up; a sleep of none still takes a moment
        end = self.clock.now + max(math.ceil(timeout * 1000.0) / 1000.0, SPIN_S)
        if schedule.due() <= end:
            self.clock.now = max(self.clock.now, schedule.due())
            self.sender.sendto(schedule.items[schedule.next][1], self.target)
            schedule.next += 1
        ready = super().sleep(0.0, watch)
        if not ready and schedule.due() > end and math.isfinite(end):
            self.clock.now = end
            self.timed_out += 1
            self.spins += timeout <= 0.0
        return ready


@dataclass
class Figures:
    frames: int
    stream_s: float
    wakes: int
    timed_out: int
    spins: int
    poses: int
    cpu_s: float


def simulate(hz: float, cursors: int, seconds: float, poses: bool, jitter_s: float, seed: int) -> Figures:
    clock = SimClock()
    port = free_port(socket.SOCK_DGRAM)
    uri = f"tuio:udp://127.0.0.1:{port}?width_mm={TABLE_MM:g}&height_mm={TABLE_MM:g}"
    settings = Settings()
    settings = replace(settings, publish=replace(settings.publish, endpoint="tcp://127.0.0.1:*"),
                       live=replace(settings.live, rate_hz=60.0 if poses else 0.0))
    context = zmq.Context()
    subscriber = context.socket(zmq.SUB)
    subscriber.setsockopt(zmq.RCVHWM, 0)
    subscriber.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")

    def make_publisher(publish: PublishSettings) -> Publisher:
        publisher = Publisher(publish.endpoint, context=context, clock=clock, heartbeat_s=publish.heartbeat_s)
        subscriber.connect(publisher.bound_endpoint)
        return publisher

    schedule = Schedule(hz, cursors, seconds, jitter_s, seed)
    ready = threading.Event()
    service = Service(settings, extra_devices=[uri], env={}, reconnect=False, clock=clock,
                      make_driver=lambda u: TuioDriver(DeviceURI.parse(u), clock=clock),
                      make_publisher=make_publisher)
    waiter = service.waiter = SimWaiter(clock, schedule, ("127.0.0.1", port), ready)
    counted = {"poses": 0}

    def when_inline() -> None:  # the schedule starts once the loop reads the socket itself
        while service.daemon is None or not all(s.inline for s in service.daemon.slots.values()):
            time.sleep(0.005)
        ready.set()

    threading.Thread(target=when_inline, daemon=True).start()
    service.on_event = lambda kind, device, body: counted.__setitem__("poses", counted["poses"] + (kind == "pose"))
    service.run(LEAD_S + seconds + TAIL_S)  # the simulated clock stands still until the schedule starts
    cpu = time.thread_time() - waiter.cpu_at_start
    subscriber.close(0)
    context.term()
    assert service.daemon is not None
    return Figures(schedule.frames, LEAD_S + seconds + TAIL_S, waiter.wakes, waiter.timed_out,
                   waiter.spins, counted["poses"], cpu)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="stream seconds of cursors down (default 10)")
    parser.add_argument("--jitter-ms", type=float, default=1.0, help="how late a datagram is at most (default 1)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--load", action="append", metavar="HZxN",
                        help="frame rate and cursors (repeatable; default 60x2 and 240x10)")
    parser.add_argument("--poses", choices=("on", "off", "both"), default="both")
    args = parser.parse_args(argv)
    loads = args.load or ["60x2", "240x10"]
    print(f"{'load':>8} {'poses':>5} {'frames':>7} {'wakes/s':>8} {'own/s':>7} {'poses/s':>8} {'spins':>6} {'CPU µs/frame':>13}")
    for load in loads:
        hz, cursors = load.split("x")
        for poses in {"on": (True,), "off": (False,), "both": (True, False)}[args.poses]:
            f = simulate(float(hz), int(cursors), args.seconds, poses, args.jitter_ms / 1000.0, args.seed)
            print(f"{load:>8} {'on' if poses else 'off':>5} {f.frames:7d} {f.wakes / f.stream_s:8.1f} "
                  f"{f.timed_out / f.stream_s:7.1f} {f.poses / f.stream_s:8.1f} {f.spins:6d} {f.cpu_s / f.frames * 1e6:13.0f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
