"""journald priority prefixes when $JOURNAL_STREAM names stderr."""

from __future__ import annotations

import io
import logging
import os
from pathlib import Path

from fwd.service.journal import priority, setup_logging, stream_is_journal


def identity(stream: io.TextIOWrapper) -> str:
    status = os.fstat(stream.fileno())
    return f"{status.st_dev}:{status.st_ino}"


def test_priorities() -> None:
    levels = [logging.DEBUG, logging.INFO, logging.WARNING, logging.ERROR, logging.CRITICAL, 25]
    assert [priority(level) for level in levels] == [7, 6, 4, 3, 2, 6]


def test_journal_stream_detection(tmp_path: Path) -> None:
    with open(tmp_path / "a", "w") as a, open(tmp_path / "b", "w") as b:
        env = {"JOURNAL_STREAM": identity(a)}
        assert stream_is_journal(a, env)
        assert not stream_is_journal(b, env)
        assert not stream_is_journal(a, {})
        assert not stream_is_journal(a, {"JOURNAL_STREAM": "garbage"})
        assert not stream_is_journal(io.StringIO(), env)


def test_prefixed_lines_when_stderr_is_the_journal(tmp_path: Path) -> None:
    with open(tmp_path / "stderr", "w") as stream:
        setup_logging("debug", stream=stream, env={"JOURNAL_STREAM": identity(stream)}, logger_name="fwd.t1")
        log = logging.getLogger("fwd.t1.daemon")
        log.info("device %s ready", "table")
        log.warning("two\nlines")
        log.debug("detail")
        log.error("bad")
    assert (tmp_path / "stderr").read_text().splitlines() == [
        "<6>fwd.t1.daemon: device table ready",
        "<4>fwd.t1.daemon: two",
        "<4>lines",
        "<7>fwd.t1.daemon: detail",
        "<3>fwd.t1.daemon: bad",
    ]


def test_plain_lines_with_time_otherwise_and_level_respected() -> None:
    stream = io.StringIO()
    setup_logging("warning", stream=stream, env={}, logger_name="fwd.t2")
    logging.getLogger("fwd.t2").info("hidden")
    logging.getLogger("fwd.t2").warning("shown")
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1
    assert lines[0].endswith(" WARNING fwd.t2: shown")
    assert not lines[0].startswith("<")


def test_setup_twice_replaces_the_handler() -> None:
    first, second = io.StringIO(), io.StringIO()
    setup_logging("info", stream=first, env={}, logger_name="fwd.t3")
    setup_logging("info", stream=second, env={}, logger_name="fwd.t3")
    logging.getLogger("fwd.t3").info("once")
    assert first.getvalue() == ""
    assert second.getvalue().count("once") == 1
