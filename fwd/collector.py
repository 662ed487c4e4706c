"""When the cyclic garbage collector runs its full passes: while no touch is under way.

A full pass walks every tracked object that start-up did not freeze: the touches of the
performance under way, analyses and caches; on a busy machine that takes tens of
milliseconds, and every frame that arrives meanwhile waits. The young generations stay
automatic (their passes are short). Full passes are deferred while the daemon works and
run when it is idle; if it is never idle, the interpreter still runs one once
``DEFERRED_FULL`` young passes have piled up, so memory held by cycles stays bounded.
"""

from __future__ import annotations

import gc
from typing import Protocol

#: young (generation 1) passes after which the interpreter runs a full pass by itself,
#: instead of its default 10: with them, full passes wait for the daemon's idle times
DEFERRED_FULL = 1000


class GcModule(Protocol):
    """What the policy uses of :mod:`gc` (tests pass a stand-in)."""

    def get_threshold(self) -> tuple[int, ...]: ...

    def set_threshold(self, threshold0: int, threshold1: int = ..., threshold2: int = ...) -> None: ...

    def get_count(self) -> tuple[int, int, int]: ...

    def collect(self, generation: int = ...) -> int: ...


class Collector:
    """Defers full collections while applied (:meth:`apply` .. :meth:`restore`) and runs
    one when told the daemon is idle, once young passes promoted enough since the last.

    Several collectors may be applied at once (daemons side by side): the interpreter's
    thresholds come back when the last of them is restored.
    """

    #: per gc module: its thresholds before the first collector applied, and how many are applied
    _holders: dict[int, tuple[tuple[int, ...], int]] = {}

    def __init__(self, gc_module: GcModule = gc, deferred_full: int = DEFERRED_FULL) -> None:
        self._gc = gc_module
        self.deferred_full = deferred_full
        self.applied = False
        #: full passes run at idle times
        self.idle_collections = 0

    def apply(self) -> None:
        if self.applied:
            return
        key = id(self._gc)
        saved, count = self._holders.get(key, (tuple(self._gc.get_threshold()), 0))
        self._holders[key] = (saved, count + 1)
        self._gc.set_threshold(saved[0], saved[1], max(self.deferred_full, saved[2]))
        self.applied = True

    def restore(self) -> None:
        """The interpreter's own thresholds again once no other collector is applied."""
        if not self.applied:
            return
        key = id(self._gc)
        saved, count = self._holders.pop(key)
        if count > 1:
            self._holders[key] = (saved, count - 1)
        else:
            self._gc.set_threshold(*saved)
        self.applied = False

    def idle(self) -> bool:
        """The daemon has nothing under way: a full pass now stalls no frame. True if run.

        It runs once as many young passes have promoted objects as the interpreter would
        have waited for before its own full pass: as often as it would, only not mid-stream."""
        if not self.applied:
            return False
        saved, _ = self._holders[id(self._gc)]
        if self._gc.get_count()[2] < max(saved[2], 1):
            return False
        self._gc.collect()
        self.idle_collections += 1
        return True
