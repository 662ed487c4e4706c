"""Bad input files give one clear line naming file and line, exit 1 — never a traceback.

Every case is a file a careless or hostile user could hand to fwd. Each command that reads
recordings is run on it in-process; what it printed and logged must hold exactly one error
line, naming the file (and the line where there is one), and no Python exception text.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import pytest

from fwd.cli import main
from fwd.daemon import Daemon
from fwd.drivers.hid.descriptor import parse_hex
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, event_line, format_hid_recording, read_hid_recording
from fwd.model import DeviceInfo

RECORD = '{"t":0.1,"contacts":[{"id":1,"x":10,"y":10}]}'
EVDEV_RECORD = '{"t":0.1,"evdev":"0300350001000000"}'
OSC_RECORD = '{"t":0.1,"osc":"2f7475696f2f32446375720000000000"}'
# a two-finger touch screen (report 3: tip, id, X, Y per finger, scan time, count)
DESCRIPTOR = parse_hex(
    "05 0d 09 04 a1 01 85 03"
    " 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03 09 51 75 08 95 01 26 ff 00 81 02"
    " 05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02 46 8a 03 09 31 81 02 c0"
    " 05 0d 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03 09 51 75 08 95 01 26 ff 00 81 02"
    " 05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02 46 8a 03 09 31 81 02 c0"
    " 05 0d 09 56 27 ff ff 00 00 75 10 95 01 81 02 09 54 25 7f 95 01 75 08 81 02 85 05 09 55 25 0a b1 02 c0"
)
EVEMU_HEAD = "N: table\nI: 0003 0001 0002 0001\nA: 35 0 1000 0 0 10\nA: 36 0 1000 0 0 10\nA: 39 0 65535 0 0 0\n"
PYTHON_ERROR = re.compile(r"Traceback|\b[A-Z]\w*Error\b(?!:? *$)|__init__\(\)|\[Errno \d+\]|codec can't")


def header(**fields: object) -> str:
    data: dict[str, object] = {"fwdrec": 1, "driver": "test",
                               "device": {"name": "table", "width_mm": 300, "height_mm": 200}}
    data.update(fields)
    return json.dumps(data)


def fwdrec(*lines: str) -> bytes:
    return ("\n".join(lines) + "\n").encode()


#: name -> (file contents or None for a directory, the error that must be named)
CASES: dict[str, tuple[bytes | None, str]] = {
    "device_a_number.fwdrec": (fwdrec(header(device=5), RECORD), r":1: .*device must be an object"),
    "header_not_utf8.fwdrec": (fwdrec(header()[:-1] + ',"x":"\x80"}', RECORD).replace(b"\xc2\x80", b"\x80"),
                               r":1: .*not UTF-8"),
    "record_not_utf8.fwdrec": (fwdrec(header(), RECORD[:-1] + ',"z":"\xff"}', RECORD).replace(b"\xc3\xbf", b"\xff"),
                               r":2: .*not UTF-8"),
    "name_a_number.fwdrec": (fwdrec(header(device={"name": 5, "uri": "u"}), RECORD), r":1: .*device\.name"),
    "unknown_decoder_key.fwdrec": (fwdrec(header(decoder={"x": 1}), OSC_RECORD), r":1: .*'decoder\.x'"),
    "decoder_width_null.fwdrec": (fwdrec(header(device={"name": "t"}, decoder={"width_mm": None}), OSC_RECORD),
                                  r":1: .*decoder\.width_mm"),
    "tuio_without_size.fwdrec": (fwdrec(header(device={"name": "t"}), OSC_RECORD), r":1: .*table size"),
    "absinfo_a_number.fwdrec": (fwdrec(header(decoder={"absinfo": 1.5}), EVDEV_RECORD), r":1: .*decoder\.absinfo"),
    "absinfo_bad_key.fwdrec": (fwdrec(header(decoder={"absinfo": {"x": [0, 1]}}), EVDEV_RECORD),
                               r":1: .*decoder\.absinfo\['x'\]"),
    "absinfo_bad_value.fwdrec": (fwdrec(header(decoder={"absinfo": {"0": 1.5}}), EVDEV_RECORD),
                                 r":1: .*decoder\.absinfo\['0'\]"),
    "vendor_a_fraction.fwdrec": (fwdrec(header(device={"name": "t", "vendor_id": 1.5}, hid_descriptor=DESCRIPTOR.hex()),
                                        RECORD), r":1: .*device\.vendor_id"),
    "width_a_list.fwdrec": (fwdrec(header(device={"name": "t", "width_mm": [1], "height_mm": 10}), RECORD),
                            r":1: .*device\.width_mm"),
    "width_a_word.fwdrec": (fwdrec(header(device={"name": "t", "width_mm": "wide", "height_mm": 10}), RECORD),
                            r":1: .*device\.width_mm"),
    "contacts_not_a_list.fwdrec": (fwdrec(header(), '{"t":0.1,"contacts":5}'), r":2: .*'contacts' must be an array"),
    "contact_kind.fwdrec": (fwdrec(header(), '{"t":0.1,"contacts":[{"id":1,"x":1,"y":1,"kind":7}]}'),
                            r":2: .*contacts\[0\]\.kind"),
    "record_time_1e308.fwdrec": (fwdrec(header(), RECORD, RECORD.replace('"t":0.1', '"t":1e308')),
                                 r":3: .*record\.t 1e\+308 is out of range"),
    "finger_a_word.fwdrec": (fwdrec(header(labels={"finger_mm": "long"}), RECORD), r":1: .*labels\.finger_mm"),
    "value_too_big.events": ((EVEMU_HEAD + "E: 0.000001 0003 0039 2147483648\n").encode(), r":6: .*value .*out of range"),
    "code_too_big.events": ((EVEMU_HEAD + "E: 0.000001 0003 10000 0001\n").encode(), r":6: .*code .*out of range"),
    "time_not_finite.events": ((EVEMU_HEAD + "E: nan 0003 0039 0001\n").encode(), r":6: .*time"),
    "time_1e308.events": ((EVEMU_HEAD + "E: 1e308 0000 0000 0000\n").encode(), r":6: .*time 1e308 is out of range"),
    "time_inf.events": ((EVEMU_HEAD + "E: inf 0000 0000 0000\n").encode(), r":6: .*time 'inf' is not a finite"),
    "time_negative.events": ((EVEMU_HEAD + "E: -1 0000 0000 0000\n").encode(), r":6: .*time -1 is out of range"),
    "time_exponent_huge.events": ((EVEMU_HEAD + "E: 1e19 0000 0000 0000\n").encode(), r":6: .*time 1e19 is out"),
    "time_exponent_overflows.events": ((EVEMU_HEAD + "E: 1e400 0000 0000 0000\n").encode(), r":6: .*not a finite"),
    "time_goes_back.events": ((EVEMU_HEAD + "E: 0.5 0003 0035 5\nE: 0.25 0000 0000 0000\n").encode(),
                              r":7: .*time goes back from 0\.500000 to 0\.250000 s"),
    "binary.fwdrec": (bytes(range(256)) * 4, r"binary\.fwdrec:1: "),
    "binary.hid": (bytes(range(256)) * 4, r"binary\.hid:\d+: .*not UTF-8"),
    "binary.events": (bytes(range(256)) * 4, r"binary\.events:\d+: .*not UTF-8"),
    "a_directory.fwdrec": (None, r"a_directory\.fwdrec: is a directory"),
    "a_directory": (None, r"a_directory: is a directory"),
    "notes.txt": (b"hello\n", r"notes\.txt: unknown recording suffix '\.txt'"),
}
COMMANDS = ("replay", "diag", "analyze", "contacts", "record")


def make_case(tmp_path: Path, name: str) -> Path:
    content, _ = CASES[name]
    path = tmp_path / name
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    return path


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_naming_file_and_line(name: str, command: str, tmp_path: Path, capsys, caplog) -> None:
    path = make_case(tmp_path, name)
    caplog.set_level(logging.WARNING)
    status = main([command, str(path)] + (["-o", str(tmp_path / "out.fwdrec")] if command == "record" else []))
    captured = capsys.readouterr()
    logged = [record.getMessage() for record in caplog.records]
    text = "\n".join([captured.out, captured.err, *logged])
    assert status == 1, text
    assert not PYTHON_ERROR.search(text), text
    expected = re.compile(CASES[name][1])
    naming = [line for line in text.splitlines() if expected.search(line)]
    assert len(naming) == 1, f"expected one line matching {expected.pattern!r}:\n{text}"
    assert str(path) in naming[0]


def test_a_bad_file_is_that_devices_error_in_the_daemon(tmp_path: Path, caplog) -> None:
    bad = make_case(tmp_path, "width_a_word.fwdrec")
    good = tmp_path / "good.fwdrec"
    good.write_text(header() + "\n" + RECORD + "\n")
    daemon = Daemon([f"replay:{bad}", f"replay:{good}"], None)
    daemon.run(seconds=20)
    states = {name: slot.state for name, slot in daemon.slots.items()}
    assert states == {"width_a_word": "failed", "good": "closed"}
    assert daemon.frames == 1  # the good device was read to its end
    assert not any(record.exc_info for record in caplog.records)  # no traceback logged


def hid_file(reports: int) -> str:
    device = RecordedHidDevice(DeviceInfo(name="panel", uri="u", bus="usb", vendor_id=1, product_id=2), DESCRIPTOR,
                               [(0.01 * i, bytes([3, 1, 1, 0, 8, 0, 8, 0, 0, 0, 0, 0, 0, i, 0, 1])) for i in range(reports)])
    return format_hid_recording([device])


def test_a_torn_last_line_of_a_hid_recording_keeps_what_came_before(tmp_path: Path, caplog) -> None:
    text = hid_file(5)
    torn = tmp_path / "torn.hid"
    torn.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 12])  # stop inside the last E: line
    (device,) = read_hid_recording(torn)
    assert len(device.reports) == 4
    assert [t for t, _ in device.reports] == pytest.approx([0.0, 0.01, 0.02, 0.03])
    assert "torn last line" in caplog.text


def test_a_bad_line_inside_a_hid_recording_is_still_an_error(tmp_path: Path) -> None:
    text = hid_file(5).splitlines()
    text[-2] = text[-2][:20]  # not the last line: damage, not an interrupted recorder
    bad = tmp_path / "bad.hid"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(Exception, match=r"bad\.hid:\d+: E: line"):
        read_hid_recording(bad)


def test_replay_reports_an_error_once(tmp_path: Path, capsys, caplog) -> None:
    path = make_case(tmp_path, "absinfo_bad_key.fwdrec")
    assert main(["replay", str(path)]) == 1
    captured = capsys.readouterr()
    named = f"{path}:1:"
    shown = [line for line in (captured.out + captured.err).splitlines() if named in line]
    logged = [r for r in caplog.records if named in r.getMessage()]
    assert len(shown) == 1 and "failed" in shown[0]
    assert logged == []  # the daemon's journal line is not printed again


def test_path_on_a_binary_file_names_file_and_line(tmp_path: Path, capsys) -> None:
    path = tmp_path / "steps.json"
    path.write_bytes(b'{"footprints": [\n\xff\xfe]}')
    assert main(["path", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"fwd path: error: {path}:2: not a footprints JSON file (byte 0xff is not UTF-8 text)"


def test_path_on_a_directory_says_so(tmp_path: Path, capsys) -> None:
    assert main(["path", str(tmp_path)]) == 1
    assert capsys.readouterr().err.strip() == f"fwd path: error: {tmp_path}: is a directory, not a footprints JSON file"


@pytest.mark.parametrize("address", ["127.0.0.1:99999", "127.0.0.1:-1", "127.0.0.1:http"])
def test_view_refuses_a_port_out_of_range_in_one_line(address: str, capsys) -> None:
    assert main(["view", "--http", address, "--seconds", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fwd view: error: --http '{address}'") and "\n" not in err


def _readme_recording_section() -> str:
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    return readme[readme.index("## Recording format"):readme.index("## Performance")]


def test_the_readme_minimal_header_is_enough(tmp_path: Path) -> None:
    section = _readme_recording_section()
    example = next(line.strip() for line in section.splitlines() if line.startswith("    {\"fwdrec\""))
    path = tmp_path / "hand.fwdrec"
    path.write_text(example + "\n" + RECORD + "\n")
    daemon = Daemon([f"replay:{path}"], None)
    daemon.run(seconds=20)
    (slot,) = daemon.slots.values()
    assert slot.state == "closed" and daemon.frames == 1
    assert slot.info is not None and slot.info.name == "my table"
    assert (slot.info.width_mm, slot.info.height_mm) == (520, 320)


def test_the_readme_wrong_header_message_is_what_fwd_says(tmp_path: Path, capsys) -> None:
    section = _readme_recording_section()
    shown = next(line.strip() for line in section.splitlines() if ":1: bad header:" in line)
    path = tmp_path / "walk.fwdrec"
    path.write_text(header(device={"name": "t", "width_mm": "wide", "height_mm": 10}) + "\n" + RECORD + "\n")
    assert main(["diag", str(path)]) == 1
    assert capsys.readouterr().err.strip() == f"fwd diag: error: {tmp_path}/{shown}"
    assert "__init__" not in shown


@pytest.mark.parametrize(("argv", "expected"), [
    (["describe", "{dir}"], "{dir}: is a directory, not a descriptor, a .hid file or a hidraw node"),
    (["animate", "{binary}", "-o", "{dir}/out.bvh"], "{binary}:1: not a footprints JSON file (byte 0xff is not UTF-8 text)"),
    (["train", "{binary}", "-o", "{dir}/model.json"], "{binary}: not a folder: a dataset is a folder of .fwdrec recordings"),
])
def test_other_commands_name_a_directory_or_a_binary_file(argv: list[str], expected: str, tmp_path: Path,
                                                          capsys) -> None:
    binary = tmp_path / "steps.json"
    binary.write_bytes(b"\xff\xfe{}")
    names = {"dir": str(tmp_path), "binary": str(binary)}
    assert main([arg.format(**names) for arg in argv]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"fwd {argv[0]}: error: {expected.format(**names)}"


def test_record_of_a_bad_source_leaves_no_empty_recording(tmp_path: Path, capsys) -> None:
    bad = make_case(tmp_path, "width_a_word.fwdrec")
    out = tmp_path / "copy.fwdrec"
    assert main(["record", str(bad), "-o", str(out)]) == 1
    assert not out.exists()
    assert "device.width_mm" in capsys.readouterr().err


def test_an_evemu_time_too_large_to_compute_with_is_one_line_in_fwd_diag(tmp_path: Path) -> None:
    """As a user runs it: a separate process, its whole output and its exit status."""
    import subprocess
    import sys

    path = tmp_path / "huge.events"
    path.write_text(EVEMU_HEAD + "E: 0.1 0003 0035 5\nE: 1e308 0000 0000 0000\n")
    done = subprocess.run([sys.executable, "-m", "fwd", "diag", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == (f"fwd diag: error: {path}:7: malformed evemu 'E' line (time 1e308 is out of range "
                           "0..4294967296 s): 'E: 1e308 0000 0000 0000'\n")
