"""``fwd describe`` and ``fwd devices`` against corpus descriptors and a fake sysfs tree."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fwd.cli import main
from fwd.drivers.hid.hidrecorder import read_hid_recording

RECORDINGS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
ELAN = RECORDINGS / "multitouch/win8/elan_04f3_0125.hid"


@pytest.fixture(scope="module")
def oracle(corpus: Path) -> dict[str, dict]:
    devices = json.loads((corpus / "hid" / "parsed_summary.json").read_text())["devices"]
    return {d["source_path"].removeprefix("events/"): d for d in devices}


def test_describe_json_of_a_hid_file_matches_the_oracle(oracle: dict, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(ELAN), "--json"]) == 0
    ours = json.loads(capsys.readouterr().out)
    theirs = oracle["multitouch/win8/elan_04f3_0125.hid"]
    for key in ("input_report_ids", "feature_report_ids", "output_report_ids", "contact_count_max_feature",
                "input_mode_feature", "win8_certification_blob"):
        assert ours[key] == theirs[key], key
    assert ours["touch_reports"][0]["x"]["physical_extent_mm"] == theirs["touch_reports"][0]["x"]["physical_extent_mm"]
    assert ours["touch_reports"][0]["contact_collections"] == 10
    assert (ours["vendor_id"], ours["product_id"]) == (0x04F3, 0x0125)


def test_describe_accepts_hex_text_and_hex_files(corpus: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    descriptor = read_hid_recording(ELAN)[0].descriptor
    hex_text = " ".join(f"{b:02x}" for b in descriptor)
    hex_file = tmp_path / "elan.txt"
    hex_file.write_text("\n".join(hex_text[i : i + 48] for i in range(0, len(hex_text), 48)))
    assert main(["describe", hex_text, "--json"]) == 0
    from_text = json.loads(capsys.readouterr().out)
    assert main(["describe", str(hex_file), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert from_text["touch_reports"] == from_file["touch_reports"]
    assert from_text["size"] == len(descriptor)


def test_describe_datasheet_reads_like_one(corpus: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", str(ELAN)]) == 0
    text = capsys.readouterr().out
    assert "ELAN Touchscreen" in text
    assert "344.0 x 193.0 mm" in text
    assert "up to 10 contacts, 10 per report" in text
    assert "Scan Time: 32 bit" in text
    assert "hid-multitouch class WIN_8" in text


def test_describe_bad_input_is_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["describe", "05 0d zz"]) == 1
    assert "not hex" in capsys.readouterr().err
    assert main(["describe", "c0"]) == 1
    assert "end collection" in capsys.readouterr().err
    assert main(["describe", str(tmp_path / "missing.hid")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_devices_lists_a_fake_sysfs_tree(corpus: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recorded = read_hid_recording(ELAN)[0]
    device = tmp_path / "sys" / "class" / "hidraw" / "hidraw2" / "device"
    device.mkdir(parents=True)
    (device / "report_descriptor").write_bytes(recorded.descriptor)
    (device / "uevent").write_text("HID_ID=0003:000004F3:00000125\nHID_NAME=ELAN Touchscreen\n")
    assert main(["devices", "--root", str(tmp_path), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert len(listed) == 1
    entry = listed[0]
    assert entry["uri"] == "hidraw:/dev/hidraw2" and entry["node"] == "/dev/hidraw2"
    assert (entry["vendor_id"], entry["product_id"], entry["max_contacts"]) == (0x04F3, 0x0125, 10)
    assert entry["width_mm"] == pytest.approx(344.0) and entry["height_mm"] == pytest.approx(193.0)
    assert "hidraw" in entry["backends"]
    assert main(["devices", "--root", str(tmp_path)]) == 0
    assert "ELAN Touchscreen" in capsys.readouterr().out


def test_devices_with_nothing_present_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["devices", "--root", str(tmp_path)]) == 0
    assert "no touch digitizer found" in capsys.readouterr().out
