"""``fwd describe SOURCE`` — what a HID report descriptor says about a digitizer."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from fwd.cli._common import print_json
from fwd.errors import DescriptorError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "describe",
        help="describe a HID digitizer from its report descriptor",
        description="Read a HID report descriptor and describe the digitizer: surface size, contacts, "
        "reports, features, quirks. SOURCE is a hex string, a file of hex, a hid-recorder .hid file "
        "or a hidraw node. --json gives the keys of the corpus' parsed_summary.json "
        "(input_report_ids, touch_reports, ...).",
        epilog="examples:\n  fwd describe /dev/hidraw0\n  fwd describe touch.hid --json\n"
        "  fwd describe '05 0d 09 04 a1 01 ... c0'",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("source", metavar="SOURCE", help="hex string, hex file, .hid file or /dev/hidrawN")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.set_defaults(func=run)


def _sources(text: str) -> list[dict[str, Any]]:
    """Descriptors with what is known of their device (name, bus, ids)."""
    from fwd.drivers.hid.decoder import bus_number
    from fwd.drivers.hid.descriptor import parse_hex
    from fwd.drivers.hid.hidrecorder import read_hid_recording

    if text.startswith("hidraw:") or text.startswith("/dev/"):
        from fwd.drivers.hid.hidraw import HidrawDriver
        from fwd.drivers.uri import DeviceURI

        uri = text if text.startswith("hidraw:") else f"hidraw:{text}"
        with HidrawDriver(DeviceURI.parse(uri)) as driver:
            info = driver.info
            return [{"descriptor": driver.hid_descriptor or b"", "name": info.name, "bus": bus_number(info.bus),
                     "vendor_id": info.vendor_id, "product_id": info.product_id}]
    path = Path(text)
    looks_like_hex = all(c in "0123456789abcdefABCDEFxX, \n\t" for c in text)
    if not looks_like_hex and path.is_dir():
        raise DescriptorError(f"{text}: is a directory, not a descriptor, a .hid file or a hidraw node")
    if not looks_like_hex and path.is_file():
        if path.suffix == ".hid":
            return [
                {"descriptor": d.descriptor, "name": d.info.name, "bus": bus_number(d.info.bus),
                 "vendor_id": d.info.vendor_id, "product_id": d.info.product_id}
                for d in read_hid_recording(path)
            ]
        try:
            descriptor = parse_hex(path.read_text(errors="replace"))
        except DescriptorError as exc:
            raise DescriptorError(f"{path}: {exc}") from None
        return [{"descriptor": descriptor, "name": path.name, "bus": 3, "vendor_id": 0, "product_id": 0}]
    if any(sep in text for sep in ("/", "\\")) or text.endswith(".hid"):
        raise DescriptorError(f"{text}: no such file")
    return [{"descriptor": parse_hex(text), "name": "", "bus": 3, "vendor_id": 0, "product_id": 0}]


def run(args: argparse.Namespace) -> int:
    from fwd.drivers.hid.datasheet import datasheet
    from fwd.drivers.hid.descriptor import ReportDescriptor
    from fwd.drivers.hid.summary import summarize

    sources = _sources(args.source)
    if args.json:
        out = []
        for source in sources:
            summary = summarize(ReportDescriptor.parse(source["descriptor"]))
            summary.update({k: source[k] for k in ("name", "bus", "vendor_id", "product_id")})
            out.append(summary)
        print_json(out[0] if len(out) == 1 else {"devices": out})
        return 0
    for index, source in enumerate(sources):
        if index:
            print()
        print(datasheet(source["descriptor"], name=source["name"], bus=source["bus"],
                        vendor_id=source["vendor_id"], product_id=source["product_id"]))
    return 0
