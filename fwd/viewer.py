"""A live view in the browser: fwd's ZeroMQ messages relayed as server-sent events.

One thread subscribes to the publisher and fans each message out to the connected pages;
the HTTP side is the standard library's threading server. Nothing from the wire is
evaluated: messages are parsed as JSON and re-serialised.
"""

from __future__ import annotations

import json
import queue
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

import zmq

from fwd import wire

RELAYED_KINDS = ("device", "contact", "footprint", "performance", "path", "class")
REPLAYED_KINDS = ("device", "performance", "path", "class")  # a page that opens late gets the latest


class Relay:
    """ZeroMQ SUB -> every subscribed page's queue (a slow page loses messages, never blocks)."""

    def __init__(self, endpoint: str, context: zmq.Context | None = None) -> None:
        self.endpoint = endpoint
        self._context = context or zmq.Context.instance()
        self._pages: list[queue.Queue[str]] = []
        self._latest: dict[tuple[str, str], str] = {}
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
            for event in self._latest.values():
                page.put_nowait(event)
            self._pages.append(page)
        return page

    def unsubscribe(self, page: queue.Queue[str]) -> None:
        with self._lock:
            if page in self._pages:
                self._pages.remove(page)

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
            self.malformed += 1
            return
        event = json.dumps({"kind": kind, "body": body}, separators=(",", ":"))
        self.relayed += 1
        with self._lock:
            if kind in REPLAYED_KINDS:
                self._latest[(kind, str(body.get("device", "")))] = event
            pages = list(self._pages)
        for page in pages:
            try:
                page.put_nowait(event)
            except queue.Full:
                pass


def page_html() -> bytes:
    return resources.files("fwd").joinpath("data/viewer.html").read_bytes()


def make_handler(relay: Relay) -> type[BaseHTTPRequestHandler]:
    html = page_html()

    class Handler(BaseHTTPRequestHandler):
        server_version = "fwd-view"

        def do_GET(self) -> None:  # noqa: N802 - the http.server API
            if self.path in ("/", "/index.html"):
                self._send(200, "text/html; charset=utf-8", html)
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
            except (BrokenPipeError, ConnectionResetError):
                pass  # the page was closed
            finally:
                relay.unsubscribe(page)

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - http.server API
            pass  # quiet: the terminal shows fwd's own lines

    return Handler


def serve(relay: Relay, host: str, port: int) -> ThreadingHTTPServer:
    server = ThreadingHTTPServer((host, port), make_handler(relay))
    server.daemon_threads = True
    return server
