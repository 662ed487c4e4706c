"""A configured device: the driver a URI names, with the configuration's overrides applied.

:class:`ConfiguredDriver` wraps the real driver behind the same contract, so the daemon
loop needs no knowledge of configuration: the device id comes from ``name``, frames are
rescaled, rotated and flipped into table coordinates (every source a driver carries keeps
its own device), quirks reach HID drivers as their
``quirks`` URI parameter, and with recording enabled every session is written to a
``.fwdrec`` file (raw records when the source has them, frames otherwise). A recording that
cannot be written (a full disk, a removed folder) stops alone: the device goes on unrecorded
and says why through ``on_problem``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

from fwd.drivers.base import Driver, RawSink, WrappingDriver
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.model import DeviceInfo, Frame
from fwd.record import RecordingHeader, RecordingWriter
from fwd.service.config import DeviceSettings
from fwd.drivers.orient import Orientation, Orienter

log = logging.getLogger("fwd.service.devices")
HID_SCHEMES = ("hidraw", "hidapi", "usb")
DriverFactory = Callable[[str], Driver]
WriterFactory = Callable[[Path, RecordingHeader], RecordingWriter]


def effective_uri(device: DeviceSettings) -> str:
    """The device URI with the configured quirks added as a parameter (HID schemes only)."""
    uri = DeviceURI.parse(device.uri)
    if not device.quirks or uri.scheme not in HID_SCHEMES or "quirks" in uri.params:
        return device.uri
    separator = "&" if uri.params else "?"
    return device.uri + separator + urlencode({"quirks": ",".join(device.quirks)}, safe=",+-")


#: sources whose device id a configured driver keeps (more are worked out per frame)
MAX_KEPT_SOURCES = 256


class ConfiguredDriver(WrappingDriver):
    """Delegates to ``inner``; shares its statistics so counters stay the driver's own."""

    scheme = "configured"

    def __init__(
        self,
        inner: Driver,
        settings: DeviceSettings,
        recording_dir: Path | None = None,
        wall_clock: Callable[[], float] = time.time,
        labels: Mapping[str, Any] | None = None,
        writer: WriterFactory = RecordingWriter,
    ) -> None:
        super().__init__(inner)
        self.settings = settings
        self.recording_dir = recording_dir
        self.wall_clock = wall_clock
        self.extra_labels = dict(labels or {})
        self.recording: RecordingWriter | None = None
        self._raw_sink: RawSink | None = None
        self._writer = writer
        #: once open, unless the orientation is the identity (its frames pass as they are, renamed)
        self._orienter: Orienter | None = None
        #: the frames' devices as this device names them (_device_of), by the source's own name
        self._devices: dict[str, str] = {}
        self._first_source: str | None = None
        #: the device id once open: a driver's id is fixed by then, and it is asked per frame published
        self._own_id = ""
        self.orientation = Orientation(
            settings.width_mm, settings.height_mm, settings.rotation, settings.flip_x, settings.flip_y
        )

    @property
    def info(self) -> DeviceInfo:
        info = self.inner.info
        if self._orienter is not None:
            return self._orienter.info(info, self.settings.name)
        return replace(info, name=self.settings.name) if self.settings.name else info

    @property
    def device_id(self) -> str:
        return self._own_id or self.settings.name or self.inner.device_id

    @property
    def decoder_facts(self) -> Any:
        return getattr(self.inner, "decoder_facts", None)

    @property
    def raw_sink(self) -> RawSink | None:
        return self._raw_sink

    @raw_sink.setter
    def raw_sink(self, sink: RawSink | None) -> None:
        self._raw_sink = sink
        if self._opened:
            self._route_raw()

    def _route_raw(self) -> None:
        """The inner driver's raw records pass through here while a recording takes them,
        and go straight to the sink otherwise: a record makes no call of this driver's."""
        self.inner.raw_sink = self._forward_raw if self.recording is not None else self._raw_sink

    def _open(self) -> None:
        self._route_raw()
        self.inner.open()
        self._own_id = self.settings.name or self.inner.device_id
        if not self.orientation.identity:
            self._orienter = Orienter(self.orientation, self.inner.info)
        if self.recording_dir is not None:
            try:
                self._start_recording(self.recording_dir)
            except OSError as exc:
                self._recording_failed(exc, self.recording_dir)

    def _close(self) -> None:
        try:
            self.inner.close()
        finally:
            recording = self.recording
            if recording is not None:
                try:
                    recording.close()
                except OSError as exc:
                    self._recording_failed(exc, recording.path)
                else:
                    log.info("%s: recording %s closed (%d records)", self.device_id, recording.path, recording.records)

    def _read_internal(self, timeout: float | None) -> Frame | None:
        """The inner driver's next frame as this device's (its read keeps the deadline and the counts)."""
        frame = self.inner.read(timeout)
        if frame is None:
            return None
        device = self._devices.get(frame.device) or self._device_of(frame.device)
        if self.recording is not None and self.stats.reports == 0:
            self._record_frame(frame, device)
        orienter = self._orienter
        if orienter is not None:
            return orienter.frame(frame, device)
        # frames are values: an unturned one serves as it is, under this device's name
        return frame if device == frame.device else Frame(frame.t, device, frame.contacts)

    def _record_frame(self, frame: Frame, device: str) -> None:
        """Sources without raw records are recorded as frames, a further source's with its device."""
        assert self.recording is not None
        try:
            self.recording.write_frame(frame, None if device == self.device_id else device)
        except OSError as exc:
            self._recording_failed(exc, self.recording.path)

    def _device_of(self, source: str) -> str:
        """The device a frame belongs to: the driver's own device, or the first source it
        delivers, takes this device's id; further sources it carries (more TUIO senders on
        one port) keep their own, so they stay apart in the daemon, recordings and the wire.
        Kept per source: the ids are fixed once the driver is open. A driver that can name a
        source's frames itself (:meth:`Driver.rename`) is asked to, so they need no copy."""
        if self._first_source is None:
            self._first_source = source
        device = self.device_id if source in (self._first_source, self.inner.device_id) else source
        if device != source and self.inner.rename(source, device):
            source = device  # its next frames come under this device's id: they pass as they are
        if len(self._devices) < MAX_KEPT_SOURCES:  # a sender naming ever new sources grows nothing here
            self._devices[source] = device
        return device

    def _start_recording(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(self.wall_clock()))
        path = directory / f"{self.device_id}-{stamp}.fwdrec"
        n = 2
        while path.exists():
            path, n = directory / f"{self.device_id}-{stamp}-{n}.fwdrec", n + 1
        decoder = getattr(self.inner, "decoder_settings", None)  # e.g. TUIO table size, for replay
        header = RecordingHeader(
            self.inner.uri.scheme, self.inner.info, {**self.extra_labels, **self.inner.labels},
            self.inner.hid_descriptor,
            dict(decoder) if isinstance(decoder, dict) else {},
        )
        self.recording = self._writer(path, header)
        self._route_raw()
        log.info("%s: recording to %s", self.device_id, path)

    def _recording_failed(self, exc: OSError, where: Path) -> None:
        """Stop recording (what was written stays readable); the device itself goes on."""
        recording, self.recording = self.recording, None
        self._route_raw()
        if recording is not None:
            recording.abandon()
        problem = f"recording stopped: {where}: {exc.strerror or exc}"
        self.stats.last_error = problem
        if self.on_problem is not None:
            self.on_problem(problem)  # the daemon publishes it and writes the journal line
        else:
            log.error("%s: %s (the device goes on, unrecorded)", self.device_id, problem)

    def _forward_raw(self, t: float, kind: str, data: bytes) -> None:
        if self.recording is not None:
            try:
                self.recording.write_raw(t, kind, data)
            except OSError as exc:
                self._recording_failed(exc, self.recording.path)
        if self._raw_sink is not None:
            self._raw_sink(t, kind, data)


def configured_driver_factory(
    devices: tuple[DeviceSettings, ...],
    recording_dir: Path | None,
    make: DriverFactory = open_driver,
    labels: Mapping[str, Any] | None = None,
    writer: WriterFactory = RecordingWriter,
) -> DriverFactory:
    """A factory the daemon calls with a configured URI to get a fresh configured driver."""
    by_uri = {d.uri: d for d in devices}

    def factory(uri: str) -> Driver:
        settings = by_uri.get(uri) or DeviceSettings(uri=uri)
        return ConfiguredDriver(make(effective_uri(settings)), settings, recording_dir, labels=labels, writer=writer)

    return factory
