"""The orientation stage: size, rotation and flips map device coordinates into table coordinates,
the same from a URI as from the configuration."""

from __future__ import annotations

import math

import pytest

from driver_contract import DriverContract
from fwd.drivers.base import Driver
from fwd.drivers.uri import DeviceURI
from fwd.errors import DriverError
from fwd.model import Contact, DeviceInfo, Frame
from fwd.drivers.orient import Orientation, Orienter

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
    # an axis: its angle stays in [0, pi) (a quarter turn either way is the same axis)
    assert mapped(Orientation(rotation=270), 10, 10, 0.0)[2] == round(math.pi / 2, 9)
    assert mapped(Orientation(rotation=180), 10, 10, 0.5)[2] == 0.5


def test_flips_mirror_positions_and_angles() -> None:
    assert mapped(Orientation(flip_x=True), 100, 50, 0.25) == (300.0, 50.0, round(math.pi - 0.25, 9))
    assert mapped(Orientation(flip_y=True), 100, 50, 0.25) == (100.0, 250.0, round(math.pi - 0.25, 9))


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


class _Frames(Driver):
    """Gives the frames it was made with, then none."""

    scheme = "frames"

    def __init__(self, *frames: Frame) -> None:
        super().__init__(DeviceURI.parse("sim:"))
        self._frames = list(frames)

    @property
    def info(self) -> DeviceInfo:
        return INFO

    def _read_internal(self, timeout: float | None) -> Frame | None:
        return self._frames.pop(0) if self._frames else None


def test_an_unturned_device_passes_its_frames_as_they_are() -> None:
    from fwd.drivers.orient import OrientedDriver
    from fwd.service.config import DeviceSettings
    from fwd.service.devices import ConfiguredDriver

    # an angle outside [0, pi): a turn would fold it, and no turn touches it
    contact = Contact(1, 1.0, 5.0, 6.0, 10.0, 5.0, 4.0)
    frame = Frame(1.0, "d", (contact,))
    assert OrientedDriver(_Frames(frame), Orientation()).open().read(0) is frame
    assert ConfiguredDriver(_Frames(frame), DeviceSettings(uri="sim:")).open().read(0) is frame
    renamed = ConfiguredDriver(_Frames(frame), DeviceSettings(uri="sim:", name="table")).open().read(0)
    assert renamed is not None and renamed.device == "table" and renamed.contacts[0] is contact
    turned = ConfiguredDriver(_Frames(frame), DeviceSettings(uri="sim:", flip_x=True)).open().read(0)
    assert turned is not None and turned.device == "d"
    assert (turned.contacts[0].x, turned.contacts[0].angle) == (395.0, pytest.approx((math.pi - 4.0) % math.pi))


def _contacts(driver) -> list[tuple[float, float, float, float]]:
    out = []
    with driver:
        while (frame := driver.read(None)) is not None:
            out += [tuple(round(v, 6) if math.isfinite(v) else None for v in (c.x, c.y, c.angle, c.major))
                    for c in frame.contacts]
    return out


@pytest.mark.parametrize("recording", [
    "hid/recordings/multitouch/win7/3m_0596_0506.hid",  # ellipses: width and height, so angles 0 or pi/2
    "hid/recordings/multitouch/win8/elan_04f3_0125.hid",
])
def test_a_uri_and_the_configuration_orient_alike(recording: str, corpus) -> None:
    from fwd.drivers.registry import open_driver
    from fwd.service.config import DeviceSettings
    from fwd.service.devices import configured_driver_factory

    path = corpus / recording
    by_uri = _contacts(open_driver(f"replay:{path}?rotation=90&flip_x=1"))
    settings = DeviceSettings(uri=f"replay:{path}", rotation=90, flip_x=True)
    by_config = _contacts(configured_driver_factory((settings,), None)(settings.uri))
    plain = _contacts(open_driver(f"replay:{path}"))
    assert by_uri == by_config and len(by_uri) == len(plain) > 100
    assert by_uri != plain
    info = open_driver(f"replay:{path}").open().info
    width, height = info.width_mm, info.height_mm
    for (x, y, angle, _), (px, py, pangle, _) in zip(by_uri, plain, strict=True):
        # a quarter turn clockwise (x' = h - y, y' = x), then mirrored across the new width (h)
        assert (x, y) == (pytest.approx(py, abs=1e-5), pytest.approx(px, abs=1e-5))
        if pangle is not None:
            assert 0.0 <= angle < math.pi
            assert angle == pytest.approx((math.pi - (pangle + math.pi / 2)) % math.pi, abs=1e-5)
    assert (open_driver(f"replay:{path}?rotation=90").open().info.width_mm, width) == (height, width)


def test_hid_drivers_leave_orientation_to_the_stage() -> None:
    from fwd.drivers.hid.hidraw import HidrawDriver
    from fwd.drivers.uri import DeviceURI
    from fwd.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match="unknown parameter 'rotation'"):
        HidrawDriver(DeviceURI.parse("hidraw:/dev/hidraw0?rotation=90"))


def test_a_recording_of_an_oriented_source_replays_oriented(corpus, tmp_path) -> None:
    from fwd.cli import main
    from fwd.drivers.registry import open_driver

    source = corpus / "hid/recordings/multitouch/win7/3m_0596_0506.hid"  # raw reports, re-decoded on replay
    out = tmp_path / "turned.fwdrec"
    assert main(["record", f"replay:{source}?rotation=270&flip_y=1", "-o", str(out)]) == 0
    assert _contacts(open_driver(f"replay:{out}")) == _contacts(open_driver(f"replay:{source}?rotation=270&flip_y=1"))


class TestOrientedReplayContract(DriverContract):

    @pytest.fixture(autouse=True)
    def _corpus(self, corpus) -> None:
        type(self).corpus_path = corpus

    def make_driver(self):
        from fwd.drivers.registry import open_driver

        path = self.corpus_path / "hid/recordings/multitouch/win7/3m_0596_0506.hid"
        return open_driver(f"replay:{path}?rotation=90&flip_x=1", clock=self.clock)
