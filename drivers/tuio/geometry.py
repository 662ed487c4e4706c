"""Normalised TUIO coordinates (0..1, origin top-left, y down) to table millimetres."""

from __future__ import annotations

import math
from dataclasses import dataclass

NAN = math.nan


@dataclass(frozen=True, slots=True)
class Ellipse:
    """Full axis lengths in mm; angle of the major axis from +x toward +y, in [0, pi)."""

    major: float = NAN
    minor: float = NAN
    angle: float = NAN


NO_SHAPE = Ellipse()


@dataclass(frozen=True, slots=True)
class TableGeometry:
    """The table's size, and whether its axes run against TUIO's: a normalised point (in
    0..1) is ``(1 - x if flip_x else x) * width_mm`` across (the source stream converts
    its samples so), and alike down."""

    width_mm: float
    height_mm: float
    flip_x: bool = False
    flip_y: bool = False

    def __post_init__(self) -> None:
        for name in ("width_mm", "height_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of millimetres, got {value!r}")

    def box(self, width: float, height: float, angle: float) -> Ellipse:
        """A rotated normalised box (TUIO 2Dblb / tuio2 bnd) as an ellipse in mm.

        Each box axis is scaled per table axis, so a non-square table stretches it the way
        it stretches positions; the longer scaled axis becomes the major axis.
        """
        if not (_usable(width) and _usable(height)):
            return NO_SHAPE
        if not math.isfinite(angle):
            angle = 0.0
        sx = -self.width_mm if self.flip_x else self.width_mm
        sy = -self.height_mm if self.flip_y else self.height_mm
        cos_a, sin_a = math.cos(angle), math.sin(angle)
        along = (width * cos_a * sx, width * sin_a * sy)
        across = (-height * sin_a * sx, height * cos_a * sy)
        len_along, len_across = math.hypot(*along), math.hypot(*across)
        major_vector = along if len_along >= len_across else across
        orientation = math.atan2(major_vector[1], major_vector[0]) % math.pi
        return Ellipse(max(len_along, len_across), min(len_along, len_across), orientation)

    def circle(self, radius: float) -> Ellipse:
        """A normalised radius (tuio2 ptr) as a circle; scaled by the mean table side."""
        if not _usable(radius):
            return NO_SHAPE
        diameter = 2.0 * radius * math.sqrt(self.width_mm * self.height_mm)
        return Ellipse(diameter, diameter, NAN)


def in_unit_range(value: float) -> bool:
    return 0.0 <= value <= 1.0


def clamp_unit(value: float) -> float:
    return min(1.0, max(0.0, value))


def _usable(length: float) -> bool:
    return math.isfinite(length) and length > 0.0
