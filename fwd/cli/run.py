"""``fwd run`` — the daemon: devices in, everything published over ZeroMQ."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from fwd.analyzing import make_analyzer
from fwd.cli._common import StopFlag, add_seconds_argument, source_uri
from fwd.daemon import Daemon
from fwd.publish import DEFAULT_ENDPOINT, Publisher
from fwd.segment import SegmenterOptions


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run", help="run the daemon: read devices, publish over ZeroMQ",
        description="Read one or more devices, run the pipeline (tracking, segmentation, analysis) and publish "
        "contacts, footprints, performances, classes, paths, animations, device state and heartbeats on a "
        "ZeroMQ PUB endpoint. Prints what happens, line by line. Stops on Ctrl-C, SIGTERM or --seconds.",
        epilog="examples:\n  fwd run --device 'sim:?type=walk&count=0&realtime=1'\n"
        "  fwd run --device hidraw:/dev/hidraw0 --device tuio: --publish tcp://127.0.0.1:5556\n"
        "subscribe with `fwd listen` or the clients in examples/.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--device", action="append", required=True, metavar="URI", help="a device URI (repeatable)")
    parser.add_argument("--publish", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
                        help=f"ZeroMQ endpoint to bind (default {DEFAULT_ENDPOINT})")
    parser.add_argument("--finger-mm", type=float, metavar="F", help="the performer's finger length in mm")
    parser.add_argument("--idle-gap", type=float, default=0.8, metavar="S", help="seconds of no contact that end a performance")
    parser.add_argument("--quiet", action="store_true", help="print only device changes and performance ends")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    stop = StopFlag().install()
    publisher = Publisher(args.publish)
    daemon = Daemon(
        [source_uri(u) for u in args.device], publisher,
        options=SegmenterOptions(idle_gap=args.idle_gap),
        on_performance=make_analyzer(args.finger_mm),
        on_event=lambda kind, device, body: print_event(kind, device, body, args.quiet),
    )
    daemon.stop_event = stop.event
    print(f"fwd: publishing on {publisher.bound_endpoint}", file=sys.stderr, flush=True)
    try:
        daemon.start()
        daemon.run(args.seconds)
    finally:
        publisher.close()
    print(f"fwd: stopped after {daemon.frames} frames, {daemon.performances} performances", file=sys.stderr)
    return 0


def print_event(kind: str, device: str, body: dict[str, Any], quiet: bool) -> None:
    line = ""
    if kind == "device":
        line = f"device {device}: {body['state']}" + (f" ({body['error']})" if body.get("error") else "")
    elif kind == "performance" and body["state"] in ("begin", "end") and not body.get("discarded"):
        extra = f" type={body['type']}" if "type" in body else ""
        line = f"{device}: performance {body['performance']} {body['state']} ({len(body['footprints'])} footprints){extra}"
    elif kind == "footprint" and body["final"] and not quiet:
        merged = " merged" if body["merged"] else ""
        line = f"{device}: footprint at ({body['x']:.0f}, {body['y']:.0f}) mm{merged}"
    if line:
        print(f"{body.get('t', 0):10.3f}  {line}", flush=True)
