"""``fwd devices`` — HID digitizers present, and which backend can open them."""

from __future__ import annotations

import argparse

from fwd.cli._common import fmt, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "devices",
        help="list touch digitizers present",
        description="List HID touch digitizers: from sysfs (/sys/class/hidraw), hidapi enumeration and USB, "
        "with name, ids, node, size in mm, max contacts and the backends that can open each.",
        epilog="examples:\n  fwd devices\n  fwd devices --json\n  fwd devices --root /tmp/fake-sysfs",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list")
    parser.add_argument("--root", default="/", help="filesystem root holding sys/class/hidraw (default /)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fwd.drivers.hid.enumerate import find_digitizers

    found = find_digitizers(args.root, include_libraries=args.root == "/")
    if args.json:
        print_json([d.to_json() for d in found])
        return 0
    if not found:
        print("no touch digitizer found (hidraw nodes need read permission: see systemd/70-fwd.rules)")
        return 0
    for d in found:
        print(
            f"{d.uri:<28} {d.name}  [{d.bus} {d.vendor_id:04x}:{d.product_id:04x}]  "
            f"{fmt(d.width_mm)} x {fmt(d.height_mm)} mm, {d.max_contacts} contacts, backends: {', '.join(d.backends)}"
        )
    return 0
