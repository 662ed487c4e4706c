"""`fwd diag` on the real hid-recorder recordings reports what INDEX.json knows of them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from fwd.cli import main
from fwd.cli.diag import diagnose
from fwd.drivers.registry import open_driver


@pytest.fixture(scope="module")
def index(corpus: Path) -> list[dict[str, Any]]:
    pytest.importorskip("fwd.drivers.hid.decoder")
    return json.loads((corpus / "hid" / "recordings" / "INDEX.json").read_text())


@pytest.fixture(scope="module")
def diagnosed(corpus: Path, index: list[dict[str, Any]]) -> dict[str, Any]:
    recordings = corpus / "hid" / "recordings"
    return {e["file"]: diagnose(open_driver(f"replay:{recordings / e['file']}"), None)[1] for e in index}


def test_scan_time_wraps_match_the_index_on_every_recording(index: list[dict[str, Any]], diagnosed: dict[str, Any]) -> None:
    assert len(index) == 70
    found = {e["file"]: diagnosed[e["file"]].decoder["scan_time_wraps"] for e in index}
    assert found == {e["file"]: e["scan_time_wraps"] for e in index}
    assert sum(found.values()) > 100  # advanced-silicon_2149_231c alone wraps 122 times


def test_hybrid_frames_match_the_index(index: list[dict[str, Any]], diagnosed: dict[str, Any]) -> None:
    for entry in index:
        facts = diagnosed[entry["file"]].decoder
        first_reports = entry["reports_with_cc_gt_slots"]
        assert (facts["hybrid_frames"] > 0) == (first_reports > 0), entry["file"]
        if entry["reports_with_cc_zero_and_tips"]:
            # classic hybrid mode: the first report carries the count, the rest carry 0
            assert facts["hybrid_frames"] == first_reports, entry["file"]
        else:
            # every report of the frame repeats the count: the index counts each report
            assert facts["hybrid_frames"] <= first_reports <= 3 * facts["hybrid_frames"], entry["file"]


def test_reports_and_duration_match(index: list[dict[str, Any]], diagnosed: dict[str, Any]) -> None:
    for entry in index:
        report = diagnosed[entry["file"]]
        assert report.reports == entry["events"], entry["file"]
        assert report.parse_errors.get("report", 0) <= entry["undecoded"], entry["file"]


def test_diag_command_on_a_hybrid_device(corpus: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = corpus / "hid" / "recordings" / "multitouch" / "win8" / "advanced-silicon_2149_231c.hid"
    plot = tmp_path / "plot.png"
    main(["diag", f"replay:{path}", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert "device: " in out and "2149:231c" in out
    assert "scan_time_wraps: 122" in out
    assert "hybrid_frames: 1083" in out
    assert plot.stat().st_size > 10_000
