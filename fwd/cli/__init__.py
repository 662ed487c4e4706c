"""The ``fwd`` command line.

Each module of this package that defines ``register(subparsers)`` adds one command, so a
capability brings its own command without editing a central list.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from fwd.service import signals


def _holds_signals(argv: Sequence[str]) -> bool:
    """``fwd run`` holds service signals from its first moment: a service manager may send them
    at any time, and Python's default actions would end it."""
    return list(argv[:1]) == ["run"]


if _holds_signals(sys.argv[1:]):  # before the rest is imported
    signals.hold()

import argparse  # noqa: E402
import importlib  # noqa: E402
import pkgutil  # noqa: E402

from fwd import __version__  # noqa: E402
from fwd.errors import FwdError  # noqa: E402

DESCRIPTION = """\
fwd, the finger walking daemon: turns finger walking on a touch table (index and middle
finger pantomiming legs) into full-body character animation, published over ZeroMQ.

Start with `fwd demo` (no hardware needed). Sources are device URIs such as
  sim:?type=run&path=turn90      a simulated finger walker
  replay:session.fwdrec          a recording (also .hid from hid-recorder)
  tuio:udp://127.0.0.1:3333      a TUIO tracker
  hidraw:/dev/hidraw0            a HID multitouch digitizer
`fwd COMMAND --help` explains each command.
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fwd", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"fwd {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if module_info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{module_info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    if _holds_signals(sys.argv[1:] if argv is None else argv):
        signals.hold()  # called with arguments of its own (the module's import held for sys.argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except FwdError as exc:
        print(f"fwd {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        # the reader of our stdout went away (e.g. `| head`): not an error of ours
        sys.stderr.close()
        return 0
    except OSError as exc:
        print(f"fwd {args.command}: error: {exc}", file=sys.stderr)
        return 1
