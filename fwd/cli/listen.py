"""``fwd listen ENDPOINT`` — subscribe to what fwd publishes and print it."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass

import zmq

from fwd import wire
from fwd.cli._common import StopFlag, add_seconds_argument
from fwd.errors import PublishError
from fwd.service.config import checked, positive


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "listen", help="print what an fwd daemon publishes",
        description="Subscribe to an fwd publisher and print each message as it arrives: topic, seq and body. "
        "Use it to check a setup end to end. --check validates every body against the wire schema and "
        "reports seq gaps (lost messages).",
        epilog="examples:\n  fwd listen\n  fwd listen tcp://127.0.0.1:5556 --kind footprint --kind performance\n"
        "  fwd listen --json --check --seconds 10",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("endpoint", nargs="?", default="tcp://127.0.0.1:5556", metavar="ENDPOINT",
                        help="the publisher's endpoint (default tcp://127.0.0.1:5556)")
    parser.add_argument("--kind", action="append", choices=wire.KINDS, help="only these kinds (repeatable)")
    parser.add_argument("--json", action="store_true", help="print {topic, body} objects, one per line")
    parser.add_argument("--check", action="store_true", help="validate bodies and report seq gaps")
    parser.add_argument("--connect-timeout", type=checked(float, positive), default=5.0, metavar="S",
                        help="fail if no publisher is reachable within S seconds (default 5)")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def _wait_connected(monitor: zmq.Socket, endpoint: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if monitor.poll(100):
            event = zmq.utils.monitor.recv_monitor_message(monitor)
            if event["event"] == zmq.EVENT_CONNECTED:
                return
    raise PublishError(f"no publisher reachable at {endpoint} within {timeout:g} s (is `fwd run` running?)")


def run(args: argparse.Namespace) -> int:
    import zmq.utils.monitor  # noqa: F401 - used by _wait_connected

    stop = StopFlag().install()
    context = zmq.Context.instance()
    socket = context.socket(zmq.SUB)
    socket.setsockopt(zmq.LINGER, 0)
    monitor = socket.get_monitor_socket(zmq.EVENT_CONNECTED)
    try:  # both sockets closed on every way out: an open one makes the exit wait in zmq_ctx_term
        return _listen(socket, monitor, args, stop)
    finally:
        monitor.close(0)
        socket.close(0)


def _listen(socket: zmq.Socket, monitor: zmq.Socket, args: argparse.Namespace, stop: StopFlag) -> int:
    try:
        socket.connect(args.endpoint)
    except zmq.ZMQError as exc:
        raise PublishError(f"cannot connect to {args.endpoint}: {exc.strerror}") from None
    for kind in args.kind or [""]:
        socket.setsockopt(zmq.SUBSCRIBE, f"fwd.v1.{kind}".encode() if kind else b"fwd.v1.")
    _wait_connected(monitor, args.endpoint, args.connect_timeout)
    deadline = None if args.seconds is None else time.monotonic() + args.seconds
    last_seq: dict[bytes, int] = {}
    tally = CheckTally()
    try:
        while not stop.stopped and (deadline is None or time.monotonic() < deadline):
            if not socket.poll(100):
                continue
            topic, payload = socket.recv_multipart()
            tally.messages += 1
            tally.problems += show(topic, payload, args, last_seq, tally)
    finally:
        if args.check:  # a summary also when all was well: silence alone proves nothing
            print(tally.line(), file=sys.stderr)
    return 1 if args.check and tally.problems else 0


@dataclass
class CheckTally:
    """What ``--check`` saw: messages, schema problems and messages lost (seq gaps)."""

    messages: int = 0
    problems: int = 0
    lost: int = 0

    def line(self) -> str:
        if not (self.problems or self.lost):
            return f"check: {self.messages} message(s), all valid, no seq gaps"
        return f"check: {self.messages} message(s), {self.problems} problem(s), {self.lost} lost (seq gaps)"


def show(topic: bytes, payload: bytes, args: argparse.Namespace, last_seq: dict[bytes, int],
         tally: CheckTally | None = None) -> int:
    try:
        kind, _ = wire.parse_topic(topic)
        body = json.loads(payload)
    except (ValueError, UnicodeDecodeError) as exc:
        print(f"malformed message on {topic!r}: {exc}", file=sys.stderr)
        return 1
    if kind == "snapshot":  # a late joiner's catch-up: the messages it carries, one by one
        return sum(show(inner, wire.encode(message), args, last_seq) for inner, message in wire.unpack_snapshot(body))
    problems = 0
    if args.check:
        for problem in wire.validate(kind, body):
            print(f"schema: {topic.decode()}: {problem}", file=sys.stderr)
            problems += 1
        seq = body.get("seq", 0)
        previous = last_seq.get(topic)
        if previous is not None and seq > previous + 1:
            print(f"gap: {topic.decode()}: lost {seq - previous - 1} message(s)", file=sys.stderr)
            if tally is not None:
                tally.lost += seq - previous - 1
        last_seq[topic] = max(seq, previous or 0)
    if args.json:
        sys.stdout.write(json.dumps({"topic": topic.decode(), "body": body}) + "\n")
    else:
        sys.stdout.write(f"{topic.decode():<40} seq {body.get('seq', '?'):<6} {summary(kind, body)}\n")
    sys.stdout.flush()
    return problems


def summary(kind: str, body: dict) -> str:
    if kind == "contact":
        return " ".join(f"{c['event']}#{c['id']}({c['x']:.0f},{c['y']:.0f})" for c in body.get("contacts", []))
    if kind == "footprint":
        return f"perf {body.get('performance')} at ({body.get('x', 0):.0f}, {body.get('y', 0):.0f}) merged={body.get('merged')} final={body.get('final')}"
    if kind == "performance":
        return f"perf {body.get('performance')} {body.get('state')} footprints={len(body.get('footprints', []))}"
    if kind == "device":
        return f"{body.get('state')} {body.get('info', {}).get('name')} {body.get('error', '')}"
    if kind == "class":
        return f"perf {body.get('performance')} type={body.get('type')}"
    return json.dumps({k: v for k, v in body.items() if k not in ('v', 'seq')})[:120]
