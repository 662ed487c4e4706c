"""Per-device size, rotation and flips map device coordinates into table coordinates."""

from __future__ import annotations

import math

import pytest

from fwd.errors import DriverError
from fwd.model import Contact, DeviceInfo, Frame
from fwd.service.orient import Orientation, Orienter

INFO = DeviceInfo(name="d", uri="sim:", width_mm=400.0, height_mm=300.0)
CORNERS = {"top_left": (0.0, 0.0), "top_right": (400.0, 0.0), "bottom_left": (0.0, 300.0)}


def mapped(orientation: Orientation, x: float, y: float, angle: float = 0.0) -> tuple[float, float, float]:
    c = Orienter(orientation, INFO).contact(Contact(1, 0.0, x, y, 10.0, 5.0, angle))
    return round(c.x, 9), round(c.y, 9), round(c.angle, 9)


@pytest.mark.parametrize(
    ("rotation", "size", "top_left", "top_right"),
    [
        (0, (400, 300), (0, 0), (400, 0)),
        (90, (300, 400), (300, 0), (300, 400)),  # clockwise: the top edge becomes the right edge
        (180, (400, 300), (400, 300), (0, 300)),
        (270, (300, 400), (0, 400), (0, 0)),
    ],
)
def test_rotation_maps_corners_and_swaps_the_size(
    rotation: int, size: tuple[float, float], top_left: tuple[float, float], top_right: tuple[float, float]
) -> None:
    orientation = Orientation(rotation=rotation)
    orienter = Orienter(orientation, INFO)
    assert (orienter.out_width, orienter.out_height) == size
    assert orienter.info(INFO).width_mm == size[0]
    assert mapped(orientation, *CORNERS["top_left"])[:2] == top_left
    assert mapped(orientation, *CORNERS["top_right"])[:2] == top_right


def test_rotation_turns_the_ellipse_angle() -> None:
    assert mapped(Orientation(rotation=90), 10, 10, 0.0)[2] == round(math.pi / 2, 9)
    assert mapped(Orientation(rotation=270), 10, 10, 0.0)[2] == round(-math.pi / 2, 9)


def test_flips_mirror_positions_and_angles() -> None:
    assert mapped(Orientation(flip_x=True), 100, 50, 0.25) == (300.0, 50.0, round(math.pi - 0.25, 9))
    assert mapped(Orientation(flip_y=True), 100, 50, 0.25) == (100.0, 250.0, -0.25)


def test_size_override_rescales_positions_and_shapes() -> None:
    orienter = Orienter(Orientation(width_mm=800.0, height_mm=900.0), INFO)
    c = orienter.contact(Contact(1, 0.0, 100.0, 100.0, 10.0, 10.0, 0.0))
    assert (c.x, c.y, c.major, c.minor) == (200.0, 300.0, 20.0, 30.0)
    assert (orienter.info(INFO, "table").width_mm, orienter.info(INFO, "table").name) == (800.0, "table")


def test_size_override_on_a_device_of_unknown_size_only_sets_the_size() -> None:
    unknown = DeviceInfo(name="d", uri="tuio:")
    orienter = Orienter(Orientation(width_mm=800.0, height_mm=600.0, rotation=180), unknown)
    c = orienter.contact(Contact(1, 0.0, 100.0, 100.0))
    assert (c.x, c.y) == (700.0, 500.0)
    assert math.isnan(c.angle)


def test_rotation_needs_a_size() -> None:
    with pytest.raises(DriverError, match="set width_mm and height_mm"):
        Orienter(Orientation(rotation=90), DeviceInfo(name="d", uri="tuio:"))


def test_identity_keeps_contacts_and_renames_the_device() -> None:
    frame = Frame(1.0, "old", (Contact(1, 1.0, 5.0, 6.0),))
    out = Orienter(Orientation(), INFO).frame(frame, "new")
    assert out.device == "new" and out.contacts == frame.contacts
