"""Pieces shared by commands: sources, stopping on Ctrl-C / SIGTERM / --seconds, output."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
import importlib
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.errors import ConfigError, FwdError
from fwd.model import Frame
from fwd.record import RECORDING_KINDS
from fwd.service.config import checked, not_negative


def source_uri(text: str) -> str:
    """A device URI; a bare path to a recording (or to anything that exists, so that
    replay can say what is wrong with it) means ``replay:PATH``."""
    if text.startswith("replay:"):
        return text
    path = Path(text)
    if path.suffix.lower() in RECORDING_KINDS or (":" not in text and _exists(path) and not path.is_char_device()):
        return f"replay:{text}"
    return text


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:  # e.g. a name too long to be a file: then it is not one
        return False


def add_source_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "source", metavar="SOURCE",
        help="a device URI (sim:?type=walk, replay:FILE, tuio:, hidraw:/dev/hidraw0) or a recording file",
    )


def add_seconds_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=checked(float, not_negative), metavar="N", help="stop after N seconds (live sources run until Ctrl-C or SIGTERM)")


class StopFlag:
    """Set by SIGTERM / SIGINT so loops end cleanly and commands exit 0."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def install(self) -> StopFlag:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, self._handle)
            signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.event.set()

    @property
    def stopped(self) -> bool:
        return self.event.is_set()


def frames(driver: Driver, stop: StopFlag, seconds: float | None) -> Iterator[Frame]:
    """Frames until the source ends, ``stop`` is set or ``seconds`` pass."""
    return (item for item in quiet_ticks(driver, stop, seconds) if not isinstance(item, float))


class StreamClock:
    """Stream time while a source is quiet: the last frame's time plus host time since.

    Idle detection (the end of a performance, a silent device) needs time to pass even when
    no frame arrives; the stream's own clock may be device time, so host time is added on.
    """

    def __init__(self) -> None:
        self._last: tuple[float, float] | None = None

    def saw(self, frame: Frame) -> None:
        self._last = (frame.t, time.monotonic())

    def now(self) -> float | None:
        if self._last is None:
            return None
        stream_t, host_t = self._last
        return stream_t + (time.monotonic() - host_t)


def quiet_ticks(driver: Driver, stop: StopFlag, seconds: float | None) -> Iterator[Frame | float]:
    """Frames until the source ends, ``stop`` is set or ``seconds`` pass, and the stream
    time (a float) whenever 0.1 s passes without a frame, so stateful stages can tick."""
    clock = StreamClock()
    deadline = None if seconds is None else time.monotonic() + seconds
    with driver:
        while not stop.stopped and not driver.exhausted:
            if deadline is not None and time.monotonic() >= deadline:
                return
            frame = driver.read(0.1)
            if frame is not None:
                clock.saw(frame)
                yield frame
            elif (now := clock.now()) is not None and not driver.exhausted:
                yield now


def open_source(text: str) -> Driver:
    return open_driver(source_uri(text))


class LazyChoices(Sequence[str]):
    """argparse ``choices`` that live in a module with a heavy stack (classifiers in the
    scikit-learn module, path methods beside numpy): the module is imported only when its
    command parses its arguments or prints its help, so building the parser stays fast and
    the names keep one owner. Give the argument a ``metavar`` (argparse lists the choices in
    the usage line otherwise, when the argument is added) and ``%(choices)s`` in its help."""

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)
        self._names: tuple[str, ...] | None = None

    def _load(self) -> tuple[str, ...]:
        if self._names is None:
            module, name = self._where
            self._names = tuple(getattr(importlib.import_module(module), name))
        return self._names

    def __getitem__(self, index: Any) -> Any:
        return self._load()[index]

    def __len__(self) -> int:
        return len(self._load())

    def __contains__(self, value: object) -> bool:
        return value in self._load()


def progress_line(label: str, stream: TextIO | None = None) -> Callable[[int, int, str], None] | None:
    """A progress callback ``(done, total, name)`` redrawing one line with a carriage return
    on a terminal; None (no progress) into a pipe or a file, which would keep every redraw."""
    out = sys.stderr if stream is None else stream
    if not out.isatty():
        return None

    def show(done: int, total: int, name: str) -> None:
        print(f"\r{label}{done}/{total} {name[:40]:<40}", end="" if done < total else "\n", file=out, flush=True)

    return show


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, metavar="FILE",
                        help="classify with this model (written by `fwd train`) instead of the one shipped with fwd")


def chosen_model(args: argparse.Namespace) -> Any:
    """The ``--model`` the user named, loaded (a ModelError names a bad file), or None."""
    if args.model is None:
        return None
    from fwd.analysis.model import LocomotionModel

    return LocomotionModel.load(args.model)


def read_text_argument(file: str, what: str) -> str:
    """The text of a file named on the command line (``-``: standard input); a directory,
    a missing file or bytes that are not UTF-8 are one line naming the file (and line)."""
    source = "<stdin>" if file == "-" else file
    if file != "-" and Path(file).is_dir():
        raise ConfigError(f"{source}: is a directory, not {what}")
    try:
        data = sys.stdin.buffer.read() if file == "-" else Path(file).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read ({(exc.strerror or str(exc)).lower()})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{source}:{line}: not {what} (byte 0x{data[exc.start]:02x} is not UTF-8 text)") from None


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(obj, separators=(", ", ": "), allow_nan=False) + "\n")
    sys.stdout.flush()


def fmt(value: float | None, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def parse_labels(items: list[str] | None) -> dict[str, Any]:
    labels: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--label {item!r}: expected KEY=VALUE, e.g. --label type=walk")
        if key == "finger_mm":
            try:
                labels[key] = float(value)
            except ValueError:
                raise ConfigError(f"--label finger_mm={value!r}: not a number") from None
        else:
            labels[key] = value
    return labels


__all__ = ["FwdError", "StopFlag", "StreamClock", "quiet_ticks", "add_seconds_argument", "add_source_argument", "fmt", "frames",
           "open_source", "parse_labels", "print_json", "progress_line", "LazyChoices", "source_uri"]
