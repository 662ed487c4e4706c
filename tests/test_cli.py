"""The command line: one-line errors, --help everywhere, the JSON shapes, the demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fwd.cli import build_parser, main


def commands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return sorted(action.choices)


@pytest.mark.parametrize("command", commands())
def test_every_command_has_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    assert len(capsys.readouterr().out) > 200


@pytest.mark.parametrize(
    "argv, message",
    [
        (["contacts", "bogus:thing"], "fwd contacts: error: unknown device scheme 'bogus'; known schemes: "),
        (["analyze", "sim:?type=walk&colour=red"], "fwd analyze: error: 'sim:?type=walk&colour=red': unknown parameter 'colour'"),
        (["analyze", "sim:?seed=seven"], "fwd analyze: error: 'sim:?seed=seven': bad value for 'seed'"),
        (["contacts", "replay:/nonexistent/x.fwdrec"], "fwd contacts: error: /nonexistent/x.fwdrec: no such file"),
        (["record", "sim:", "-o", "/tmp/x.fwdrec", "--label", "oops"], "fwd record: error: --label 'oops': expected KEY=VALUE"),
    ],
)
def test_user_mistakes_are_one_line(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message), err


def test_contacts_json_has_exactly_the_documented_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["contacts", "sim:?type=jump_up&seed=2", "--json"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert lines
    keys = {"event", "id", "t", "x", "y", "major", "minor", "angle", "pressure", "device"}
    assert all(set(obj) == keys for obj in lines)
    downs = [o["id"] for o in lines if o["event"] == "down"]
    ups = [o["id"] for o in lines if o["event"] == "up"]
    assert sorted(downs) == sorted(ups) and len(downs) >= 4  # every down has an up
    times = [o["t"] for o in lines]
    assert times == sorted(times)


def test_analyze_json_per_performance(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["analyze", "sim:?type=walk&count=2&seed=4&palm=1", "--json"]) == 0
    perfs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [p["performance"] for p in perfs] == [0, 1]
    for perf in perfs:
        assert {"performance", "t_begin", "t_end", "footprints", "excluded"} <= set(perf)
        assert perf["t_end"] > perf["t_begin"]
        for footprint in perf["footprints"]:
            assert set(footprint) == {"x", "y", "t_down", "t_up", "touches", "merged"}
            assert footprint["merged"] == (len(footprint["touches"]) == 2)
    assert sum(p["excluded"].get("palm", 0) for p in perfs) >= 1


def test_sigterm_ends_a_live_command_with_exit_0() -> None:
    import signal
    import time

    process = subprocess.Popen(
        [sys.executable, "-m", "fwd", "contacts", "sim:?type=walk&count=0&realtime=1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    first = process.stdout.readline()  # it prints as things happen
    assert "down" in first
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=10)
    assert process.returncode == 0 and "Traceback" not in err


def test_demo_writes_every_output(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    result = subprocess.run(
        [sys.executable, "-m", "fwd", "demo", "--out", str(out)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    performed = [s["performed"]["type"] for s in summary]
    assert set(performed) == {"walk", "jog", "run", "sneak", "march", "jump_up", "jump_short", "jump_long"}
    assert all(s["footprints"] >= 2 for s in summary)
    for name in {p.stem for p in out.glob("*.fwdrec")}:
        result_json = json.loads((out / f"{name}.json").read_text())
        for output in result_json["outputs"].values():
            assert (out / output).stat().st_size > 0
    for kind in ("walk", "run", "jump_long"):
        assert kind in result.stdout


def test_analyze_uses_the_users_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--user", "ana", "--finger-mm", "60", "--profile-dir", str(tmp_path)]) == 0
    capsys.readouterr()
    uri = "sim:?type=walk&seed=3&finger_mm=60"
    assert main(["analyze", uri, "--json", "--user", "ana", "--profile-dir", str(tmp_path)]) == 0
    with_profile = json.loads(capsys.readouterr().out.splitlines()[0])
    assert main(["analyze", uri, "--json", "--finger-mm", "120"]) == 0
    doubled = json.loads(capsys.readouterr().out.splitlines()[0])
    # relative distances are in finger lengths: half the finger, twice the value
    ratio = with_profile["features"]["relative_path"][5] / doubled["features"]["relative_path"][5]
    assert ratio == pytest.approx(2.0, rel=1e-9)
    assert main(["analyze", uri, "--user", "bo", "--profile-dir", str(tmp_path)]) == 1
    assert "no profile for user 'bo'" in capsys.readouterr().err


def test_quiet_sources_still_advance_stream_time() -> None:
    from fwd.cli._common import StopFlag, quiet_ticks
    from fwd.drivers.base import Driver
    from fwd.drivers.uri import DeviceURI
    from fwd.model import Contact, DeviceInfo, Frame

    class OneFrameThenSilence(Driver):
        sent = False

        @property
        def info(self) -> DeviceInfo:
            return DeviceInfo("quiet", "quiet:")

        def _read_internal(self, timeout):
            if self.sent:
                return None
            self.sent = True
            return Frame(50.0, "quiet", (Contact(1, 50.0, 1.0, 1.0),))

    items = []
    for item in quiet_ticks(OneFrameThenSilence(DeviceURI.parse("quiet:")), StopFlag(), 0.45):
        items.append(item)
    assert isinstance(items[0], Frame)
    ticks = items[1:]
    assert len(ticks) >= 2 and all(isinstance(t, float) for t in ticks)
    assert 50.0 < ticks[0] < ticks[-1] < 51.0  # stream time, moving on with the host clock
