"""Finger-length calibration: two touches, a hand image (PNG), and per-user profiles."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from fwd.analysis.calibrate import finger_from_image, finger_from_touches
from fwd.analysis.png import decode_png, read_png_intensity
from fwd.analysis.profiles import Profile, load_finger_mm, load_profile, save_profile
from fwd.cli import main
from fwd.errors import AnalysisError, ConfigError
from fwd.model import Contact, DeviceInfo, Frame, Touch
from fwd.record import RecordingHeader, RecordingWriter

PX_PER_MM = 2.0


def hand_image(index_mm: float = 72.0, middle_mm: float = 80.0) -> np.ndarray:
    """A bright hand on dark: palm, four fingers up from y = 112 mm, thumb out to the lower left."""
    rr, cc = np.mgrid[0:420, 0:360] / PX_PER_MM
    img = ((rr - 150.0) / 45.0) ** 2 + ((cc - 90.0) / 42.0) ** 2 <= 1.0
    for col, length in ((62.0, index_mm), (82.0, middle_mm), (102.0, 74.0), (120.0, 58.0)):
        top = 112.0 - length
        img |= (np.abs(cc - col) <= 8.0) & (rr >= top + 8.0) & (rr <= 122.0)
        img |= (rr - (top + 8.0)) ** 2 + (cc - col) ** 2 <= 64.0
    for s in np.linspace(0.0, 1.0, 200):
        img |= (rr - (170.0 - 45.0 * s)) ** 2 + (cc - (55.0 - 40.0 * s)) ** 2 <= 81.0
    return np.where(img, 0.9, 0.1)


def png_bytes(gray: np.ndarray, filter_type: int = 1) -> bytes:
    """A minimal 8-bit greyscale PNG encoder (filter 0 or 1) for the tests."""
    pixels = np.round(gray * 255).astype(np.uint8)
    rows = []
    for row in pixels:
        if filter_type == 1:
            row = np.diff(row.astype(np.int16), prepend=0).astype(np.uint8)
        rows.append(bytes([filter_type]) + row.tobytes())

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", pixels.shape[1], pixels.shape[0], 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"".join(rows))) + chunk(b"IEND", b"")


def test_png_reader_round_trips_grey() -> None:
    gray = np.random.default_rng(0).random((20, 30))
    for filter_type in (0, 1):
        decoded = decode_png(png_bytes(gray, filter_type))
        assert decoded.shape == (20, 30)
        assert np.abs(decoded - gray).max() <= 0.5 / 255 + 1e-9


def test_png_reader_rejects_other_files(tmp_path: Path) -> None:
    path = tmp_path / "x.png"
    path.write_bytes(b"GIF89a....")
    with pytest.raises(AnalysisError, match="not a PNG"):
        read_png_intensity(path)


def test_image_measures_index_and_middle() -> None:
    hand = finger_from_image(hand_image(), 1.0 / PX_PER_MM)
    # index from tip to the index/middle valley, middle from tip to its valleys' midpoint:
    # the valleys sit where the fingers leave the palm, a few mm above y = 112
    assert hand.index_mm == pytest.approx(72.0, rel=0.06)
    assert hand.middle_mm == pytest.approx(80.0, rel=0.08)
    assert hand.finger_mm == pytest.approx(0.5 * (hand.index_mm + hand.middle_mm))
    assert hand.tips[0][1] < 60  # the thumb (far left) comes first
    longer = finger_from_image(hand_image(82.0, 90.0), 1.0 / PX_PER_MM)
    assert longer.finger_mm - hand.finger_mm == pytest.approx(10.0, abs=1.5)


def test_image_without_hand_raises() -> None:
    with pytest.raises(AnalysisError, match="no hand"):
        finger_from_image(np.zeros((50, 50)), 0.5)
    dark = np.zeros((50, 50))
    dark[0, 0] = 0.2
    with pytest.raises(AnalysisError, match="no hand"):
        finger_from_image(dark, 0.5, threshold=0.5)


def test_fist_without_fingers_raises() -> None:
    rr, cc = np.mgrid[0:200, 0:200]
    blob = ((rr - 100) ** 2 + (cc - 100) ** 2 <= 60**2).astype(float)
    with pytest.raises(AnalysisError, match="fingertips"):
        finger_from_image(blob, 0.5, threshold=0.5)


def touch(ident: int, x: float, y: float, t: float) -> Touch:
    return Touch(ident, "d", [Contact(ident, t, x, y), Contact(ident, t + 0.2, x + 1.0, y)])


def test_two_touches_give_the_distance() -> None:
    assert finger_from_touches([touch(2, 100.0, 178.0, 1.0), touch(1, 100.0, 100.0, 0.0)]) == pytest.approx(78.0)
    with pytest.raises(AnalysisError, match="two touches"):
        finger_from_touches([touch(1, 0.0, 0.0, 0.0)])
    with pytest.raises(AnalysisError, match="plausible"):
        finger_from_touches([touch(1, 0.0, 0.0, 0.0), touch(2, 0.0, 5.0, 1.0)])


def test_profiles_round_trip(tmp_path: Path) -> None:
    path = save_profile(Profile("ana", 77.5, "manual"), tmp_path)
    assert path == tmp_path / "ana.json"
    assert load_finger_mm("ana", tmp_path) == 77.5
    assert load_profile("ana", tmp_path).method == "manual"
    with pytest.raises(ConfigError, match="no profile for user 'bo'"):
        load_profile("bo", tmp_path)
    with pytest.raises(ConfigError, match="user name"):
        save_profile(Profile("../etc", 70.0, "manual"), tmp_path)


def test_profile_dir_follows_xdg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert main(["calibrate", "--user", "cy", "--finger-mm", "81"]) == 0
    assert json.loads((tmp_path / "fwd" / "profiles" / "cy.json").read_text())["finger_mm"] == 81.0


def test_calibrate_from_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recording = tmp_path / "taps.fwdrec"
    header = RecordingHeader(driver="sim", device=DeviceInfo(name="t", uri="sim:"))
    with RecordingWriter(recording, header) as writer:
        t = 0.0
        for x, y in ((300.0, 200.0), (300.0, 276.0)):
            for k in range(10):
                writer.write_frame(Frame(t, "t", (Contact(1, t, x + 0.2 * k, y),)))
                t += 0.02
            for _ in range(20):
                writer.write_frame(Frame(t, "t", ()))
                t += 0.02
    assert main(["calibrate", "--user", "dee", str(recording), "--profile-dir", str(tmp_path), "--json"]) == 0
    stored = json.loads(capsys.readouterr().out)
    assert stored["finger_mm"] == pytest.approx(76.0) and stored["method"] == "touch"
    assert load_finger_mm("dee", tmp_path) == pytest.approx(76.0)


def test_calibrate_from_an_image(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    image = tmp_path / "hand.png"
    image.write_bytes(png_bytes(hand_image()))
    assert main(["calibrate", "--user", "eve", "--image", str(image), "--mm-per-pixel", "0.5",
                 "--profile-dir", str(tmp_path)]) == 0
    assert "eve: finger length" in capsys.readouterr().out
    assert 68.0 < load_finger_mm("eve", tmp_path) < 80.0


def test_calibrate_needs_exactly_one_method(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--user", "f", "--profile-dir", str(tmp_path)]) == 1
    assert "exactly one of" in capsys.readouterr().err
    assert main(["calibrate", "--user", "f", "--image", "x.png", "--profile-dir", str(tmp_path)]) == 1
    assert "--mm-per-pixel" in capsys.readouterr().err
