"""sd_notify over a real datagram socket bound as $NOTIFY_SOCKET."""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from fwd.service.notify import Notifier, WatchdogPinger, socket_address, watchdog_interval


@pytest.fixture
def listener(tmp_path: Path) -> Iterator[tuple[socket.socket, str]]:
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(2.0)
    yield sock, path
    sock.close()


def test_messages_reach_the_socket(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    notifier = Notifier.from_env({"NOTIFY_SOCKET": path})
    assert notifier.enabled
    assert notifier.ready("2 devices")
    assert sock.recv(4096) == b"READY=1\nSTATUS=2 devices"
    assert notifier.status("one\ntwo")
    assert sock.recv(4096) == b"STATUS=one two"
    assert notifier.watchdog()
    assert sock.recv(4096) == b"WATCHDOG=1"
    assert notifier.reloading(123)
    assert sock.recv(4096) == b"RELOADING=1\nMONOTONIC_USEC=123"
    assert notifier.stopping()
    assert sock.recv(4096) == b"STOPPING=1"
    notifier.close()
    assert not notifier.ready()


def test_abstract_socket() -> None:
    name = f"@fwd-test-{os.getpid()}"
    assert socket_address(name) == b"\0" + name[1:].encode()
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(socket_address(name))
    sock.settimeout(2.0)
    try:
        assert Notifier(name).ready()
        assert sock.recv(4096) == b"READY=1"
    finally:
        sock.close()


def test_without_socket_everything_is_a_no_op(tmp_path: Path) -> None:
    assert not Notifier.from_env({}).enabled
    assert Notifier.from_env({}).ready() is False
    # a manager that went away is not fatal
    assert Notifier(str(tmp_path / "nobody")).watchdog() is False


def test_watchdog_interval_from_env() -> None:
    assert watchdog_interval({"WATCHDOG_USEC": "10000000"}) == 10.0
    assert watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "42"}, pid=42) == 2.0
    assert watchdog_interval({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "41"}, pid=42) is None
    assert watchdog_interval({"WATCHDOG_USEC": "0"}) is None
    assert watchdog_interval({"WATCHDOG_USEC": "x"}) is None
    assert watchdog_interval({}) is None


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_pinger_pings_at_half_the_timeout_only_when_called(listener: tuple[socket.socket, str]) -> None:
    sock, path = listener
    clock = FakeClock()
    pinger = WatchdogPinger(Notifier(path), timeout_s=2.0, clock=clock)
    sent = []
    for step in range(9):  # the loop runs every 0.25 s for 2 s
        clock.now = step * 0.25
        sent.append(pinger.alive())
    assert sent == [True, False, False, False, True, False, False, False, True]
    assert [sock.recv(64) for _ in range(3)] == [b"WATCHDOG=1"] * 3
    # a wedged loop stops calling alive(): time passes, nothing is sent
    clock.now = 100.0
    sock.settimeout(0.05)
    with pytest.raises(TimeoutError):
        sock.recv(64)
    assert pinger.pings == 3


def test_pinger_without_watchdog_never_pings(listener: tuple[socket.socket, str]) -> None:
    pinger = WatchdogPinger(Notifier(listener[1]), timeout_s=None, clock=FakeClock())
    assert pinger.alive() is False
