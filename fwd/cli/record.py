"""``fwd record SOURCE -o FILE`` — write a crash-safe recording of a source."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import IO, TYPE_CHECKING

from fwd.cli._common import StopFlag, add_seconds_argument, add_source_argument, frames, open_source, parse_labels
from fwd.errors import ConfigError
from fwd.record import RecordingHeader, RecordingWriter

if TYPE_CHECKING:
    from fwd.drivers.base import Driver


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "record", help="record a source to a .fwdrec (or .hid) file",
        description="Record a source. Sources with raw records (HID reports, TUIO datagrams) are stored raw, "
        "so replay decodes them again with the same decoder; other sources are stored frame by frame. "
        "Every record is flushed as it is written: a crash loses at most the last line.",
        epilog="examples:\n  fwd record 'sim:?type=walk&subject=ana' -o walk.fwdrec\n"
        "  fwd record hidraw:/dev/hidraw0 -o table.fwdrec --seconds 30 --label type=run --label subject=ana "
        "--label finger_mm=78\n  fwd record hidraw:/dev/hidraw0 -o table.hid --format hid",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_source_argument(parser)
    parser.add_argument("-o", "--output", required=True, type=Path, metavar="FILE", help="the file to write")
    parser.add_argument("--format", choices=("fwdrec", "hid"), default=None,
                        help="fwdrec (default) or hid (hid-recorder text, HID sources only); default from the file suffix")
    parser.add_argument("--label", action="append", metavar="KEY=VALUE",
                        help="a label stored in the header (type, subject, finger_mm, ...); repeatable")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    labels = parse_labels(args.label)
    fmt = args.format or ("hid" if args.output.suffix.lower() == ".hid" else "fwdrec")
    driver = open_source(args.source)
    stop = StopFlag().install()
    if fmt == "hid":
        count = record_hid(driver, args.output, stop, args.seconds)
    else:
        count = record_fwdrec(driver, args.output, labels, stop, args.seconds)
    print(f"recorded {count} records to {args.output}", file=sys.stderr)
    return 0


def record_fwdrec(driver: Driver, path: Path, labels: dict, stop: StopFlag, seconds: float | None) -> int:
    writer: RecordingWriter | None = None
    raw_seen = False
    backlog: list[tuple[float, str, bytes]] = []

    def on_raw(t: float, kind: str, data: bytes) -> None:
        nonlocal raw_seen
        raw_seen = True
        if writer is None:
            backlog.append((t, kind, data))  # raw records before the first frame
        else:
            writer.write_raw(t, kind, data)

    driver.raw_sink = on_raw
    ended = False
    try:
        for frame in frames(driver, stop, seconds):
            if writer is None:
                writer = RecordingWriter(path, header_of(driver, labels))
                for record in backlog:
                    writer.write_raw(*record)
            if not raw_seen:
                writer.write_frame(frame)
        ended = True
    finally:
        # a source that failed before giving anything leaves no empty recording behind;
        # one that ended without frames, or failed after raw records, is written
        if writer is None and (ended or backlog):
            writer = RecordingWriter(path, header_of(driver, labels))
            for record in backlog:
                writer.write_raw(*record)
        if writer is not None:
            writer.close()
    return writer.records - 1 if writer is not None else 0


def header_of(driver: Driver, labels: dict) -> RecordingHeader:
    return RecordingHeader(
        driver=driver.uri.scheme, device=driver.info, labels={**driver.labels, **labels},
        hid_descriptor=driver.hid_descriptor, decoder=driver.decoder_settings,
    )


def record_hid(driver: Driver, path: Path, stop: StopFlag, seconds: float | None) -> int:
    """A hid-recorder file, written as reports arrive (line-buffered: a crash keeps all but
    the line being written)."""
    from fwd.drivers.hid.hidrecorder import RecordedHidDevice, event_line, format_hid_recording

    count = 0
    out: IO[str] | None = None
    backlog: list[tuple[float, bytes]] = []

    def on_raw(t: float, kind: str, data: bytes) -> None:
        nonlocal count
        if kind != "hid":
            return
        count += 1
        if out is None:
            backlog.append((t, data))
        else:
            out.write(event_line(t, data) + "\n")

    driver.raw_sink = on_raw
    try:
        for _ in frames(driver, stop, seconds):
            if out is None:
                if driver.hid_descriptor is None:
                    raise ConfigError(f"{driver.uri.text}: --format hid needs a HID source (this one has no report descriptor)")
                out = open(path, "w", encoding="utf-8", buffering=1)
                out.write(format_hid_recording([RecordedHidDevice(driver.info, driver.hid_descriptor, [])]))
                for t, data in backlog:
                    out.write(event_line(t, data) + "\n")
    finally:
        if out is not None:
            out.close()
    if out is None:
        raise ConfigError(f"{driver.uri.text}: nothing to record in hid format (no frames from a HID source)")
    return count
