"""``tuio:`` - TUIO 1.1 / 2.0 from a tracker over UDP (default) or TCP.

URIs: ``tuio:`` (= ``tuio:udp://127.0.0.1:3333``), ``tuio:udp://HOST:PORT``,
``tuio:tcp://HOST:PORT``; query parameters ``width_mm``, ``height_mm`` (table size: TUIO
coordinates are normalised), ``flip_x``, ``flip_y``, ``source`` (accept one sender only)
and ``release_timeout`` (seconds of sender silence after which its contacts are up).
"""

from __future__ import annotations

import math
import socket
import time
from collections import deque
from typing import Any, ClassVar
from urllib.parse import urlsplit

from fwd.drivers.base import Clock, Driver
from fwd.drivers.tuio.decoder import DEFAULT_RELEASE_TIMEOUT, MAX_CONTACTS, TuioDecoder
from fwd.drivers.tuio.osc import TuioDatagramError
from fwd.drivers.tuio.transport import TcpTransport, Transport, UdpTransport
from fwd.drivers.uri import DeviceURI, boolean, positive, take_params
from fwd.errors import DeviceGone, InvalidURI, ParseError
from fwd.model import DeviceInfo, Frame

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 3333
#: a 27-inch 16:9 panel; set width_mm/height_mm to the real table
DEFAULT_WIDTH_MM = 600.0
DEFAULT_HEIGHT_MM = 340.0

PARAMETERS = {
    "width_mm": positive(float),
    "height_mm": positive(float),
    "flip_x": boolean,
    "flip_y": boolean,
    "source": str,
    "release_timeout": positive(float),
}
DEFAULTS: dict[str, Any] = {
    "width_mm": DEFAULT_WIDTH_MM,
    "height_mm": DEFAULT_HEIGHT_MM,
    "flip_x": False,
    "flip_y": False,
    "source": None,
    "release_timeout": DEFAULT_RELEASE_TIMEOUT,
}


def parse_endpoint(uri: DeviceURI) -> tuple[str, str, int]:
    """(transport, host, port) from the URI target; empty target = UDP on 127.0.0.1:3333."""
    target = uri.target or f"udp://{DEFAULT_HOST}:{DEFAULT_PORT}"
    parts = urlsplit(target)
    if parts.scheme not in ("udp", "tcp") or parts.path not in ("", "/") or parts.query:
        raise InvalidURI(f"{uri.text!r}: expected tuio:, tuio:udp://HOST:PORT or tuio:tcp://HOST:PORT")
    try:
        port = parts.port
    except ValueError as exc:
        raise InvalidURI(f"{uri.text!r}: bad port ({exc})") from None
    return parts.scheme, parts.hostname or DEFAULT_HOST, DEFAULT_PORT if port is None else port


def decoder_params(uri: DeviceURI) -> dict[str, Any]:
    """The TuioDecoder keyword arguments a ``tuio:`` URI asks for (JSON-safe)."""
    values = take_params(uri, PARAMETERS, DEFAULTS)
    return {
        "width_mm": values["width_mm"],
        "height_mm": values["height_mm"],
        "flip_x": values["flip_x"],
        "flip_y": values["flip_y"],
        "source_filter": values["source"],
        "release_timeout": values["release_timeout"],
    }


class TuioDriver(Driver):
    scheme: ClassVar[str] = "tuio"
    releases_contacts = True  # per sender: on alive messages, and after its release_timeout
    #: a socket never runs out (a lost TCP connection raises); a plain attribute, as every read asks
    exhausted = False

    def __init__(
        self, uri: DeviceURI, *, clock: Clock = time.monotonic, sock: socket.socket | None = None,
        transport: Transport | None = None,
    ) -> None:
        """``sock``: an already bound (UDP) or connected (TCP) socket; ``transport``: where
        packets come from instead of a socket (tests: packets on an injected clock)."""
        super().__init__(uri, clock=clock)
        self.transport_kind, host, port = parse_endpoint(uri)
        self.decoder_params = decoder_params(uri)
        self.decoder = TuioDecoder(**self.decoder_params, on_error=self._count_error)
        self.stats.discards = self.decoder.discards
        self.stats.kernel_drop_count = self._kernel_drops
        if transport is None:
            transport = TcpTransport(host, port, sock) if self.transport_kind == "tcp" else UdpTransport(host, port, sock)
        self._transport: Transport = transport
        self._pending: deque[Frame] = deque()
        #: what due() says until the next read (None: not asked since)
        self._due: float | None = None
        self._device_id = ""  # known once open
        # wake up often enough to release contacts of a silent sender on time
        self._poll = max(0.01, self.decoder_params["release_timeout"] / 4)

    @property
    def address(self) -> tuple[str, int]:
        """The bound (UDP) or connected (TCP) address; the real port once opened."""
        return self._transport.address

    @property
    def info(self) -> DeviceInfo:
        host, port = self.address
        return DeviceInfo(
            name=f"TUIO {self.transport_kind} {host}:{port}",
            uri=self.uri.text or "tuio:",
            bus=self.transport_kind,
            width_mm=self.decoder_params["width_mm"],
            height_mm=self.decoder_params["height_mm"],
            max_contacts=MAX_CONTACTS,
            backends=("struct",),
        )

    @property
    def reads_from_a_buffer(self) -> bool:
        return True  # the socket's receive buffer

    @property
    def descriptor(self) -> int | None:
        # a transport without a socket (a test's packets) is read with timeouts instead
        return getattr(self._transport, "descriptor", None)

    def due(self) -> float:
        # asked twice or more between two reads, and only a read changes it: kept until the next
        due = self._due
        if due is None:
            if self._pending or getattr(self._transport, "buffered", False):
                due = -math.inf
            else:
                due = self.decoder.next_release()
            self._due = due
        return due

    @property
    def decoder_settings(self) -> dict[str, Any]:
        """What replay passes to ``TuioDecoder(**settings)`` for this driver's records."""
        return dict(self.decoder_params)

    @property
    def device_id(self) -> str:
        """Asked for every frame published; fixed once open (the socket is bound by then)."""
        if self._device_id:
            return self._device_id
        host, port = self.address
        name = f"tuio-{self.transport_kind}-{host.replace('.', '-').replace(':', '-')}-{port}"
        if self._opened:
            self._device_id = name
        return name

    def rename(self, device: str, name: str) -> bool:
        return self.decoder.rename(device, name)

    def _kernel_drops(self) -> int:
        return self._transport.kernel_drops

    def _open(self) -> None:
        self._transport.open()

    def _close(self) -> None:
        self._transport.close()

    def _read_internal(self, timeout: float | None) -> Frame | None:
        # one frame a read: each step written out here, as every frame passes through them all
        self._due = None
        pending = self._pending
        if pending:
            return pending.popleft()
        poll = self._poll
        try:
            data = self._transport.receive(poll if timeout is None or timeout > poll else timeout)
        except TuioDatagramError as error:
            # a TCP stream out of sync cannot be trusted again: the connection is lost, and the
            # service reconnects with backoff and says so (a server that keeps sending junk
            # must not be hammered with connections)
            self._count_error(error)
            raise DeviceGone(f"{self.uri.text}: {error}") from None
        t = self.clock()
        if data is None:  # the contacts of a sender silent for its release timeout go up now
            pending.extend(self.decoder.tick(t))  # (with a datagram, feed makes them first)
            return pending.popleft() if pending else None
        self._emit_raw(t, "osc", data)
        try:
            pending.extend(self.decoder.feed(t, data))
        except ParseError as error:
            self._count_error(error)
        return pending.popleft() if pending else None
