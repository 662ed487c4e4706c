"""The driver contract.

As in python-can, the public :meth:`Driver.read` owns the timeout on a monotonic clock and
the statistics; a backend implements :meth:`Driver._read_internal`, which may return early
with ``None`` and is called again until the deadline passes.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

from fwd.drivers.uri import DeviceURI
from fwd.errors import DriverError, ParseError
from fwd.model import DeviceInfo, Frame

Clock = Callable[[], float]
RawSink = Callable[[float, str, bytes], None]
ProblemSink = Callable[[str], None]


@dataclass(slots=True)
class DriverStats:
    frames: int = 0
    reports: int = 0
    parse_errors: Counter[str] = field(default_factory=Counter)
    #: frames the daemon could not take in time from a live source (it was overloaded)
    drops: int = 0
    #: asks the source how many datagrams the kernel dropped before fwd could read them (its
    #: receive buffer was full); None when it cannot tell. Asked when the stats are read.
    kernel_drop_count: Callable[[], int] | None = None
    last_error: str = ""
    #: the decoder's counts of what it threw away, by reason (read when the stats are sent)
    discards: Callable[[], Mapping[str, int]] | None = None
    #: ended performances the daemon published without their analysis, by reason
    #: (``fwd.wire.UNANALYSED_REASONS``: it failed, too many were waiting, or it was cut short)
    unanalysed: Counter[str] = field(default_factory=Counter)

    @property
    def kernel_drops(self) -> int:
        return 0 if self.kernel_drop_count is None else self.kernel_drop_count()

    def to_json(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "reports": self.reports,
            "parse_errors": dict(self.parse_errors),
            "drops": self.drops,
            "kernel_drops": self.kernel_drops,
            "discarded": dict(self.discards()) if self.discards is not None else {},
            "unanalysed": dict(self.unanalysed),
            "last_error": self.last_error,
        }


class Driver(ABC):
    """One source of frames. Subclasses set ``scheme`` and implement the ``_`` methods."""

    scheme: ClassVar[str] = ""
    #: the pip extra that provides this driver's optional dependency, if any
    extra: ClassVar[str | None] = None
    #: True when the driver ends its own contacts: a contact that lifted is left out of the
    #: next frame (or an empty frame), and a finger resting on a silent device stays in its
    #: frames. The tracker then never times its contacts out; its timeout is only for
    #: drivers that cannot tell a resting finger from a lost one (this default).
    releases_contacts: bool = False
    #: told of every raw source record (for a recorder); a class default, so that a wrapper
    #: may make it a property of its own
    raw_sink: RawSink | None = None

    def __init__(self, uri: DeviceURI, *, clock: Clock = time.monotonic) -> None:
        self.uri = uri
        self.clock = clock
        self.stats = DriverStats()
        #: told of a problem that does not end the driver (e.g. its recording stopped)
        self.on_problem: ProblemSink | None = None
        self._opened = False
        self._closed = False

    # -- public contract -------------------------------------------------------------
    def open(self) -> Driver:
        if self._closed:
            raise DriverError(f"{self.uri.text}: driver already closed")
        if not self._opened:
            self._open()
            self._opened = True
        return self

    def read(self, timeout: float | None = None) -> Frame | None:
        """The next frame, or None when ``timeout`` seconds pass (or a finite source ends).

        ``timeout=None`` waits until a frame arrives or the source is exhausted.
        """
        if self._closed:
            raise DriverError(f"{self.uri.text}: read after close")
        if not self._opened:
            self.open()
        if timeout == 0:  # one look, no deadline to keep: what a loop woken by the descriptor asks
            frame = None if self.exhausted else self._read_internal(0.0)
            if frame is not None:
                self.stats.frames += 1
            return frame
        deadline = None if timeout is None else self.clock() + max(0.0, timeout)
        while not self.exhausted:
            remaining = None if deadline is None else max(0.0, deadline - self.clock())
            frame = self._read_internal(remaining)
            if frame is not None:
                self.stats.frames += 1
                return frame
            if deadline is not None and self.clock() >= deadline:
                return None
        return None

    def close(self) -> None:
        if self._opened and not self._closed:
            try:
                self._close()
            finally:
                self._closed = True
        self._closed = True

    def __enter__(self) -> Driver:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def exhausted(self) -> bool:
        """True when a finite source (a recording) has nothing more to give."""
        return False

    @property
    def can_wait(self) -> bool:
        """True when the source makes frames only as they are read (a recording, the
        simulator): a busy reader slows it down and nothing is lost. A live source (a device,
        a socket) goes on regardless; frames its reader cannot pass on are dropped and
        counted in ``stats.drops``."""
        return False

    @property
    def reads_from_a_buffer(self) -> bool:
        """True when ``read`` waits on a kernel buffer of its own (a socket) and returns within
        its timeout: a burst waits there, bounded and counted by the kernel, so a reader
        thread in front of the work loop would only add a thread hop to every frame."""
        return False

    @property
    def descriptor(self) -> int | None:
        """A file descriptor that turns readable when input for :meth:`read` arrives, for a
        loop that sleeps on it among other things and then reads with no timeout; None (the
        default) when there is none, and the loop waits in ``read`` itself."""
        return None

    def due(self) -> float:
        """When (on ``clock``) a read with no timeout gives a frame that needs no new input:
        ``-inf`` when one is buffered already, ``inf`` (the default) when time alone makes none."""
        return math.inf

    def rename(self, device: str, name: str) -> bool:
        """From now on, frames of ``device`` (a device this driver's frames carry) carry
        ``name`` instead, for a wrapper that would otherwise rename every one of them; True
        when the driver does so, False (the default) when it cannot, and its frames keep
        coming under ``device``."""
        return False

    @property
    def paced(self) -> bool:
        """True when frames come as the stream's time passes (a live device, a paced replay),
        so host time since the last frame is stream time too; False for a source read as
        fast as possible, whose time only its frames advance."""
        return True

    @property
    @abstractmethod
    def info(self) -> DeviceInfo: ...

    @property
    def device_id(self) -> str:
        """A short id for topics and logs: letters, digits, ``-`` and ``_`` only."""
        return self.info.name.replace(" ", "_")

    @property
    def hid_descriptor(self) -> bytes | None:
        """The HID report descriptor for HID sources (stored in recordings)."""
        return None

    @property
    def decoder_settings(self) -> dict[str, Any]:
        """Settings replay needs to decode this driver's raw records (e.g. TUIO table size)."""
        return {}

    @property
    def labels(self) -> dict[str, Any]:
        """Labels a source knows about itself (replayed recordings, the simulator)."""
        return {}

    def check_source(self) -> None:
        """Checks that need the source but do not acquire it (a recording's header), for
        ``fwd check-config``; raise :class:`fwd.errors.FwdError` naming the problem."""

    @classmethod
    def detect(cls) -> list[DeviceInfo]:
        """Devices of this kind present on the machine (for ``fwd devices``)."""
        return []

    # -- for subclasses --------------------------------------------------------------
    def _open(self) -> None:  # noqa: B027 - optional hook
        """Acquire the source."""

    def _close(self) -> None:  # noqa: B027 - optional hook
        """Release the source; called at most once."""

    @abstractmethod
    def _read_internal(self, timeout: float | None) -> Frame | None:
        """Return a frame, or None if none came within ``timeout`` (may return early)."""

    def _emit_raw(self, t: float, kind: str, data: bytes) -> None:
        """Hand one raw source record (HID report, OSC datagram) to a recorder."""
        self.stats.reports += 1
        if self.raw_sink is not None:
            self.raw_sink(t, kind, data)

    def _count_error(self, error: ParseError | str) -> None:
        """Count malformed input by kind; it is never fatal."""
        kind = error if isinstance(error, str) else error.kind
        self.stats.parse_errors[kind] += 1
        if not isinstance(error, str):
            self.stats.last_error = str(error)


class WrappingDriver(Driver):
    """A driver around another, ``inner``: its facts, statistics and read deadline are the
    inner driver's (so frames are counted once); subclasses change what passes through."""

    def __init__(self, inner: Driver) -> None:
        super().__init__(inner.uri, clock=inner.clock)
        self.inner = inner
        self.stats = inner.stats

    @property
    def info(self) -> DeviceInfo:
        return self.inner.info

    @property
    def device_id(self) -> str:
        return self.inner.device_id

    @property
    def exhausted(self) -> bool:
        return self.inner.exhausted

    @property
    def paced(self) -> bool:
        return self.inner.paced

    @property
    def can_wait(self) -> bool:
        return self.inner.can_wait

    @property
    def releases_contacts(self) -> bool:  # type: ignore[override]
        return self.inner.releases_contacts

    @property
    def reads_from_a_buffer(self) -> bool:
        return self.inner.reads_from_a_buffer

    @property
    def descriptor(self) -> int | None:
        return self.inner.descriptor

    def due(self) -> float:
        return self.inner.due()

    @property
    def hid_descriptor(self) -> bytes | None:
        return self.inner.hid_descriptor

    @property
    def decoder_settings(self) -> dict[str, Any]:
        return self.inner.decoder_settings

    @property
    def labels(self) -> dict[str, Any]:
        return self.inner.labels

    def read(self, timeout: float | None = None) -> Frame | None:
        if self._closed:
            raise DriverError(f"{self.uri.text}: read after close")
        if not self._opened:
            self.open()
        return self._read_internal(timeout)
