"""A live view in the browser: fwd's ZeroMQ messages relayed as server-sent events.

One thread subscribes to the publisher and fans each message out to the connected pages;
the HTTP side is the standard library's threading server, bounded: at most
``MAX_CONNECTIONS`` connections at once (more are closed as they arrive), each silent for at
most ``CONNECTION_TIMEOUT_S``, and only requests whose Host header names this server are
answered (a DNS-rebinding page elsewhere cannot read the stream). Nothing from the wire is
evaluated: messages are parsed as JSON and re-serialised.
"""

from __future__ import annotations

import ipaddress
import json
import queue
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from collections import OrderedDict
from importlib import resources
from typing import Any

import zmq

from fwd import wire

RELAYED_KINDS = ("device", "contact", "footprint", "performance", "path", "class", "skeleton", "pose")
REPLAYED_KINDS = ("device", "performance", "path", "class", "skeleton")  # a page that opens late gets the latest
#: the latest pose of this many characters under way is replayed too, so a page opened between
#: two poses draws them at once (the page keeps drawing a character's last pose). A character
#: whose performance has ended (its final pose) is not: a late page would draw it standing
#: there with nothing to say it is over.
REPLAYED_POSES = 8


class Relay:
    """ZeroMQ SUB -> every subscribed page's queue (a slow page loses messages, never blocks)."""

    def __init__(self, endpoint: str, context: zmq.Context | None = None) -> None:
        self.endpoint = endpoint
        self._context = context or zmq.Context.instance()
        self._pages: list[queue.Queue[str]] = []
        self._latest: dict[tuple[str, str], str] = {}
        self._poses: OrderedDict[tuple[str, int], str] = OrderedDict()  # (device, performance)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.relayed = 0
        self.malformed = 0
        self._thread = threading.Thread(target=self._run, daemon=True, name="fwd-view-relay")

    def start(self) -> Relay:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

    def subscribe(self) -> queue.Queue[str]:
        page: queue.Queue[str] = queue.Queue(maxsize=2000)
        with self._lock:
            for event in self._replayed():
                page.put_nowait(event)
            self._pages.append(page)
        return page

    def latest(self) -> list[str]:
        """What a page that opens now is given first (the events ``subscribe`` replays)."""
        with self._lock:
            return self._replayed()

    def _replayed(self) -> list[str]:
        return [*self._latest.values(), *self._poses.values()]

    def unsubscribe(self, page: queue.Queue[str]) -> None:
        with self._lock:
            if page in self._pages:
                self._pages.remove(page)

    def _remember_pose(self, body: dict, event: str) -> None:
        performance = body.get("performance")
        key = (str(body.get("device", "")), performance if isinstance(performance, int) else -1)
        if body.get("provisional") is False:  # the final pose: the character is over
            self._poses.pop(key, None)
            return
        self._poses[key] = event
        self._poses.move_to_end(key)
        while len(self._poses) > REPLAYED_POSES:
            self._poses.popitem(last=False)

    def _run(self) -> None:
        socket = self._context.socket(zmq.SUB)
        socket.setsockopt(zmq.LINGER, 0)
        for kind in RELAYED_KINDS:
            socket.setsockopt(zmq.SUBSCRIBE, f"fwd.v{wire.MAJOR}.{kind}.".encode())
        socket.connect(self.endpoint)
        try:
            while not self._stop.is_set():
                if socket.poll(100):
                    self._fan_out(*socket.recv_multipart()[:2])
        finally:
            socket.close()

    def _fan_out(self, topic: bytes, payload: bytes) -> None:
        try:
            kind, _ = wire.parse_topic(topic)
            body = json.loads(payload)
        except (ValueError, UnicodeDecodeError):
            body = None
        if not isinstance(body, dict):  # not a fwd message body: counted, never relayed
            self.malformed += 1
            return
        event = json.dumps({"kind": kind, "body": body}, separators=(",", ":"))
        self.relayed += 1
        with self._lock:
            if kind in REPLAYED_KINDS:
                self._latest[(kind, str(body.get("device", "")))] = event
            elif kind == "pose":
                self._remember_pose(body, event)
            pages = list(self._pages)
        for page in pages:
            try:
                page.put_nowait(event)
            except queue.Full:
                pass


#: pages and requests served at once; more connections are refused (closed at once), so a
#: flood of idle connections cannot make a thread each
MAX_CONNECTIONS = 32
#: seconds a connection may stay silent (a request not sent, a page that stopped reading)
CONNECTION_TIMEOUT_S = 10.0
#: connections the kernel queues before the server accepts them
LISTEN_BACKLOG = 128
LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")


def allowed_hosts(bound_host: str, port: int, extra: tuple[str, ...] = ()) -> frozenset[str]:
    """Host header values a page of this server may send: the bound address (loopback names
    when it is loopback; any address of this machine's when bound to all) and ``extra``
    names, each with the port. A name outside these is refused: a DNS-rebinding page on
    another site resolves its own name to 127.0.0.1 and would read the stream otherwise."""
    names = {bound_host, *extra}
    if bound_host in LOCAL_NAMES or bound_host.startswith("127."):
        names.update(LOCAL_NAMES)
    hosts = set()
    for name in names:
        shown = f"[{name}]" if ":" in name else name
        hosts.add(f"{shown}:{port}".lower())
        if port == 80:
            hosts.add(shown.lower())
    return frozenset(hosts)


def host_allowed(header: str | None, allowed: frozenset[str], any_address_port: int | None) -> bool:
    """``any_address_port``: the port when bound to every interface, where any IP address
    literal of this machine is fine (a rebinding attack needs a name)."""
    if not header:
        return False
    value = header.strip().lower()
    if value in allowed:
        return True
    if any_address_port is None:
        return False
    host, _, port = value.rpartition(":")
    try:
        ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        return False
    return port == str(any_address_port)


#: where the page holds the events it draws before its stream opens
INITIAL_EVENTS = b'<script id="initial" type="application/json">[]</script>'


def page_html() -> bytes:
    return resources.files("fwd").joinpath("data/viewer.html").read_bytes()


def page_with(html: bytes, events: list[str]) -> bytes:
    """The page with ``events`` written into it, so its first paint shows the latest state
    instead of an empty table until the stream's first messages arrive. ``<`` is escaped:
    no text in an event can close the script element it sits in."""
    initial = ("[" + ",".join(events) + "]").replace("<", "\\u003c").encode()
    return html.replace(INITIAL_EVENTS, INITIAL_EVENTS.replace(b"[]", initial), 1)


def make_handler(relay: Relay, timeout: float = CONNECTION_TIMEOUT_S) -> type[BaseHTTPRequestHandler]:
    html = page_html()

    class Handler(BaseHTTPRequestHandler):
        server: ViewServer

        def version_string(self) -> str:
            return "fwd-view"  # not the Python version: nothing for a scanner to match

        def setup(self) -> None:
            self.timeout = timeout  # a connection that sends nothing, or stops reading, ends
            super().setup()

        def do_GET(self) -> None:  # noqa: N802 - the http.server API
            if not self.server.host_allowed(self.headers.get("Host")):
                self.server.refused_hosts += 1
                self._send(421, "text/plain", b"this server does not answer for that Host\n")
            elif self.path in ("/", "/index.html"):
                self._send(200, "text/html; charset=utf-8", page_with(html, relay.latest()))
            elif self.path == "/events":
                self._stream()
            else:
                self._send(404, "text/plain", b"not found\n")

        def _send(self, status: int, kind: str, data: bytes) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def _stream(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/event-stream")
            self.send_header("Cache-Control", "no-cache")
            self.end_headers()
            page = relay.subscribe()
            try:
                self.wfile.write(b": fwd live view\n\n")
                self.wfile.flush()
                while True:
                    try:
                        event = page.get(timeout=15)
                    except queue.Empty:
                        event = None
                    self.wfile.write(b": keep-alive\n\n" if event is None else f"data: {event}\n\n".encode())
                    self.wfile.flush()
            except (BrokenPipeError, ConnectionResetError, TimeoutError):
                pass  # the page was closed, or stopped reading
            finally:
                relay.unsubscribe(page)

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - http.server API
            pass  # quiet: the terminal shows fwd's own lines

    return Handler


class ViewServer(ThreadingHTTPServer):
    """A threading HTTP server with a bound on connections and a Host check."""

    daemon_threads = True
    request_queue_size = LISTEN_BACKLOG

    def __init__(self, address: tuple[str, int], handler: type[BaseHTTPRequestHandler],
                 max_connections: int = MAX_CONNECTIONS, extra_hosts: tuple[str, ...] = ()) -> None:
        if ":" in address[0]:
            self.address_family = socket.AF_INET6
        super().__init__(address, handler)
        self._slots = threading.BoundedSemaphore(max_connections)
        bound_host, bound_port = self.server_address[:2]
        self._allowed = allowed_hosts(str(bound_host), int(bound_port), extra_hosts)
        self._any_address_port = int(bound_port) if str(bound_host) in ("0.0.0.0", "::") else None
        #: connections closed at once because ``max_connections`` were open
        self.refused_connections = 0
        #: requests answered 421 for a Host header naming another server
        self.refused_hosts = 0

    def host_allowed(self, header: str | None) -> bool:
        return host_allowed(header, self._allowed, self._any_address_port)

    def process_request(self, request: socket.socket, client_address: Any) -> None:  # type: ignore[override]
        if not self._slots.acquire(blocking=False):
            self.refused_connections += 1
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request: socket.socket, client_address: Any) -> None:  # type: ignore[override]
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()


def serve(relay: Relay, host: str, port: int, *, max_connections: int = MAX_CONNECTIONS,
          timeout: float = CONNECTION_TIMEOUT_S, extra_hosts: tuple[str, ...] = ()) -> ViewServer:
    return ViewServer((host, port), make_handler(relay, timeout), max_connections, extra_hosts)
