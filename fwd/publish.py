"""ZeroMQ publishing: an XPUB socket with a last-value cache.

The pipeline never waits on subscribers: sends are non-blocking, and ZeroMQ drops a message
for a subscriber whose queue is past the high-water mark (that subscriber alone loses it and
sees the gap in ``seq``; the others are unaffected). ``dropped`` counts the rarer case where
the socket refuses a send outright. Subscriptions are handled when :meth:`pump` runs (the
daemon does it once per pass of its work loop, before that pass publishes, not once per
message).

Subscriptions are applied by hand (``ZMQ_XPUB_MANUAL``), so the publisher decides what each
may be and sends the cache to the new subscriber alone: libzmq's ``ZMQ_XPUB_MANUAL_LAST_VALUE``
sends the first message after a subscription to its subscriber only. That is one message, so
a subscription matching several cached topics (``fwd.v1.``: every device's latest ``device``,
``performance`` and live ``skeleton``; ``fwd.v1.device.``: every device's latest ``device``)
gets them as one ``snapshot`` message, on a topic its prefix lets through
(:func:`fwd.wire.snapshot_topic`), and one matching a single cached topic gets that message.
Nobody else ever sees a cached message again. The cache holds one message per (kind, device),
at most ``MAX_CACHED`` of them (the longest unchanged goes first).

Subscriptions that cannot match an fwd topic, longer than ``MAX_PREFIX_BYTES`` or a new
prefix beyond the ``MAX_SUBSCRIPTIONS`` distinct ones a connection may hold are refused and
counted in ``refused`` by reason (ZeroMQ itself drops a connection whose message is longer
than a topic could be, before its bytes are stored). The bound is each connection's, so one
that fills its own locks nobody else out: every connection is given its own User-Id at the
handshake (:mod:`fwd.zap`), which comes with each of its subscriptions
(:mod:`fwd.subscribers` keeps the counts). ZeroMQ keeps every subscription it receives,
refused ones too, until its connection ends: past ``REFUSED_BUDGET`` bytes of refused prefixes
the publisher rebuilds its socket on the same endpoint (:meth:`Publisher._rebuild`), which
frees them (ZeroMQ takes a fast sender's in before they are counted: this bounds how long
they are held, not how many one flood brings in). Peers that speak no ZMTP 3 (raw TCP junk would otherwise count as an old peer
subscribed to everything) are refused at the handshake: with a ZAP domain set, ZeroMQ accepts
ZMTP 3 peers only.
"""

from __future__ import annotations

import logging
import os
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import zmq

from fwd import wire, zap
from fwd.errors import PublishError
from fwd.subscribers import IN_PROCESS, Subscribers

log = logging.getLogger(__name__)

DEFAULT_ENDPOINT = "tcp://127.0.0.1:5556"
CACHED_KINDS = ("device", "performance", "skeleton")
#: every fwd topic starts so; a subscription is a prefix of it or starts with it
TOPIC_ROOT = f"fwd.v{wire.MAJOR}.".encode()
#: the longest subscription prefix accepted (a topic is the root, a kind and a device name)
MAX_PREFIX_BYTES = 256
#: distinct subscription prefixes one connection may hold at once (in-process peers, which
#: have no handshake to tell them apart, share one bound); a subscriber of every kind of 20
#: devices one by one needs 220
MAX_SUBSCRIPTIONS = 256
#: ZeroMQ drops a connection sending a longer message (a subscription command carries the
#: prefix and a few bytes of framing)
MAX_INBOUND_BYTES = MAX_PREFIX_BYTES + 32
#: subscription messages queued per connection: ZeroMQ stores each one it takes from a queue,
#: so a short queue keeps what it stores ahead of the publisher's count short (the rest wait
#: in the sender's buffers)
INBOUND_HWM = MAX_SUBSCRIPTIONS
SNAPSHOT_TOPIC = wire.SNAPSHOT_TOPIC
#: ZeroMQ keeps every subscription a connection sent, refused ones too (to hand them back when
#: it ends), in a tree of about 80 bytes per prefix byte, and takes them in faster than they
#: are counted here: refused prefixes from connections (their length plus one) past this
#: many bytes make the publisher start a new socket, which frees them. Small, because ZeroMQ
#: may hold many times what was counted by then (the longest refused prefixes: 33 counted,
#: tens of MB held); honest mistakes stay far below it (each is refused once per connection)
REFUSED_BUDGET = 8 * 1024
#: how long a rebuilt socket tries to bind again while the old one's listener closes
REBIND_WAIT_S = 2.0
#: (kind, device) topics kept encoded; past this many they are encoded per message
MAX_TOPICS = 4096
#: last values kept for late subscribers (a daemon has a few devices, three cached kinds each)
MAX_CACHED = 1024


class Publisher:
    def __init__(
        self,
        endpoint: str = DEFAULT_ENDPOINT,
        *,
        context: zmq.Context | None = None,
        high_water_mark: int = 10_000,
        curve_secret_key: bytes | None = None,
        curve_public_key: bytes | None = None,
        curve_authorized_keys: frozenset[bytes] | None = None,
        clock: Callable[[], float] = time.monotonic,
        heartbeat_s: float = 1.0,
        refused_budget: int = REFUSED_BUDGET,
    ) -> None:
        self.endpoint = endpoint
        self.clock = clock
        self.heartbeat_s = heartbeat_s  # [publish] heartbeat_s: a heartbeat this often, however busy
        self._context = context or zmq.Context.instance()
        # curve_authorized_keys: the z85 public keys of the CURVE clients allowed (None: any)
        self._gatekeeper, self._zap_domain = zap.join(self._context, curve_authorized_keys)
        self._options: dict[int, Any] = {zmq.SNDHWM: high_water_mark}
        if curve_secret_key is not None:
            self._options.update({zmq.CURVE_SECRETKEY: curve_secret_key,
                                  zmq.CURVE_PUBLICKEY: curve_public_key or zmq.curve_public(curve_secret_key),
                                  zmq.CURVE_SERVER: 1})
        self._socket = self._new_socket()
        try:
            self._socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self._socket.close(0)
            zap.leave(self._context, self._zap_domain)
            raise PublishError(f"cannot publish on {endpoint}: {exc.strerror}") from None
        #: where a rebuilt socket binds again (``tcp://127.0.0.1:*`` resolved to its port)
        self._bound = self._socket.getsockopt_string(zmq.LAST_ENDPOINT)
        self._unbound = False  # a rebuilt socket that could not bind yet
        #: estimated bytes of refused prefixes the socket holds; past this it is rebuilt
        self.refused_budget = refused_budget
        self._refused_held = 0
        self.rebuilds = 0
        self.sent: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.subscriptions = 0  # accepted so far
        self.refused: Counter[str] = Counter()  # by reason: foreign, too_long, too_many
        self._subscribers = Subscribers(MAX_SUBSCRIPTIONS)
        self._seq: Counter[bytes] = Counter()
        self._cache: dict[bytes, tuple[dict[str, Any], bytes]] = {}  # topic -> (message, payload), oldest first
        self._topics: dict[tuple[str, str], bytes] = {}
        self._started = clock()
        self._last_heartbeat = clock()

    def _new_socket(self) -> zmq.Socket:
        socket = self._context.socket(zmq.XPUB)
        socket.setsockopt(zmq.XPUB_MANUAL, 1)  # every (un)subscription comes here to be applied
        socket.setsockopt(zmq.MAXMSGSIZE, MAX_INBOUND_BYTES)
        socket.setsockopt(zmq.RCVHWM, INBOUND_HWM)
        socket.setsockopt(zmq.ZAP_DOMAIN, self._zap_domain)
        socket.setsockopt(zmq.LINGER, 200)
        for option, value in self._options.items():
            socket.setsockopt(option, value)
        return socket

    @property
    def bound_endpoint(self) -> str:
        """The endpoint actually bound (resolves ``tcp://127.0.0.1:*``)."""
        return self._bound

    def publish(self, kind: str, device: str, body: dict[str, Any]) -> bool:
        """Send one message; False if it was dropped. ``body`` must hold ``t``."""
        topic = self._topics.get((kind, device))
        if topic is None:
            topic = wire.topic(kind, device)
            if len(self._topics) < MAX_TOPICS:
                self._topics[(kind, device)] = topic
        self._seq[topic] += 1
        message = {"v": wire.MINOR, "seq": self._seq[topic], "device": device, **body}
        payload = wire.encode(message)
        if kind in CACHED_KINDS:
            self._cache.pop(topic, None)  # re-inserted last: the cache stays in update order
            self._cache[topic] = (message, payload)
            if len(self._cache) > MAX_CACHED:
                del self._cache[next(iter(self._cache))]
        return self._send(kind, topic, payload)

    def heartbeat(self, devices: int, stats: dict[str, dict[str, Any]] | None = None) -> bool:
        """``stats``: each device's counters, so losses show while they happen."""
        now = self.clock()
        self._last_heartbeat = now
        body: dict[str, Any] = {"t": now, "uptime": now - self._started, "devices": devices,
                                "publisher": self.stats()}
        if stats is not None:
            body["stats"] = stats
        return self.publish("hb", "fwd", body)

    def heartbeat_due(self) -> bool:
        """Every ``heartbeat_s``, however busy: under load the stats it carries matter most."""
        return self.clock() - self._last_heartbeat >= self.heartbeat_s

    def pump(self, timeout: float = 0.0) -> None:
        """Handle pending (un)subscriptions: apply or refuse each; a new one gets the cache.

        ``timeout`` waits that long for a first one (the daemon never waits; tests do). Past
        ``refused_budget`` the socket is rebuilt (:meth:`_rebuild`)."""
        if self._unbound:
            self._bind_again(0.0)
        if timeout > 0:
            self._socket.poll(int(timeout * 1000), zmq.POLLIN)
        ended: Counter[bytes] = Counter()  # unsubscriptions of connections that ended
        try:
            # EVENTS asked once (it makes ZeroMQ take in every connection's queued messages,
            # which it stores): recv takes them in once per 100 messages
            if self._socket.get(zmq.EVENTS) & zmq.POLLIN:
                while self._refused_held <= self.refused_budget:
                    self._handle(self._socket.recv(zmq.NOBLOCK, copy=False), ended)
        except zmq.Again:
            pass
        finally:
            if ended and self._refused_held <= self.refused_budget:
                self._subscribers.release(ended)
        if self._refused_held > self.refused_budget:
            self._rebuild()

    def _rebuild(self) -> None:
        """A new socket on the same endpoint: closing the old one frees what ZeroMQ held for
        its connections, the refused subscriptions too. Subscribers reconnect and subscribe
        again by themselves, getting the cache as late joiners; seq numbers and the cache go
        on, the connection records start afresh (every connection has ended)."""
        try:  # unbound first, so the endpoint is free as soon as the listener has closed
            self._socket.unbind(self._bound)
        except zmq.ZMQError:
            pass
        self._socket.close(0)
        self._socket = self._new_socket()
        self._subscribers = Subscribers(MAX_SUBSCRIPTIONS)
        self._refused_held = 0
        self.rebuilds += 1
        log.warning("publisher: refused subscriptions held past %d bytes; a new socket on %s "
                    "(its subscribers reconnect)", self.refused_budget, self._bound)
        self._unbound = True
        self._bind_again(REBIND_WAIT_S)

    def _bind_again(self, wait_s: float) -> None:
        """Bind the rebuilt socket, trying for ``wait_s`` while the old listener closes (in
        ZeroMQ's own thread); if it is still taken, :meth:`pump` tries again every call."""
        deadline = time.monotonic() + wait_s
        while True:
            last = time.monotonic() >= deadline
            if last or _endpoint_free(self._bound):
                try:
                    self._socket.bind(self._bound)
                except zmq.ZMQError as exc:
                    if last:
                        if wait_s > 0:
                            log.error("publisher: cannot bind %s again yet: %s (trying on)", self._bound, exc.strerror)
                        return
                else:
                    self._unbound = False
                    return
            time.sleep(0.005)

    def _handle(self, event: zmq.Frame, ended: Counter[bytes]) -> None:
        data = event.bytes
        try:
            user = event.get("User-Id").encode()
        except zmq.ZMQError:  # no handshake: in-process, or ZeroMQ giving back an ended connection's
            user = None
        if data[:1] == b"\x01":
            self._subscribe(IN_PROCESS if user is None else user, data[1:])
        elif data[:1] == b"\x00" and user is not None:
            self._unsubscribe(user, data[1:])
        elif data[:1] == b"\x00":
            ended[data[1:]] += 1  # an in-process peer's own, or an ended connection's: release sorts them out

    def _subscribe(self, user: bytes, prefix: bytes) -> None:
        """Apply one subscription (it is the last one received, so ZeroMQ knows whose)."""
        reason = self._refusal(user, prefix)
        if reason:
            self.refused[reason] += 1
            if self._subscribers.refuse(user, prefix) and user != IN_PROCESS:
                self._refused_held += len(prefix) + 1  # (in-process peers are the daemon's own code)
            return
        self._socket.setsockopt(zmq.SUBSCRIBE, prefix)
        self._subscribers.accept(user, prefix)
        self.subscriptions += 1
        cached = self._last_values(prefix)
        if cached is not None:
            self._send_to_newest("cache", *cached)

    def _refusal(self, user: bytes, prefix: bytes) -> str:
        if len(prefix) > MAX_PREFIX_BYTES:
            return "too_long"
        if not (TOPIC_ROOT.startswith(prefix) or prefix.startswith(TOPIC_ROOT)):
            return "foreign"
        if not self._subscribers.holds(user, prefix) and self._subscribers.accepted(user) >= MAX_SUBSCRIPTIONS:
            return "too_many"
        return ""

    def _unsubscribe(self, user: bytes, prefix: bytes) -> None:
        """A subscriber's own unsubscription (it is the last one received: applied to it)."""
        self._socket.setsockopt(zmq.UNSUBSCRIBE, prefix)
        self._subscribers.cancel(user, prefix)

    def _last_values(self, prefix: bytes) -> tuple[bytes, bytes] | None:
        """The one message that brings a subscriber of ``prefix`` up to date, if any."""
        matching = [(topic, entry) for topic, entry in self._cache.items() if topic.startswith(prefix)]
        if not matching:
            return None
        if len(matching) == 1:
            topic, (_, payload) = matching[0]
            return topic, payload
        self._seq[SNAPSHOT_TOPIC] += 1  # one count for every snapshot, whatever its topic
        snapshot = {"v": wire.MINOR, "seq": self._seq[SNAPSHOT_TOPIC], "device": "fwd", "t": self.clock(),
                    "messages": [{"topic": topic.decode(), "body": message} for topic, (message, _) in matching]}
        return wire.snapshot_topic(prefix), wire.encode(snapshot)

    def _send_to_newest(self, kind: str, topic: bytes, payload: bytes) -> None:
        """Send to the subscriber whose subscription was applied last, and to nobody else."""
        self._socket.setsockopt(zmq.XPUB_MANUAL_LAST_VALUE, 1)
        try:
            self._send(kind, topic, payload)
        finally:  # back to sending to every matching subscriber
            self._socket.setsockopt(zmq.XPUB_MANUAL_LAST_VALUE, 0)
            self._socket.setsockopt(zmq.XPUB_MANUAL, 1)

    def _send(self, kind: str, topic: bytes, payload: bytes) -> bool:
        try:  # the two frames by hand: send_multipart's generality costs a third more per message
            self._socket.send(topic, zmq.SNDMORE | zmq.NOBLOCK)
            self._socket.send(payload)  # never blocks: the high-water mark was checked at the first part
        except zmq.Again:
            self.dropped[kind] += 1
            return False
        self.sent[kind] += 1
        return True

    def stats(self) -> dict[str, Any]:
        """``subscribers``: connections holding a subscription now; ``refused``: subscriptions
        by reason, and ``unauthorized`` CURVE clients turned away at the handshake;
        ``rebuilds``: new sockets made to free what refused subscriptions held."""
        refused = self.refused + Counter(unauthorized=self._gatekeeper.denied[self._zap_domain])
        return {"sent": dict(self.sent), "dropped": dict(self.dropped), "subscriptions": self.subscriptions,
                "subscribers": len(self._subscribers), "refused": dict(refused),
                "rebuilds": self.rebuilds}

    def close(self) -> None:
        if not self._socket.closed:
            self._socket.close()
            zap.leave(self._context, self._zap_domain)

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _endpoint_free(endpoint: str) -> bool:
    """False while a closing ipc listener's file is still there (it removes the file as it
    closes, which would take a new listener's with it)."""
    if endpoint.startswith("ipc://") and not endpoint.startswith("ipc://@"):
        return not os.path.exists(endpoint.removeprefix("ipc://"))
    return True
