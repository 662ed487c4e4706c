"""What a new user trying the commands runs into: examples that work, numbers that agree,
options that are never silently ignored, units that say what they are."""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path

import pytest

from fwd.cli import main
from fwd.cli.demo import PROGRAMME, demo_recording_name
from fwd.cli.run import print_event
from fwd.model import Contact, DeviceInfo, Frame
from fwd.publish import Publisher
from fwd.record import RecordingHeader, RecordingWriter


def help_text(command: str, capsys) -> str:
    with pytest.raises(SystemExit):
        main([command, "--help"])
    return capsys.readouterr().out


def test_the_replay_example_is_a_file_the_demo_writes(capsys) -> None:
    out = help_text("replay", capsys)
    example = re.search(r"fwd replay (fwd-demo/\S+)", out)
    assert example is not None
    assert example.group(1) == f"fwd-demo/{demo_recording_name(1, *PROGRAMME[0])}"


def test_animate_numbers_performances_as_analyze_does(tmp_path: Path, capsys) -> None:
    source = "sim:?type=walk&count=2&seed=3"
    assert main(["analyze", source, "--json"]) == 0
    analysed = [json.loads(line)["performance"] for line in capsys.readouterr().out.splitlines()]
    out = tmp_path / "walk.json"
    assert main(["animate", source, "-o", str(out), "--json"]) == 0
    animated = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [a["performance"] for a in animated] == analysed == [0, 1]
    assert [Path(a["output"]).name for a in animated] == ["walk.json", "walk-1.json"]
    assert all(Path(a["output"]).is_file() for a in animated)


def test_speed_alone_paces_the_replay() -> None:
    from fwd.cli.replay import replay_uri

    assert replay_uri("r.fwdrec", False, 4.0) == "replay:r.fwdrec?realtime=1&speed=4.0"
    assert replay_uri("r.fwdrec", True, None) == "replay:r.fwdrec?realtime=1&speed=1.0"
    assert replay_uri("r.fwdrec", False, None) == "replay:r.fwdrec"


def test_a_device_of_unknown_size_says_its_positions_are_device_units(capsys) -> None:
    unknown = DeviceInfo(name="evemu", uri="replay:x.events").to_json()
    known = DeviceInfo(name="table", uri="replay:t.fwdrec", width_mm=300.0, height_mm=200.0).to_json()
    print_event("device", "evemu", {"t": 1.0, "state": "open", "info": unknown, "stats": {}, "error": ""}, False)
    print_event("device", "table", {"t": 1.0, "state": "open", "info": known, "stats": {}, "error": ""}, False)
    lines = capsys.readouterr().out.splitlines()
    assert "device units, not mm" in lines[0]
    assert lines[1].endswith("device table: open")


def test_contacts_of_a_device_of_unknown_size_say_so(tmp_path: Path, capsys) -> None:
    events = tmp_path / "touch.events"
    events.write_text("N: panel\nI: 0003 0001 0002 0001\nA: 35 0 1000 0 0 0\nA: 36 0 1000 0 0 0\nA: 39 0 65535 0 0 0\n"
                      "E: 0.000001 0003 0039 0001\nE: 0.000001 0003 0035 0500\nE: 0.000001 0003 0036 0500\n"
                      "E: 0.000001 0000 0000 0000\nE: 0.100000 0003 0039 -1\nE: 0.100000 0000 0000 0000\n")
    assert main(["contacts", str(events)]) == 0
    captured = capsys.readouterr()
    assert "device units, not mm" in captured.err
    assert "x   500.0 y   500.0 units" in captured.out


def test_calibrate_refuses_a_walking_performance(tmp_path: Path, capsys) -> None:
    status = main(["calibrate", "--user", "ana", "sim:?type=walk&count=1&seed=2", "--profile-dir", str(tmp_path)])
    assert status == 1
    err = capsys.readouterr().err
    assert "looks like a performance" in err and "exactly 2" in err
    assert not (tmp_path / "ana.json").exists()


def two_taps(path: Path) -> Path:
    with RecordingWriter(path, RecordingHeader("sim", DeviceInfo(name="t", uri="sim:"))) as writer:
        t = 0.0
        for x, y in ((300.0, 200.0), (300.0, 276.0)):
            for _ in range(10):
                writer.write_frame(Frame(t, "t", (Contact(1, t, x, y),)))
                t += 0.02
            for _ in range(20):
                writer.write_frame(Frame(t, "t", ()))
                t += 0.02
    return path


def test_calibrate_still_takes_two_taps(tmp_path: Path) -> None:
    taps = two_taps(tmp_path / "taps.fwdrec")
    assert main(["calibrate", "--user", "bo", str(taps), "--profile-dir", str(tmp_path)]) == 0


def test_analyze_uses_the_model_named_by_model(tmp_path: Path, capsys) -> None:
    from importlib import resources

    shipped = tmp_path / "shipped.json"
    shipped.write_bytes(resources.files("fwd").joinpath("data/default_model.json").read_bytes())
    source = "sim:?type=jog&count=1&seed=4"
    assert main(["analyze", source, "--json", "--model", str(shipped)]) == 0
    with_model = json.loads(capsys.readouterr().out)
    assert main(["analyze", source, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["probabilities"] == with_model["probabilities"]
    broken = tmp_path / "broken.json"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    assert main(["analyze", source, "--json", "--model", str(broken)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("fwd analyze: error: ") and str(broken) in err and "\n" not in err


def test_run_and_replay_take_a_model(capsys) -> None:
    for command in ("run", "replay"):
        assert "--model FILE" in help_text(command, capsys)


def test_listen_check_prints_a_summary_when_all_is_valid(capsys) -> None:
    publisher = Publisher("tcp://127.0.0.1:*")
    stop = threading.Event()

    def publish() -> None:
        while not stop.is_set():
            publisher.pump(timeout=0.05)
            publisher.publish("hb", "fwd", {"t": time.monotonic(), "uptime": 1.0, "devices": 0})

    sender = threading.Thread(target=publish, daemon=True)
    sender.start()
    try:
        status = main(["listen", publisher.bound_endpoint, "--check", "--json", "--seconds", "1.5"])
    finally:
        stop.set()
        sender.join(timeout=5)
        publisher.close()
    assert status == 0
    summary = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.fullmatch(r"check: \d+ message\(s\), all valid, no seq gaps", summary), summary


def test_the_preview_keeps_its_labels_and_titles_clear() -> None:
    pytest.importorskip("matplotlib")
    import numpy as np

    from fwd.analysis.path import estimate_path
    from fwd.motion.edit import animate_along_path
    from fwd.motion.preview import _pyplot, preview_figure
    from fwd.pipeline import performances_from_source

    (perf,) = [p for p in performances_from_source("sim:?type=walk&path=turn180&count=1&seed=3") if p.footprints]
    path = np.asarray(estimate_path(perf.footprints).points, dtype=float)
    animation = animate_along_path(path, "walk", 75.0, perf.footprints)
    fig = preview_figure(animation, path, perf.footprints, title="a title long enough to span the figure")
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        page = fig.bbox
        labels = [fig._suptitle] + [t for ax in fig.axes for t in (ax.xaxis.label, ax.yaxis.label, ax.title) if t.get_text()]
        for text in labels:  # inside the image: nothing clipped at its edges
            box = text.get_window_extent(renderer)
            assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1, text.get_text()
        top = fig.axes[0]
        numbers = [t for t in top.texts if t.get_text().isdigit()]
        assert len(numbers) == len(perf.footprints)
        # a number by a footprint at the edge is clipped to the plot, never drawn over a title
        assert all(t.get_clip_on() and t.get_clip_box() is not None for t in numbers)
        assert all(t.get_clip_box().bounds == top.bbox.bounds for t in numbers)
    finally:
        _pyplot().close(fig)
