"""Real-time pacing for finite sources (replay, simulator), kept apart from reading.

As in python-can's MessageSync: the reader yields records with stream times; the pacer maps
stream time onto a clock and waits. Clock and sleep are injected so tests never sleep.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class Pacer:
    def __init__(
        self,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        speed: float = 1.0,
    ) -> None:
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.clock = clock
        self.sleep = sleep
        self.speed = speed
        self._origin: tuple[float, float] | None = None  # (stream t, clock t) of the first record

    def host_time(self, stream_t: float) -> float:
        """The clock time at which a record with ``stream_t`` is due."""
        if self._origin is None:
            self._origin = (stream_t, self.clock())
        stream0, clock0 = self._origin
        return clock0 + (stream_t - stream0) / self.speed

    def wait(self, stream_t: float, timeout: float | None) -> bool:
        """Wait until ``stream_t`` is due; False if ``timeout`` ran out first."""
        due = self.host_time(stream_t)
        remaining = due - self.clock()
        if remaining <= 0:
            return True
        if timeout is not None and timeout < remaining:
            if timeout > 0:
                self.sleep(timeout)
            return False
        self.sleep(remaining)
        return True
