"""When to retry a device that failed to open or disappeared: pure, time passed in."""

from __future__ import annotations

import random
from dataclasses import dataclass, field


@dataclass(slots=True)
class Backoff:
    """Exponential backoff with jitter: initial, initial*factor, ... capped at ``maximum``.

    Jitter (a fraction of each delay, drawn from ``rng``) keeps several failed devices
    from retrying in lockstep.
    """

    initial: float = 0.5
    maximum: float = 30.0
    factor: float = 2.0
    jitter: float = 0.1
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    failures: int = 0
    retry_at: float | None = None

    def __post_init__(self) -> None:
        if not 0 < self.initial <= self.maximum:
            raise ValueError(f"need 0 < initial <= maximum, got {self.initial}, {self.maximum}")
        if self.factor < 1 or not 0 <= self.jitter < 1:
            raise ValueError("need factor >= 1 and 0 <= jitter < 1")

    def delay(self, failures: int) -> float:
        """The wait after the ``failures``-th consecutive failure, before jitter."""
        return min(self.maximum, self.initial * self.factor ** max(0, failures - 1))

    def failed(self, now: float) -> float:
        """Record a failure at ``now``; returns the time of the next attempt."""
        self.failures += 1
        base = self.delay(self.failures)
        spread = base * self.jitter
        self.retry_at = now + base + self.rng.uniform(-spread, spread)
        return self.retry_at

    def due(self, now: float) -> bool:
        return self.retry_at is None or now >= self.retry_at

    def succeeded(self) -> None:
        self.failures = 0
        self.retry_at = None
