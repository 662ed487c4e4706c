"""``fwd diag SOURCE``: is this touch table working, and how well?"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fwd.cli._common import source_uri
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.record import RecordingHeader
from fwd.service.config import checked, not_negative

if TYPE_CHECKING:  # the diagnosis needs numpy: imported when one runs, not to build the parser
    from fwd.service.diag import Diagnostics, DiagReport
    from fwd.service.diag_hid import HidObserver
    from fwd.service.diag_tuio import TuioObserver

#: exit status when the diagnosis found a problem (1 is an error of fwd itself)
PROBLEMS_FOUND = 3


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "diag",
        help="diagnose a touch device or recording",
        description="Read SOURCE (a device URI: hidraw:/dev/hidraw0, tuio:udp://127.0.0.1:3333, "
        "replay:FILE, sim:) and report device facts, report and frame rate, contacts per frame, "
        "timing jitter, late and dropped frames, parse errors, contacts released by timeout, "
        "coverage of the active area, and one verdict line per problem. Exit status 3 when a "
        "problem was found. Touch the table while it runs.",
        epilog="examples:\n  fwd diag hidraw:/dev/hidraw0 --seconds 20     (touch the whole table meanwhile)\n"
        "  fwd diag tuio:udp://127.0.0.1:3333 --json\n  fwd diag session.hid --plot session.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="SOURCE", help="device URI, or a recording file (.fwdrec, .hid)")
    parser.add_argument("--seconds", type=checked(float, not_negative), default=None, metavar="N",
                        help="stop after N seconds (of wall time or of the recording); default: "
                        "until a recording ends, 10 s for a live device")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--plot", metavar="FILE.png",
                        help="plot contacts over time and active contacts (needs the 'plot' extra)")
    parser.set_defaults(func=run)


def decoder_facts(driver: Driver) -> dict[str, Any]:
    """Facts only the decoder knows (hybrid frames, Scan Time wraps), if the driver tells.

    A driver may expose ``decoder_facts``: a mapping, an object with ``to_json()``, or a
    method returning either.
    """
    from fwd.drivers.tuio.decoder import TuioDecoder
    from fwd.service.diag_tuio import tuio_facts

    source: Any = getattr(driver, "decoder_facts", None)
    decoder = getattr(driver, "decoder", None)
    if source is None and isinstance(decoder, TuioDecoder):
        return tuio_facts(decoder)  # a live TUIO driver's own decoder
    if callable(source):
        source = source()
    if hasattr(source, "to_json"):
        source = source.to_json()
    return dict(source) if isinstance(source, Mapping) else {}


def diagnose(driver: Driver, seconds: float | None, poll: float = 0.25) -> tuple[Diagnostics, DiagReport]:
    """Read ``driver`` until it is exhausted or ``seconds`` pass (host or stream time)."""
    from fwd.service.diag import Diagnostics
    from fwd.service.diag_hid import HidObserver
    from fwd.service.diag_tuio import TuioObserver

    diagnostics = Diagnostics()
    observer: HidObserver | TuioObserver | None = None

    def sink(t: float, kind: str, data: bytes) -> None:
        nonlocal observer
        diagnostics.add_raw(t, kind, data)
        if observer is None and kind == "osc" and isinstance(getattr(driver, "header", None), RecordingHeader):
            observer = TuioObserver(driver.header.decoder, driver.header.device)  # type: ignore[attr-defined]
        if observer is not None:
            observer.feed(t, kind, data)

    driver.raw_sink = sink
    with driver:
        diagnostics.info = driver.info
        if driver.hid_descriptor is not None:
            observer = HidObserver(driver.hid_descriptor, driver.info, driver.device_id, driver.decoder_settings)
        live_limit = 10.0 if seconds is None else seconds
        started = time.monotonic()
        first_t: float | None = None
        while not driver.exhausted:
            frame = driver.read(poll)
            if frame is not None:
                diagnostics.add_frame(frame)
                first_t = frame.t if first_t is None else first_t
                if seconds is not None and frame.t - first_t >= seconds:
                    break
            if time.monotonic() - started >= live_limit and not _is_recording(driver):
                break
        facts = decoder_facts(driver) or (observer.facts() if observer is not None else {})
        if driver.stats.kernel_drops:
            facts["kernel_drops"] = driver.stats.kernel_drops
        discarded = driver.stats.to_json()["discarded"]
        report = diagnostics.report(driver.stats.parse_errors, driver.stats.drops, facts, discarded)
    return diagnostics, report


def plot_title(diagnostics: Diagnostics, source: str) -> str:
    """Device name and source; a recording is named by its file name, not its whole path."""
    name = diagnostics.info.name if diagnostics.info else ""
    scheme, _, rest = source_uri(source).partition(":")
    shown = f"{scheme}:{Path(rest.split('?')[0]).name}" if scheme == "replay" else source
    return f"{name} ({shown})" if name else shown


def _is_recording(driver: Driver) -> bool:
    return driver.uri.scheme == "replay"


def run(args: argparse.Namespace) -> int:
    driver = open_driver(source_uri(args.source))
    diagnostics, report = diagnose(driver, args.seconds)
    if args.plot:
        from fwd.service.diagplot import plot_diagnostics

        plot_diagnostics(diagnostics, args.plot, title=plot_title(diagnostics, args.source))
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        print("\n".join(report.lines()))
        if args.plot:
            print(f"plot: {args.plot}")
    return PROBLEMS_FOUND if any(v.level == "problem" for v in report.verdicts) else 0
