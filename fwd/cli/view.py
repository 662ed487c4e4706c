"""``fwd view`` — watch a running fwd in the browser."""

from __future__ import annotations

import argparse
import sys
import threading

from fwd.cli._common import StopFlag, add_seconds_argument
from fwd.errors import PublishError
from fwd.publish import DEFAULT_ENDPOINT


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "view", help="a live view of what fwd publishes, in the browser",
        description="Subscribe to an fwd publisher and serve a page that draws the table live: contacts as "
        "ellipses, footprints (merged double stances filled), the estimated path and the class of the last "
        "performance. Open the printed address in a browser.",
        epilog="example:\n  fwd run --device 'sim:?type=walk&count=0&realtime=1' &\n  fwd view   # then open http://127.0.0.1:8765/",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("endpoint", nargs="?", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
                        help=f"the publisher (default {DEFAULT_ENDPOINT})")
    parser.add_argument("--http", default="127.0.0.1:8765", metavar="HOST:PORT",
                        help="where to serve the page (default 127.0.0.1:8765; port 0 picks a free one)")
    parser.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                        help="also answer pages that reach this server by NAME (e.g. table.local when "
                        "serving on 0.0.0.0); other names are refused, against DNS rebinding (repeatable)")
    add_seconds_argument(parser)
    parser.set_defaults(func=run)


def http_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (host defaults to 127.0.0.1; port 0 picks a free one)."""
    host, _, port = text.rpartition(":")
    try:
        port_number = int(port)
    except ValueError:
        raise PublishError(f"--http {text!r}: expected HOST:PORT, e.g. 127.0.0.1:8765") from None
    if not 0 <= port_number <= 65535:
        raise PublishError(f"--http {text!r}: the port must be 0..65535 (0 picks a free one)")
    return host.strip("[]") or "127.0.0.1", port_number


def run(args: argparse.Namespace) -> int:
    from fwd.viewer import Relay, serve

    host, port_number = http_address(args.http)
    stop = StopFlag().install()
    relay = Relay(args.endpoint).start()
    try:
        server = serve(relay, host, port_number, extra_hosts=tuple(args.allow_host))
    except OSError as exc:
        relay.stop()
        raise PublishError(f"cannot serve on {args.http}: {(exc.strerror or str(exc)).lower()}") from None
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    bound_host, bound_port = server.server_address[:2]
    print(f"fwd view: open http://{bound_host}:{bound_port}/ (relaying {args.endpoint})", flush=True)
    stop.event.wait(args.seconds)
    server.shutdown()
    server.server_close()
    relay.stop()
    refused = f"; refused {server.refused_connections} connections over the limit, {server.refused_hosts} " \
        "requests for another Host" if server.refused_connections or server.refused_hosts else ""
    print(f"fwd view: relayed {relay.relayed} messages{refused}", file=sys.stderr)
    return 0
