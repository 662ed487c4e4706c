"""Floods a running `fwd run` for a bounded time and measures what a service manager sees.

`fwd run` starts as systemd runs it (NOTIFY_SOCKET and WATCHDOG_USEC point at a socket this
script creates) with two devices: a TUIO/UDP port on 127.0.0.1 and a simulated walker that
never waits (`realtime=0`: a source faster than the pipeline). For --seconds it is flooded
at once by TUIO datagrams sent as fast as one process can, subscribe frames with long
distinct prefixes, one connection streaming distinct refused subscriptions for the whole
flood (reconnecting when it is cut, as ZeroMQ peers do), raw TCP connections sending junk,
and subscribers that never read.
It prints a table: RSS before and after, the watchdog ping cadence during the flood,
heartbeats and the losses they report, and the time from SIGTERM to exit.
Run: python bench/flood.py [--seconds S] [--prefixes N] [--prefix-kib K] [--refused-bytes B] [--stuck N]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zmq
from pythonosc.osc_message_builder import OscMessageBuilder

READY_TIMEOUT_S = 120.0
WATCHDOG_USEC = 1_000_000  # fwd pings at half of it
FAST = "sim:?type=walk&count=0&realtime=0&name=fast"


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    """Resident memory from /proc (Linux); NaN elsewhere."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def tuio_bundle(fseq: int) -> bytes:
    """A TUIO 1.1 cursor bundle: one finger sliding, frame number ``fseq``."""
    def message(*args: object) -> bytes:
        builder = OscMessageBuilder(address="/tuio/2Dcur")
        for arg in args:
            builder.add_arg(arg)
        return builder.build().dgram

    x = 0.2 + (fseq % 500) / 1000
    parts = [message("source", "flood"), message("alive", 1), message("set", 1, x, 0.5, 0.0, 0.0, 0.0),
             message("fseq", fseq)]
    body = b"".join(len(p).to_bytes(4, "big") + p for p in parts)
    return b"#bundle\x00" + (1).to_bytes(8, "big") + body


class Notifications(threading.Thread):
    """Collects (host time, message) from the NOTIFY_SOCKET the daemon writes to."""

    def __init__(self, path: str) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.2)
        self.seen: list[tuple[float, str]] = []
        self.ready = threading.Event()
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            try:
                text = self.sock.recv(4096).decode()
            except TimeoutError:
                continue
            self.seen.append((time.monotonic(), text))
            if text.startswith("READY=1"):
                self.ready.set()

    def pings(self, start: float, end: float) -> list[float]:
        return [t for t, text in self.seen if text == "WATCHDOG=1" and start <= t <= end]


def flood_udp(port: int, until: float, sent: list[int]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        fseq = 0
        while time.monotonic() < until:
            for _ in range(200):  # check the clock every 200 datagrams
                fseq += 1
                try:
                    sender.sendto(tuio_bundle(fseq), ("127.0.0.1", port))
                except OSError:
                    pass  # a full send buffer: the flood goes on
            sent[0] = fseq


def subscribe_flood(context: zmq.Context, endpoint: str, prefixes: int, size: int) -> zmq.Socket:
    """One connection subscribing to ``prefixes`` distinct prefixes of ``size`` bytes."""
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    sub.connect(endpoint)
    for n in range(prefixes):
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.%08d" % n + b"x" * (size - 15))
    return sub


def stream_refused(context: zmq.Context, endpoint: str, until: float, size: int, sent: list[int]) -> None:
    """Distinct subscriptions no fwd topic matches, as fast as ZeroMQ takes them, until ``until``."""
    sock = context.socket(zmq.XSUB)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.SNDHWM, 1000)
    sock.connect(endpoint)
    n = 0
    try:
        while time.monotonic() < until:
            try:
                sock.send(b"\x01" + (b"refused.%010d." % n).ljust(size, b"r"), zmq.NOBLOCK)
                n += 1
            except zmq.Again:
                time.sleep(0.001)
    finally:
        sent[0] = n
        sock.close(0)


def junk_connections(port: int, count: int) -> list[socket.socket]:
    connections = []
    for n in range(count):
        try:
            connection = socket.create_connection(("127.0.0.1", port), timeout=2)
            connection.sendall(b"GET / HTTP/1.0\r\n\r\n" + bytes(range(256)) * 4)
            connections.append(connection)
        except OSError:
            break
    return connections


def stuck_subscribers(context: zmq.Context, endpoint: str, count: int) -> list[zmq.Socket]:
    subs = []
    for _ in range(count):
        sub = context.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.setsockopt(zmq.RCVHWM, 1)
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        sub.connect(endpoint)
        subs.append(sub)  # never read
    return subs


def read_heartbeats(sub: zmq.Socket, until: float) -> list[dict[str, Any]]:
    beats = []
    while time.monotonic() < until:
        if sub.poll(100):
            beats.append(json.loads(sub.recv_multipart()[1]))
    return beats


def config(tuio_port: int, publish_port: int) -> str:
    return (
        f'[[devices]]\nuri = "tuio:udp://127.0.0.1:{tuio_port}"\nname = "table"\n'
        f'[[devices]]\nuri = "{FAST}"\nname = "fast"\n'
        f'[publish]\nendpoint = "tcp://127.0.0.1:{publish_port}"\n'
    )


def run(args: argparse.Namespace, directory: Path) -> list[tuple[str, str]]:
    tuio_port, publish_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    endpoint = f"tcp://127.0.0.1:{publish_port}"
    (directory / "fwd.toml").write_text(config(tuio_port, publish_port))
    notifications = Notifications(str(directory / "notify"))
    notifications.start()
    env = {**os.environ, "NOTIFY_SOCKET": str(directory / "notify"), "WATCHDOG_USEC": str(WATCHDOG_USEC)}
    log = (directory / "stderr").open("w")
    process = subprocess.Popen([sys.executable, "-m", "fwd", "run", "--config", str(directory / "fwd.toml"), "--quiet"],
                               stdout=subprocess.DEVNULL, stderr=log, env=env)
    context = zmq.Context()
    try:
        if not notifications.ready.wait(READY_TIMEOUT_S):
            raise SystemExit(f"fwd run sent no READY=1 within {READY_TIMEOUT_S:g} s")
        time.sleep(1.0)  # settle: the first frames, the first heartbeat
        before = rss_mb(process.pid)
        reader = context.socket(zmq.SUB)
        reader.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.hb")
        reader.connect(endpoint)
        start = time.monotonic()
        until = start + args.seconds
        sent = [0]
        udp = threading.Thread(target=flood_udp, args=(tuio_port, until, sent), daemon=True)
        udp.start()
        streamed = [0]
        streamer = threading.Thread(target=stream_refused, args=(context, endpoint, until, args.refused_bytes, streamed),
                                    daemon=True)
        streamer.start()
        flooder = subscribe_flood(context, endpoint, args.prefixes, args.prefix_kib * 1024)
        junk = junk_connections(publish_port, args.junk)
        stuck = stuck_subscribers(context, endpoint, args.stuck)
        beats = read_heartbeats(reader, until)
        udp.join()
        streamer.join()
        after = rss_mb(process.pid)
        end = time.monotonic()
        signalled = time.monotonic()
        process.send_signal(signal.SIGTERM)
        status = process.wait(timeout=60)
        to_exit = time.monotonic() - signalled
        for s in (flooder, reader, *stuck):
            s.close(0)
        for connection in junk:
            connection.close()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        notifications.stop.set()
        context.destroy(linger=0)
        log.close()
    return table(args, before, after, notifications.pings(start, end), end - start, beats, sent[0], streamed[0],
                 to_exit, status)


def table(args: argparse.Namespace, before: float, after: float, pings: list[float], seconds: float,
          beats: list[dict[str, Any]], datagrams: int, streamed: int, to_exit: float,
          status: int) -> list[tuple[str, str]]:
    gaps = [b - a for a, b in zip(pings, pings[1:])]
    stats = beats[-1].get("stats", {}) if beats else {}
    publisher = beats[-1].get("publisher", {}) if beats else {}
    table_stats, fast = stats.get("table", {}), stats.get("fast", {})
    expected = WATCHDOG_USEC / 2e6
    rows = [
        ("flood", f"{seconds:.1f} s"),
        ("TUIO datagrams sent", f"{datagrams} ({datagrams / seconds:.0f}/s)"),
        ("subscribe frames", f"{args.prefixes} x {args.prefix_kib} KiB"),
        ("refused subscriptions streamed", f"{streamed} x {args.refused_bytes} B"),
        ("publisher: refused / connections cut",
         f"{json.dumps(publisher.get('refused', {}))} / {publisher.get('cut', 0)}"),
        ("junk TCP connections / stuck subscribers", f"{args.junk} / {args.stuck}"),
        ("RSS before / after (MB)", f"{before:.0f} / {after:.0f}"),
        ("watchdog pings (every %.2f s due)" % expected, f"{len(pings)} of {seconds / expected:.0f}"),
        ("ping interval median / max (s)",
         f"{statistics.median(gaps):.2f} / {max(gaps):.2f}" if gaps else "no pings"),
        ("heartbeats received", f"{len(beats)}"),
        ("table: reports / kernel_drops / drops",
         f"{table_stats.get('reports', 0)} / {table_stats.get('kernel_drops', 0)} / {table_stats.get('drops', 0)}"),
        ("table: discarded", json.dumps(table_stats.get("discarded", {})) or "{}"),
        ("fast: frames / drops", f"{fast.get('frames', 0)} / {fast.get('drops', 0)}"),
        ("SIGTERM to exit (s)", f"{to_exit:.2f}"),
        ("exit status", f"{status}"),
    ]
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="how long the flood lasts (default 10)")
    parser.add_argument("--prefixes", type=int, default=200, help="distinct subscription prefixes (default 200)")
    parser.add_argument("--prefix-kib", type=int, default=16, help="size of each prefix in KiB (default 16)")
    parser.add_argument("--refused-bytes", type=int, default=243,
                        help="size of each streamed refused subscription (default 243)")
    parser.add_argument("--junk", type=int, default=20, help="raw TCP connections sending junk (default 20)")
    parser.add_argument("--stuck", type=int, default=5, help="subscribers that never read (default 5)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fwd-flood-") as folder:
        rows = run(args, Path(folder))
    width = max(len(name) for name, _ in rows)
    print(f"{'measure':<{width}}  value")
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    status_ok = rows[-1][1] == "0"
    return 0 if status_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
