"""End-of-performance analysis on a thread of its own, beside the daemon's work loop.

Analysing one performance (path, features, classification, motion editing) takes tens to
hundreds of milliseconds. On the work loop it would hold up every device's frames, the
heartbeats and the watchdog; here it runs while the loop goes on, and numpy, scipy and
scikit-learn release the GIL in their heavy parts. One thread: performances are analysed in
the order they ended, and the analysis stack never runs twice at once.

The hook fills a copy of the performance, so nothing the loop reads is written while it
runs; the loop takes the results (:meth:`AnalysisJob.apply`) once the job is done. The number
of jobs not yet done is bounded; the caller decides what a full thread means for its source.
"""

from __future__ import annotations

import dataclasses
import queue
import sys
import threading
from collections.abc import Callable

from fwd.model import Analysis, Performance

PerformanceHook = Callable[[Performance], None]
#: the interpreter's thread switch interval while analyses run beside the loop. Python's 5 ms
#: default lets a thread that wants the GIL (the loop, woken by a frame) wait up to that long
#: for a busy analysis to hand it over; 1 ms shortens that wait without slowing the analyses,
#: and shorter gains nothing more (bench/analysis_thread.py compares them)
SWITCH_INTERVAL_S = 0.001


@dataclasses.dataclass(eq=False)
class AnalysisJob:
    """One performance handed to the thread; ``done`` is set when the hook returned or raised."""

    performance: Performance
    work: Performance  # the copy the hook fills
    done: threading.Event = dataclasses.field(default_factory=threading.Event)
    error: Exception | None = None

    def apply(self) -> None:
        """Give the performance what the hook made of it (also what it made before it failed)."""
        self.performance.analysis = self.work.analysis
        self.performance.finger_mm = self.work.finger_mm


class AnalysisThread:
    """Runs ``hook`` on ended performances, at most ``capacity`` of them submitted and not done
    (unless the caller says its source bounds them).

    ``on_done`` is called on the thread after each job (the daemon wakes its loop with it).
    The thread starts with the first job and is a daemon thread: an analysis that never returns
    cannot keep the process alive past a shutdown that stopped waiting for it. Starting it
    lowers the process's switch interval to ``switch_interval`` (None: leaves it).
    """

    def __init__(self, hook: PerformanceHook, capacity: int, on_done: Callable[[], None] | None = None,
                 switch_interval: float | None = SWITCH_INTERVAL_S) -> None:
        if capacity < 1:
            raise ValueError(f"an analysis thread needs room for at least one job, not {capacity}")
        self.hook = hook
        self.capacity = capacity
        self.on_done = on_done
        self.switch_interval = switch_interval
        self._jobs: queue.SimpleQueue[AnalysisJob | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._open = 0  # jobs submitted and not done
        self._thread: threading.Thread | None = None

    @property
    def open(self) -> int:
        """Jobs submitted and not done yet."""
        return self._open

    def submit(self, performance: Performance, *, beyond_capacity: bool = False) -> AnalysisJob | None:
        """Queue ``performance`` for analysis; None when ``capacity`` jobs are not done yet.

        ``beyond_capacity``: take it anyway. For a source that waits while its analysis runs,
        whose jobs are bounded by that wait rather than by the thread's room."""
        with self._lock:
            if self._open >= self.capacity and not beyond_capacity:
                return None
            self._open += 1
        work = dataclasses.replace(
            performance, touches=list(performance.touches), footprints=list(performance.footprints),
            excluded=dict(performance.excluded), analysis=Analysis(),
        )
        job = AnalysisJob(performance, work)
        if self._thread is None:
            if self.switch_interval is not None and self.switch_interval < sys.getswitchinterval():
                sys.setswitchinterval(self.switch_interval)
            self._thread = threading.Thread(target=self._run, daemon=True, name="fwd-analysis")
            self._thread.start()
        self._jobs.put(job)
        return job

    def close(self) -> None:
        """Let the thread end once the jobs queued before this are done."""
        if self._thread is not None:
            self._jobs.put(None)
            self._thread = None

    def _run(self) -> None:
        while (job := self._jobs.get()) is not None:
            try:
                self.hook(job.work)
            except Exception as exc:  # the loop logs it with the performance's device and number
                job.error = exc
            finally:
                with self._lock:
                    self._open -= 1
                job.done.set()
                if self.on_done is not None:
                    self.on_done()
