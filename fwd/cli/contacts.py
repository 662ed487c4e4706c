"""``fwd contacts SOURCE`` — touch events (down / move / up) as they happen."""

from __future__ import annotations

import argparse
import math
import sys

from fwd.cli._common import StopFlag, add_seconds_argument, add_source_argument, fmt, open_source, print_json, quiet_ticks
from fwd.model import DeviceInfo, TouchEvent, json_value
from fwd.pipeline import release_timeout_for
from fwd.tracker import Tracker


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "contacts", help="print touch events from a source",
        description="Print every touch event (down, move, up) of a source, one line each, as it happens. "
        "Ids are fwd's stable touch ids. With --json each line is an object with exactly event, id, t, x, y, "
        "major, minor, angle, pressure, device (null where unknown).",
        epilog="examples:\n  fwd contacts 'sim:?type=walk' --json\n  fwd contacts replay:session.fwdrec\n  "
        "fwd contacts hidraw:/dev/hidraw0 --seconds 10",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_source_argument(parser)
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def event_json(event: TouchEvent) -> dict:
    c = event.contact
    return {
        "event": event.kind, "id": c.id, "t": c.t, "x": c.x, "y": c.y, "major": json_value(c.major),
        "minor": json_value(c.minor), "angle": json_value(c.angle), "pressure": json_value(c.pressure),
        "device": event.device or None,
    }


def run(args: argparse.Namespace) -> int:
    stop = StopFlag().install()
    driver = open_source(args.source)
    tracker = Tracker(release_timeout_for(driver))
    units = ""
    for item in quiet_ticks(driver, stop, args.seconds):
        if not units:  # the driver knows its size once it is open
            units = _units(driver.info, args.source)
        # a quiet moment: the tracker releases touches of a device that went silent
        events = tracker.tick(item) if isinstance(item, float) else tracker.feed(item)
        for event in events:
            show(event, args.json, units)
    for event in tracker.flush():
        show(event, args.json, units or "mm")
    return 0


def _units(info: DeviceInfo, source: str) -> str:
    """mm, or device units (said once on stderr) for a device whose size is unknown, such as
    an evemu recording with Resolution 0."""
    if math.isfinite(info.width_mm) and math.isfinite(info.height_mm):
        return "mm"
    print(f"fwd contacts: {source}: the device's size is unknown: x and y are device units, not mm",
          file=sys.stderr, flush=True)
    return "units"


def show(event: TouchEvent, as_json: bool, units: str = "mm") -> None:
    if as_json:
        print_json(event_json(event))
        return
    c = event.contact
    print(f"{c.t:10.3f}  {event.kind:<4}  touch {c.id:<4} x {fmt(c.x):>7} y {fmt(c.y):>7} {units}"
          f"  ellipse {fmt(c.major)}x{fmt(c.minor)}  {event.device}", flush=True)
