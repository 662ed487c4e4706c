"""``fwd replay FILE`` — play a recording through the whole pipeline, printing and publishing."""

from __future__ import annotations

import argparse
import logging
import sys

from fwd.analyzing import make_analyzer
from fwd.cli._common import StopFlag, add_model_argument, chosen_model
from fwd.cli.demo import PROGRAMME, demo_recording_name
from fwd.cli.run import PRINTED_KINDS, print_event
from fwd.daemon import DEVICE_STATE_RECORD, Daemon
from fwd.publish import Publisher
from fwd.service.config import checked, positive


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay", help="play a recording through the pipeline",
        description="Play a recording (.fwdrec, or hid-recorder .hid) through the same decoders and pipeline as a "
        "live device, printing footprints and performances; optionally publish like `fwd run`.",
        epilog=f"examples:\n  fwd replay fwd-demo/{demo_recording_name(1, *PROGRAMME[0])}     (after `fwd demo`)\n  fwd replay session.fwdrec --realtime --publish tcp://127.0.0.1:5556",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", help="the recording")
    parser.add_argument("--realtime", action="store_true", help="pace records as they were recorded")
    parser.add_argument("--speed", type=checked(float, positive), default=None, metavar="F", help="playback speed factor of --realtime (given alone, it implies --realtime)")
    parser.add_argument("--publish", metavar="ENDPOINT", help="also publish on this ZeroMQ endpoint")
    parser.add_argument("--quiet", action="store_true", help="print only performance ends")
    add_model_argument(parser)
    parser.set_defaults(func=run)


def _not_a_device_state(record: logging.LogRecord) -> bool:
    """The device lines replay prints already say why a device failed: log it only once."""
    return not hasattr(record, DEVICE_STATE_RECORD)


def replay_uri(file: str, realtime: bool, speed: float | None) -> str:
    """The device URI replaying ``file``; a speed means pacing (never silently ignored)."""
    if realtime or speed is not None:
        return f"replay:{file}?realtime=1&speed={speed or 1.0}"
    return f"replay:{file}"


def run(args: argparse.Namespace) -> int:
    stop = StopFlag().install()
    publisher = Publisher(args.publish) if args.publish else None
    daemon = Daemon([replay_uri(args.file, args.realtime, args.speed)], publisher, on_performance=make_analyzer(model=chosen_model(args)),
                    on_event=lambda kind, device, body: print_event(kind, device, body, args.quiet),
                    event_kinds=PRINTED_KINDS)
    daemon.stop_event = stop.event
    daemon_log = logging.getLogger("fwd.daemon")
    daemon_log.addFilter(_not_a_device_state)
    try:
        daemon.start()
        daemon.run()
    finally:
        daemon_log.removeFilter(_not_a_device_state)
        if publisher is not None:
            publisher.close()
    failed = [s for s in daemon.slots.values() if s.state == "failed"]
    print(f"replayed {daemon.frames} frames, {performance_summary(daemon)}", file=sys.stderr)
    return 1 if failed else 0


def performance_summary(daemon: Daemon) -> str:
    """``5 performances (3 analysed, 2 discarded: stray=2)``: every one that began."""
    discarded = sum(daemon.discarded.values())
    reasons = ", ".join(f"{reason}={n}" for reason, n in sorted(daemon.discarded.items()))
    detail = f"{daemon.performances} analysed, {discarded} discarded" + (f": {reasons}" if reasons else "")
    return f"{daemon.begun} performance{'s' if daemon.begun != 1 else ''} ({detail})"
