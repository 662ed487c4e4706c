"""The one orientation stage of every driver: active-area size, rotation and flips (pure).

Applied to every contact of a frame, in this order: rescale to the configured size (the
size of the active area along the device's own axes: the driver converted to mm with the
size it believed), rotate clockwise about the active area (so the table's top-left stays
the origin), then flip. Angles follow: a clockwise rotation on screen (+y down) adds to
the angle, a flip mirrors it; an ellipse's angle is its major axis' and stays in [0, pi).

The same stage serves a device URI's ``rotation``, ``flip_x`` and ``flip_y`` parameters
(:func:`split_orientation`, applied by ``open_driver`` through :class:`OrientedDriver`)
and a configured device's settings (``fwd.service.devices``), so both give the same
coordinates and angles. A recording's raw records are the device's own; the orientation
they were read with is stored with the decoder settings and applied again on replay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from typing import Any

from fwd.drivers.base import Driver, WrappingDriver
from fwd.drivers.uri import DeviceURI, take_params
from fwd.errors import DriverError, InvalidParameter
from fwd.model import Contact, DeviceInfo, Frame

#: the URI parameters of the orientation stage, taken before the driver sees its URI
ORIENTATION_KEYS = ("rotation", "flip_x", "flip_y")
#: where a recording keeps the orientation its raw records were read with
SETTINGS_KEY = "orientation"


@dataclass(frozen=True, slots=True)
class Orientation:
    width_mm: float | None = None
    height_mm: float | None = None
    rotation: int = 0
    flip_x: bool = False
    flip_y: bool = False

    @property
    def identity(self) -> bool:
        return self.width_mm is None and not self.rotation and not self.flip_x and not self.flip_y

    def to_json(self) -> dict[str, Any]:
        return {"rotation": self.rotation, "flip_x": self.flip_x, "flip_y": self.flip_y}

    @classmethod
    def from_json(cls, data: Any) -> Orientation:
        """From recorded settings; raises ValueError naming what is wrong."""
        if not isinstance(data, dict) or set(data) - set(ORIENTATION_KEYS):
            raise ValueError(f"decoder.{SETTINGS_KEY} must be an object of {', '.join(ORIENTATION_KEYS)}")
        rotation, flip_x, flip_y = data.get("rotation", 0), data.get("flip_x", False), data.get("flip_y", False)
        if rotation not in (0, 90, 180, 270) or isinstance(rotation, bool):
            raise ValueError(f"decoder.{SETTINGS_KEY}.rotation must be 0, 90, 180 or 270, got {rotation!r}")
        if not (isinstance(flip_x, bool) and isinstance(flip_y, bool)):
            raise ValueError(f"decoder.{SETTINGS_KEY}.flip_x and flip_y must be true or false")
        return cls(rotation=rotation, flip_x=flip_x, flip_y=flip_y)


class Orienter:
    """Maps a device's frames and info into the configured table coordinates.

    Its users make none for an orientation that is the identity (an unturned device's frames
    pass as they are), so a frame is never asked whether it needs turning."""

    def __init__(self, orientation: Orientation, info: DeviceInfo) -> None:
        if orientation.rotation not in (0, 90, 180, 270):
            raise ValueError(f"rotation must be 0, 90, 180 or 270, got {orientation.rotation}")
        self.orientation = orientation
        width, height = info.width_mm, info.height_mm
        self.scale_x = self.scale_y = 1.0
        if orientation.width_mm is not None and orientation.height_mm is not None:
            if math.isfinite(width) and math.isfinite(height) and width > 0 and height > 0:
                self.scale_x, self.scale_y = orientation.width_mm / width, orientation.height_mm / height
            width, height = orientation.width_mm, orientation.height_mm
        needs_size = orientation.rotation or orientation.flip_x or orientation.flip_y
        if needs_size and not (math.isfinite(width) and math.isfinite(height)):
            raise DriverError(
                f"{info.uri}: rotation and flips need the active area's size; the device does not "
                "report one, so set width_mm and height_mm for it in the configuration"
            )
        self.width, self.height = width, height
        if orientation.rotation in (90, 270):
            self.out_width, self.out_height = height, width
        else:
            self.out_width, self.out_height = width, height

    def info(self, info: DeviceInfo, name: str | None = None) -> DeviceInfo:
        return replace(info, width_mm=self.out_width, height_mm=self.out_height, name=name or info.name)

    def frame(self, frame: Frame, device: str | None = None) -> Frame:
        return Frame(frame.t, device or frame.device, tuple(self.contact(c) for c in frame.contacts))

    def contact(self, c: Contact) -> Contact:
        x, y = c.x * self.scale_x, c.y * self.scale_y
        major, minor = c.major * self.scale_x, c.minor * self.scale_y
        angle = c.angle
        w, h = self.width, self.height
        rotation = self.orientation.rotation
        if rotation == 90:
            x, y = h - y, x
        elif rotation == 180:
            x, y = w - x, h - y
        elif rotation == 270:
            x, y = y, w - x
        angle = angle + math.radians(rotation)
        if self.orientation.flip_x:
            x, angle = self.out_width - x, math.pi - angle
        if self.orientation.flip_y:
            y, angle = self.out_height - y, -angle
        if math.isfinite(angle):
            angle %= math.pi  # an axis: the angle and its opposite are one
        return replace(c, x=x, y=y, major=major, minor=minor, angle=angle)


def split_orientation(uri: DeviceURI) -> tuple[DeviceURI, Orientation]:
    """The URI without its orientation parameters, and the orientation they ask for."""
    asked = {k: v for k, v in uri.params.items() if k in ORIENTATION_KEYS}
    if not asked:
        return uri, Orientation()
    from fwd.drivers.uri import boolean

    values = take_params(replace(uri, params=asked),
                         {"rotation": int, "flip_x": boolean, "flip_y": boolean}, {})
    orientation = Orientation(rotation=values.get("rotation", 0), flip_x=values.get("flip_x", False),
                              flip_y=values.get("flip_y", False))
    if orientation.rotation not in (0, 90, 180, 270):
        raise InvalidParameter(f"{uri.text!r}: bad value for 'rotation': must be 0, 90, 180 or 270")
    rest = {k: v for k, v in uri.params.items() if k not in ORIENTATION_KEYS}
    return replace(uri, params=rest), orientation


class OrientedDriver(WrappingDriver):
    """``inner``'s frames and info through the orientation stage."""

    def __init__(self, inner: Driver, orientation: Orientation) -> None:
        super().__init__(inner)
        self.orientation = orientation
        #: once open, unless the orientation is the identity (its frames pass as they are)
        self._orienter: Orienter | None = None

    def __getattr__(self, name: str) -> Any:
        # what only the inner driver has (a TUIO driver's address, a HID driver's decoder)
        inner = self.__dict__.get("inner")
        if inner is None:
            raise AttributeError(name)
        return getattr(inner, name)

    @property
    def info(self) -> DeviceInfo:
        info = self.inner.info
        return info if self._orienter is None else self._orienter.info(info)

    @property
    def decoder_settings(self) -> dict[str, Any]:
        return {**self.inner.decoder_settings, SETTINGS_KEY: self.orientation.to_json()}

    def _open(self) -> None:
        self.inner.raw_sink = self._forward_raw
        self.inner.open()
        if not self.orientation.identity:
            self._orienter = Orienter(self.orientation, self.inner.info)

    def _close(self) -> None:
        self.inner.close()

    def _read_internal(self, timeout: float | None) -> Frame | None:
        frame = self.inner.read(timeout)
        if frame is None or self._orienter is None:
            return frame
        return self._orienter.frame(frame)

    def _forward_raw(self, t: float, kind: str, data: bytes) -> None:
        if self.raw_sink is not None:
            self.raw_sink(t, kind, data)
