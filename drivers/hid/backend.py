"""What the HID backends share: decoder wiring, URI options, report pumping.

A backend implements ``_open_device`` (descriptor and DeviceInfo), ``_read_report`` and
``_close_device``; everything else (decoding, timeouts, raw records, statistics) is here.
"""

from __future__ import annotations

import re
import time
from abc import abstractmethod
from collections import deque
from typing import Any

from fwd.drivers.base import Clock, Driver
from fwd.drivers.hid.decoder import HidDecoder, make_hid_decoder
from fwd.drivers.hid.descriptor import ReportDescriptor
from fwd.drivers.hid.digitizer import Digitizer, FeatureRef
from fwd.drivers.uri import DeviceURI, boolean, take_params
from fwd.errors import DriverError, ParseError
from fwd.model import DeviceInfo, Frame

#: URI query parameters every HID backend accepts (the decoder overrides, plus input_mode)
HID_PARAMS: dict[str, Any] = {
    "width_mm": float,
    "height_mm": float,
    "x_min": int,
    "x_max": int,
    "y_min": int,
    "y_max": int,
    "quirks": str,
    "release_timeout": float,
    "max_contacts": int,
    "input_mode": boolean,
}

INPUT_MODE_TOUCH_SCREEN = 2
INPUT_MODE_TOUCH_PAD = 3


def safe_device_id(name: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")
    return cleaned or "hid"


def input_mode_report(digitizer: Digitizer, uses_ids: bool) -> bytes | None:
    """The SET_FEATURE payload that switches a digitizer to multitouch (kernel values)."""
    ref: FeatureRef | None = digitizer.input_mode
    if ref is None:
        return None
    touchpad = any(lay.application == 0x000D0005 for lay in digitizer.fingers.values())
    mode = INPUT_MODE_TOUCH_PAD if touchpad else INPUT_MODE_TOUCH_SCREEN
    payload_len = ref.report_size_bytes - (1 if uses_ids else 0)
    value = (mode & ref.value.mask) << ref.value.bit
    body = value.to_bytes(max(payload_len, 1), "little")
    return (bytes([ref.report_id]) if uses_ids else b"") + body


class HidDriverBase(Driver):
    """A HID digitizer source; see the module docstring for what subclasses provide."""

    # the decoder releases: on a lift report, on a lost one, after the device's silence timeout
    releases_contacts = True

    def __init__(self, uri: DeviceURI, *, clock: Clock = time.monotonic) -> None:
        super().__init__(uri, clock=clock)
        params = take_params(uri, {**HID_PARAMS, **self.extra_params()}, {})
        self.set_input_mode = bool(params.pop("input_mode", self.default_input_mode))
        self.backend_options = {k: params.pop(k) for k in list(params) if k in self.extra_params()}
        self.overrides: dict[str, Any] = params
        self._descriptor = b""
        self._info: DeviceInfo | None = None
        self._decoder: HidDecoder | None = None
        self._pending: deque[Frame] = deque()

    default_input_mode = False

    @classmethod
    def extra_params(cls) -> dict[str, Any]:
        return {}

    # -- for subclasses ----------------------------------------------------------------
    @abstractmethod
    def _open_device(self) -> tuple[bytes, DeviceInfo]: ...

    @abstractmethod
    def _read_report(self, timeout: float | None) -> bytes | None: ...

    def _close_device(self) -> None:  # noqa: B027 - optional
        """Give the device back."""

    def _send_feature(self, report: bytes) -> None:  # noqa: B027 - optional
        raise DriverError(f"{self.uri.text}: this backend cannot send feature reports")

    def send_feature(self, report: bytes) -> None:
        """SET_FEATURE ``report`` (report id first when the descriptor uses ids)."""
        if not self._opened or self._closed:
            raise DriverError(f"{self.uri.text}: not open")
        self._send_feature(bytes(report))

    # -- Driver ------------------------------------------------------------------------
    def _open(self) -> None:
        self._descriptor, self._info = self._open_device()
        try:
            self._decoder = make_hid_decoder(self._descriptor, self._info, self.device_id, self.overrides)
        except Exception:
            self._close_device()
            raise
        self.stats.discards = self._decoder.discards
        if self.set_input_mode:
            digitizer = self._decoder.digitizer
            report = input_mode_report(digitizer, digitizer.descriptor.uses_report_ids)
            if report is not None:
                self._send_feature(report)

    def _close(self) -> None:
        self._close_device()

    def _read_internal(self, timeout: float | None) -> Frame | None:
        if self._pending:
            return self._pending.popleft()
        assert self._decoder is not None
        report = self._read_report(timeout)
        t = self.clock()
        if report is None:
            self._pending.extend(self._decoder.tick(t))
        else:
            self._emit_raw(t, "hid", report)
            try:
                self._pending.extend(self._decoder.feed(t, report))
            except ParseError as exc:
                self._count_error(exc)
        return self._pending.popleft() if self._pending else None

    @property
    def info(self) -> DeviceInfo:
        if self._info is not None:
            return self._info
        return DeviceInfo(name=self.uri.target or self.scheme, uri=self.uri.text)

    @property
    def device_id(self) -> str:
        return safe_device_id(self.info.name)

    @property
    def decoder_settings(self) -> dict[str, Any]:
        """The decoder overrides this driver was given (size, ranges, quirks, ...), so a
        recording's reports replay as they were decoded live."""
        return dict(self.overrides)

    @property
    def hid_descriptor(self) -> bytes | None:
        return self._descriptor or None

    @property
    def decoder(self) -> HidDecoder | None:
        return self._decoder


def is_digitizer(descriptor: bytes) -> bool:
    try:
        digitizer = Digitizer.from_descriptor(ReportDescriptor.parse(descriptor))
    except ParseError:
        return False
    return any(lay.slots and lay.kind in ("finger", "pen") for lay in digitizer.inputs.values())
