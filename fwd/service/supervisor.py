"""The service around the daemon loop: what ``fwd run`` does under systemd.

:class:`Service` builds a :class:`fwd.daemon.Daemon` from :class:`Settings`, drives its
work loop, and around each pass: pings the watchdog (only a loop that still works pings),
retries devices that failed to open or disappeared with backoff while the others keep
running (their state goes out on the ``device`` topic); a finite source that ended (a
recording, ``sim:?count=N``) stays ``closed`` unless its URI says ``loop=1``, and a
driver whose optional extra is not installed fails once with the install hint. It
refreshes ``STATUS=``,
reloads the configuration on SIGHUP and stops cleanly on SIGTERM (performances ended,
recordings closed, subscribers told, ``STOPPING=1``).
"""

from __future__ import annotations

import itertools
import gc
import logging
import math
import os
import random
import signal
import threading
import time
import zlib
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from types import FrameType
from typing import Any

from fwd import wire
from fwd.daemon import Daemon, DeviceSlot, EventHook, PerformanceHook
from fwd.drivers.registry import open_driver
from fwd.errors import ConfigError, FwdError
from fwd.model import DeviceInfo
from fwd.publish import Publisher
from fwd.segment import SegmenterOptions
from fwd.service import signals as held_signals
from fwd.service.backoff import Backoff
from fwd.service.config import DeviceSettings, PublishSettings, Settings, load_settings, require_devices
from fwd.service.devices import DriverFactory, configured_driver_factory
from fwd.service.notify import Notifier, WatchdogPinger, watchdog_interval
from fwd.service.stages import live_stage
from fwd.service.waiting import Waiter

log = logging.getLogger("fwd.service")
ENDED_STATES = ("closed", "failed", "lost")
DEFAULT_STATE_DIRECTORY = Path("/var/lib/fwd")

PerformanceHookFactory = Callable[[Settings], PerformanceHook | None]
PublisherFactory = Callable[[PublishSettings], Publisher]


def segmenter_options(settings: Settings) -> SegmenterOptions:
    s = settings.segmentation
    return SegmenterOptions(
        idle_gap=s.idle_gap_s, merge_overlap=s.merge_overlap, hand_radius_mm=s.hand_radius_mm,
        min_touch_s=s.min_touch_s, max_fingers=s.max_fingers, min_footprints=s.min_footprints,
        area_margin_mm=s.area_margin_mm,
    )


def recording_directory(settings: Settings, env: Mapping[str, str]) -> Path | None:
    """Where sessions are recorded: configured, else ``$STATE_DIRECTORY/recordings``."""
    if not settings.recording.enabled:
        return None
    if settings.recording.directory is not None:
        return settings.recording.directory
    state = env.get("STATE_DIRECTORY", "").split(":")[0]
    return (Path(state) if state else DEFAULT_STATE_DIRECTORY) / "recordings"


def profile_labels(settings: Settings) -> dict[str, Any]:
    """Labels recorded with every session: who performed (and their finger length)."""
    labels: dict[str, Any] = {"subject": settings.profile.user}
    if settings.profile.finger_mm is not None:
        labels["finger_mm"] = settings.profile.finger_mm
    return labels


def make_publisher(publish: PublishSettings) -> Publisher:
    """The ZeroMQ publisher, with CURVE encryption (and client authentication) if configured."""
    secret = public = None
    if publish.curve_secret_key is not None:
        import zmq.auth

        try:
            public, secret = zmq.auth.load_certificate(publish.curve_secret_key)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"publish.curve_secret_key: cannot load {publish.curve_secret_key}: {exc}") from None
        if secret is None:
            raise ConfigError(f"publish.curve_secret_key: {publish.curve_secret_key} holds no secret key")
    authorized = None if publish.curve_authorized_keys is None else _authorized_keys(publish.curve_authorized_keys)
    return Publisher(publish.endpoint, curve_secret_key=secret, curve_public_key=public,
                     curve_authorized_keys=authorized, heartbeat_s=publish.heartbeat_s,
                     max_connections=publish.max_connections)


def _authorized_keys(folder: Path) -> frozenset[bytes]:
    """The public keys (z85) of the client certificates in ``folder``: only they may subscribe."""
    import zmq.auth

    if not folder.is_dir():
        raise ConfigError(f"publish.curve_authorized_keys: {folder} is not a folder")
    try:
        return frozenset(zmq.auth.load_certificates(str(folder)))
    except (OSError, ValueError) as exc:
        raise ConfigError(f"publish.curve_authorized_keys: cannot load {folder}: {exc}") from None


def _any_port(endpoint: str) -> bool:
    """``tcp://HOST:*`` / ``:0`` bind a free port each time: never in use by the old socket."""
    return endpoint.startswith("tcp://") and endpoint.rsplit(":", 1)[-1] in ("*", "0")


def warm_up(hook: PerformanceHook) -> None:
    """Analyse one simulated performance before READY=1.

    The first analysis imports and prepares the analysis stack (seconds on a busy
    machine); done here, neither the first real performance nor the performances ended
    by SIGTERM pay for it, so stopping stays well under a second.
    """
    from fwd.pipeline import performances_from_source

    started = time.monotonic()
    try:
        for performance in performances_from_source("sim:?type=walk&count=1&seed=0"):
            hook(performance)
    except FwdError as exc:
        log.warning("analysis warm-up failed: %s", exc)
    log.debug("analysis warmed up in %.2f s", time.monotonic() - started)


class Service:
    """One run of the service; :meth:`run` returns the exit status."""

    def __init__(
        self,
        settings: Settings,
        *,
        config_file: Path | None = None,
        extra_devices: Sequence[str] = (),
        env: Mapping[str, str] | None = None,
        notifier: Notifier | None = None,
        make_driver: DriverFactory = open_driver,
        make_publisher: PublisherFactory = make_publisher,
        performance_hook: PerformanceHookFactory | None = None,
        on_event: EventHook | None = None,
        event_kinds: Callable[[Settings], Collection[str] | None] | None = None,
        reconnect: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.env = dict(os.environ if env is None else env)
        self.settings = self._with_extra_devices(settings, extra_devices)
        self.config_file = config_file
        self.extra_devices = tuple(extra_devices)
        self.notifier = notifier or Notifier.from_env(self.env)
        self.pinger = WatchdogPinger(self.notifier, watchdog_interval(self.env), clock)
        self.make_driver = make_driver
        self.make_publisher = make_publisher
        self.performance_hook = performance_hook
        self.on_event = on_event
        #: the kinds of message on_event takes under a configuration (None, or None from it:
        #: every kind), asked at each start and reload: poses nobody takes are not worked out
        self.event_kinds = event_kinds
        self.reconnect = reconnect
        self.clock = clock
        self.stop_event = threading.Event()
        self.reload_event = threading.Event()
        #: where the work loop sleeps between passes: frames, subscriptions and signals wake it
        self.waiter = Waiter()
        self._wakeup_fd: int | None = None  # the one signals wrote to before install_signals
        self.publisher: Publisher | None = None
        self.daemon: Daemon | None = None
        self.backoffs: dict[str, Backoff] = {}
        self._reopened: set[str] = set()  # reopened devices that have not delivered frames yet
        #: the daemon and its count of device state changes when the retries last looked
        self._states_seen: tuple[Daemon | None, int] = (None, 0)
        #: the earliest retry of an ended device (inf: none waits)
        self._retry_due = math.inf
        self._activity: dict[str, tuple[int, float]] = {}  # name -> (reports + frames, when it last changed)
        #: each device's settings by URI, for the settings they were read from (asked every pass)
        self._devices_of: tuple[Settings | None, dict[str, DeviceSettings]] = (None, {})
        self.performances = 0
        self.discarded = 0
        self.frames = 0
        self.reloads = 0
        #: performance numbers for the life of this process, across reloads and reconnects
        self.numbers = itertools.count().__next__
        self._status_due = 0.0
        #: the earliest of the watchdog's ping, the status line and a retry (-inf: at the next pass)
        self._housekeeping_at = -math.inf
        #: a device has a silence timeout: every pass looks for silence
        self._watching_silence = False

    # -- signals -------------------------------------------------------------------
    def install_signals(self) -> None:
        """SIGTERM/SIGINT stop, SIGHUP reloads; only the main thread may install handlers."""
        if threading.current_thread() is not threading.main_thread():
            return
        signal.signal(signal.SIGTERM, self._on_stop_signal)
        signal.signal(signal.SIGINT, self._on_stop_signal)
        signal.signal(signal.SIGHUP, self._on_reload_signal)
        # a signal may land on any thread: this wakes the loop's sleep wherever it lands
        self._wakeup_fd = signal.set_wakeup_fd(self.waiter.wake_fd, warn_on_full_buffer=False)
        for signum in held_signals.take():  # arrived while starting
            if signum == signal.SIGHUP:
                log.info("SIGHUP while starting: the configuration was just read, nothing to reload")
            else:
                self.stop_event.set()

    def _on_stop_signal(self, signum: int, frame: FrameType | None) -> None:
        self.stop()

    def _on_reload_signal(self, signum: int, frame: FrameType | None) -> None:
        self.reload()

    def stop(self) -> None:
        self.stop_event.set()
        self.waiter.wake()

    def reload(self) -> None:
        """Re-read the configuration file at the loop's next pass (what SIGHUP does)."""
        self.reload_event.set()
        self.waiter.wake()

    # -- the loop ------------------------------------------------------------------
    def run(self, seconds: float | None = None) -> int:
        require_devices(self.settings)
        if self.stop_event.is_set():  # told to stop while starting: nothing was started yet
            log.info("stopped before start")
            self.notifier.close()
            return 0
        self.publisher = self.make_publisher(self.settings.publish)
        try:
            hook = self._make_hook(self.settings)
            if hook is not None and not self.stop_event.is_set():
                warm_up(hook)
            # what is loaded by now lives as long as the process: keep it out of the cyclic
            # collector, whose full passes would walk the whole analysis stack (70 ms on this
            # machine) in the middle of a stream of frames
            gc.freeze()
            self.daemon = self._start_daemon(self.settings, hook)
            log.info("publishing on %s; %d device(s)", self.publisher.bound_endpoint, len(self.daemon.slots))
            self.notifier.ready(self.status_text())
            self._work(None if seconds is None else self.clock() + seconds)
            self.notifier.stopping()
            log.info("stopping")
            self._stop_daemon()
        finally:
            if self.daemon is not None and not self.daemon.stop_event.is_set():
                self._stop_daemon()
            self.publisher.close()
            self.notifier.close()
            self._close_waiter()
        log.info("stopped after %d frames, %d performances (%d analysed, %d discarded)",
                 self.frames, self.performances + self.discarded, self.performances, self.discarded)
        return self._exit_status()

    def _close_waiter(self) -> None:
        if self._wakeup_fd is not None:
            signal.set_wakeup_fd(self._wakeup_fd)
            self._wakeup_fd = None
        self.waiter.close()

    def _exit_status(self) -> int:
        """0; 1 when a run that does not reconnect (``fwd run --once``) had a device that
        never opened: nothing was read from it, and a script must be able to tell."""
        if self.reconnect or self.daemon is None:
            return 0
        unopened = [name for name, slot in self.daemon.slots.items() if slot.info is None]
        if unopened:
            log.error("%s never opened", ", ".join(unopened))
            return 1
        return 0

    def _work(self, deadline: float | None) -> None:
        """The work loop: one pass = frames through the pipeline, then the service's own work
        when some is due (the watchdog's ping, the status line, retries, silence)."""
        while not self.stop_event.is_set():
            now = self.clock()
            if deadline is not None and now >= deadline:
                return
            daemon = self.daemon
            assert daemon is not None
            daemon.step(self._sleep_limit(deadline, now))
            if self._housekeeping_due(daemon):
                self.pinger.alive()
                if self._supervise():
                    return
                self._refresh_status()
                self._housekeeping_at = min(self.clock() + self.pinger.due_in(), self._status_due, self._retry_due)
            if self.reload_event.is_set():
                self._reload()

    def _housekeeping_due(self, daemon: Daemon) -> bool:
        """Whether this pass has service work: one of its deadlines came, what the retries
        decide may have changed, or a device is watched for silence (that looks at every
        pass). Most passes are a frame's, and have none."""
        now = self.clock()
        return now >= self._housekeeping_at or self._watching_silence or self._retries_may_change(daemon, now)

    def _retries_may_change(self, daemon: Daemon, now: float) -> bool:
        """A device's state changed since the retries last looked, a retry fell due, or a
        reopened device has yet to deliver."""
        return (daemon, daemon.state_changes) != self._states_seen or bool(self._reopened) or now >= self._retry_due

    def _sleep_limit(self, deadline: float | None, now: float) -> float:
        """How long the loop may sleep for the service's own deadlines: the watchdog's ping,
        the status line, a device's retry or silence timeout, the end of the run. The daemon
        adds its own; frames, subscriptions, signals and reloads wake it sooner."""
        limit = self._housekeeping_at - now
        if deadline is not None:
            limit = min(limit, deadline - now)
        for name, (_, since) in self._activity.items():
            timeout = self._silence_timeout(name)
            if timeout is not None:
                limit = min(limit, since + timeout - now)
        return max(limit, 0.0)

    def _silence_timeout(self, name: str) -> float | None:
        assert self.daemon is not None
        slot = self.daemon.slots.get(name)
        return None if slot is None else self._device_settings(slot).silence_timeout_s

    def _make_hook(self, settings: Settings) -> PerformanceHook | None:
        return self.performance_hook(settings) if self.performance_hook else None

    def _start_daemon(self, settings: Settings, hook: PerformanceHook | None) -> Daemon:
        factory = configured_driver_factory(
            settings.enabled_devices, recording_directory(settings, self.env), self.make_driver,
            labels=profile_labels(settings),
        )
        daemon = Daemon(
            [d.uri for d in settings.enabled_devices], self.publisher,
            options=segmenter_options(settings), on_performance=hook, on_event=self.on_event,
            event_kinds=None if self.event_kinds is None else self.event_kinds(settings),
            clock=self.clock, driver_factory=factory, live=live_stage(settings), numbers=self.numbers,
            waiter=self.waiter,
        )
        daemon.start()
        self.backoffs = {}
        self._reopened = set()
        self._retry_due = math.inf
        self._housekeeping_at = -math.inf
        self._watching_silence = any(self._device_settings(slot).silence_timeout_s is not None
                                     for slot in daemon.slots.values())
        return daemon

    def _stop_daemon(self, cause: str = "shutdown") -> None:
        daemon = self.daemon
        assert daemon is not None
        daemon.shutdown(cause)
        self.frames += daemon.frames
        self.performances += daemon.performances
        self.discarded += sum(daemon.discarded.values())

    # -- reconnecting --------------------------------------------------------------
    def _supervise(self) -> bool:
        """Watch for silent devices; retry ended ones; True when nothing is left to run
        (reconnect off). What the retries decide changes only when a device's state does, a
        retry falls due or a reopened device has yet to deliver: the passes in between (a
        frame's, mostly) only look for silence."""
        daemon = self.daemon
        assert daemon is not None
        now = self.clock()
        for name, slot in daemon.slots.items():
            self._check_silence(name, slot, now)
        if not self._retries_may_change(daemon, now):
            return False
        self._states_seen = (daemon, daemon.state_changes)
        ended = self._retry_ended(daemon, now)
        self._retry_due = min((b.retry_at for b in self.backoffs.values() if b.retry_at is not None),
                              default=math.inf)
        return ended

    def _retry_ended(self, daemon: Daemon, now: float) -> bool:
        for name, slot in daemon.slots.items():
            backoff = self._backoff(name)
            if backoff.failures and slot.pipeline.frames > 0 and name in self._reopened:
                log.info("%s: back after %d attempt(s)", name, backoff.failures)
                backoff.succeeded()  # it delivered frames: the next loss starts the backoff anew
                self._reopened.discard(name)
            if slot.state not in ENDED_STATES or not self.reconnect or not self._retryable(slot):
                continue
            if backoff.retry_at is None:
                retry_at = backoff.failed(now)
                log.warning("%s: %s; retrying in %.1f s", name, slot.state, retry_at - now)
                self._publish_state(name, slot, "retrying", "", retry_in_s=retry_at - now, attempt=backoff.failures)
            elif backoff.due(now):
                self._reopen(name, slot, backoff, now)
        if self.reconnect:
            return False
        return all(s.state in ENDED_STATES for s in daemon.slots.values())

    @staticmethod
    def _retryable(slot: DeviceSlot) -> bool:
        """A lost or failed device is retried; a source that ended (``closed``) is done, and
        so is a failure retrying cannot fix (a missing optional extra)."""
        return slot.state != "closed" and not slot.final

    def _check_silence(self, name: str, slot: DeviceSlot, now: float) -> None:
        """Drop an open device that has sent nothing for its ``silence_timeout_s``."""
        timeout = self._device_settings(slot).silence_timeout_s
        if timeout is None or slot.state != "open" or slot.driver is None:
            self._activity.pop(name, None)
            return
        activity = slot.driver.stats.reports + slot.driver.stats.frames
        last = self._activity.get(name)
        if last is None or last[0] != activity:
            self._activity[name] = (activity, now)
        elif now - last[1] >= timeout:
            assert self.daemon is not None
            self._activity.pop(name, None)
            self.daemon.drop(name, f"silent for {timeout:g} s (no data from the source)")

    def _device_settings(self, slot: DeviceSlot) -> DeviceSettings:
        """The first configured device of the slot's URI, or the defaults for one given
        beside the configuration; kept until the settings change, as the work loop asks at
        every pass and making the defaults checks the URI."""
        settings_of, by_uri = self._devices_of
        if settings_of is not self.settings:
            by_uri = {device.uri: device for device in reversed(self.settings.devices)}  # the first wins
            self._devices_of = (self.settings, by_uri)
        device = by_uri.get(slot.uri)
        if device is None:
            device = by_uri[slot.uri] = DeviceSettings(uri=slot.uri)
        return device

    def _reopen(self, name: str, slot: DeviceSlot, backoff: Backoff, now: float) -> None:
        assert self.daemon is not None
        try:
            self.daemon.reopen(name)
        except FwdError as exc:
            retry_at = backoff.failed(now)
            log.warning("%s: cannot reopen: %s; retrying in %.1f s", name, exc, retry_at - now)
            self._publish_state(name, slot, "retrying", str(exc), retry_in_s=retry_at - now, attempt=backoff.failures)
            return
        self._reopened.add(name)
        backoff.retry_at = None

    def _backoff(self, name: str) -> Backoff:
        if name not in self.backoffs:
            service = self.settings.service
            rng = random.Random(zlib.crc32(name.encode()))  # devices retry out of lockstep
            self.backoffs[name] = Backoff(service.reconnect_initial_s, service.reconnect_max_s, rng=rng)
        return self.backoffs[name]

    def _publish_state(self, name: str, slot: DeviceSlot, state: str, error: str, **extra: Any) -> None:
        info = slot.info or DeviceInfo(name=name, uri=slot.uri)
        stats = slot.driver.stats.to_json() if slot.driver is not None else {}
        body = {**wire.device_body(self.clock(), info, state, stats, error), **extra}
        if self.publisher is not None:
            self.publisher.publish("device", name, body)
        if self.on_event is not None:
            self.on_event("device", name, body)

    # -- reload and status ---------------------------------------------------------
    def _reload(self) -> None:
        """SIGHUP: re-read the file. A reload that cannot be applied (a broken file, an
        endpoint in use, a model that does not load) keeps the running configuration."""
        self.reload_event.clear()
        if self.config_file is None:
            log.warning("SIGHUP: no configuration file to reload (devices came from the command line)")
            return
        self.notifier.reloading(time.monotonic_ns() // 1000)
        try:
            settings = self._with_extra_devices(load_settings(self.config_file), self.extra_devices)
            hook = self._make_hook(settings)  # e.g. a model file that does not load
            publisher = self._bind_new_publisher(settings.publish)
        except FwdError as exc:
            log.error("reload failed, keeping the running configuration: %s", exc)
            self.notifier.ready(self.status_text())
            return
        self._stop_daemon("reload")
        if publisher is not None:
            assert self.publisher is not None
            self.publisher.close()
            self.publisher = publisher
        old_settings, self.settings = self.settings, settings
        try:
            self.daemon = self._start_daemon(settings, hook)
        except FwdError as exc:  # the old devices are closed already: start them again
            log.error("reload failed, back to the running configuration: %s", exc)
            self.settings = old_settings
            self.daemon = self._start_daemon(old_settings, self._make_hook(old_settings))
            self.notifier.ready(self.status_text())
            return
        self.reloads += 1
        log.info("reloaded %s: %d device(s)", self.config_file, len(self.daemon.slots))
        self.notifier.ready(self.status_text())

    def _bind_new_publisher(self, publish: PublishSettings) -> Publisher | None:
        """The publisher for changed settings, bound while the old one still runs (None if
        unchanged). The same endpoint cannot be bound twice: then the old one gives way,
        and comes back if the new one fails."""
        assert self.publisher is not None
        current = self.settings.publish
        if publish == current:
            return None
        if publish.endpoint != current.endpoint or _any_port(publish.endpoint):
            return self.make_publisher(publish)
        self.publisher.close()
        try:
            return self.make_publisher(publish)
        except FwdError:
            self.publisher = self.make_publisher(current)
            raise

    def _refresh_status(self) -> None:
        now = self.clock()
        if now >= self._status_due:
            self._status_due = now + self.settings.service.status_interval_s
            self.notifier.status(self.status_text())

    def status_text(self) -> str:
        """``systemctl status`` line: devices and their states, performances so far."""
        daemon = self.daemon
        if daemon is None:
            return "starting"
        states = ", ".join(f"{name} {self._state_word(name, slot)}" for name, slot in daemon.slots.items())
        performances = self.performances + daemon.performances
        frames = self.frames + daemon.frames
        return f"{len(daemon.slots)} device(s): {states}; {performances} performance(s), {frames} frames"

    def _state_word(self, name: str, slot: DeviceSlot) -> str:
        backoff = self.backoffs.get(name)
        if slot.state in ENDED_STATES and backoff is not None and backoff.failures and self.reconnect \
                and self._retryable(slot):
            return f"retrying ({backoff.failures})"
        return slot.state

    @staticmethod
    def _with_extra_devices(settings: Settings, uris: Sequence[str]) -> Settings:
        known = {d.uri for d in settings.devices}
        extra = tuple(DeviceSettings(uri=u) for u in uris if u not in known)
        return replace(settings, devices=settings.devices + extra) if extra else settings
