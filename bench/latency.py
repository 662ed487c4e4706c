"""End-to-end latency and CPU of the live TUIO path, next to the transport floor.

One sender process plays TUIO 1.1 ``/tuio/2Dcur`` bundles over UDP loopback at a fixed
rate; one subscriber (this process) reads ZeroMQ over tcp loopback. Between them runs one
of three relays, each its own process:

  floor       receive the datagram, send it on ZeroMQ unchanged (the transport alone)
  python-osc  a hand-written relay: python-osc parse -> json contact list -> ZeroMQ
  fwd         ``fwd run --device tuio:udp://127.0.0.1:PORT`` (decode, tracking,
              segmentation, the live characters, publishing); its subscriber takes the
              contacts alone, so no pose is worked out (fwd poses only for a subscriber)
  fwd +poses  the same, its subscriber also subscribed to ``fwd.v1.pose.``: the pose
              stream flows (latency is still the contacts'; the poses are counted, and
              the poses a second it received are given under the table)
  fwd thread  (``--thread-hop``) fwd with the pose stream off (``[live] rate_hz = 0``)
              and the socket read by a reader thread that queues frames to the work
              loop, as for every other kind of device

Relays take turns round by round, so a load change on the machine hits all of them alike.
In a round the cursors land, move for the round's length and are lifted only after it, so
the analysis of the performance they made runs between rounds; each round starts once its
relay has ended that performance (its idle gap) and is idle again.
Latency is send -> subscriber receive (CLOCK_MONOTONIC is system-wide); the sender writes
its frame number into the cursors' y, so every relay's output names the frame it carries.
CPU is the relay process's own on-CPU time (all its threads, /proc schedstat) divided by
the round's wall time, in cores; also with no input at all, what a relay's loop costs while
nothing comes. Wakes are the relay's main thread going to sleep (its voluntary context
switches, /proc status) per second: at least one a frame. The HID row replays a real recording through
``fwd run --device replay:FILE?realtime=1``: its latency has no external send time, so it
is given above the fastest message of the run (jitter), next to its CPU.

Run: ``python bench/latency.py`` (about two minutes; ``--quick`` for a short check). The
daemon's CPU at one table with the pose stream on and off, and its wakes:
``python bench/latency.py --load 60x2 --only fwd --only 'fwd +poses' --no-extras --rounds 6``.
Figures on a shared machine are noisy: compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import zmq

HERE = Path(__file__).resolve().parent
CORPUS = HERE.parents[1] / "shared" / "corpus"
HID_RECORDING = CORPUS / "hid" / "recordings" / "multitouch" / "win8" / "advanced-silicon_2619_5610.hid"
TABLE_MM = 1000.0  # width and height the relays convert normalised coordinates with
Y0, Y_SPAN = 0.05, 0.9  # frame k of n is at y = Y0 + Y_SPAN * k / n: a steady stroke
FLOOR_TOPIC = b"floor"
CONTACT_TOPIC = b"fwd.v1.contact."
POSE_TOPIC = b"fwd.v1.pose."
DEVICE_TOPIC = b"fwd.v1.device."
READY_TIMEOUT_S = 120.0  # fwd starts in seconds, more on a loaded machine
NO_POSES = Path(tempfile.gettempdir()) / "fwd-latency-no-poses.toml"
DRAIN_S = 0.3  # after the last datagram, wait this long for late messages
#: after the cursors lift, fwd ends their performances once its idle gap (0.8 s by default)
#: has passed and analyses them: a round waits this long before it checks the relay is idle
PERFORMANCE_END_S = 1.2


# -- the datagrams -------------------------------------------------------------------------
def _osc_string(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return raw + b"\x00" * (-len(raw) % 4)


def _osc_message(address: str, args: Sequence[object]) -> bytes:
    tags, payload = ",", b""
    for arg in args:
        if isinstance(arg, str):
            tags, payload = tags + "s", payload + _osc_string(arg)
        elif isinstance(arg, int):
            tags, payload = tags + "i", payload + struct.pack(">i", arg)
        else:
            tags, payload = tags + "f", payload + struct.pack(">f", arg)
    return _osc_string(address) + _osc_string(tags) + payload


def tuio_bundle(frame: int, frames: int, cursors: int) -> bytes:
    """Frame ``frame`` of ``frames``: ``cursors`` cursors in a row, all at the frame's y."""
    address = "/tuio/2Dcur"
    y = Y0 + Y_SPAN * frame / frames
    parts = [_osc_message(address, ["source", "latency@127.0.0.1"]),
             _osc_message(address, ["alive", *range(1, cursors + 1)])]
    parts += [_osc_message(address, ["set", s, 0.05 + 0.09 * (s - 1), y, 0.0, 0.2, 0.0])
              for s in range(1, cursors + 1)]
    parts.append(_osc_message(address, ["fseq", frame + 1]))
    body = b"".join(struct.pack(">i", len(p)) + p for p in parts)
    return b"#bundle\x00" + struct.pack(">Q", 1) + body


def tuio_release(frame: int) -> bytes:
    """Every cursor up (empty alive list)."""
    address = "/tuio/2Dcur"
    parts = [_osc_message(address, ["source", "latency@127.0.0.1"]), _osc_message(address, ["alive"]),
             _osc_message(address, ["fseq", frame + 1])]
    return b"#bundle\x00" + struct.pack(">Q", 1) + b"".join(struct.pack(">i", len(p)) + p for p in parts)


def frame_of_y(y_mm: float, frames: int) -> int:
    return round((y_mm / TABLE_MM - Y0) / Y_SPAN * frames)


# -- the sender (its own process, so the subscriber never delays it) ---------------------
def sender_main(pipe: multiprocessing.connection.Connection) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    while True:
        job = pipe.recv()
        if job is None:
            return
        port, hz, cursors, frames, release = job
        datagrams = [tuio_bundle(k, frames, cursors) for k in range(frames)]
        sent = [math.nan] * frames
        start = time.monotonic() + 0.05
        for k, data in enumerate(datagrams):
            due = start + k / hz
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            sent[k] = time.monotonic()
            sock.sendto(data, ("127.0.0.1", port))
        if release:
            sock.sendto(tuio_release(frames), ("127.0.0.1", port))
        pipe.send(sent)


# -- the relays ---------------------------------------------------------------------------
def floor_relay(port: int, endpoint: str) -> None:
    """The transport alone: one datagram in, the same bytes out."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    pub = zmq.Context.instance().socket(zmq.PUB)
    pub.bind(endpoint)
    while True:
        pub.send_multipart([FLOOR_TOPIC, sock.recv(65536)], zmq.NOBLOCK)


def python_osc_relay(port: int, endpoint: str) -> None:
    """What one would write by hand with python-osc: parse, pick the cursors, send JSON."""
    from pythonosc.osc_packet import OscPacket

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    pub = zmq.Context.instance().socket(zmq.PUB)
    pub.bind(endpoint)
    seq = 0
    while True:
        data = sock.recv(65536)
        t = time.monotonic()
        contacts = []
        for timed in OscPacket(data).messages:
            params = timed.message.params
            if params and params[0] == "set" and timed.message.address == "/tuio/2Dcur":
                contacts.append({"id": params[1], "x": params[2] * TABLE_MM, "y": params[3] * TABLE_MM})
        if contacts:
            seq += 1
            body = json.dumps({"v": 1, "seq": seq, "t": t, "contacts": contacts}, separators=(",", ":"))
            pub.send_multipart([CONTACT_TOPIC + b"tuio.", body.encode()], zmq.NOBLOCK)


@dataclass
class Relay:
    name: str
    command: list[str]
    port: int
    endpoint: str
    topic: bytes
    frame_of: Callable[[bytes, int], int | None]
    #: also subscribed to, not timed: only counted (so the relay publishes them for somebody)
    counted: tuple[bytes, ...] = ()
    process: subprocess.Popen | None = None
    socket: zmq.Socket | None = None
    log: IO[bytes] | None = None  # the relay's stderr, shown if it fails
    lifted_at: float = 0.0  # when its last round's cursors lifted (monotonic)


def floor_frame(payload: bytes, frames: int) -> int | None:
    at = payload.rfind(b"fseq\x00\x00\x00\x00")
    return struct.unpack_from(">i", payload, at + 8)[0] - 1 if at >= 0 else None


def contact_frame(payload: bytes, frames: int) -> int | None:
    contacts = json.loads(payload)["contacts"]
    moving = [c for c in contacts if c.get("event", "move") != "up"]
    return frame_of_y(moving[0]["y"], frames) if moving else None


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def fwd_with_a_reader_thread(port: int, endpoint: str) -> None:
    """fwd run, but its TUIO socket read by a reader thread (what the daemon does for devices
    that do not read from a buffer of their own): measures what that hop costs."""
    from fwd.cli import main as fwd_main
    from fwd.drivers.tuio.driver import TuioDriver

    TuioDriver.reads_from_a_buffer = property(lambda self: False)  # type: ignore[method-assign]
    uri = f"tuio:udp://127.0.0.1:{port}?width_mm={TABLE_MM:g}&height_mm={TABLE_MM:g}"
    fwd_main(fwd_command(uri, endpoint, "--config", str(NO_POSES))[3:])


def make_relays(thread_hop: bool) -> list[Relay]:
    relays = []
    for name in ("floor", "python-osc", "fwd", "fwd +poses", *(["fwd thread"] if thread_hop else [])):
        port, endpoint = free_port(socket.SOCK_DGRAM), f"tcp://127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        if name == "fwd thread":
            command = [sys.executable, __file__, "--relay", "fwd-thread", str(port), endpoint]
            relays.append(Relay(name, command, port, endpoint, CONTACT_TOPIC, contact_frame))
        elif name.startswith("fwd"):
            uri = f"tuio:udp://127.0.0.1:{port}?width_mm={TABLE_MM:g}&height_mm={TABLE_MM:g}"
            counted = (POSE_TOPIC,) if name == "fwd +poses" else ()
            relays.append(Relay(name, fwd_command(uri, endpoint), port, endpoint, CONTACT_TOPIC, contact_frame, counted))
        else:
            command = [sys.executable, __file__, "--relay", name, str(port), endpoint]
            topic = FLOOR_TOPIC if name == "floor" else CONTACT_TOPIC
            relays.append(Relay(name, command, port, endpoint, topic, floor_frame if name == "floor" else contact_frame))
    return relays


def fwd_command(uri: str, endpoint: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "fwd", "run", "--device", uri, "--publish", endpoint, "--quiet", *extra]


def start(relay: Relay, context: zmq.Context) -> None:
    relay.log = tempfile.TemporaryFile()
    relay.process = subprocess.Popen(relay.command, stdout=subprocess.DEVNULL, stderr=relay.log)
    relay.socket = context.socket(zmq.SUB)
    relay.socket.setsockopt(zmq.RCVHWM, 100_000)
    for topic in (relay.topic, *relay.counted):
        relay.socket.setsockopt(zmq.SUBSCRIBE, topic)
    relay.socket.connect(relay.endpoint)


def wait_ready(relay: Relay, sender: multiprocessing.connection.Connection) -> None:
    """Send short bursts until the relay's output reaches the subscriber."""
    assert relay.socket is not None and relay.process is not None
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        if relay.process.poll() is not None:
            assert relay.log is not None
            relay.log.seek(0)
            sys.stderr.write(relay.log.read().decode(errors="replace")[-2000:])
            raise SystemExit(f"relay {relay.name} exited with status {relay.process.returncode}")
        sender.send((relay.port, 240.0, 2, 24, True))
        sender.recv()
        if relay.socket.poll(300):
            drain(relay.socket)
            relay.lifted_at = time.monotonic()
            return
    raise SystemExit(f"relay {relay.name}: no output within {READY_TIMEOUT_S:.0f} s")


def drain(sock: zmq.Socket) -> None:
    end = time.monotonic() + DRAIN_S
    while time.monotonic() < end:
        if sock.poll(50):
            while sock.poll(0):
                sock.recv_multipart()


# -- measuring ----------------------------------------------------------------------------
def cpu_seconds(pid: int) -> float:
    """On-CPU time of every thread of ``pid`` so far (schedstat: nanoseconds)."""
    total = 0
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/schedstat") as f:
                total += int(f.read().split()[0])
        except (FileNotFoundError, ProcessLookupError):
            continue  # a thread that just ended
    return total / 1e9


def wakes(pid: int) -> int:
    """How often the main thread of ``pid`` has gone to sleep so far (its voluntary context
    switches): the relay's loop wakes once for each."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("voluntary_ctxt_switches:"):
                return int(line.split()[1])
    return 0


@dataclass
class Result:
    latencies: list[float] = field(default_factory=list)  # seconds
    cpu: float = 0.0
    wall: float = 0.0
    expected: int = 0
    wakes: int = 0  # of the relay's main thread
    counted: int = 0  # messages of the relay's counted topics received

    @property
    def counted_per_s(self) -> float:
        return self.counted / self.wall if self.wall else math.nan

    def percentile(self, q: float) -> float:
        if not self.latencies:
            return math.nan
        ordered = sorted(self.latencies)
        return ordered[min(len(ordered) - 1, int(q / 100 * len(ordered)))]

    @property
    def cores(self) -> float:
        return self.cpu / self.wall if self.wall else math.nan

    @property
    def wakes_per_s(self) -> float:
        return self.wakes / self.wall if self.wall else math.nan

    @property
    def lost(self) -> int:
        return self.expected - len(self.latencies)


def take_waiting(relay: Relay, frames: int, received: dict[int, float]) -> tuple[int, int]:
    """The messages waiting for the subscriber: each timed one's frame and arrival into
    ``received``; returns how many were timed and how many only counted."""
    assert relay.socket is not None
    timed = counted = 0
    while True:
        try:
            topic, payload = relay.socket.recv_multipart(zmq.NOBLOCK)
        except zmq.Again:
            return timed, counted
        now = time.monotonic()
        if relay.counted and topic.startswith(relay.counted):
            counted += 1
            continue
        timed += 1
        frame = relay.frame_of(payload, frames)
        if frame is not None and 0 <= frame < frames and frame not in received:
            received[frame] = now


def run_round(relay: Relay, sender: multiprocessing.connection.Connection, hz: float, cursors: int,
              seconds: float, into: Result) -> None:
    assert relay.socket is not None and relay.process is not None
    frames = int(hz * seconds)
    received: dict[int, float] = {}
    counted = 0
    time.sleep(max(0.0, relay.lifted_at + PERFORMANCE_END_S - time.monotonic()))
    settle(relay.process.pid)
    cpu0, wall0, wakes0 = cpu_seconds(relay.process.pid), time.monotonic(), wakes(relay.process.pid)
    sender.send((relay.port, hz, cursors, frames, False))
    sent: list[float] | None = None
    quiet_since = None
    while True:
        timed = 0
        if relay.socket.poll(20):
            timed, extra = take_waiting(relay, frames, received)
            counted += extra
        if timed:
            quiet_since = None
        elif sent is not None:  # quiet once the timed messages stop: the poses flow on meanwhile
            quiet_since = quiet_since or time.monotonic()
            if time.monotonic() - quiet_since >= DRAIN_S:
                break
        if sent is None and sender.poll():
            sent = sender.recv()
    into.cpu += cpu_seconds(relay.process.pid) - cpu0
    into.wakes += wakes(relay.process.pid) - wakes0
    into.wall += time.monotonic() - wall0
    into.expected += frames
    into.counted += counted
    into.latencies += [received[k] - sent[k] for k in received]
    sender.send((relay.port, hz, cursors, 0, True))  # every cursor up, after the measurement
    sender.recv()
    relay.lifted_at = time.monotonic()


def settle(pid: int, idle_cores: float = 0.05, window: float = 0.25, limit: float = 30.0) -> None:
    """Wait (up to ``limit`` seconds) until the relay is idle: what the last round left it to
    do (a performance's analysis) is not measured as this round's work."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        before = cpu_seconds(pid)
        time.sleep(window)
        if cpu_seconds(pid) - before < idle_cores * window:
            return


def cores_without_input(relays: list[Relay], seconds: float) -> dict[str, float]:
    """Each relay's CPU with no input at all, in turn: what its loop costs while nothing comes."""
    cores = {}
    for relay in relays:
        assert relay.process is not None
        time.sleep(max(0.0, relay.lifted_at + PERFORMANCE_END_S - time.monotonic()))
        settle(relay.process.pid)
        cpu0, wall0 = cpu_seconds(relay.process.pid), time.monotonic()
        time.sleep(seconds)
        cores[relay.name] = (cpu_seconds(relay.process.pid) - cpu0) / (time.monotonic() - wall0)
    return cores


def hid_replay(context: zmq.Context, seconds: float) -> Result | None:
    """fwd run on a real recording paced in real time: CPU, and latency above the fastest."""
    if not HID_RECORDING.is_file():
        return None
    endpoint = f"tcp://127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    command = fwd_command(f"replay:{HID_RECORDING}?realtime=1", endpoint, "--seconds", f"{seconds:g}", "--once")
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, CONTACT_TOPIC)
    sub.connect(endpoint)
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    offsets: list[float] = []
    wall0 = time.monotonic()
    first: float | None = None
    cpu = 0.0
    while process.poll() is None:
        if sub.poll(50):
            topic, payload = sub.recv_multipart()
            now = time.monotonic()
            if first is None:
                first, cpu0 = now, cpu_seconds(process.pid)
            offsets.append(now - json.loads(payload)["t"])
            last, cpu = now, cpu_seconds(process.pid) - cpu0
    sub.close(0)
    if first is None or len(offsets) < 2:
        return None
    fastest = min(offsets)
    return Result([o - fastest for o in offsets], cpu, last - first, len(offsets))


# -- the report ---------------------------------------------------------------------------
def measure(relays: list[Relay], sender: multiprocessing.connection.Connection, hz: float,
            cursors: int, seconds: float, rounds: int) -> dict[str, Result]:
    results = {relay.name: Result() for relay in relays}
    for number in range(rounds):
        order = relays if number % 2 == 0 else relays[::-1]
        for relay in order:
            run_round(relay, sender, hz, cursors, seconds, results[relay.name])
            drain(relay.socket)
    return results


def print_table(title: str, results: dict[str, Result]) -> None:
    print(f"\n{title}")
    print(f"{'relay':<12}{'p50 µs':>9}{'p99 µs':>9}{'p99.9 µs':>10}{'CPU cores':>11}{'wakes/s':>9}{'lost':>6}"
          f"{'p50 ×':>8}{'p99 ×':>8}{'p99.9 ×':>9}{'CPU ×':>8}")
    floor = results.get("floor")
    for name, r in results.items():
        row = f"{name:<12}{r.percentile(50) * 1e6:9,.0f}{r.percentile(99) * 1e6:9,.0f}" \
              f"{r.percentile(99.9) * 1e6:10,.0f}{r.cores:11.3f}{r.wakes_per_s:9.1f}{r.lost:6d}"
        if floor is not None:
            ratios = [r.percentile(q) / floor.percentile(q) for q in (50, 99, 99.9)] + [r.cores / floor.cores]
            row += "".join(f"{x:{w}.2f}" for x, w in zip(ratios, (8, 8, 9, 8)))
        print(row)
    for name, r in results.items():
        if r.counted:
            print(f"{name}: its subscriber also received {r.counted_per_s:,.0f} poses/s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="rounds per relay and load (alternating; default 3)")
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per round (default 5)")
    parser.add_argument("--hid-seconds", type=float, default=15.0, help="seconds of the HID replay (default 15)")
    parser.add_argument("--idle-seconds", type=float, default=5.0, help="seconds of each relay with no input (default 5)")
    parser.add_argument("--quick", action="store_true", help="1 round of 2 s, 5 s of HID")
    parser.add_argument("--thread-hop", action="store_true",
                        help="also fwd with a reader thread in front of the work loop (what the hop costs)")
    parser.add_argument("--load", action="append", metavar="HZxN",
                        help="frame rate and cursors of a table (repeatable; default 240x10 and 60x2)")
    parser.add_argument("--only", action="append", metavar="RELAY",
                        help="measure this relay alone (repeatable; e.g. --only fwd --only 'fwd +poses'; "
                        "the floor is always measured)")
    parser.add_argument("--no-extras", action="store_true", help="leave out the no-input and HID rows")
    parser.add_argument("--relay", nargs=3, metavar=("NAME", "PORT", "ENDPOINT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.relay:
        name, port, endpoint = args.relay
        relay = {"floor": floor_relay, "python-osc": python_osc_relay, "fwd-thread": fwd_with_a_reader_thread}[name]
        relay(int(port), endpoint)
        return 0
    if args.quick:
        args.rounds, args.seconds, args.hid_seconds, args.idle_seconds = 1, 2.0, 5.0, 2.0
    loads = [(float(hz), int(n)) for hz, n in (load.split("x") for load in args.load or ["240x10", "60x2"])]
    context = zmq.Context.instance()
    NO_POSES.write_text("[live]\nrate_hz = 0\n")
    relays = [r for r in make_relays(args.thread_hop) if not args.only or r.name in ("floor", *args.only)]
    spawn = multiprocessing.get_context("spawn")
    ours, theirs = spawn.Pipe()
    sender = spawn.Process(target=sender_main, args=(theirs,), daemon=True)
    sender.start()
    try:
        for relay in relays:
            start(relay, context)
        for relay in relays:
            wait_ready(relay, ours)
        print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, {args.rounds} alternating rounds "
              f"of {args.seconds:g} s per relay; UDP and ZeroMQ tcp on loopback")
        for hz, cursors in loads:
            results = measure(relays, ours, hz, cursors, args.seconds, args.rounds)
            print_table(f"TUIO 1.1, {hz:g} Hz x {cursors} cursors (× = ratio to the floor)", results)
        if args.no_extras:
            return 0
        idle = cores_without_input(relays, args.idle_seconds)
        print(f"\nNo input for {args.idle_seconds:g} s, CPU cores: "
              + ", ".join(f"{name} {cores:.4f}" for name, cores in idle.items()))
        hid = hid_replay(context, args.hid_seconds)
        if hid is None:
            print("\nHID replay: skipped (corpus recording not found)")
        else:
            print(f"\nHID replayed in real time ({HID_RECORDING.name}, {hid.expected} contact messages in "
                  f"{hid.wall:.1f} s): fwd CPU {hid.cores:.3f} cores; latency above the fastest message "
                  f"p50 {hid.percentile(50) * 1e6:,.0f} µs, p99 {hid.percentile(99) * 1e6:,.0f} µs, "
                  f"p99.9 {hid.percentile(99.9) * 1e6:,.0f} µs")
    finally:
        ours.send(None)
        for relay in relays:
            if relay.process is not None:
                relay.process.terminate()
                relay.process.wait(10)
            if relay.socket is not None:
                relay.socket.close(0)
        sender.join(5)
    return 0


if __name__ == "__main__":
    sys.exit(main())
