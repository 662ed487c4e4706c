"""The live evdev driver: a thin shell around :class:`EvdevDecoder`.

The device object is injectable (anything with ``fd``, ``name``, ``info``, ``path``,
``absinfo(code)``/``capabilities(absinfo=True)`` and ``read()``, as python-evdev's
``InputDevice``), and so is how the driver waits for its events (``select`` on its ``fd`` by
default), so tests run without ``/dev/input`` and on an injected clock.
"""

from __future__ import annotations

import math
import select
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from fwd.drivers.base import Clock, Driver
from fwd.drivers.evdev import codes as c
from fwd.drivers.evdev.decoder import EVENT, EvdevDecoder
from fwd.drivers.evdev.evemu import AbsInfo
from fwd.drivers.uri import DeviceURI, positive, take_params
from fwd.errors import DeviceGone, DriverError, DriverUnavailable, ParseError
from fwd.model import DeviceInfo, Frame

PARAMS: dict[str, Callable[[str], Any]] = {"width_mm": positive(float), "height_mm": positive(float)}


def _open_input_device(path: str) -> Any:
    try:
        import evdev  # type: ignore[import-not-found]
    except ImportError as exc:
        raise DriverUnavailable("evdev", "evdev", str(exc)) from None
    try:
        return evdev.InputDevice(path)
    except OSError as exc:
        raise DriverError(f"evdev:{path}: cannot open: {exc.strerror}") from None


def wait_readable(device: Any, timeout: float | None) -> bool:
    """True when ``device`` has events to read, False when ``timeout`` passed first."""
    ready, _, _ = select.select([device.fd], [], [], timeout)
    return bool(ready)


class EvdevDriver(Driver):
    scheme = "evdev"
    releases_contacts = True  # the kernel reports every lift (tracking id -1)
    extra = "evdev"

    def __init__(
        self, uri: DeviceURI, *, clock: Clock = time.monotonic, opener: Callable[[str], Any] = _open_input_device,
        wait: Callable[[Any, float | None], bool] = wait_readable,
    ) -> None:
        super().__init__(uri, clock=clock)
        self._wait = wait
        if not uri.target:
            raise DriverError("evdev: needs a device node, e.g. evdev:/dev/input/event5")
        self.params = take_params(uri, PARAMS, {"width_mm": None, "height_mm": None})
        self._opener = opener
        self._device: Any = None
        self._decoder: EvdevDecoder | None = None
        self._queue: deque[Frame] = deque()

    def _open(self) -> None:
        self._device = self._opener(self.uri.target)
        absinfo = {
            code: AbsInfo(info.min, info.max, getattr(info, "resolution", 0))
            for code, info in self._device.capabilities(absinfo=True).get(c.EV_ABS, [])
        }
        self._decoder = EvdevDecoder(absinfo, self.device_id, self.params["width_mm"], self.params["height_mm"])
        self.stats.discards = self._decoder.discards

    def _close(self) -> None:
        if self._device is not None:
            self._device.close()

    @property
    def info(self) -> DeviceInfo:
        name = getattr(self._device, "name", "evdev") if self._device is not None else "evdev"
        ident = getattr(self._device, "info", None)
        width, height = self._decoder.size_mm if self._decoder and self._decoder.units_known else (math.nan, math.nan)
        return DeviceInfo(
            name=name, uri=self.uri.text, bus=f"{getattr(ident, 'bus', 0):04x}",
            vendor_id=getattr(ident, "vendor", 0), product_id=getattr(ident, "product", 0),
            width_mm=width, height_mm=height, node=self.uri.target, backends=("evdev",),
        )

    @property
    def device_id(self) -> str:
        return "evdev-" + self.uri.target.rsplit("/", 1)[-1]

    @property
    def decoder_settings(self) -> dict[str, Any]:
        if self._decoder is None:
            return {}
        return {**self._decoder.settings(), **{k: v for k, v in self.params.items() if v}}

    def _read_internal(self, timeout: float | None) -> Frame | None:
        if self._queue:
            return self._queue.popleft()
        assert self._device is not None and self._decoder is not None
        if not self._wait(self._device, timeout):
            return None
        try:
            events = list(self._device.read())
        except OSError as exc:  # ENODEV when unplugged
            raise DeviceGone(f"{self.uri.text}: {exc.strerror or exc}") from None
        for event in events:
            t = event.sec + event.usec / 1e6
            self._emit_raw(t, "evdev", EVENT.pack(event.type, event.code, event.value))
            try:
                self._queue.extend(self._decoder.feed_event(t, event.type, event.code, event.value))
            except ParseError as exc:
                self._count_error(exc)
        return self._queue.popleft() if self._queue else None
