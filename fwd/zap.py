"""The publisher's handshake check (ZeroMQ's ZAP, RFC 27): every connection gets its own User-Id.

An XPUB tells its owner whose subscription it hands over only through the message's metadata,
and the User-Id a ZAP handler gives a connection at its handshake is part of that metadata: the
publisher can then bound what each connection holds. libzmq asks the handler bound at
``inproc://zeromq.zap.01`` of the socket's context, so there is one :class:`Gatekeeper` per
context, shared by the publishers in it; each owns a ZAP domain with its own rule (any CURVE
client, or only the authorized public keys, and at most so many connections at once). A
thread of its own answers, so a handshake never waits for the daemon's work loop (a
subscriber that connects before it runs is subscribed when the loop's first pass looks, as
without the check). pyzmq's authenticator is not used
because it gives every connection of one key (and every NULL connection) the same User-Id.
"""

from __future__ import annotations

import itertools
import threading
from collections import Counter

import zmq
from zmq.utils import z85

from fwd import connections
from fwd.errors import PublishError

ZAP_ENDPOINT = "inproc://zeromq.zap.01"
ZAP_VERSION = b"1.0"
_domains = itertools.count(1)


class Gatekeeper:
    """Answers one context's ZAP requests in a thread: a fresh User-Id per connection admitted."""

    def __init__(self, context: zmq.Context) -> None:
        self.context = context
        # its sockets come from a second handle on the same context: closing every socket of
        # ``context`` (Context.destroy, from another thread) cannot pull them from under the
        # thread; ending the context ends the thread's poll, and it closes them itself
        self._zmq = zmq.Context.shadow(context.underlying)
        self._socket = self._zmq.socket(zmq.REP)  # the thread's alone once it runs
        self._socket.setsockopt(zmq.LINGER, 0)
        try:
            self._socket.bind(ZAP_ENDPOINT)
        except zmq.ZMQError:
            self._socket.close(0)
            raise PublishError(f"cannot check handshakes: another ZAP handler holds {ZAP_ENDPOINT} "
                               "in this ZeroMQ context") from None
        self._control = f"inproc://fwd-zap-control-{id(self)}"
        self._stop = self._zmq.socket(zmq.PAIR)  # the thread's too: told to stop through it
        self._stop.setsockopt(zmq.LINGER, 0)
        self._stop.bind(self._control)
        self._ids = itertools.count(1)
        #: domain -> authorized CURVE public keys (z85), or None: any client
        self._rules: dict[bytes, frozenset[bytes] | None] = {}
        #: domain -> connections turned away (a CURVE key not authorized)
        self.denied: Counter[bytes] = Counter()
        #: domain -> (its tcp listener, the connections it may have open at once)
        self._limits: dict[bytes, tuple[tuple[str, int], int]] = {}
        #: domain -> connections turned away because that many were open
        self.crowded: Counter[bytes] = Counter()
        self.users = 0
        self._thread = threading.Thread(target=self._serve, name="fwd-zap", daemon=True)
        self._thread.start()

    def admit(self, authorized_keys: frozenset[bytes] | None) -> bytes:
        """A new ZAP domain with this rule (for one publisher's socket)."""
        domain = b"fwd-%d" % next(_domains)
        self._rules[domain] = authorized_keys
        self.users += 1
        return domain

    def limit(self, domain: bytes, listener: tuple[str, int], max_connections: int) -> None:
        """Turn away a handshake on ``listener`` while ``max_connections`` are open there."""
        self._limits[domain] = (listener, max_connections)

    def forget(self, domain: bytes) -> None:
        self._rules.pop(domain, None)
        self.denied.pop(domain, None)
        self._limits.pop(domain, None)
        self.crowded.pop(domain, None)
        self.users -= 1

    def _serve(self) -> None:
        poller = zmq.Poller()
        poller.register(self._socket, zmq.POLLIN)
        poller.register(self._stop, zmq.POLLIN)
        try:
            while self._stop not in dict(poller.poll()):
                self._socket.send_multipart(self._answer(self._socket.recv_multipart()))
        except zmq.ZMQError:  # the context is ending
            pass
        finally:  # unbound first: at once free for a publisher made next
            _unbind(self._stop, self._control)
            self._stop.close(0)
            _unbind(self._socket, ZAP_ENDPOINT)
            self._socket.close(0)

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
        if self._crowded(domain):
            self.crowded[domain] += 1
            return [ZAP_VERSION, request_id, b"400", b"too many connections", b"", b""]
        return [ZAP_VERSION, request_id, b"200", b"OK", b"%d" % next(self._ids), b""]

    def _crowded(self, domain: bytes) -> bool:
        """More connections open than allowed (the one asking is among them: it is accepted)."""
        if domain not in self._limits:
            return False
        listener, most = self._limits[domain]
        return connections.count_accepted(listener) > most

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def close(self) -> None:
        """Stop the thread (it closes its sockets) and wait for it."""
        if self._thread.is_alive():
            try:
                with self._zmq.socket(zmq.PAIR) as stop:
                    stop.setsockopt(zmq.LINGER, 1000)  # the word is delivered before this closes
                    stop.connect(self._control)
                    stop.send(b"stop", zmq.NOBLOCK)
            except zmq.ZMQError:  # the context already ended: so did the thread
                pass
            self._thread.join(5.0)


def _unbind(socket: zmq.Socket, endpoint: str) -> None:
    """An inproc endpoint is free again once unbound (closing frees it only later)."""
    try:
        socket.unbind(endpoint)
    except zmq.ZMQError:  # already gone with its context
        pass


_gatekeepers: dict[int, Gatekeeper] = {}
_registry_lock = threading.Lock()


def join(context: zmq.Context, authorized_keys: frozenset[bytes] | None = None) -> tuple[Gatekeeper, bytes]:
    """The context's gatekeeper (made on first use) and a new ZAP domain with this rule; hand
    the domain back with :func:`leave`."""
    with _registry_lock:
        keeper = _gatekeepers.get(id(context))
        if keeper is None or keeper.context is not context or not keeper.running:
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
