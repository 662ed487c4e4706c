"""systemd's notification protocol (sd_notify) over ``$NOTIFY_SOCKET``, stdlib only.

A datagram of newline-separated ``KEY=value`` lines to an AF_UNIX socket; a name starting
with ``@`` is in the abstract namespace (a leading NUL byte). Without ``$NOTIFY_SOCKET``
(not started by systemd) every call is a no-op, so the daemon never needs to ask.
"""

from __future__ import annotations

import math
import os
import socket
from collections.abc import Callable, Mapping

Clock = Callable[[], float]


def socket_address(name: str) -> str | bytes:
    """The AF_UNIX address for a ``$NOTIFY_SOCKET`` value."""
    if name.startswith("@"):
        return b"\0" + name[1:].encode()
    return name


def watchdog_interval(env: Mapping[str, str], pid: int | None = None) -> float | None:
    """The watchdog timeout in seconds from ``$WATCHDOG_USEC``, if it is meant for us."""
    usec = env.get("WATCHDOG_USEC", "")
    if not usec.isdigit() or int(usec) == 0:
        return None
    owner = env.get("WATCHDOG_PID", "")
    if owner and owner.isdigit() and int(owner) != (os.getpid() if pid is None else pid):
        return None
    return int(usec) / 1_000_000


class Notifier:
    """Sends state changes to the service manager."""

    def __init__(self, address: str | None) -> None:
        self.address = address
        self._socket: socket.socket | None = None
        if address:
            self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> Notifier:
        return cls((os.environ if env is None else env).get("NOTIFY_SOCKET") or None)

    @property
    def enabled(self) -> bool:
        return self._socket is not None

    def send(self, **fields: str | int) -> bool:
        """Send ``KEY=value`` fields in one datagram; False if there is nobody to tell.

        A service manager that went away must not take the daemon with it, so send
        errors are reported through the return value, not raised.
        """
        if self._socket is None or self.address is None:
            return False
        message = "\n".join(f"{key}={value}" for key, value in fields.items())
        try:
            self._socket.sendto(message.encode(), socket_address(self.address))
        except OSError:
            return False
        return True

    def ready(self, status: str | None = None) -> bool:
        return self.send(READY=1, **({"STATUS": status} if status else {}))

    def status(self, text: str) -> bool:
        return self.send(STATUS=text.replace("\n", " "))

    def watchdog(self) -> bool:
        return self.send(WATCHDOG=1)

    def reloading(self, monotonic_usec: int) -> bool:
        return self.send(RELOADING=1, MONOTONIC_USEC=monotonic_usec)

    def stopping(self) -> bool:
        return self.send(STOPPING=1)

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None


class WatchdogPinger:
    """Pings ``WATCHDOG=1`` at half the timeout, but only when the work loop calls it.

    The loop that does the work calls :meth:`alive` after each pass; a wedged loop stops
    calling, the pings stop, and systemd restarts the service.
    """

    def __init__(self, notifier: Notifier, timeout_s: float | None, clock: Clock) -> None:
        self.notifier = notifier
        self.interval = None if timeout_s is None else timeout_s / 2
        self.clock = clock
        self._last: float | None = None
        self.pings = 0

    def due_in(self) -> float:
        """Seconds until :meth:`alive` sends the next ping (inf: no watchdog)."""
        if self.interval is None:
            return math.inf
        if self._last is None:
            return 0.0
        return max(self._last + self.interval - self.clock(), 0.0)

    def alive(self) -> bool:
        """Called by the work loop; sends a ping when one is due. True if it sent one."""
        if self.interval is None:
            return False
        now = self.clock()
        if self._last is not None and now - self._last < self.interval:
            return False
        self._last = now
        self.pings += 1
        return self.notifier.watchdog()
