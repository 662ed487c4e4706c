"""Helpers for tests that run fwd and clients as processes."""

from __future__ import annotations

import socket
import subprocess
import time


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 free right now (TCP by default, ``socket.SOCK_DGRAM`` for UDP)."""
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def read_until(process: subprocess.Popen, text: str, seconds: float, *, prefix: bool = False) -> list[str]:
    """``process``'s output lines up to the first containing ``text`` (starting with it if
    ``prefix``); fails with the last lines when it ends or ``seconds`` pass first."""
    lines: list[str] = []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if line.startswith(text) if prefix else text in line:
            return lines
    raise AssertionError(f"no line with {text!r} within {seconds} s:\n" + "\n".join(lines[-20:]))
