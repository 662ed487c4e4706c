"""ZeroMQ publishing (DESIGN §8): an XPUB socket with a last-value cache.

The pipeline never waits on subscribers: sends are non-blocking, and ZeroMQ drops a message
for a subscriber whose queue is past the high-water mark (that subscriber alone loses it and
sees the gap in ``seq``; the others are unaffected). ``dropped`` counts the rarer case where
the socket refuses a send outright. Late joiners get the latest ``device`` message and the last
``performance`` state and live ``skeleton`` of every device when subscriptions are next handled
(:meth:`pump`; the daemon does it once per pass of its work loop, before that pass publishes,
not once per message).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import zmq

from fwd import wire
from fwd.errors import PublishError

DEFAULT_ENDPOINT = "tcp://127.0.0.1:5556"
CACHED_KINDS = ("device", "performance", "skeleton")
#: (kind, device) topics kept encoded; past this many they are encoded per message
MAX_TOPICS = 4096


class Publisher:
    def __init__(
        self,
        endpoint: str = DEFAULT_ENDPOINT,
        *,
        context: zmq.Context | None = None,
        high_water_mark: int = 10_000,
        curve_secret_key: bytes | None = None,
        curve_public_key: bytes | None = None,
        clock: Callable[[], float] = time.monotonic,
        heartbeat_s: float = 1.0,
    ) -> None:
        self.endpoint = endpoint
        self.clock = clock
        self.heartbeat_s = heartbeat_s  # [publish] heartbeat_s: a heartbeat this often, however busy
        self._context = context or zmq.Context.instance()
        self._socket = self._context.socket(zmq.XPUB)
        self._socket.setsockopt(zmq.XPUB_VERBOSE, 1)  # see every subscription, even repeated ones
        self._socket.setsockopt(zmq.SNDHWM, high_water_mark)
        self._socket.setsockopt(zmq.LINGER, 200)
        if curve_secret_key is not None:
            self._socket.curve_secretkey = curve_secret_key
            self._socket.curve_publickey = curve_public_key or zmq.curve_public(curve_secret_key)
            self._socket.curve_server = True
        try:
            self._socket.bind(endpoint)
        except zmq.ZMQError as exc:
            self._socket.close(0)
            raise PublishError(f"cannot publish on {endpoint}: {exc.strerror}") from None
        self.sent: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()
        self.subscriptions = 0
        self._seq: Counter[bytes] = Counter()
        self._cache: dict[bytes, bytes] = {}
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
        self._seq[topic] += 1
        message = {"v": wire.MINOR, "seq": self._seq[topic], "device": device, **body}
        payload = wire.encode(message)
        if kind in CACHED_KINDS:
            self._cache[topic] = payload
        return self._send(kind, topic, payload)

    def heartbeat(self, devices: int, stats: dict[str, dict[str, Any]] | None = None) -> bool:
        """``stats``: each device's counters, so losses show while they happen."""
        now = self.clock()
        self._last_heartbeat = now
        body: dict[str, Any] = {"t": now, "uptime": now - self._started, "devices": devices}
        if stats is not None:
            body["stats"] = stats
        return self.publish("hb", "fwd", body)

    def heartbeat_due(self) -> bool:
        """Every ``heartbeat_s``, however busy: under load the stats it carries matter most."""
        return self.clock() - self._last_heartbeat >= self.heartbeat_s

    def pump(self, timeout: float = 0.0) -> None:
        """Handle pending subscriptions: replay cached last values to the new subscriber.

        ``timeout`` waits that long for a first one (the daemon never waits; tests do)."""
        if timeout > 0:
            self._socket.poll(int(timeout * 1000), zmq.POLLIN)
        while self._socket.get(zmq.EVENTS) & zmq.POLLIN:  # only when the socket says there are some
            try:
                event = self._socket.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if event[:1] != b"\x01":
                continue
            self.subscriptions += 1
            prefix = event[1:]
            for topic, payload in list(self._cache.items()):
                if topic.startswith(prefix):
                    self._send("cache", topic, payload)

    def _send(self, kind: str, topic: bytes, payload: bytes) -> bool:
        try:
            self._socket.send_multipart([topic, payload], zmq.NOBLOCK)
        except zmq.Again:
            self.dropped[kind] += 1
            return False
        self.sent[kind] += 1
        return True

    def stats(self) -> dict[str, Any]:
        return {"sent": dict(self.sent), "dropped": dict(self.dropped), "subscriptions": self.subscriptions}

    def close(self) -> None:
        if not self._socket.closed:
            self._socket.close()

    def __enter__(self) -> Publisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
