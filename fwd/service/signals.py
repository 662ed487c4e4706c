"""Signals that arrive while ``fwd run`` is still starting (imports, configuration, warm-up).

Python's default actions would end the process there: SIGTERM with status 143 instead of
a clean 0, SIGHUP (a reload under systemd) with 129. :func:`hold` installs handlers first
thing, before anything heavy is imported; they only remember the signal, and the service
acts on it once it can (:func:`take`). Importing this module costs nothing beyond ``signal``.
"""

from __future__ import annotations

import signal
from types import FrameType

HELD = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
_pending: list[int] = []


def hold() -> None:
    """Remember SIGTERM, SIGINT and SIGHUP until the service installs its own handlers."""
    for signum in HELD:
        signal.signal(signum, _remember)


def _remember(signum: int, frame: FrameType | None) -> None:
    _pending.append(signum)


def take() -> list[int]:
    """The signals held so far, in order of arrival; each is returned once."""
    taken = list(_pending)
    del _pending[: len(taken)]
    return taken
