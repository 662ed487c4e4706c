"""``replay:FILE`` — plays a recording through the same decoders live drivers use.

Reads ``.fwdrec`` (frames, raw HID reports, OSC datagrams, evdev events), hid-recorder
``.hid`` files and evemu recordings (``.events``, ``.ev``). ``?realtime=1`` paces records on the clock (``speed`` scales it); otherwise frames
come as fast as they are read. ``?strict=0`` skips and counts malformed lines instead of
stopping at the first; ``?device=N`` picks one device of a multi-device ``.hid`` file.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from fwd.drivers.base import Clock, Driver
from fwd.drivers.decoding import RawDecoder
from fwd.drivers.pacing import Pacer
from fwd.drivers.uri import DeviceURI, boolean, positive, take_params
from fwd.errors import DriverError, ParseError, RecordingError
from fwd.model import DeviceInfo, Frame
from fwd.record import RawRecord, RecordingHeader, RecordingReader

PARAMS: dict[str, Callable[[str], Any]] = {
    "realtime": boolean, "speed": positive(float), "strict": boolean, "device": int,
}
DEFAULTS: dict[str, Any] = {"realtime": False, "speed": 1.0, "strict": True, "device": 0}
#: after the last record, decoders are ticked this much later so timeouts release contacts
END_OF_STREAM_S = 1.0
EVEMU_SUFFIXES = (".events", ".ev")


def _device_id(info: DeviceInfo) -> str:
    cleaned = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in info.name)
    return cleaned.strip("_") or "replay"


class ReplayDriver(Driver):
    scheme = "replay"

    def __init__(
        self, uri: DeviceURI, *, clock: Clock = time.monotonic, sleep: Callable[[float], None] = time.sleep
    ) -> None:
        super().__init__(uri, clock=clock)
        if not uri.target:
            raise DriverError("replay: needs a file, e.g. replay:session.fwdrec")
        values = take_params(uri, PARAMS, DEFAULTS)
        self.path = Path(uri.target).expanduser()
        self.strict: bool = values["strict"]
        self.device_index: int = values["device"]
        self._pacer = Pacer(clock, sleep, values["speed"]) if values["realtime"] else None
        self._queue: deque[Frame] = deque()
        self._records: Iterator[Frame | RawRecord] = iter(())
        self._decoders: dict[str, RawDecoder] = {}
        self._header: RecordingHeader | None = None
        self._reader: RecordingReader | None = None
        self._source_done = False
        self._last_t = 0.0

    # -- contract ----------------------------------------------------------------------
    @property
    def info(self) -> DeviceInfo:
        if self._header is None:
            return DeviceInfo(name=self.path.stem, uri=self.uri.text, bus="file")
        return replace(self._header.device, uri=self.uri.text)

    @property
    def device_id(self) -> str:
        return _device_id(self.info)

    @property
    def labels(self) -> dict[str, Any]:
        return dict(self._header.labels) if self._header else {}

    @property
    def hid_descriptor(self) -> bytes | None:
        return self._header.hid_descriptor if self._header else None

    @property
    def header(self) -> RecordingHeader | None:
        return self._header

    @property
    def can_wait(self) -> bool:
        return True

    @property
    def paced(self) -> bool:
        return self._pacer is not None

    @property
    def exhausted(self) -> bool:
        return self._source_done and not self._queue

    def check_source(self) -> None:
        """A ``.fwdrec`` header that would fail the device at run time fails the check now
        (a file that is not there yet is left to run time)."""
        if self.path.is_file() and self.path.suffix.lower() not in (".hid", *EVEMU_SUFFIXES):
            RecordingReader(self.path).close()

    def _open(self) -> None:
        if not self.path.is_file():
            raise RecordingError(str(self.path), None, "no such file")
        if self.path.suffix.lower() == ".hid":
            self._open_hid_recorder()
        elif self.path.suffix.lower() in EVEMU_SUFFIXES:
            self._open_evemu()
        else:
            self._reader = RecordingReader(self.path, strict=self.strict)
            self._header = self._reader.header
            self._records = self._reader.records()

    def _close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def _read_internal(self, timeout: float | None) -> Frame | None:
        while not self._queue and not self._source_done:
            self._pull()
        if not self._queue:
            return None
        frame = self._queue[0]
        if self._pacer is not None and not self._pacer.wait(frame.t, timeout):
            return None
        return self._queue.popleft()

    # -- decoding ----------------------------------------------------------------------
    def _pull(self) -> None:
        """Move one record (or the end-of-stream releases) into the frame queue."""
        try:
            record = next(self._records, None)
        except RecordingError as exc:
            self._count_error(exc)
            raise
        if record is None:
            self._source_done = True
            for decoder in self._decoders.values():
                end = self._last_t + END_OF_STREAM_S
                self._queue.extend(decoder.tick(end))
                flush = getattr(decoder, "flush", None)  # release what a timeout would not
                if flush is not None:
                    self._queue.extend(flush(end))
            return
        self._last_t = record.t
        if isinstance(record, Frame):
            self._queue.append(replace(record, device=record.device or self.device_id))
            return
        decoder = self._decoder(record.kind)
        self._emit_raw(record.t, record.kind, record.data)
        self._queue.extend(decoder.tick(record.t))
        try:
            self._queue.extend(decoder.feed(record.t, record.data))
        except ParseError as exc:
            self._count_error(exc)

    def _decoder(self, kind: str) -> RawDecoder:
        if kind not in self._decoders:
            self._decoders[kind] = self._make_decoder(kind)
        return self._decoders[kind]

    def _make_decoder(self, kind: str) -> RawDecoder:
        header = self._header
        assert header is not None
        if kind == "evdev":
            from fwd.drivers.evdev.decoder import EvdevDecoder, absinfo_from_settings

            settings = header.decoder
            if "absinfo" not in settings:
                raise RecordingError(str(self.path), 1, "evdev records but no 'decoder.absinfo' in the header")
            return EvdevDecoder(absinfo_from_settings(settings["absinfo"]), self.device_id,
                                settings.get("width_mm"), settings.get("height_mm"))
        if kind == "hid":
            from fwd.drivers.hid.decoder import make_hid_decoder

            if header.hid_descriptor is None:
                raise RecordingError(str(self.path), 1, "HID records but no 'hid_descriptor' in the header")
            return make_hid_decoder(header.hid_descriptor, header.device, self.device_id, header.decoder or None)
        from fwd.drivers.tuio.decoder import TuioDecoder

        options = dict(header.decoder)
        options.setdefault("width_mm", header.device.width_mm)
        options.setdefault("height_mm", header.device.height_mm)
        return TuioDecoder(**options)

    def _open_evemu(self) -> None:
        from fwd.drivers.evdev.decoder import EVENT, EvdevDecoder
        from fwd.drivers.evdev.evemu import read_evemu

        device = read_evemu(self.path)
        probe = EvdevDecoder(device.absinfo)
        width, height = probe.size_mm if probe.units_known else (math.nan, math.nan)
        info = DeviceInfo(
            name=device.name or self.path.stem, uri=self.uri.text, bus=f"{device.bus:04x}",
            vendor_id=device.vendor, product_id=device.product, width_mm=width, height_mm=height,
        )
        self._header = RecordingHeader("evdev", info, {}, None, probe.settings())
        self._records = (RawRecord(t, "evdev", EVENT.pack(ty, code, value)) for t, ty, code, value in device.events)

    def _open_hid_recorder(self) -> None:
        from fwd.drivers.hid.hidrecorder import read_hid_recording

        devices = read_hid_recording(self.path)
        if not devices:
            raise RecordingError(str(self.path), None, "no device in this hid-recorder file")
        if not 0 <= self.device_index < len(devices):
            raise DriverError(f"{self.path}: device={self.device_index} but the file has {len(devices)} device(s)")
        device = devices[self.device_index]
        info = replace(device.info, uri=self.uri.text)
        self._header = RecordingHeader("hid", info, {}, device.descriptor)
        self._records = (RawRecord(t, "hid", data) for t, data in device.reports)
