"""The TCP connections a publisher accepted, as the kernel sees them: how many, who sent how much.

libzmq keeps every subscription a connection sends, refused ones too, until that connection
ends, and offers no way to end one connection of a socket. The kernel can: shutting down an
accepted socket makes libzmq see the peer gone, drop the connection and free what it kept.
libzmq does not say which file descriptor a subscription came from, so a heavy sender is
found by what the kernel counted for each connection (``tcpi_bytes_received``) instead.

Linux only (``/proc/self/fd`` and ``TCP_INFO``); elsewhere nothing is found and nothing cut.
"""

from __future__ import annotations

import ipaddress
import os
import socket
import stat
import struct
from collections.abc import Iterator
from urllib.parse import urlsplit

#: connections a publisher keeps open at once by default (a table has a few subscribers; each
#: may hold a whole quota of subscriptions, so this bounds what ZeroMQ keeps for them all)
MAX_CONNECTIONS = 64
FD_DIR = "/proc/self/fd"
#: ``struct tcp_info``: ``tcpi_bytes_received`` (Linux 4.1+) is the u64 at this offset
BYTES_RECEIVED_OFFSET = 128
TCP_INFO_SIZE = 256


def tcp_listener(endpoint: str) -> tuple[str, int] | None:
    """(host, port) of a bound ``tcp://`` endpoint; host ``""`` when bound to every address.
    None for other transports (ipc:// is guarded by its file's permissions instead)."""
    if not endpoint.startswith("tcp://"):
        return None
    parts = urlsplit(endpoint)
    try:
        port = parts.port
    except ValueError:
        return None
    if port is None:
        return None
    host = parts.hostname or ""
    return ("" if host in ("*", "0.0.0.0", "::") else host), port


def cut_heavy_senders(listener: tuple[str, int], min_bytes: int) -> int:
    """Shut down every connection accepted on ``listener`` whose peer has sent at least
    ``min_bytes``; how many were cut."""
    cut = 0
    for connection in _accepted(listener):
        with connection:
            if _bytes_received(connection) >= min_bytes:
                try:
                    connection.shutdown(socket.SHUT_RDWR)  # the socket itself, for every handle on it
                    cut += 1
                except OSError:  # it ended meanwhile
                    pass
    return cut


def count_accepted(listener: tuple[str, int]) -> int:
    """Connections accepted on ``listener`` and open now."""
    count = 0
    for connection in _accepted(listener):
        connection.close()
        count += 1
    return count


def _accepted(listener: tuple[str, int]) -> Iterator[socket.socket]:
    """A handle (its own descriptor) on each connection accepted on ``listener``."""
    try:
        names = os.listdir(FD_DIR)
    except OSError:
        return
    for name in names:
        handle = _socket_handle(int(name))
        if handle is None:
            continue
        if _accepted_on(handle, listener):
            yield handle
        else:
            handle.close()


def _socket_handle(fd: int) -> socket.socket | None:
    """A duplicate of ``fd`` as a socket object when it is a TCP socket (closing it leaves
    ``fd`` open); None otherwise or when it went away meanwhile."""
    try:
        if not stat.S_ISSOCK(os.fstat(fd).st_mode):
            return None
        duplicate = os.dup(fd)
    except OSError:
        return None
    try:
        handle = socket.socket(fileno=duplicate)
    except OSError:  # the number was reused for something else meanwhile
        os.close(duplicate)
        return None
    if handle.family not in (socket.AF_INET, socket.AF_INET6) or handle.type != socket.SOCK_STREAM:
        handle.close()
        return None
    return handle


def _accepted_on(handle: socket.socket, listener: tuple[str, int]) -> bool:
    try:
        local = handle.getsockname()
        handle.getpeername()  # a listening socket has no peer
    except OSError:
        return False
    host, port = listener
    return local[1] == port and (not host or _same_address(local[0], host))


def _same_address(a: str, b: str) -> bool:
    try:
        first, second = ipaddress.ip_address(a), ipaddress.ip_address(b)
    except ValueError:
        return a == b
    mapped = getattr(first, "ipv4_mapped", None)  # an IPv4 peer on a dual-stack socket
    return first == second or (mapped is not None and mapped == second)


def _bytes_received(handle: socket.socket) -> int:
    try:
        info = handle.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, TCP_INFO_SIZE)
    except (OSError, AttributeError):  # no TCP_INFO on this system
        return -1
    if len(info) < BYTES_RECEIVED_OFFSET + 8:  # a kernel older than the field
        return -1
    return int(struct.unpack_from("=Q", info, BYTES_RECEIVED_OFFSET)[0])
