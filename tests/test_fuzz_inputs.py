"""Seeded fuzz suites over every input fwd reads: HID descriptors and reports, .hid files,
.fwdrec recordings, evemu files, OSC (TUIO) datagrams and the TOML configuration.

Each mutates valid input with the mutators of fuzzing.py (byte flips, truncation, huge
numbers, bytes that are not UTF-8, spliced pieces, values of the wrong JSON type) and runs
it through the public API. The rule: an input is accepted or raises fwd's typed errors
(FwdError) — 0 untyped exceptions.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

from fuzzing import Outcomes, mutate_bytes, mutate_json_line
from test_bad_input import DESCRIPTOR, EVEMU_HEAD, hid_file
from test_tuio_wire import tuio1_frame

from fwd.drivers.evdev.decoder import EVENT
from fwd.drivers.hid.datasheet import datasheet
from fwd.drivers.hid.decoder import make_hid_decoder
from fwd.drivers.hid.descriptor import ReportDescriptor
from fwd.drivers.hid.hidrecorder import read_hid_recording
from fwd.drivers.hid.summary import summarize
from fwd.drivers.registry import open_driver
from fwd.drivers.tuio import TuioDecoder
from fwd.model import DeviceInfo
from fwd.pipeline import Pipeline
from fwd.service.config import load_settings, parse_settings

SEED = 20260612
ROOT = Path(__file__).resolve().parent.parent
INFO = DeviceInfo(name="fuzz", uri="replay:fuzz", bus="usb", vendor_id=0x1234, product_id=0x5678)
REPORT = bytes([3, 1, 1, 0, 8, 0, 8, 1, 2, 0, 9, 0, 9, 5, 0, 2])  # two fingers, scan time, count


def replay_all(path: Path, strict: bool = True) -> int:
    """Every frame of the recording through the driver and the pipeline."""
    pipeline = Pipeline()
    frames = 0
    with open_driver(f"replay:{path}?strict={int(strict)}") as driver:
        pipeline.set_area(driver.info.width_mm, driver.info.height_mm)
        while (frame := driver.read(None)) is not None:
            pipeline.feed(frame)
            frames += 1
    pipeline.flush()
    return frames


def fwdrec_sources() -> list[list[str]]:
    device = {"name": "fuzz", "width_mm": 300, "height_mm": 200}
    frames = [json.dumps({"fwdrec": 1, "driver": "sim", "device": device, "labels": {"type": "walk", "finger_mm": 75}})]
    frames += [json.dumps({"t": 0.02 * i, "contacts": [{"id": 1, "x": 10.0 + i, "y": 20.0, "major": 9.0, "minor": 7.0,
                                                        "angle": 0.1, "pressure": None}]}) for i in range(12)]
    hid = [json.dumps({"fwdrec": 1, "driver": "hidraw", "device": device, "hid_descriptor": DESCRIPTOR.hex()})]
    hid += [json.dumps({"t": 0.01 * i, "hid": bytes([3, 1, 1, i, 8, 0, 8, 0, 0, 0, 0, 0, 0, i, 0, 1]).hex()})
            for i in range(10)]
    osc = [json.dumps({"fwdrec": 1, "driver": "tuio", "device": device, "decoder": {"width_mm": 300, "height_mm": 200}})]
    osc += [json.dumps({"t": 0.02 * i, "osc": tuio1_frame(i + 1, {1: (0.1 + 0.01 * i, 0.5)}, source="t").hex()})
            for i in range(10)]
    evdev = [json.dumps({"fwdrec": 1, "driver": "evdev", "device": device,
                         "decoder": {"absinfo": {"53": [0, 1000, 10], "54": [0, 1000, 10], "57": [0, 65535, 0]}}})]
    for i in range(8):
        for ty, code, value in ((3, 57, 1 if i < 7 else -1), (3, 53, 100 + 10 * i), (3, 54, 200), (0, 0, 0)):
            evdev.append(json.dumps({"t": 0.01 * i, "evdev": EVENT.pack(ty, code, value).hex()}))
    return [frames, hid, osc, evdev]


def test_damaged_fwdrec_recordings(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    sources = fwdrec_sources()
    outcomes = Outcomes()
    trials = 240
    for trial in range(trials):
        lines = list(rng.choice(sources))
        for _ in range(rng.randint(1, 3)):
            index = 0 if rng.random() < 0.3 else rng.randrange(len(lines))
            lines[index] = mutate_json_line(lines[index], rng)
        path = tmp_path / f"t{trial}.fwdrec"
        path.write_bytes("\n".join(lines).encode("utf-8", "surrogateescape") + b"\n")
        outcomes.run(trial, lambda: replay_all(path, strict=trial % 2 == 0))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0  # the mutators reach both outcomes


def test_damaged_hid_recorder_files(tmp_path: Path) -> None:
    rng = random.Random(SEED + 1)
    good = hid_file(12).encode()
    outcomes = Outcomes()
    trials = 200
    for trial in range(trials):
        path = tmp_path / f"t{trial}.hid"
        path.write_bytes(mutate_bytes(good, rng, rounds=3))
        outcomes.run(trial, lambda: (read_hid_recording(path), replay_all(path)))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0


def test_damaged_evemu_files(tmp_path: Path) -> None:
    rng = random.Random(SEED + 2)
    events = "".join(f"E: 0.{i:06d} 0003 0039 {1 if i < 7 else -1}\nE: 0.{i:06d} 0003 0035 {100 + i}\n"
                     f"E: 0.{i:06d} 0003 0036 200\nE: 0.{i:06d} 0000 0000 0000\n" for i in range(8))
    good = (EVEMU_HEAD + events).encode()
    outcomes = Outcomes()
    trials = 200
    for trial in range(trials):
        path = tmp_path / f"t{trial}.events"
        path.write_bytes(mutate_bytes(good, rng, rounds=3))
        outcomes.run(trial, lambda: replay_all(path))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0


def test_mutated_hid_descriptors() -> None:
    rng = random.Random(SEED + 3)
    outcomes = Outcomes()
    trials = 300

    def exercise(descriptor: bytes) -> None:
        parsed = ReportDescriptor.parse(descriptor)
        summarize(parsed)
        datasheet(descriptor, name="fuzz")
        decoder = make_hid_decoder(descriptor, INFO, "fuzz")
        for i in range(4):
            decoder.feed(0.01 * i, mutate_bytes(REPORT, rng))

    for trial in range(trials):
        outcomes.run(trial, lambda: exercise(mutate_bytes(DESCRIPTOR, rng, rounds=3)))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0


def test_mutated_hid_reports() -> None:
    rng = random.Random(SEED + 4)
    decoder = make_hid_decoder(DESCRIPTOR, INFO, "fuzz")
    outcomes = Outcomes()
    trials = 2000
    for trial in range(trials):
        outcomes.run(trial, lambda: decoder.feed(0.001 * trial, mutate_bytes(REPORT, rng, rounds=3)))
    outcomes.check(trials)
    # the decoder still decodes after all that
    assert decoder.feed(10.0, REPORT) is not None


def test_mutated_osc_datagrams() -> None:
    rng = random.Random(SEED + 5)
    good = [tuio1_frame(i + 1, {1: (0.2, 0.3), 2: (0.6, 0.7)}, source="fuzz@127.0.0.1") for i in range(4)]
    decoder = TuioDecoder(300.0, 200.0)
    outcomes = Outcomes()
    trials = 2000
    for trial in range(trials):
        outcomes.run(trial, lambda: decoder.feed(0.001 * trial, mutate_bytes(rng.choice(good), rng, rounds=3)))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0


def test_mutated_toml_configurations(tmp_path: Path) -> None:
    rng = random.Random(SEED + 6)
    good = (ROOT / "systemd" / "fwd.toml").read_bytes()
    outcomes = Outcomes()
    trials = 300
    for trial in range(trials):
        damaged = mutate_bytes(good, rng, rounds=3)
        if trial % 3:
            path = tmp_path / f"t{trial}.toml"
            path.write_bytes(damaged)
            outcomes.run(trial, lambda: load_settings(path))
        else:
            outcomes.run(trial, lambda: parse_settings(damaged.decode("utf-8", "replace"), "fuzz.toml"))
    outcomes.check(trials)
    assert outcomes.accepted > 0 and outcomes.typed > 0
