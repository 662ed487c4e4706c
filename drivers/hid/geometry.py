"""Logical HID coordinates to table millimetres, with per-device overrides.

The surface size comes from the descriptor's physical extents; a device override can give
the size, logical ranges (firmware that declares 0..4095 and sends 0..32767) and a
libinput-style 3x2 calibration matrix on normalised coordinates. Rotation and flips are
not the decoder's: every driver's frames go through the one orientation stage
(``fwd.drivers.orient``). When neither gives a size, fwd assumes square logical units spanning
:data:`ASSUMED_LONG_SIDE_MM` and says so (``size_source == "assumed"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fwd.drivers.hid.digitizer import Value
from fwd.errors import ConfigError

ASSUMED_LONG_SIDE_MM = 400.0
OVERRIDE_KEYS = frozenset(
    {
        "width_mm",
        "height_mm",
        "x_min",
        "x_max",
        "y_min",
        "y_max",
        "calibration",
        "quirks",
        "release_timeout",
        "scan_time_unit_s",
        "max_contacts",
    }
)


@dataclass(frozen=True, slots=True)
class Geometry:
    x_min: int
    x_max: int
    y_min: int
    y_max: int
    width_mm: float  # along the sensor's own x and y
    height_mm: float
    calibration: tuple[float, float, float, float, float, float] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    size_source: str = "descriptor"

    @property
    def mm_per_unit_x(self) -> float:
        return self.width_mm / max(1, self.x_max - self.x_min)

    @property
    def mm_per_unit_y(self) -> float:
        return self.height_mm / max(1, self.y_max - self.y_min)

    def linear(self) -> tuple[int, float, float, int, float, float] | None:
        """(x_min, mm/unit x, width, y_min, mm/unit y, height) when the map is a plain
        scale (no calibration): the decoder's fast path."""
        if self.calibration != (1.0, 0.0, 0.0, 0.0, 1.0, 0.0):
            return None
        sx = self.width_mm / ((self.x_max - self.x_min) or 1)
        sy = self.height_mm / ((self.y_max - self.y_min) or 1)
        return self.x_min, sx, self.width_mm, self.y_min, sy, self.height_mm

    def normalise(self, lx: int, ly: int) -> tuple[float, float]:
        nx = (lx - self.x_min) / ((self.x_max - self.x_min) or 1)
        ny = (ly - self.y_min) / ((self.y_max - self.y_min) or 1)
        a, b, c, d, e, f = self.calibration
        nx, ny = a * nx + b * ny + c, d * nx + e * ny + f
        # sensors overshoot their declared range by a few units; the table has edges
        return min(1.0, max(0.0, nx)), min(1.0, max(0.0, ny))

    def to_mm(self, lx: int, ly: int) -> tuple[float, float]:
        nx, ny = self.normalise(lx, ly)
        return nx * self.width_mm, ny * self.height_mm


def _number(value: Any, key: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"HID override {key!r} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ConfigError(f"HID override {key!r} must be finite, got {value!r}")
    return number


def check_overrides(overrides: Mapping[str, Any]) -> None:
    unknown = sorted(set(overrides) - OVERRIDE_KEYS)
    if unknown:
        raise ConfigError(f"unknown HID override {unknown[0]!r}; known: {', '.join(sorted(OVERRIDE_KEYS))}")


def build_geometry(x: Value, y: Value, overrides: Mapping[str, Any]) -> Geometry:
    """The geometry of the axes ``x``/``y`` with ``overrides`` applied."""
    check_overrides(overrides)
    x_min = int(_number(overrides.get("x_min", x.logical_min), "x_min"))
    x_max = int(_number(overrides.get("x_max", x.logical_max), "x_max"))
    y_min = int(_number(overrides.get("y_min", y.logical_min), "y_min"))
    y_max = int(_number(overrides.get("y_max", y.logical_max), "y_max"))
    if x_max <= x_min or y_max <= y_min:
        raise ConfigError(f"HID logical ranges are empty: x {x_min}..{x_max}, y {y_min}..{y_max}")
    sensor_w, sensor_h, source = _sensor_size(x, y, x_max - x_min, y_max - y_min)
    width = _number(overrides.get("width_mm", sensor_w), "width_mm")
    height = _number(overrides.get("height_mm", sensor_h), "height_mm")
    if width <= 0 or height <= 0:
        raise ConfigError(f"HID surface size must be positive, got {width} x {height} mm")
    if "width_mm" in overrides or "height_mm" in overrides:
        source = "override"
    matrix = overrides.get("calibration", (1.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    if isinstance(matrix, str):
        matrix = matrix.replace(",", " ").split()
    if len(matrix) != 6:
        raise ConfigError(f"HID override 'calibration' needs 6 numbers, got {matrix!r}")
    calibration = tuple(_number(v, "calibration") for v in matrix)
    return Geometry(
        x_min,
        x_max,
        y_min,
        y_max,
        width,
        height,
        calibration,  # type: ignore[arg-type]
        source,
    )


def _sensor_size(x: Value, y: Value, x_span: int, y_span: int) -> tuple[float, float, str]:
    width, height = x.extent_mm, y.extent_mm
    if width and height:
        return width, height, "descriptor"
    if width:  # assume square logical units for the missing axis
        return width, width * y_span / x_span, "assumed"
    if height:
        return height * x_span / y_span, height, "assumed"
    longest = max(x_span, y_span)
    return ASSUMED_LONG_SIDE_MM * x_span / longest, ASSUMED_LONG_SIDE_MM * y_span / longest, "assumed"
