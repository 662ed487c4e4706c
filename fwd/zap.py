"""The publisher's handshake check (ZeroMQ's ZAP, RFC 27): every connection gets its own User-Id.

An XPUB tells its owner whose subscription it hands over only through the message's metadata,
and the User-Id a ZAP handler gives a connection at its handshake is part of that metadata: the
publisher can then bound what each connection holds. libzmq asks the handler bound at
``inproc://zeromq.zap.01`` of the socket's context, so there is one :class:`Gatekeeper` per
context, shared by the publishers in it; each owns a ZAP domain with its own rule (any CURVE
client, or only the authorized public keys). Requests are answered when a publisher pumps: a
handshake waits for that, never for a thread. pyzmq's authenticator is not used because it
gives every connection of one key (and every NULL connection) the same User-Id.
"""

from __future__ import annotations

import itertools
import threading
from collections import Counter

import zmq
from zmq.utils import z85

ZAP_ENDPOINT = "inproc://zeromq.zap.01"
ZAP_VERSION = b"1.0"
_domains = itertools.count(1)


class Gatekeeper:
    """Answers one context's ZAP requests: a fresh User-Id per connection admitted."""

    def __init__(self, context: zmq.Context) -> None:
        self.context = context
        self._socket = context.socket(zmq.REP)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.bind(ZAP_ENDPOINT)
        self._lock = threading.Lock()  # publishers of one context may pump from different threads
        self._ids = itertools.count(1)
        #: domain -> authorized CURVE public keys (z85), or None: any client
        self._rules: dict[bytes, frozenset[bytes] | None] = {}
        #: domain -> connections turned away (a CURVE key not authorized)
        self.denied: Counter[bytes] = Counter()
        self.users = 0

    def admit(self, authorized_keys: frozenset[bytes] | None) -> bytes:
        """A new ZAP domain with this rule (for one publisher's socket)."""
        domain = b"fwd-%d" % next(_domains)
        self._rules[domain] = authorized_keys
        self.users += 1
        return domain

    def forget(self, domain: bytes) -> None:
        self._rules.pop(domain, None)
        self.denied.pop(domain, None)
        self.users -= 1

    def serve(self) -> None:
        """Answer every pending request (never waits)."""
        with self._lock:
            while self._socket.get(zmq.EVENTS) & zmq.POLLIN:  # cheaper than a failed receive, every pass
                try:
                    request = self._socket.recv_multipart(zmq.NOBLOCK)
                except zmq.Again:
                    return
                self._socket.send_multipart(self._answer(request))

    def _answer(self, request: list[bytes]) -> list[bytes]:
        request_id = request[1] if len(request) > 1 else b""
        if len(request) < 6 or request[0] != ZAP_VERSION:
            return [ZAP_VERSION, request_id, b"400", b"malformed request", b"", b""]
        domain, mechanism, credentials = request[2], request[5], request[6:]
        if domain not in self._rules:
            return [ZAP_VERSION, request_id, b"400", b"unknown domain", b"", b""]
        authorized = self._rules[domain]
        if authorized is not None and not (mechanism == b"CURVE" and credentials
                                           and z85.encode(credentials[0]) in authorized):
            self.denied[domain] += 1
            return [ZAP_VERSION, request_id, b"400", b"key not authorized", b"", b""]
        return [ZAP_VERSION, request_id, b"200", b"OK", b"%d" % next(self._ids), b""]

    @property
    def socket(self) -> zmq.Socket:
        """To poll on: readable when a handshake waits for an answer."""
        return self._socket

    def close(self) -> None:
        self._socket.close(0)


_gatekeepers: dict[int, Gatekeeper] = {}
_registry_lock = threading.Lock()


def join(context: zmq.Context, authorized_keys: frozenset[bytes] | None = None) -> tuple[Gatekeeper, bytes]:
    """The context's gatekeeper (made on first use) and a new ZAP domain with this rule; hand
    the domain back with :func:`leave`."""
    with _registry_lock:
        keeper = _gatekeepers.get(id(context))
        if keeper is None or keeper.context is not context or keeper.socket.closed:
            keeper = _gatekeepers[id(context)] = Gatekeeper(context)  # (a destroyed context's is gone)
        return keeper, keeper.admit(authorized_keys)


def leave(context: zmq.Context, domain: bytes) -> None:
    """One publisher of ``context`` is done with its domain; the last one closes the gatekeeper."""
    with _registry_lock:
        keeper = _gatekeepers.get(id(context))
        if keeper is None or keeper.context is not context:
            return
        keeper.forget(domain)
        if keeper.users <= 0:
            del _gatekeepers[id(context)]
            keeper.close()
