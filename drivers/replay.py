"""``replay:FILE`` — plays a recording through the same decoders live drivers use.

Reads ``.fwdrec`` (frames, raw HID reports, OSC datagrams, evdev events), hid-recorder
``.hid`` files and evemu recordings (``.events``, ``.ev``). ``?realtime=1`` paces records on the clock (``speed`` scales it); otherwise frames
come as fast as they are read. ``?strict=0`` skips and counts malformed lines instead of
stopping at the first; ``?device=N`` picks one device of a multi-device ``.hid`` file.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from fwd.drivers.base import Clock, Driver
from fwd.drivers.decoding import RawDecoder
from fwd.drivers.orient import SETTINGS_KEY, Orientation, Orienter
from fwd.drivers.pacing import Pacer
from fwd.drivers.uri import DeviceURI, boolean, positive, take_params
from fwd.errors import DriverError, FwdError, ParseError, RecordingError
from fwd.model import DeviceInfo, Frame
from fwd.record import RECORDING_KINDS, RawRecord, RecordingHeader, RecordingReader, is_number, json_kind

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


#: the TUIO decoder settings a header may hold, and what each must be
TUIO_SETTINGS: dict[str, str] = {
    "width_mm": "a positive number", "height_mm": "a positive number", "flip_x": "true or false",
    "flip_y": "true or false", "source_filter": "a string or null", "release_timeout": "a positive number",
}


def _setting_ok(key: str, value: Any) -> bool:
    rule = TUIO_SETTINGS[key]
    if rule == "true or false":
        return isinstance(value, bool)
    if rule == "a string or null":
        return value is None or isinstance(value, str)
    return is_number(value) and math.isfinite(value) and value > 0


def _optional_size(settings: dict[str, Any], key: str) -> float | None:
    value = settings.get(key)
    if value is not None and not (is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"decoder.{key} must be a positive number or null, got {json_kind(value)}")
    return value


def tuio_settings(settings: dict[str, Any], device: DeviceInfo) -> dict[str, Any]:
    """``TuioDecoder`` keyword arguments from a header's ``decoder`` settings, the table
    size falling back to the device's; raises ValueError naming a wrong setting."""
    options = dict(settings)
    for key, fallback in (("width_mm", device.width_mm), ("height_mm", device.height_mm)):
        if options.get(key) is None and math.isfinite(fallback):
            options[key] = fallback
    for key, value in options.items():
        if key not in TUIO_SETTINGS:
            raise ValueError(f"unknown TUIO decoder setting 'decoder.{key}'; known: {', '.join(TUIO_SETTINGS)}")
        if not _setting_ok(key, value):
            raise ValueError(f"decoder.{key} must be {TUIO_SETTINGS[key]}, got {json_kind(value)}")
    missing = [key for key in ("width_mm", "height_mm") if key not in options]
    if missing:
        raise ValueError("TUIO records need the table size: give 'device.width_mm' and 'device.height_mm' "
                         "(or 'decoder.width_mm' / 'decoder.height_mm') in mm")
    return options


class ReplayDriver(Driver):
    scheme = "replay"
    # raw records go through the live decoders, which end their contacts; recorded frames
    # hold the releases their driver made
    releases_contacts = True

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
        self._orienter: Orienter | None = None  # the orientation raw records were read with
        self.stats.discards = self._discards

    # -- contract ----------------------------------------------------------------------
    @property
    def info(self) -> DeviceInfo:
        if self._header is None:
            return DeviceInfo(name=self.path.stem, uri=self.uri.text, bus="file")
        info = replace(self._header.device, uri=self.uri.text)
        return info if self._orienter is None else self._orienter.info(info)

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
    def decoder_settings(self) -> dict[str, Any]:
        """The recording's decoder settings (evdev axes, TUIO table size and flips, HID
        overrides): a recording of this replay decodes its raw records as this one does."""
        return dict(self._header.decoder) if self._header else {}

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
        suffix = self.path.suffix.lower()
        if self.path.is_dir():
            raise RecordingError(str(self.path), None, "is a directory, not a recording file")
        if not self.path.exists():
            raise RecordingError(str(self.path), None, "no such file")
        if suffix not in RECORDING_KINDS:
            known = ", ".join(f"{s} ({kind})" for s, kind in RECORDING_KINDS.items())
            raise RecordingError(str(self.path), None, f"unknown recording suffix {suffix or '(none)'!r}; replay reads {known}")
        if suffix == ".hid":
            self._open_hid_recorder()
        elif suffix in EVEMU_SUFFIXES:
            self._open_evemu()
        else:
            self._reader = RecordingReader(self.path, strict=self.strict, on_skip=self._count_error)
            self._header = self._reader.header
            self._records = self._reader.records()
            self._orienter = self._recorded_orientation(self._header)

    def _recorded_orientation(self, header: RecordingHeader) -> Orienter | None:
        """The orientation stage the raw records were read with live, if any."""
        if SETTINGS_KEY not in header.decoder:
            return None
        try:
            orientation = Orientation.from_json(header.decoder[SETTINGS_KEY])
            return None if orientation.identity else Orienter(orientation, header.device)
        except (ValueError, FwdError) as exc:
            raise RecordingError(str(self.path), 1, f"bad header: {exc}") from None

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
    def _discards(self) -> dict[str, int]:
        """What the decoders threw away, and a torn last line the recording lost."""
        total: Counter[str] = Counter()
        for decoder in self._decoders.values():
            total.update(decoder.discards())
        if self._reader is not None and self._reader.torn_last_line:
            total["torn_last_lines"] += 1
        return dict(total)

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
                self._queue.extend(self._oriented(decoder.tick(end)))
                flush = getattr(decoder, "flush", None)  # release what a timeout would not
                if flush is not None:
                    self._queue.extend(self._oriented(flush(end)))
            return
        self._last_t = record.t
        if isinstance(record, Frame):
            self._queue.append(replace(record, device=record.device or self.device_id))
            return
        decoder = self._decoder(record.kind)
        self._emit_raw(record.t, record.kind, record.data)
        self._queue.extend(self._oriented(decoder.tick(record.t)))
        try:
            self._queue.extend(self._oriented(decoder.feed(record.t, record.data)))
        except ParseError as exc:
            self._count_error(exc)

    def _oriented(self, frames: list[Frame]) -> list[Frame]:
        """Decoded frames through the orientation they were read with (recorded frames
        are stored as their driver gave them, oriented already)."""
        if self._orienter is None:
            return frames
        return [self._orienter.frame(frame) for frame in frames]

    def _decoder(self, kind: str) -> RawDecoder:
        if kind not in self._decoders:
            self._decoders[kind] = self._make_decoder(kind)
        return self._decoders[kind]

    def _make_decoder(self, kind: str) -> RawDecoder:
        """The decoder for ``kind`` records, from the header; a wrong setting is the
        header's error (line 1), naming the setting."""
        header = self._header
        assert header is not None
        try:
            return self._decoder_from_header(kind, header)
        except ValueError as exc:
            raise RecordingError(str(self.path), 1, f"bad header: {exc}") from None
        except FwdError as exc:  # the HID decoder's own checks (overrides, descriptor)
            raise RecordingError(str(self.path), 1, f"bad header: {exc}") from None

    def _decoder_from_header(self, kind: str, header: RecordingHeader) -> RawDecoder:
        settings = {k: v for k, v in header.decoder.items() if k != SETTINGS_KEY}
        if kind == "evdev":
            from fwd.drivers.evdev.decoder import EvdevDecoder, absinfo_from_settings

            if "absinfo" not in settings:
                raise ValueError("evdev records but no 'decoder.absinfo' in the header")
            width, height = (_optional_size(settings, key) for key in ("width_mm", "height_mm"))
            return EvdevDecoder(absinfo_from_settings(settings["absinfo"]), self.device_id, width, height)
        if kind == "hid":
            from fwd.drivers.hid.decoder import make_hid_decoder

            if header.hid_descriptor is None:
                raise ValueError("HID records but no 'hid_descriptor' in the header")
            return make_hid_decoder(header.hid_descriptor, header.device, self.device_id, settings or None)
        from fwd.drivers.tuio.decoder import TuioDecoder

        return TuioDecoder(**tuio_settings(settings, header.device))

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
