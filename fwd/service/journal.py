"""Logging to stderr, with journald priority prefixes when stderr is the journal.

systemd sets ``$JOURNAL_STREAM`` to ``<device>:<inode>`` of the stream it connected to
stdout/stderr; when stderr's fstat matches, lines are prefixed ``<N>`` (syslog priority)
and carry no timestamp (the journal adds its own). See sd-daemon(3) and systemd.exec(5).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Mapping
from typing import TextIO

#: syslog priorities (sd-daemon.h SD_ERR .. SD_DEBUG) for logging levels
PRIORITIES = ((logging.CRITICAL, 2), (logging.ERROR, 3), (logging.WARNING, 4), (logging.INFO, 6))
DEBUG_PRIORITY = 7


def priority(levelno: int) -> int:
    for level, value in PRIORITIES:
        if levelno >= level:
            return value
    return DEBUG_PRIORITY


def stream_is_journal(stream: TextIO, env: Mapping[str, str]) -> bool:
    """True when ``stream`` is the one ``$JOURNAL_STREAM`` names."""
    device, sep, inode = env.get("JOURNAL_STREAM", "").partition(":")
    if not sep or not device.isdigit() or not inode.isdigit():
        return False
    try:
        status = os.fstat(stream.fileno())
    except (OSError, ValueError, AttributeError):
        return False
    return (status.st_dev, status.st_ino) == (int(device), int(inode))


class JournalFormatter(logging.Formatter):
    """``<6>fwd.daemon: message``; continuation lines repeat the prefix."""

    def format(self, record: logging.LogRecord) -> str:
        prefix = f"<{priority(record.levelno)}>"
        text = f"{record.name}: {super().format(record)}"
        return "\n".join(prefix + line for line in text.splitlines() or [""])


class ConsoleFormatter(logging.Formatter):
    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)-7s %(name)s: %(message)s")


def setup_logging(
    level: str | int = "info",
    stream: TextIO | None = None,
    env: Mapping[str, str] | None = None,
    logger_name: str = "fwd",
) -> logging.Handler:
    """Send ``logger_name``'s records to ``stream`` (stderr) in the right format.

    Replaces a handler installed by an earlier call, so a reload can change the level.
    """
    stream = sys.stderr if stream is None else stream
    env = os.environ if env is None else env
    handler = logging.StreamHandler(stream)
    journal = stream_is_journal(stream, env)
    handler.setFormatter(JournalFormatter() if journal else ConsoleFormatter())
    handler.set_name("fwd-service")
    logger = logging.getLogger(logger_name)
    for old in [h for h in logger.handlers if h.get_name() == "fwd-service"]:
        logger.removeHandler(old)
    logger.addHandler(handler)
    logger.setLevel(level.upper() if isinstance(level, str) else level)
    logger.propagate = False
    return handler
