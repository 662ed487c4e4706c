"""The UDP edge of the engine outputs, and the sink the daemon's events go through.

Sending never blocks the daemon: the socket is non-blocking, a datagram the kernel cannot
take is dropped and counted, and a target that refuses (nothing listening) or cannot be
reached is logged once and counted, never raised. A malformed message (a bug) is logged and
counted too: an engine output must not stop the table's service.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from fwd.engines.osc_events import event_messages
from fwd.engines.performers import Performers
from fwd.engines.vmc import VmcStream
from fwd.errors import ConfigError, FwdError
from fwd.service.config import split_target

log = logging.getLogger("fwd.engines")
Datagram = bytes | memoryview


def parse_target(text: str) -> tuple[str, int]:
    """``host:port`` or ``[v6]:port`` -> (host, port)."""
    target = split_target(text)
    if target is None:
        raise ConfigError(f"target must be 'host:port' such as '127.0.0.1:39539', got {text!r}")
    return target


@dataclass
class SendStats:
    sent: int = 0
    dropped: int = 0  # the kernel's send buffer was full
    errors: int = 0  # refused, unreachable, ...

    def to_json(self) -> dict[str, int]:
        return {"sent": self.sent, "dropped": self.dropped, "errors": self.errors}


class UdpSender:
    """Datagrams to fixed targets from one non-blocking socket per address family."""

    def __init__(self, targets: Sequence[str], name: str) -> None:
        self.name = name
        self.targets: list[tuple[str, socket.socket, Any]] = []
        self._sockets: dict[int, socket.socket] = {}
        self.stats = SendStats()
        self._failing: set[str] = set()
        for text in targets:
            host, port = parse_target(text)
            try:
                family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            except socket.gaierror as exc:
                raise ConfigError(f"{name} target {text!r}: cannot resolve {host!r}: {exc.strerror}") from None
            self.targets.append((text, self._socket(family), address))

    def _socket(self, family: int) -> socket.socket:
        sock = self._sockets.get(family)
        if sock is None:
            sock = self._sockets[family] = socket.socket(family, socket.SOCK_DGRAM)
            sock.setblocking(False)
        return sock

    def send(self, datagrams: Sequence[Datagram]) -> None:
        for text, sock, address in self.targets:
            for datagram in datagrams:
                try:
                    sock.sendto(datagram, address)
                except BlockingIOError:
                    self.stats.dropped += 1
                except OSError as exc:
                    self.stats.errors += 1
                    if text not in self._failing:
                        self._failing.add(text)
                        log.warning("%s target %s: %s (counted; logged once)", self.name, text, exc.strerror or exc)
                else:
                    self.stats.sent += 1
                    self._failing.discard(text)

    def close(self) -> None:
        for sock in self._sockets.values():
            sock.close()
        self._sockets.clear()


@dataclass
class EngineOutputs:
    """The daemon's event sink (``on_event(kind, device, body)``) feeding VMC and OSC."""

    performers: Performers
    vmc: UdpSender | None = None
    osc: UdpSender | None = None
    stream: VmcStream = field(init=False)
    failures: int = 0

    def __post_init__(self) -> None:
        self.stream = VmcStream(self.performers)

    def __call__(self, kind: str, device: str, body: dict[str, Any]) -> None:
        try:
            character = self.performers.observe(kind, device, body)
            if self.vmc is not None and kind == "pose" and character is not None:
                self.vmc.send(self.stream.pose(character, body))
            if self.osc is not None:
                self.osc.send(event_messages(kind, device, body, character))
            self.performers.release(kind, device, body)
        except (FwdError, KeyError, TypeError, ValueError, IndexError) as exc:
            self.failures += 1
            if self.failures == 1 or self.failures % 1000 == 0:
                log.warning("%s: %s message not sent to engines (%d so far): %s: %s",
                            device, kind, self.failures, type(exc).__name__, exc)

    def close(self) -> None:
        for sender in (self.vmc, self.osc):
            if sender is not None:
                sender.close()
