"""Per-device geometry overrides: active-area size, rotation and flips (pure).

Applied to every contact of a frame, in this order: rescale to the configured size (the
driver converted to mm with the size it believed), rotate clockwise about the active area
(so the table's top-left stays the origin), then flip. Angles follow: a clockwise
rotation on screen (+y down) adds to the angle; a flip mirrors it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from fwd.errors import DriverError
from fwd.model import Contact, DeviceInfo, Frame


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


class Orienter:
    """Maps a device's frames and info into the configured table coordinates."""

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
        contacts = frame.contacts if self.orientation.identity else tuple(self.contact(c) for c in frame.contacts)
        return replace(frame, contacts=contacts, device=device or frame.device)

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
            angle = math.atan2(math.sin(angle), math.cos(angle))
        return replace(c, x=x, y=y, major=major, minor=minor, angle=angle)
