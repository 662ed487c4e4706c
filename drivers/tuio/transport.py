"""Sockets for TUIO: UDP datagrams, or TCP with 4-byte big-endian length prefixes."""

from __future__ import annotations

import select
import socket
import struct
import sys
from collections import deque
from typing import Protocol

from fwd.drivers.tuio.osc import TuioDatagramError
from fwd.errors import DeviceGone, DriverError

#: larger than any UDP payload (65507 on IPv4), so datagrams are never cut short
UDP_BUFFER = 65536
#: a TCP length prefix above this is a desynchronised stream, not a TUIO packet
MAX_TCP_PACKET = 1 << 20
_LENGTH = struct.Struct(">i")
#: Linux: a socket's memory counters, asked with getsockopt; the last is how many datagrams
#: it dropped (the count SO_RXQ_OVFL would attach to datagrams, without a recvmsg per datagram)
SO_MEMINFO = getattr(socket, "SO_MEMINFO", 55)
_MEMINFO = struct.Struct("=9I")
_MEMINFO_DROPS = 8


class Transport(Protocol):
    @property
    def address(self) -> tuple[str, int]: ...

    @property
    def kernel_drops(self) -> int:
        """Packets the kernel dropped before they were read (0 where it does not tell)."""
        ...

    @property
    def descriptor(self) -> int | None:
        """The socket's descriptor once open (None before): readable when a packet comes."""
        ...

    @property
    def buffered(self) -> bool:
        """A packet is waiting here already, not in the socket."""
        ...

    def open(self) -> None: ...

    def close(self) -> None: ...

    def receive(self, timeout: float | None) -> bytes | None:
        """One packet, or None when ``timeout`` passes first."""
        ...


class LengthPrefixedStream:
    """Splits a TCP byte stream into OSC packets (OSC 1.0 stream framing); pure."""

    def __init__(self, max_packet: int = MAX_TCP_PACKET) -> None:
        self.max_packet = max_packet
        self._buffer = bytearray()

    def feed(self, chunk: bytes) -> list[bytes]:
        self._buffer += chunk
        packets: list[bytes] = []
        while len(self._buffer) >= _LENGTH.size:
            (size,) = _LENGTH.unpack_from(self._buffer)
            if size < 0 or size > self.max_packet:
                self._buffer.clear()
                raise TuioDatagramError(
                    "tcp_framing", f"TCP length prefix {size} outside 0..{self.max_packet}: stream out of sync"
                )
            end = _LENGTH.size + size
            if len(self._buffer) < end:
                break
            if size:
                packets.append(bytes(self._buffer[_LENGTH.size : end]))
            del self._buffer[:end]
        return packets

    @property
    def pending_bytes(self) -> int:
        return len(self._buffer)


def frame_tcp_packet(packet: bytes) -> bytes:
    """The TCP wire form of one OSC packet (for tests and senders)."""
    return _LENGTH.pack(len(packet)) + packet


class UdpTransport:
    """Binds ``host:port`` (port 0 = any free port) unless given a bound socket."""

    def __init__(self, host: str, port: int, sock: socket.socket | None = None) -> None:
        self._host, self._port = host, port
        self._sock = sock
        self._asks_drops = False  # the kernel tells the socket's drop count (checked on open)
        self._drops = 0  # what it told last
        #: waits for the socket, which is non-blocking from the first receive on: switching it
        #: between a read's timeout and none costs a system call each way, twice per frame
        self._poller: select.poll | None = None
        self._bound: tuple[str, int] | None = None

    @property
    def address(self) -> tuple[str, int]:
        if self._bound is not None:
            return self._bound
        if self._sock is not None:
            name = self._sock.getsockname()
            if name[1]:  # bound to its port: that never changes, and device ids ask per frame
                self._bound = (name[0], name[1])
            return name[0], name[1]
        return self._host, self._port

    @property
    def descriptor(self) -> int | None:
        return None if self._sock is None else self._sock.fileno()

    #: a datagram waits in the kernel alone (a plain attribute: the driver asks twice a frame)
    buffered = False

    def open(self) -> None:
        if self._sock is None:
            family = socket.AF_INET6 if ":" in self._host else socket.AF_INET
            sock = socket.socket(family, socket.SOCK_DGRAM)
            try:
                sock.bind((self._host, self._port))
            except OSError as exc:
                sock.close()
                raise DriverError(f"cannot listen for TUIO on udp://{self._host}:{self._port}: {exc}") from exc
            self._sock = sock
        self._count_kernel_drops(self._sock)

    def _count_kernel_drops(self, sock: socket.socket) -> None:
        if not sys.platform.startswith("linux"):
            return
        try:
            sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, _MEMINFO.size)
        except OSError:
            return  # an old kernel: drops stay unknown
        self._asks_drops = True

    @property
    def kernel_drops(self) -> int:
        """The socket's total so far, asked of the kernel (a system call) when the stats are
        read, not for every datagram; after close, what it was then."""
        sock = self._sock
        if self._asks_drops and sock is not None and sock.fileno() >= 0:
            try:
                self._drops = _MEMINFO.unpack(sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, _MEMINFO.size))[_MEMINFO_DROPS]
            except OSError:
                pass  # keeps the count told last
        return self._drops

    def close(self) -> None:
        if self._sock is not None:
            self._drops = self.kernel_drops  # the socket cannot be asked once closed
            self._sock.close()

    def receive(self, timeout: float | None) -> bytes | None:
        sock = self._sock
        assert sock is not None, "open() first"
        poller = self._poller
        if poller is None:
            poller = self._poller = _poller_of(sock)
        if timeout != 0 and not poller.poll(None if timeout is None else max(timeout, 0.0) * 1000.0):
            return None  # the wait is here: the socket itself never blocks
        try:
            return sock.recv(UDP_BUFFER)
        except (TimeoutError, BlockingIOError, InterruptedError):
            return None
        except ConnectionRefusedError:  # ICMP from an earlier send on this socket; harmless
            return None


class TcpTransport:
    """Connects to a TUIO/TCP server (unless given a connected socket) and de-frames it."""

    def __init__(
        self, host: str, port: int, sock: socket.socket | None = None, connect_timeout: float = 2.0
    ) -> None:
        self._host, self._port = host, port
        self._sock = sock
        self._connect_timeout = connect_timeout
        self._stream = LengthPrefixedStream()
        self._packets: deque[bytes] = deque()

    @property
    def address(self) -> tuple[str, int]:
        return self._host, self._port

    @property
    def kernel_drops(self) -> int:
        return 0  # TCP loses nothing: a slow reader slows the sender down

    @property
    def descriptor(self) -> int | None:
        return None if self._sock is None else self._sock.fileno()

    @property
    def buffered(self) -> bool:
        return bool(self._packets)  # one read of the stream may carry several packets

    def open(self) -> None:
        if self._sock is not None:
            return
        try:
            self._sock = socket.create_connection((self._host, self._port), self._connect_timeout)
        except OSError as exc:
            raise DeviceGone(f"cannot connect to TUIO server tcp://{self._host}:{self._port}: {exc}") from exc

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        self._stream = LengthPrefixedStream()
        self._packets.clear()

    def receive(self, timeout: float | None) -> bytes | None:
        if self._packets:
            return self._packets.popleft()
        assert self._sock is not None, "open() first"
        _set_timeout(self._sock, timeout)
        try:
            chunk = self._sock.recv(UDP_BUFFER)
        except (TimeoutError, BlockingIOError, InterruptedError):
            return None
        except OSError as exc:
            raise DeviceGone(f"TUIO server tcp://{self._host}:{self._port}: {exc}") from exc
        if not chunk:
            raise DeviceGone(f"TUIO server tcp://{self._host}:{self._port} closed the connection")
        self._packets.extend(self._stream.feed(chunk))
        return self._packets.popleft() if self._packets else None


def _poller_of(sock: socket.socket) -> select.poll:
    """A poll object waiting for ``sock`` to be readable; ``sock`` made non-blocking."""
    sock.setblocking(False)
    poller = select.poll()
    poller.register(sock, select.POLLIN)
    return poller


def _set_timeout(sock: socket.socket, timeout: float | None) -> None:
    """Only when it changes: the driver asks with the same timeout read after read."""
    if sock.gettimeout() != timeout:
        sock.settimeout(timeout)
