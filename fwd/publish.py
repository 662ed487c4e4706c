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
(:mod:`fwd.subscribers` keeps the counts). Peers that speak no ZMTP 3 (raw TCP junk would
otherwise count as an old peer subscribed to everything) are refused at the handshake: with a
ZAP domain set, ZeroMQ accepts ZMTP 3 peers only.

ZeroMQ keeps what a connection sent, refused subscriptions too, until the connection ends. So
when a subscription is refused, every connection that has sent more than an honest one ever
does (``QUOTA_BYTES``: the handshake and its whole quota of the longest prefixes, each
subscribed and unsubscribed once) is cut (:mod:`fwd.connections`) and counted in ``cut``: what
it held is freed, and a peer that reconnects starts from nothing. The kernel's count of what a
connection sent runs ahead of what the publisher has handled, so a flood is cut early.

:meth:`Publisher.wants` says whether any subscription applied now lets a topic through, so the
daemon works out only what somebody takes (the live poses): an answer is kept per topic until
a subscription comes or goes.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import zmq
import zmq.backend

from fwd import connections, wire, zap
from fwd.errors import PublishError
from fwd.subscribers import IN_PROCESS, Subscribers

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
#: the most an honest connection sends: its handshake and a whole quota of the longest prefixes,
#: each subscribed and unsubscribed once (a frame's header is at most 9 bytes)
QUOTA_BYTES = 1024 + 2 * MAX_SUBSCRIPTIONS * (MAX_INBOUND_BYTES + 9)
#: while a flood goes on, the connections are looked over at most this often
CUT_INTERVAL_S = 0.02
SNAPSHOT_TOPIC = wire.SNAPSHOT_TOPIC
# pyzmq's flags as plain ints: an operation on its enum members costs a microsecond each time
_EVENTS, _POLLIN, _FD = int(zmq.EVENTS), int(zmq.POLLIN), int(zmq.FD)
_NOBLOCK, _MORE_NOBLOCK = int(zmq.NOBLOCK), int(zmq.SNDMORE | zmq.NOBLOCK)
#: the compiled send under pyzmq's Socket.send, whose Python layer serves routing ids and
#: groups (SERVER and RADIO sockets): bytes on an XPUB need none of it
_SEND_BYTES = zmq.backend.Socket.send
#: (kind, device) topics kept encoded; past this many they are encoded per message
MAX_TOPICS = 4096
#: last values kept for late subscribers (a daemon has a few devices, three cached kinds each)
MAX_CACHED = 1024
HANDSHAKE_MS = 2000
#: a loop passing often (its passes less than FREQUENT_PASS_S apart) asks ZeroMQ for waiting
#: subscriptions once in this many passes, and sleeps at most FREQUENT_PASS_S in between
#: (Publisher.due_in)
SUBSCRIPTION_CHECK_PASSES = 8
FREQUENT_PASS_S = 0.05
#: (un)subscriptions handled per :meth:`Publisher.pump`: a flood of them cannot hold up the
#: work loop that pumps (the rest wait in ZeroMQ for the next pass)
MAX_EVENTS_PER_PUMP = 256
#: (un)subscriptions ZeroMQ takes in from one connection ahead of the publisher: what it takes
#: in it also stores (in this thread, at some cost), so under a flood it takes little at a time
INBOUND_HWM = 16
#: distinct returned unsubscriptions kept for a connection whose return spans pumps
MAX_PENDING_ENDED = 65_536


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
        max_connections: int = connections.MAX_CONNECTIONS,
    ) -> None:
        self.endpoint = endpoint
        self.clock = clock
        self.heartbeat_s = heartbeat_s  # [publish] heartbeat_s: a heartbeat this often, however busy
        self._context = context or zmq.Context.instance()
        # curve_authorized_keys: the z85 public keys of the CURVE clients allowed (None: any)
        self._gatekeeper, self._zap_domain = zap.join(self._context, curve_authorized_keys)
        self._socket = self._context.socket(zmq.XPUB)
        self._socket.setsockopt(zmq.XPUB_MANUAL, 1)  # every (un)subscription comes here to be applied
        self._socket.setsockopt(zmq.MAXMSGSIZE, MAX_INBOUND_BYTES)
        self._socket.setsockopt(zmq.RCVHWM, INBOUND_HWM)
        self._socket.setsockopt(zmq.ZAP_DOMAIN, self._zap_domain)
        self._socket.setsockopt(zmq.SNDHWM, high_water_mark)
        self._socket.setsockopt(zmq.LINGER, 200)
        # a connection counts against max_connections from its accept: one that never finishes
        # its handshake is dropped soon (an honest peer finishes it in milliseconds)
        self._socket.setsockopt(zmq.HANDSHAKE_IVL, HANDSHAKE_MS)
        if curve_secret_key is not None:
            self._socket.curve_secretkey = curve_secret_key
            self._socket.curve_publickey = curve_public_key or zmq.curve_public(curve_secret_key)
            self._socket.curve_server = True
        try:
            self._socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self._socket.close(0)
            zap.leave(self._context, self._zap_domain)
            raise PublishError(f"cannot publish on {endpoint}: {exc.strerror}") from None
        self._listener = connections.tcp_listener(self.bound_endpoint)
        if self._listener is not None:
            self._gatekeeper.limit(self._zap_domain, self._listener, max_connections)
        self.sent: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.subscriptions = 0  # accepted so far
        self.refused: Counter[str] = Counter()  # by reason: foreign, too_long, too_many
        self.cut = 0  # connections shut down for flooding
        #: more counters each heartbeat carries, by name (the daemon's live stage: its poses)
        self.reports: dict[str, Callable[[], dict[str, Any]]] = {}
        # a subscription was refused, or a backlog built up, since the connections were looked over
        self._flooded = False
        self._last_cut = float("-inf")
        self._passes = 0  # due_in's since it last asked ZeroMQ
        self._last_pass = -math.inf  # when due_in was last asked
        self._subscribers = Subscribers(MAX_SUBSCRIPTIONS)
        #: wants()'s answers by topic, good while the subscribers' version is this one
        self._wanted: dict[bytes, bool] = {}
        self._wanted_version = -1
        self._applied: frozenset[bytes] = frozenset()
        self._ended: Counter[bytes] = Counter()  # unsubscriptions without a User-Id not yet explained
        self._seq: Counter[bytes] = Counter()
        self._cache: dict[bytes, tuple[dict[str, Any], bytes]] = {}  # topic -> (message, payload), oldest first
        self._topics: dict[tuple[str, str], bytes] = {}
        self._started = clock()
        self._last_heartbeat = clock()

    @property
    def bound_endpoint(self) -> str:
        """The endpoint actually bound (resolves ``tcp://127.0.0.1:*``)."""
        return self._socket.getsockopt_string(zmq.LAST_ENDPOINT)

    def publish(self, kind: str, device: str, body: dict[str, Any]) -> bool:
        """Send one message; False if it was dropped. ``body`` must hold ``t``."""
        topic = self._topics.get((kind, device))
        if topic is None:
            topic = wire.topic(kind, device)
            if len(self._topics) < MAX_TOPICS:
                self._topics[(kind, device)] = topic
        seq = self._seq[topic] = self._seq[topic] + 1
        message = {"v": wire.MINOR, "seq": seq, "device": device, **body}
        payload = wire.encode(message)
        if kind in CACHED_KINDS:
            self._cache.pop(topic, None)  # re-inserted last: the cache stays in update order
            self._cache[topic] = (message, payload)
            if len(self._cache) > MAX_CACHED:
                del self._cache[next(iter(self._cache))]
        return self._send(kind, topic, payload)

    def wants(self, topic: bytes) -> bool:
        """Whether some subscription applied now is a prefix of ``topic`` (a message on it
        would reach somebody). Asked per pose of every performer: a look in a dict, unless a
        subscription came or went since the last ask."""
        if self._subscribers.version != self._wanted_version:
            self._wanted_version = self._subscribers.version
            self._applied = self._subscribers.prefixes()
            self._wanted = {}
        wanted = self._wanted.get(topic)
        if wanted is None:
            wanted = any(topic.startswith(prefix) for prefix in self._applied)
            if len(self._wanted) < MAX_TOPICS:
                self._wanted[topic] = wanted
        return wanted

    def heartbeat(self, devices: int, stats: dict[str, dict[str, Any]] | None = None) -> bool:
        """``stats``: each device's counters, so losses show while they happen; the
        publisher's own go with them (``publisher``)."""
        now = self.clock()
        self._last_heartbeat = now
        body: dict[str, Any] = {"t": now, "uptime": now - self._started, "devices": devices,
                                "publisher": self.stats()}
        if stats is not None:
            body["stats"] = stats
        for name, report in self.reports.items():
            body[name] = report()
        return self.publish("hb", "fwd", body)

    def heartbeat_due(self) -> bool:
        """Every ``heartbeat_s``, however busy: under load the stats it carries matter most."""
        return self.clock() - self._last_heartbeat >= self.heartbeat_s

    @property
    def descriptor(self) -> int:
        """ZeroMQ's descriptor of the socket: readable when its state may have changed (e.g. a
        subscription came); :meth:`due_in` then says whether there is something to pump."""
        return self._socket.getsockopt(_FD)

    def due_in(self) -> float:
        """Seconds until the publisher needs its loop, asked by a loop about to sleep: 0 while
        subscriptions wait (asking ZeroMQ also re-arms :attr:`descriptor`), the flood check's
        or the heartbeat's time otherwise.

        Asking ZeroMQ costs a system call, and a send can take the wake-up the descriptor
        would give. A loop passing often (for frames) is asked every
        ``SUBSCRIPTION_CHECK_PASSES`` passes, and in between is due again within
        ``FREQUENT_PASS_S`` (its frames wake it sooner; when they stop, that pass asks): a
        subscription waits a few frames at most. Any other pass asks."""
        now = self.clock()
        frequent = now - self._last_pass < FREQUENT_PASS_S
        self._last_pass = now
        self._passes += 1
        due = self._last_heartbeat + self.heartbeat_s
        if frequent and self._passes < SUBSCRIPTION_CHECK_PASSES:
            due = min(due, now + FREQUENT_PASS_S)
        else:
            self._passes = 0
            if self._socket.getsockopt(_EVENTS) & _POLLIN:
                return 0.0
        if self._flooded:
            due = min(due, self._last_cut + CUT_INTERVAL_S)
        return max(due - now, 0.0)

    def pump(self, timeout: float = 0.0) -> None:
        """Handle pending (un)subscriptions, at most ``MAX_EVENTS_PER_PUMP``: apply or refuse
        each; a new one gets the cache.

        ``timeout`` waits that long for a first one (the daemon never waits; tests do)."""
        if timeout > 0:
            self._socket.poll(int(timeout * 1000), zmq.POLLIN)
        drained = False
        try:
            if self._socket.getsockopt(_EVENTS) & _POLLIN:  # only when the socket says there are some
                for _ in range(MAX_EVENTS_PER_PUMP):
                    self._handle(self._socket.recv(_NOBLOCK, copy=False))
                self._flooded = True  # a backlog: connections may be sending while it is worked off
            else:
                drained = True
        except zmq.Again:
            drained = True
        finally:
            if self._ended:
                self._settle_ended(drained)
        if self._flooded:
            self._cut_flooders()

    def _settle_ended(self, drained: bool) -> None:
        """Forget the connections whose returned unsubscriptions are all in. An ended connection's
        come together, so once the socket is drained what no connection explains is an
        in-process peer's; before that, a pump cut short may have seen only part of them."""
        final = drained or len(self._ended) > MAX_PENDING_ENDED
        self._subscribers.release(self._ended, final=final)
        if final:
            self._ended = Counter()

    def _handle(self, event: zmq.Frame) -> None:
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
            self._ended[data[1:]] += 1  # an in-process peer's own, or an ended connection's: release sorts them out

    def _subscribe(self, user: bytes, prefix: bytes) -> None:
        """Apply one subscription (it is the last one received, so ZeroMQ knows whose)."""
        reason = self._refusal(user, prefix)
        if reason:
            self.refused[reason] += 1
            self._subscribers.refuse(user, prefix)
            self._flooded = self._flooded or user != IN_PROCESS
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

    def _cut_flooders(self) -> None:
        now = self.clock()
        if now - self._last_cut < CUT_INTERVAL_S:
            return
        self._last_cut, self._flooded = now, False
        if self._listener is not None:
            self.cut += connections.cut_heavy_senders(self._listener, QUOTA_BYTES)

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
            _SEND_BYTES(self._socket, topic, _MORE_NOBLOCK)
            _SEND_BYTES(self._socket, payload)  # never blocks: the high-water mark was checked at the first part
        except zmq.Again:
            self.dropped[kind] += 1
            return False
        self.sent[kind] += 1
        return True

    def stats(self) -> dict[str, Any]:
        """``subscribers``: connections holding a subscription now; ``refused``: subscriptions
        by reason, and ``unauthorized`` CURVE clients and ``too_many_connections`` turned away
        at the handshake; ``cut``: connections shut down for flooding."""
        refused = self.refused + Counter(unauthorized=self._gatekeeper.denied[self._zap_domain],
                                         too_many_connections=self._gatekeeper.crowded[self._zap_domain])
        return {"sent": dict(self.sent), "dropped": dict(self.dropped), "subscriptions": self.subscriptions,
                "subscribers": len(self._subscribers), "refused": dict(refused), "cut": self.cut}

    def close(self) -> None:
        if not self._socket.closed:
            self._socket.close()
            zap.leave(self._context, self._zap_domain)

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
