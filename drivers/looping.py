"""``loop=1`` on a finite source (``replay:walk.fwdrec?loop=1``, ``sim:?count=2&loop=1``).

A finite source that ends is ``closed`` and stays closed; a kiosk that wants the same
performances again and again asks for it with ``loop=1``. :class:`LoopingDriver` opens a
fresh driver each time the current one is exhausted and shifts its times on, so the stream
time keeps growing (at least ``LOOP_GAP_S`` of quiet between passes ends the last
performance of a pass by its idle gap) and the daemon sees one endless source.
"""

from __future__ import annotations

from collections.abc import Callable

from fwd.drivers.base import Driver, WrappingDriver
from fwd.model import Frame

#: quiet between the end of one pass and the start of the next, in stream seconds
LOOP_GAP_S = 2.0


class LoopingDriver(WrappingDriver):
    """Delegates to a driver made by ``make``; makes the next one when it is exhausted."""

    scheme = "loop"

    def __init__(self, make: Callable[[], Driver]) -> None:
        super().__init__(make())
        self._make = make
        self.passes = 1
        self._offset = 0.0
        self._last_t: float | None = None
        self._pass_start: float | None = None  # where the pass just begun must start

    @property
    def exhausted(self) -> bool:
        return False  # it starts again

    def _open(self) -> None:
        self.inner.raw_sink = self._forward_raw
        self.inner.open()

    def _close(self) -> None:
        self.inner.close()

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frame = self.inner.read(timeout)
        if frame is None:
            if self.inner.exhausted:
                self._next_pass()
            return None
        self._settle_offset(frame.t)
        if self._offset:
            frame = Frame(frame.t + self._offset, frame.device,
                          tuple(c.restamped(c.id, c.t + self._offset) for c in frame.contacts))
        self._last_t = frame.t
        return frame

    def _next_pass(self) -> None:
        """Start the source again; its first frame comes ``LOOP_GAP_S`` after the last one."""
        self.inner.close()
        self.inner = self._make()
        self.inner.stats = self.stats
        self.inner.raw_sink = self._forward_raw
        self.inner.open()
        self.passes += 1
        self._pass_start = (self._last_t if self._last_t is not None else 0.0) + LOOP_GAP_S

    def _settle_offset(self, first_t: float) -> None:
        """At a pass's first record: a pass on the host clock (a paced simulation) is later
        already; a recording's own times start again near 0 and are moved past the last pass."""
        if self._pass_start is not None:
            self._offset = max(0.0, self._pass_start - first_t)
            self._pass_start = None

    def _forward_raw(self, t: float, kind: str, data: bytes) -> None:
        self._settle_offset(t)
        if self.raw_sink is not None:
            self.raw_sink(t + self._offset, kind, data)
