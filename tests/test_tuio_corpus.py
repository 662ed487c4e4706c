"""Captured datagrams of the TUIO reference servers and python-tuio decode to the touches
their messages describe (expected values written out from each set's decoded.json)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from test_tuio_wire import touches

from fwd.drivers.tuio import TuioDecoder
from fwd.model import Frame

WIDTH, HEIGHT = 1000.0, 500.0  # mm: x_mm = 1000 * x, y_mm = 500 * y
STEP = 1 / 60


def decode_set(corpus: Path, name: str, decoder: TuioDecoder | None = None) -> tuple[list[Frame], TuioDecoder]:
    folder = corpus / "tuio" / "packets" / name
    files = sorted(folder.glob("*.bin"))
    assert files, f"no datagrams in {folder}"
    decoder = decoder or TuioDecoder(WIDTH, HEIGHT)
    frames: list[Frame] = []
    for index, path in enumerate(files):
        frames += decoder.feed(index * STEP, path.read_bytes())
    return frames, decoder


def xs(samples: list[tuple[float, float, float]]) -> list[float]:
    return [round(x, 1) for _, x, _ in samples]


def ys(samples: list[tuple[float, float, float]]) -> set[float]:
    return {round(y, 1) for _, _, y in samples}


def test_tuio11_reference_single_cursor_steps(corpus: Path) -> None:
    frames, decoder = decode_set(corpus, "tuio11_cpp_ref_1cursor_steps")
    samples, order = touches(frames)
    device = "tuio-walk_sender-127-0-0-1"
    assert {d for d, _ in samples} == {device}
    # four sessions (0..3), one after the other, six set messages each
    assert order == ["down0", "up0", "down1", "up1", "down2", "up2", "down3", "up3"]
    assert xs(samples[device, 0]) == [300.0, 310.0, 320.0, 330.0, 340.0, 350.0]
    assert ys(samples[device, 0]) == {225.0}
    assert xs(samples[device, 1]) == [400.0, 410.0, 420.0, 430.0, 440.0, 450.0]
    assert ys(samples[device, 1]) == {275.0}
    assert xs(samples[device, 2]) == [400.0, 410.0, 420.0, 430.0, 440.0, 450.0]
    assert ys(samples[device, 2]) == {225.0}
    assert xs(samples[device, 3]) == [500.0, 510.0, 520.0, 530.0, 540.0, 550.0]
    assert ys(samples[device, 3]) == {275.0}
    # the touch lifts in the bundle whose alive list drops it (0009.bin, 0016.bin, ...)
    ups = [f.t for f in frames if not f.contacts]
    assert ups == pytest.approx([9 * STEP, 16 * STEP, 23 * STEP, 30 * STEP])
    # the 2Dobj startup/shutdown bundles are counted, not decoded; no phantom device
    assert decoder.counters["ignored_profiles"] == 2
    assert decoder.devices == [device]
    assert decoder.counters["late_frames"] == 0


WALK_ORDER = [
    "down0", "down1", "up1", "down2", "up0", "down3", "up2", "down4", "up3", "up4",
]


def assert_two_finger_walk(samples: dict, device: str) -> None:
    s = {i: samples[device, i] for i in range(5)}
    assert [len(s[i]) for i in range(5)] == [15, 3, 15, 15, 12]
    assert xs(s[0])[0] == 500.0 and xs(s[0])[-1] == 444.0 and ys(s[0]) == {240.0}
    assert xs(s[1]) == [550.0, 498.0, 494.0] and ys(s[1]) == {260.0}
    assert xs(s[2])[0] == 650.0 and xs(s[2])[-1] == 594.0 and ys(s[2]) == {260.0}
    assert xs(s[3])[0] == 600.0 and xs(s[3])[-1] == 544.0 and ys(s[3]) == {240.0}
    assert xs(s[4])[0] == 750.0 and xs(s[4])[-1] == 706.0 and ys(s[4]) == {260.0}
    # double stances: three shared frames at each hand-over
    def times(i: int) -> set[float]:
        return {round(t, 6) for t, _, _ in s[i]}

    assert [len(times(a) & times(b)) for a, b in [(0, 1), (0, 2), (2, 3), (3, 4)]] == [3, 3, 3, 3]
    assert not times(1) & times(2) and not times(0) & times(3)


def test_tuio11_reference_two_cursor_walk_with_double_stances(corpus: Path) -> None:
    frames, decoder = decode_set(corpus, "tuio11_cpp_ref_2cursor_walk")
    samples, order = touches(frames)
    assert order == WALK_ORDER
    assert_two_finger_walk(samples, "tuio-walk2_sender-127-0-0-1")
    assert decoder.counters["late_frames"] == 0 and decoder.counters["restarts"] == 0


def test_tuio20_reference_two_pointer_walk(corpus: Path) -> None:
    frames, decoder = decode_set(corpus, "tuio20_cpp_ref_2pointer_walk")
    samples, order = touches(frames)
    device = "tuio2-walk_tuio2"
    assert order == WALK_ORDER
    assert_two_finger_walk(samples, device)
    first = frames[0].contacts[0]
    assert first.pressure == pytest.approx(0.5)
    assert first.major == pytest.approx(first.minor) == pytest.approx(2 * 0.01 * math.sqrt(WIDTH * HEIGHT), rel=1e-6)
    # the closing "frm 0" after frame 48 is 48 frames back: a late frame, not a restart
    assert decoder.counters["late_frames"] == 1
    assert decoder.counters["restarts"] == 0
    # frame times follow the sender's frm time tags (about 60 Hz), not receive times
    times = [f.t for f in frames]
    steps = [b - a for a, b in zip(times, times[1:])]
    assert all(0.014 < step < 0.019 for step in steps)


def test_python_tuio_always_fseq_minus_one_still_times_frames(corpus: Path) -> None:
    frames, decoder = decode_set(corpus, "tuio11_python-tuio_1cursor")
    samples, order = touches(frames)
    device = "tuio-default"
    assert order == ["down0", "up0"]
    assert xs(samples[device, 0]) == [500.0, 510.0, 520.0, 530.0, 540.0, 550.0, 560.0, 570.0, 580.0, 590.0]
    assert ys(samples[device, 0]) == {250.0}
    # every bundle is its own frame at its receive time, so speeds are finite
    # (the reference client prints inf here: packets/interop_python-tuio_to_TuioDump.txt)
    times = [t for t, _, _ in samples[device, 0]]
    assert times == pytest.approx([i * STEP for i in range(10)])
    speeds = [(b[1] - a[1]) / (b[0] - a[0]) for a, b in zip(samples[device, 0], samples[device, 0][1:])]
    assert speeds == pytest.approx([10.0 / STEP] * 9, rel=1e-3)
    assert decoder.counters["ignored_profiles"] == 11  # the empty 2Dobj alive in each bundle


def test_reference_and_python_tuio_sets_are_separate_devices(corpus: Path) -> None:
    decoder = TuioDecoder(WIDTH, HEIGHT)
    frames_a, _ = decode_set(corpus, "tuio11_cpp_ref_2cursor_walk", decoder)
    assert decoder.devices == ["tuio-walk2_sender-127-0-0-1"]
    frames_b, _ = decode_set(corpus, "tuio20_cpp_ref_2pointer_walk", decoder)
    assert decoder.devices == ["tuio-walk2_sender-127-0-0-1", "tuio2-walk_tuio2"]
    assert {f.device for f in frames_b} == {"tuio2-walk_tuio2"}
