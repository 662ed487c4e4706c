"""The service configuration: every error class, with its exact message."""

from __future__ import annotations

from pathlib import Path

import pytest

from fwd.cli import main
from fwd.service.config import (
    ConfigFileError,
    Settings,
    config_path,
    load_settings,
    parse_settings,
)
from fwd.service.tomlpos import KeyLocator

ROOT = Path(__file__).resolve().parent.parent
SRC = "/etc/fwd/fwd.toml"


def error_of(text: str) -> str:
    with pytest.raises(ConfigFileError) as caught:
        parse_settings(text, SRC)
    return str(caught.value)


def test_example_file_passes_and_is_typed() -> None:
    settings = load_settings(ROOT / "systemd" / "fwd.toml")
    assert [d.uri for d in settings.enabled_devices] == ["hidraw:/dev/hidraw0"]
    table = settings.devices[0]
    assert (table.name, table.width_mm, table.height_mm, table.rotation) == ("table", 1018.0, 573.0, 0)
    assert settings.devices[1].enabled is False
    assert settings.segmentation.idle_gap_s == 0.8
    assert settings.publish.endpoint == "tcp://127.0.0.1:5556"


def test_empty_file_gives_defaults() -> None:
    settings = parse_settings("", SRC)
    assert settings == Settings(source=SRC)
    assert settings.devices == ()


def test_integers_are_accepted_for_numbers_and_paths_are_relative_to_the_file() -> None:
    settings = parse_settings(
        '[segmentation]\nidle_gap_s = 2\n[publish]\ncurve_secret_key = "keys/server"\n', SRC
    )
    assert settings.segmentation.idle_gap_s == 2.0
    assert isinstance(settings.segmentation.idle_gap_s, float)
    assert settings.publish.curve_secret_key == Path("/etc/fwd/keys/server")


def test_syntax_error() -> None:
    assert error_of('[service]\nlog_level = "info"\nbroken line\n') == (
        "/etc/fwd/fwd.toml:3: invalid TOML: Expected '=' after a key in a key/value pair"
    )


def test_unknown_key_suggests_the_close_one() -> None:
    text = '[segmentation]\n\n# comment\nidle_gap = 1.0\n'
    assert error_of(text) == (
        "/etc/fwd/fwd.toml:4: unknown key 'idle_gap' in [segmentation]; did you mean 'idle_gap_s'?"
    )


def test_unknown_key_lists_known_keys_when_nothing_is_close() -> None:
    assert error_of("[profile]\nzzz = 1\n") == (
        "/etc/fwd/fwd.toml:2: unknown key 'zzz' in [profile]; known keys: user, finger_mm"
    )


def test_unknown_top_level_table() -> None:
    assert error_of("[segmentaton]\nidle_gap_s = 1.0\n") == (
        "/etc/fwd/fwd.toml:1: unknown key 'segmentaton' in the top level; did you mean 'segmentation'?"
    )


def test_unknown_key_in_second_device_names_its_line() -> None:
    text = '[[devices]]\nuri = "sim:"\n\n[[devices]]\nuri = "sim:?seed=2"\nrotate = 90\n'
    assert error_of(text) == (
        "/etc/fwd/fwd.toml:6: unknown key 'rotate' in [devices[1]]; did you mean 'rotation'?"
    )


def test_wrong_type() -> None:
    assert error_of('[publish]\nendpoint = 5556\n') == (
        "/etc/fwd/fwd.toml:2: publish.endpoint: expected a string, got an integer"
    )
    assert error_of('[profile]\nfinger_mm = true\n') == (
        "/etc/fwd/fwd.toml:2: profile.finger_mm: expected a number, got a boolean"
    )
    assert error_of('[[devices]]\nuri = "sim:"\nquirks = "NO_AREA"\n') == (
        "/etc/fwd/fwd.toml:3: devices[0].quirks: expected an array, got a string"
    )
    assert error_of('devices = 3\n') == "/etc/fwd/fwd.toml:1: devices: expected an array, got an integer"
    assert error_of('service = "x"\n') == "/etc/fwd/fwd.toml:1: service: expected a table, got a string"


def test_bad_values() -> None:
    text = '[[devices]]\nuri = "sim:"\n[[devices]]\nuri = "sim:?seed=1"\nrotation = 45\n'
    assert error_of(text) == (
        "/etc/fwd/fwd.toml:5: devices[1].rotation: must be one of 0, 90, 180, 270; got 45"
    )
    assert error_of("[segmentation]\nidle_gap_s = -1\n") == (
        "/etc/fwd/fwd.toml:2: segmentation.idle_gap_s: must be greater than 0, got -1.0"
    )
    assert error_of("[segmentation]\nidle_gap_s = nan\n") == (
        "/etc/fwd/fwd.toml:2: segmentation.idle_gap_s: must be a finite number, got nan"
    )
    assert error_of("[profile]\nfinger_mm = 5\n") == (
        "/etc/fwd/fwd.toml:2: profile.finger_mm: must be between 20 and 200, got 5.0"
    )
    assert error_of('[service]\nlog_level = "loud"\n') == (
        "/etc/fwd/fwd.toml:2: service.log_level: must be one of 'debug', 'info', 'warning', 'error'; got 'loud'"
    )
    assert error_of('[analysis]\nclassifier = "knn9"\n') == (
        "/etc/fwd/fwd.toml:2: analysis.classifier: must be one of 'knn1', 'knn3', 'knn5', 'knn7', "
        "'mahalanobis', 'svm_linear', 'svm_rbf'; got 'knn9'"
    )
    assert error_of('[service]\nlog_level = ["info"]\n') == (
        "/etc/fwd/fwd.toml:2: service.log_level: expected a string, got an array"
    )
    assert error_of('[publish]\nendpoint = "localhost:5556"\n') == (
        "/etc/fwd/fwd.toml:2: publish.endpoint: must be a ZeroMQ endpoint such as "
        "'tcp://127.0.0.1:5556', got 'localhost:5556'"
    )
    assert error_of('[[devices]]\nuri = "sim:"\nname = "my table"\n') == (
        "/etc/fwd/fwd.toml:3: devices[0].name: must be 1-64 letters, digits, '-' or '_' "
        "(it names ZeroMQ topics), got 'my table'"
    )
    assert error_of('[recording]\ndirectory = ""\n') == (
        "/etc/fwd/fwd.toml:2: recording.directory: must be a path, got an empty string"
    )


def test_bad_device_uri_and_quirk() -> None:
    assert error_of('[[devices]]\nuri = "ftp:x"\n') == (
        "/etc/fwd/fwd.toml:2: devices[0].uri: unknown device scheme 'ftp'; "
        "known schemes: evdev, hidapi, hidraw, replay, sim, tuio, usb"
    )
    assert error_of('[[devices]]\nuri = "hidraw"\n') == (
        "/etc/fwd/fwd.toml:2: devices[0].uri: device URI 'hidraw' has no scheme "
        "(expected e.g. 'sim:' or 'replay:FILE')"
    )
    assert error_of('[[devices]]\nuri = "sim:?type=fly"\n') == (
        "/etc/fwd/fwd.toml:2: devices[0].uri: 'sim:?type=fly': bad value for 'type': expected one of "
        "walk, jog, run, sneak, march, jump_up, jump_short, jump_long; got 'fly'"
    )
    assert error_of('[[devices]]\nuri = "replay:x.fwdrec?sped=2"\n') == (
        "/etc/fwd/fwd.toml:2: devices[0].uri: 'replay:x.fwdrec?sped=2': unknown parameter 'sped'; "
        "replay: accepts device, realtime, speed, strict"
    )
    message = error_of('[[devices]]\nuri = "sim:"\nquirks = ["NOT_SEEN_MEANS_UP", "WOBBLY"]\n')
    assert message.startswith("/etc/fwd/fwd.toml:3: devices[0].quirks: unknown quirk 'WOBBLY'; known quirks: ")
    assert parse_settings('[[devices]]\nuri = "sim:"\nquirks = ["MT_QUIRK_NO_AREA"]\n').devices[0].quirks == (
        "MT_QUIRK_NO_AREA",
    )


def test_missing_required_key() -> None:
    assert error_of('[[devices]]\nname = "table"\n') == (
        "/etc/fwd/fwd.toml:1: devices[0].uri: required key missing"
    )


def test_cross_field_errors() -> None:
    text = '[[devices]]\nuri = "sim:"\n[[devices]]\nuri = "sim:"\n'
    assert error_of(text) == (
        "/etc/fwd/fwd.toml:4: devices[1].uri: device 'sim:' is already configured as devices[0]"
    )
    text = '[[devices]]\nuri = "sim:"\nname = "t"\n[[devices]]\nuri = "sim:?seed=2"\nname = "t"\n'
    assert error_of(text) == (
        "/etc/fwd/fwd.toml:6: devices[1].name: name 't' is already used by devices[0]"
    )
    assert error_of('[[devices]]\nuri = "sim:"\nwidth_mm = 300\n') == (
        "/etc/fwd/fwd.toml:1: devices[0]: width_mm and height_mm must be given together"
    )
    assert error_of('[publish]\ncurve_authorized_keys = "clients"\n') == (
        "/etc/fwd/fwd.toml:2: publish.curve_authorized_keys: needs curve_secret_key too "
        "(clients are authenticated over CURVE)"
    )


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigFileError) as caught:
        load_settings(tmp_path / "absent.toml")
    assert str(caught.value) == f"{tmp_path / 'absent.toml'}: configuration file not found"
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigFileError) as caught:
        load_settings(binary)
    assert str(caught.value) == f"{binary}: not UTF-8 text (invalid start byte)"
    with pytest.raises(ConfigFileError) as caught:
        load_settings(tmp_path)
    assert str(caught.value) == f"{tmp_path}: cannot read: Is a directory"


def test_config_path_resolution() -> None:
    assert config_path("x.toml", {"CONFIGURATION_DIRECTORY": "/etc/fwd"}) == Path("x.toml")
    assert config_path(None, {"CONFIGURATION_DIRECTORY": "/etc/fwd:/other"}) == Path("/etc/fwd/fwd.toml")
    assert config_path(None, {}) == Path("/etc/fwd/fwd.toml")


def test_key_locator_handles_dotted_quoted_and_multiline() -> None:
    text = (
        'title = """\nfake = 1\n"""\n'
        '[[devices]]\nuri = "a"\n[[devices]]\n"uri" = "b"\n'
        'service.log_level = "info"\n[devices.inner]\n'
    )
    locator = KeyLocator(text)
    assert locator.line_of(("title",)) == 1
    assert locator.line_of(("fake",)) is None
    assert locator.line_of(("devices", 0, "uri")) == 5
    assert locator.line_of(("devices", 1, "uri")) == 7
    assert locator.line_of(("devices", 1, "service", "log_level")) == 8
    assert locator.line_of(("devices", 1, "inner", "x")) == 9
    assert locator.line_of(("devices", 1, "missing")) == 6


def test_check_config_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-config", "--config", str(ROOT / "systemd" / "fwd.toml")]) == 0
    out = capsys.readouterr().out
    assert "OK, 2 device(s), 1 enabled" in out
    assert "devices[1] tuio: tuio:udp://127.0.0.1:3333 (disabled)" in out
    bad = tmp_path / "fwd.toml"
    bad.write_text("[service]\nlog_levle = 'info'\n")
    assert main(["check-config", "--config", str(bad)]) == 1
    assert capsys.readouterr().err == (
        f"fwd check-config: error: {bad}:2: unknown key 'log_levle' in [service]; did you mean 'log_level'?\n"
    )


def test_motion_world_scale_settings() -> None:
    settings = parse_settings('[motion]\nscale = "finger"\nhuman_leg_m = 0.9\norigin_mm = [500, 310]\n', SRC)
    assert (settings.motion.scale, settings.motion.human_leg_m, settings.motion.origin_mm) == ("finger", 0.9, (500.0, 310.0))
    assert Settings().motion.scale == "human"
    assert error_of('[motion]\nscale = "giant"\n') == (
        "/etc/fwd/fwd.toml:2: motion.scale: must be one of 'human', 'finger'; got 'giant'"
    )
    assert error_of("[motion]\norigin_mm = [1, 2, 3]\n") == (
        "/etc/fwd/fwd.toml:2: motion.origin_mm: must be a table point [x, y] in mm, got 3 numbers"
    )
    assert error_of("[motion]\nhuman_leg_m = 82\n") == (
        "/etc/fwd/fwd.toml:2: motion.human_leg_m: must be between 0.1 and 5, got 82.0"
    )


@pytest.mark.parametrize(
    "argv, toml",
    [
        (["run", "--device", "sim:", "--finger-mm", "-5"], "[profile]\nfinger_mm = -5.0\n"),
        (["run", "--device", "sim:", "--idle-gap", "-1"], "[segmentation]\nidle_gap_s = -1.0\n"),
        (["analyze", "sim:", "--idle-gap", "0"], "[segmentation]\nidle_gap_s = 0.0\n"),
        (["run", "--device", "sim:", "--publish", "5556"], '[publish]\nendpoint = "5556"\n'),
        (["demo", "--finger-mm", "300"], "[profile]\nfinger_mm = 300.0\n"),
    ],
)
def test_an_option_rejects_what_the_configuration_file_rejects(
    argv: list[str], toml: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from fwd.cli import main

    with pytest.raises(ConfigFileError) as in_file:
        parse_settings(toml, "fwd.toml")
    file_problem = str(in_file.value).split(": ", 2)[-1]  # after "fwd.toml:2: section.key: "
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    option = next(a for a in argv if a.startswith("--") and a != "--device")
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith(f"argument {option}: {file_problem}")


@pytest.mark.parametrize("value", ["-1", "-0.5", "nan", "soon"])
def test_seconds_must_be_a_number_not_below_zero(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    from fwd.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["run", "--device", "sim:", "--seconds", value])
    assert exit_info.value.code == 2
    assert "argument --seconds: " in capsys.readouterr().err


def test_check_config_rejects_a_file_with_nothing_to_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fwd.cli import main

    empty = tmp_path / "fwd.toml"
    empty.write_text("")
    assert main(["check-config", "--config", str(empty)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"fwd check-config: error: {empty}: no devices configured: add a [[devices]] table with a uri (or give fwd run --device URI)"
    empty.write_text('[[devices]]\nuri = "sim:"\n')
    assert main(["check-config", "--config", str(empty)]) == 0


def test_the_heartbeat_interval_is_read_from_the_configuration() -> None:
    from fwd.service.supervisor import make_publisher

    settings = parse_settings('[publish]\nendpoint = "inproc://heartbeat-setting"\nheartbeat_s = 5.0\n')
    publisher = make_publisher(settings.publish)
    try:
        now = [publisher.clock()]
        publisher.clock = lambda: now[0]
        publisher.heartbeat(0)
        now[0] += 4.9
        assert not publisher.heartbeat_due()
        now[0] += 0.2
        assert publisher.heartbeat_due()
    finally:
        publisher.close()


def test_run_once_fails_when_its_device_never_opened(capsys: pytest.CaptureFixture[str]) -> None:
    from fwd.cli import main

    status = main(["run", "--once", "--quiet", "--device", "replay:/nonexistent/table.fwdrec",
                   "--publish", "tcp://127.0.0.1:*", "--seconds", "20"])
    assert status == 1
    assert "device table: failed (/nonexistent/table.fwdrec: no such file)" in capsys.readouterr().out


def test_segmentation_defaults_are_the_segmenters() -> None:
    from fwd.segment import SegmenterOptions
    from fwd.service.supervisor import segmenter_options

    assert segmenter_options(Settings()) == SegmenterOptions()
