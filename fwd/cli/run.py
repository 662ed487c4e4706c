"""``fwd run`` — the daemon: devices in, everything published over ZeroMQ."""

from __future__ import annotations

import argparse
import gc
import time
from typing import Any

import os
from dataclasses import replace
from pathlib import Path

from fwd.cli._common import add_seconds_argument, source_uri
from fwd.errors import ConfigError
from fwd.publish import DEFAULT_ENDPOINT
from fwd.service.config import (
    AnalysisSettings, ProfileSettings, PublishSettings, SegmentationSettings, Settings, checked, config_path, load_settings,
    option_type, udp_target,
)
from fwd.service.journal import setup_logging
from fwd.service.stages import EngineSink, engine_kinds, performance_hook
from fwd.service.supervisor import Service



def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run", help="run the daemon: read devices, publish over ZeroMQ",
        description="Read one or more devices, run the pipeline (tracking, segmentation, analysis) and publish "
        "contacts, footprints, performances, classes, paths, animations, device state and heartbeats on a "
        "ZeroMQ PUB endpoint. Prints what happens, line by line. Stops on Ctrl-C, SIGTERM or --seconds.",
        epilog="examples:\n  fwd run --device 'sim:?type=walk&count=0&realtime=1'\n"
        "  fwd run --device hidraw:/dev/hidraw0 --device tuio: --publish tcp://127.0.0.1:5556\n"
        "  fwd run --config /etc/fwd/fwd.toml     (what systemd runs; SIGHUP reloads it)\n"
        "  fwd run --device 'sim:?type=walk&count=0&realtime=1' --vmc 127.0.0.1:39539   (a VMC receiver)\n"
        "subscribe with `fwd listen` or the clients in examples/.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", metavar="FILE",
                        help="the configuration (default: $CONFIGURATION_DIRECTORY/fwd.toml, else /etc/fwd/fwd.toml; "
                        "read only when no --device is given, unless named)")
    parser.add_argument("--device", action="append", metavar="URI", help="a device URI (repeatable), added to the configured ones")
    parser.add_argument("--publish", metavar="ENDPOINT", type=option_type(PublishSettings, "endpoint"),
                        help=f"ZeroMQ endpoint to bind (default from the configuration, else {DEFAULT_ENDPOINT})")
    parser.add_argument("--vmc", action="append", metavar="HOST:PORT", type=checked(str, udp_target),
                        help="stream the live character over VMC to this receiver (repeatable; EVMC4U, VMC4B and "
                        "most listen on 127.0.0.1:39539), added to [vmc] target")
    parser.add_argument("--osc", action="append", metavar="HOST:PORT", type=checked(str, udp_target),
                        help="send /fwd/... OSC events to this receiver (repeatable), added to [osc] target")
    parser.add_argument("--finger-mm", type=option_type(ProfileSettings, "finger_mm"), metavar="F", help="the performer's finger length in mm")
    parser.add_argument("--model", type=option_type(AnalysisSettings, "model"), metavar="FILE",
                        help="classify with this model (written by `fwd train`; as [analysis] model)")
    parser.add_argument("--idle-gap", type=option_type(SegmentationSettings, "idle_gap_s"), metavar="S", help="seconds of no contact that end a performance (default 0.8)")
    parser.add_argument("--once", action="store_true",
                        help="stop when every device has ended instead of reconnecting with backoff")
    parser.add_argument("--quiet", action="store_true", help="print only device changes and performance ends")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config_file = _config_file(args)
    settings = load_settings(config_file) if config_file is not None else Settings()
    settings = _apply_options(settings, args)
    setup_logging(settings.service.log_level)
    engines = EngineSink(settings, lambda reloaded: _engine_targets(reloaded, args))
    service = Service(
        settings,
        config_file=config_file,
        extra_devices=[source_uri(u) for u in args.device or []],
        performance_hook=lambda s: performance_hook(s, args.finger_mm),
        on_event=lambda kind, device, body: on_event(kind, device, body, args.quiet, engines),
        # the printed lines carry no poses or contacts: only a VMC or OSC target takes those
        event_kinds=lambda reloaded: PRINTED_KINDS | engine_kinds(_engine_targets(reloaded, args)),
        reconnect=not args.once,
    )
    engines.current = lambda: service.settings  # a reload (SIGHUP) replaces them
    service.install_signals()
    try:
        status = service.run(args.seconds)  # it logs what it did, journald-prefixed under systemd
    finally:
        engines.close()
    # everything is closed and flushed: spare the exit a full garbage collection of the
    # scientific stack (0.1 s instead of 0.8 s measured on a busy 2-core machine)
    gc.freeze()
    return status


def _config_file(args: argparse.Namespace) -> Path | None:
    """The configuration to read: named, or the default one when no device is given."""
    if args.config or not args.device:
        path = config_path(args.config, os.environ)
        if not args.config and not path.exists():
            raise ConfigError(f"{path}: configuration file not found; give devices with --device URI "
                              "or a configuration with --config FILE (see systemd/fwd.toml)")
        return path
    return None


def _apply_options(settings: Settings, args: argparse.Namespace) -> Settings:
    """Command-line options override the configuration."""
    if args.publish:
        settings = replace(settings, publish=replace(settings.publish, endpoint=args.publish))
    if args.finger_mm is not None:  # the live character's scale too, not only the analysis'
        settings = replace(settings, profile=replace(settings.profile, finger_mm=args.finger_mm))
    if args.model is not None:
        settings = replace(settings, analysis=replace(settings.analysis, model=args.model))
    if args.idle_gap is not None:
        settings = replace(settings, segmentation=replace(settings.segmentation, idle_gap_s=args.idle_gap))
    return _engine_targets(settings, args)


def _engine_targets(settings: Settings, args: argparse.Namespace) -> Settings:
    """``--vmc`` / ``--osc`` added to the configured targets (also to a reloaded configuration)."""
    for name, extra in (("vmc", args.vmc), ("osc", args.osc)):
        if extra:
            section = getattr(settings, name)
            targets = tuple(dict.fromkeys((*section.target, *extra)))  # each target once
            settings = replace(settings, **{name: replace(section, target=targets)})
    return settings


def on_event(kind: str, device: str, body: dict[str, Any], quiet: bool, engines: EngineSink) -> None:
    print_event(kind, device, body, quiet)
    engines(kind, device, body)


def _size_known(info: dict[str, Any]) -> bool:
    return bool(info.get("width_mm")) and bool(info.get("height_mm"))


#: the kinds of message :func:`print_event` prints lines of
PRINTED_KINDS = frozenset({"device", "performance", "footprint"})


def print_event(kind: str, device: str, body: dict[str, Any], quiet: bool) -> None:
    """One line per device change, decided footprint and performance begin / end.

    Touch lines carry the device's stream time (when it was decided, so they never go back
    within a device's session); device lines carry the time of day, a clock of their own.
    """
    if kind == "device":
        line = f"device {device}: {body['state']}" + (f" ({body['error']})" if body.get("error") else "")
        if body["state"] == "open" and not _size_known(body.get("info") or {}):
            line += " (size unknown: positions below are device units, not mm)"
        now = time.time()
        print(f"{time.strftime('%H:%M:%S', time.localtime(now))}.{int(now % 1 * 1000):03d}  {line}", flush=True)
        return
    line = ""
    if kind == "performance" and body["state"] == "end":
        line = f"{device}: performance {body['performance']} " + performance_outcome(body)
    elif kind == "performance" and body["state"] == "begin" and not quiet:
        line = f"{device}: performance {body['performance']} begin"
    elif kind == "footprint" and body["final"] and not quiet:
        merged = " merged" if body["merged"] else ""
        line = f"{device}: footprint at ({body['x']:.0f}, {body['y']:.0f}) mm{merged}"
    if line:
        print(f"{body.get('t', 0):12.3f}  {line}", flush=True)


def performance_outcome(body: dict[str, Any]) -> str:
    """``end (7 footprints) type=walk``, ``end (7 footprints) unanalysed=overload`` or
    ``discarded (stray, 1 footprint)``, and why it ended."""
    footprints = len(body["footprints"])
    count = f"{footprints} footprint{'s' if footprints != 1 else ''}"
    cause = body.get("ended_by", "")
    why = f" [{cause}]" if cause and cause != "idle" else ""
    if body.get("discarded"):
        return f"discarded ({body['discarded']}, {count}){why}"
    extra = f" type={body['type']}" if "type" in body else ""
    if body.get("unanalysed"):
        extra += f" unanalysed={body['unanalysed']}"
    return f"end ({count}){extra}{why}"
