"""The daemon survives what a table meets unattended: a full disk, a malformed recording,
a source faster than the pipeline. Every test asserts what the code decided (counts,
states), never how long something took."""

from __future__ import annotations

import errno
import json
import os
import threading
from pathlib import Path
from typing import Any

import pytest

from fwd import daemon as daemon_module
from fwd.cli.check_config import run as check_config
from fwd.daemon import Daemon
from fwd.drivers.base import Driver
from fwd.drivers.registry import open_driver
from fwd.drivers.uri import DeviceURI
from fwd.errors import ConfigError, FwdError
from fwd.model import Contact, DeviceInfo, Frame
from fwd.record import RecordingReader, RecordingWriter
from fwd.service.config import DeviceSettings, load_settings
from fwd.service.devices import ConfiguredDriver

Event = tuple[str, str, dict[str, Any]]
RECORD = '{"t":0.1,"contacts":[{"id":1,"x":10,"y":10}]}\n'


def no_space() -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class DiskFillsUp(RecordingWriter):
    """A recording whose disk is full after ``room`` records: writes fail, and so does the
    final flush of whatever was buffered (as a real full disk does)."""

    room = 20

    def _write(self, record: dict[str, Any]) -> None:
        if self.records >= self.room:
            raise no_space()
        super()._write(record)

    def close(self) -> None:
        super().close()
        raise no_space()


def run_daemon(factory: Any, uris: list[str]) -> tuple[Daemon, list[Event]]:
    events: list[Event] = []
    daemon = Daemon(uris, None, driver_factory=factory, on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    assert daemon.run(seconds=60) == 0
    return daemon, events


def ends(events: list[Event], device: str) -> list[dict[str, Any]]:
    return [b for k, d, b in events if k == "performance" and d == device and b["state"] == "end"
            and not b.get("discarded")]


def device_messages(events: list[Event], device: str) -> list[dict[str, Any]]:
    return [b for k, d, b in events if k == "device" and d == device]


# -- a full disk while recording ------------------------------------------------------
@pytest.mark.parametrize("room", [20, 10**9], ids=["while-writing", "at-close"])
def test_a_recording_that_cannot_be_written_stops_alone_and_says_why(tmp_path: Path, room: int) -> None:
    writer = type("Full", (DiskFillsUp,), {"room": room})

    def factory(uri: str) -> Driver:
        name = DeviceURI.parse(uri).params["name"]
        recorded = tmp_path if name == "recorded" else None
        return ConfiguredDriver(open_driver(uri), DeviceSettings(uri=uri), recorded, writer=writer)

    uris = [f"sim:?type=walk&count=2&seed={seed}&name={name}" for seed, name in ((1, "recorded"), (2, "other"))]
    daemon, events = run_daemon(factory, uris)
    assert len(ends(events, "recorded")) == 2 and len(ends(events, "other")) == 2  # both devices went on
    problems = [b for b in device_messages(events, "recorded") if "recording stopped" in b["error"]]
    assert len(problems) == 1
    assert "No space left on device" in problems[0]["error"] and problems[0]["stats"]["last_error"]
    assert [b["state"] for b in device_messages(events, "recorded")][-1] == "closed"  # never "lost"
    (path,) = tmp_path.glob("recorded-*.fwdrec")
    with RecordingReader(path) as reader:  # what reached the disk stays readable
        records = list(reader.records())
    frames = daemon.slots["recorded"].driver.stats.frames
    assert len(records) == (frames if room > frames else room - 1)  # the header was the first record


def test_a_recording_that_cannot_start_leaves_the_device_running(tmp_path: Path) -> None:
    blocked = tmp_path / "file-not-folder"
    blocked.write_text("")
    uri = "sim:?type=walk&count=1&seed=1&name=walker"
    factory = lambda u: ConfiguredDriver(open_driver(u), DeviceSettings(uri=u), blocked / "recordings")  # noqa: E731
    _, events = run_daemon(factory, [uri])
    assert len(ends(events, "walker")) == 1
    (problem,) = [b["error"] for b in device_messages(events, "walker") if b["error"]]
    assert problem.startswith(f"recording stopped: {blocked / 'recordings'}: ")


# -- a malformed recording header -----------------------------------------------------
@pytest.mark.parametrize("width", [[1], "wide"])
def test_a_malformed_replay_header_fails_that_device_alone(tmp_path: Path, width: Any) -> None:
    bad = tmp_path / "bad.fwdrec"
    header = {"fwdrec": 1, "driver": "sim", "device": {"name": "bad", "uri": "sim:", "width_mm": width}}
    bad.write_text(json.dumps(header) + "\n" + RECORD)
    _, events = run_daemon(open_driver, [f"replay:{bad}", "sim:?type=walk&count=1&seed=1&name=good"])
    assert len(ends(events, "good")) == 1
    failed = [b for k, d, b in events if k == "device" and b["state"] == "failed"]
    assert len(failed) == 1 and f"{bad}:1: bad header: device.width_mm must be a number" in failed[0]["error"]


class BadInfo(Driver):
    """A driver that opens and then describes itself with nonsense (a driver bug)."""

    scheme = "badinfo"

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("bad", "badinfo:", width_mm="wide")  # type: ignore[arg-type]

    @property
    def device_id(self) -> str:
        return "bad"

    def _read_internal(self, timeout: float | None) -> Frame | None:
        return None


def test_a_driver_with_an_unusable_description_fails_alone() -> None:
    factory = lambda u: BadInfo(DeviceURI.parse(u)) if u.startswith("badinfo") else open_driver(u)  # noqa: E731
    _, events = run_daemon(factory, ["badinfo:", "sim:?type=walk&count=1&seed=1&name=good"])
    assert len(ends(events, "good")) == 1
    (failed,) = [b for b in device_messages(events, "bad") if b["state"] == "failed"]
    assert "unusable device description: TypeError" in failed["error"]


def test_check_config_rejects_a_replay_whose_header_would_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.fwdrec"
    bad.write_text(json.dumps({"fwdrec": 1, "device": {"name": "bad", "uri": "x", "width_mm": "wide"}}) + "\n" + RECORD)
    config = tmp_path / "fwd.toml"
    config.write_text(f'[[devices]]\nuri = "replay:{bad}"\n')
    with pytest.raises(ConfigError, match=r"fwd\.toml:2: devices\[0\]\.uri: .*bad\.fwdrec:1: bad header: device\.width_mm"):
        load_settings(config)
    config.write_text(f'[[devices]]\nuri = "replay:{tmp_path / "later.fwdrec"}"\n')  # not there yet: run time's
    assert load_settings(config).devices[0].uri.endswith("later.fwdrec")


# -- a source faster than the pipeline ------------------------------------------------
class Firehose(Driver):
    """A live source that makes ``total`` frames as fast as it can, then ends."""

    scheme = "firehose"

    def __init__(self, uri: DeviceURI, total: int) -> None:
        super().__init__(uri)
        self.total = total
        self.made = 0
        self.finished = threading.Event()

    @property
    def info(self) -> DeviceInfo:
        return DeviceInfo("hose", "firehose:", width_mm=300.0, height_mm=200.0)

    @property
    def device_id(self) -> str:
        return "hose"

    @property
    def exhausted(self) -> bool:
        return self.made >= self.total

    def _read_internal(self, timeout: float | None) -> Frame | None:
        self.made += 1
        t = self.made / 1000
        if self.made == self.total:
            self.finished.set()
        return Frame(t, "hose", (Contact(1, t, 100.0 + self.made % 50, 100.0),))


class Clock:
    """Host time that moves only by ``tick`` per reading (the step's budget is on it)."""

    def __init__(self, tick: float = 0.0) -> None:
        self.now, self.tick = 1000.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


def burst(total: int, clock: Clock) -> tuple[Firehose, Daemon, list[Event]]:
    """A daemon whose live source has sent its whole burst before the loop took anything."""
    hose = Firehose(DeviceURI.parse("firehose:"), total)
    events: list[Event] = []
    daemon = Daemon(["firehose:"], None, driver_factory=lambda u: hose, clock=clock,
                    on_event=lambda k, d, b: events.append((k, d, b)))
    daemon.start()
    assert hose.finished.wait(60)
    daemon.slots["hose"].thread.join(10)
    return hose, daemon, events


def test_a_live_source_faster_than_the_pipeline_loses_counted_frames_and_steps_stay_bounded() -> None:
    hose, daemon, events = burst(3000, Clock())
    assert hose.stats.drops == 3000 - daemon_module.DEVICE_BACKLOG  # every frame it could not queue is counted
    daemon.step(0)
    # one step, bounded work: the device's "open" and then frames up to the bound
    assert daemon.frames == daemon_module.STEP_MESSAGES - 1 and daemon.busy_steps == 1
    daemon.run(seconds=60)
    assert daemon.frames == daemon_module.DEVICE_BACKLOG
    closed = device_messages(events, "hose")[-1]
    assert closed["state"] == "closed" and closed["stats"]["drops"] == hose.stats.drops  # published


def test_a_source_that_can_wait_is_slowed_down_and_loses_nothing() -> None:
    daemon = Daemon(["sim:?type=walk&count=0&realtime=0&name=fast"], None)
    daemon.start()
    for _ in range(20):
        daemon.step(0.05)  # returns: the old loop drained an inbox that is never empty
    driver = daemon.slots["fast"].driver
    daemon.stop()
    daemon.shutdown()
    assert driver.stats.drops == 0 and daemon.frames == driver.stats.frames
    assert daemon.frames <= 20 * daemon_module.STEP_MESSAGES


def test_a_step_stops_when_its_time_budget_is_spent() -> None:
    _, daemon, _ = burst(100, Clock(tick=daemon_module.STEP_BUDGET_S))  # every message takes the budget
    daemon.step(0)
    assert (daemon.frames, daemon.busy_steps) == (0, 1)  # the device's "open" alone
    daemon.step(0)
    assert (daemon.frames, daemon.busy_steps) == (1, 2)
