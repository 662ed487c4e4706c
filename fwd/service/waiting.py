"""Where the work loop sleeps: until a descriptor it watches turns readable, another thread
(or a signal) wakes it, or its timeout passes.

The loop sleeps until the next thing is due instead of waking on a fixed tick: each owner
of a deadline says when it is next due, and whatever can come sooner (a frame in a socket,
a subscription, a reader thread's message, a finished analysis, SIGTERM) wakes it through
a descriptor. ``wake`` writes to a pipe the sleep watches; ``wake_fd`` is that pipe's
writing end, for :func:`signal.set_wakeup_fd`.
"""

from __future__ import annotations

import math
import os
import select
import threading

_READABLE = select.POLLIN | select.POLLPRI
_GONE = select.POLLNVAL


class Waiter:
    def __init__(self) -> None:
        self._read_fd, self._write_fd = os.pipe()
        for fd in (self._read_fd, self._write_fd):
            os.set_blocking(fd, False)  # a full pipe means a wake-up is pending already
            os.set_inheritable(fd, False)
        self._poll = select.poll()
        self._poll.register(self._read_fd, _READABLE)
        self._watched: tuple[int, ...] = ()
        #: a wake from a thread that outlives the loop must not write to a descriptor number reused since
        self._closing = threading.Lock()
        self._closed = False
        #: set by the loop while it sleeps or is about to: only then must a message wake it
        self.asleep = False
        self.sleeps = 0
        self.wakeups = 0

    @property
    def wake_fd(self) -> int:
        return self._write_fd

    def wake(self) -> None:
        """From any thread: end the current sleep, or the next one at once."""
        with self._closing:
            if self._closed:
                return
            try:
                os.write(self._write_fd, b"\0")
            except BlockingIOError:
                pass  # full: a wake-up is pending already

    def sleep(self, timeout: float, watch: tuple[int, ...] = ()) -> list[int]:
        """Sleep up to ``timeout`` seconds (``inf``: until woken) or until one of ``watch``
        is readable; the descriptors of ``watch`` that are."""
        if watch != self._watched:
            self._rewatch(watch)
        self.sleeps += 1
        events = self._poll.poll(None if math.isinf(timeout) else max(timeout, 0.0) * 1000.0)
        ready = []
        for fd, mask in events:
            if fd == self._read_fd:
                self._drain()
            elif mask & _GONE:  # closed under the loop: not waited on again
                self._poll.unregister(fd)
                self._watched = tuple(w for w in self._watched if w != fd)
            else:
                ready.append(fd)
        return ready

    def close(self) -> None:
        with self._closing:
            if self._closed:
                return
            self._closed = True
            self._poll.unregister(self._read_fd)  # a sleep after closing waits for the rest alone
            os.close(self._read_fd)
            os.close(self._write_fd)

    def _rewatch(self, watch: tuple[int, ...]) -> None:
        for fd in self._watched:
            if fd not in watch:
                self._poll.unregister(fd)
        for fd in watch:
            if fd not in self._watched:
                self._poll.register(fd, _READABLE)
        self._watched = watch

    def _drain(self) -> None:
        self.wakeups += 1
        try:
            while os.read(self._read_fd, 4096):
                pass
        except BlockingIOError:
            pass  # emptied
