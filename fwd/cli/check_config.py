"""``fwd check-config``: validate the service configuration without starting anything."""

from __future__ import annotations

import argparse
import os

from fwd.service.config import Settings, config_path, load_settings, require_devices


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check-config",
        help="validate fwd.toml (the service configuration)",
        description="Read and validate the configuration `fwd run` would use: --config FILE, "
        "else $CONFIGURATION_DIRECTORY/fwd.toml, else /etc/fwd/fwd.toml. Mistakes are "
        "reported as FILE:LINE: KEY: problem; exit status 1.",
        epilog="examples:\n  fwd check-config                          (the file fwd run would read)\n"
        "  fwd check-config --config /etc/fwd/fwd.toml && sudo systemctl reload fwd",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", metavar="FILE", help="the configuration file to check")
    parser.set_defaults(func=run)


def summary(settings: Settings) -> list[str]:
    devices = settings.devices
    lines = [f"{settings.source}: OK, {len(devices)} device(s), {len(settings.enabled_devices)} enabled"]
    for index, device in enumerate(devices):
        state = "" if device.enabled else " (disabled)"
        name = device.name or "(driver's name)"
        lines.append(f"  devices[{index}] {name}: {device.uri}{state}")
    lines.append(f"  publish: {settings.publish.endpoint}"
                 + (" (CURVE)" if settings.publish.curve_secret_key else ""))
    if settings.recording.enabled:
        lines.append(f"  recording to: {settings.recording.directory or '$STATE_DIRECTORY/recordings'}")
    return lines


def run(args: argparse.Namespace) -> int:
    settings = load_settings(config_path(args.config, os.environ))
    require_devices(settings)
    print("\n".join(summary(settings)))
    return 0
