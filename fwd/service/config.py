"""Typed settings of the service, read from ``fwd.toml``.

The schema is the dataclasses below: each field's type says what TOML value it takes and
its ``check`` metadata what values are allowed. Unknown keys, wrong types, bad values and
missing required keys are :class:`ConfigFileError`\\ s naming file, line and key, so a
person editing ``/etc/fwd/fwd.toml`` can go straight to the mistake.

Relative paths in the file are relative to the file's folder.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tomllib
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from fwd.connections import MAX_CONNECTIONS
from fwd.errors import ConfigError, InvalidURI
from fwd.segment import SegmenterOptions
from fwd.service.tomlpos import KeyLocator, KeyPath, format_path

DEFAULT_CONFIG = Path("/etc/fwd/fwd.toml")
CONFIG_NAME = "fwd.toml"

Check = Callable[[Any], str | None]

class ConfigFileError(ConfigError):
    """A mistake in a configuration file, located by file, line and key."""

    def __init__(self, path: str, line: int | None, key: str | None, problem: str) -> None:
        self.path = path
        self.line = line
        self.key = key
        where = f"{path}:{line}" if line is not None else path
        subject = f"{key}: " if key else ""
        super().__init__(f"{where}: {subject}{problem}")


# -- value checks (return a problem description, or None when the value is fine) ---------
def positive(value: float) -> str | None:
    return None if value > 0 else f"must be greater than 0, got {value!r}"


def not_negative(value: float) -> str | None:
    return None if value >= 0 else f"must not be negative, got {value!r}"


def between(low: float, high: float) -> Check:
    def check(value: float) -> str | None:
        if low <= value <= high:
            return None
        return f"must be between {low:g} and {high:g}, got {value!r}"

    return check


def one_of(*options: Any) -> Check:
    def check(value: Any) -> str | None:
        if value in options:
            return None
        return f"must be one of {', '.join(repr(o) for o in options)}; got {value!r}"

    return check


def device_uri(value: str) -> str | None:
    from fwd.drivers.registry import available_schemes
    from fwd.drivers.uri import DeviceURI

    try:
        uri = DeviceURI.parse(value)
    except InvalidURI as exc:
        return str(exc)
    if uri.scheme not in available_schemes():
        return f"unknown device scheme {uri.scheme!r}; known schemes: {', '.join(available_schemes())}"
    return _driver_accepts(uri)


def _driver_accepts(uri: Any) -> str | None:
    """Construct (never open) the driver so its parameters (and a recording's header) are checked
    now, not at run time.

    A driver whose optional dependency is missing is left to run time, where opening it
    reports the extra to install.
    """
    from fwd.drivers.orient import split_orientation
    from fwd.drivers.registry import resolve_driver, split_loop
    from fwd.errors import DriverUnavailable, FwdError

    try:
        driver_class = resolve_driver(uri.scheme)
    except DriverUnavailable:
        return None
    try:
        driver_class(split_orientation(split_loop(uri)[0])[0]).check_source()
    except FwdError as exc:
        return str(exc)
    except (TypeError, ValueError) as exc:
        return f"{uri.text!r}: {exc}"
    return None


def device_name(value: str) -> str | None:
    if re.fullmatch(r"[A-Za-z0-9_-]{1,64}", value):
        return None
    return f"must be 1-64 letters, digits, '-' or '_' (it names ZeroMQ topics), got {value!r}"


def quirk_names(values: tuple[str, ...]) -> str | None:
    """hid-multitouch quirk names; ``-NAME`` removes one the device's class has."""
    from fwd.drivers.hid.quirks import QUIRK_NAMES

    for name in values:
        if name.lstrip("+-").upper().removeprefix("MT_QUIRK_") not in QUIRK_NAMES:
            return f"unknown quirk {name!r}; known quirks: {', '.join(sorted(QUIRK_NAMES))}"
    return None


def zmq_endpoint(value: str) -> str | None:
    if re.fullmatch(r"(tcp|ipc|inproc)://\S+", value):
        return None
    return f"must be a ZeroMQ endpoint such as 'tcp://127.0.0.1:5556', got {value!r}"


def split_target(text: str) -> tuple[str, int] | None:
    """``host:port`` or ``[v6 address]:port`` -> (host, port); None when it is neither."""
    host, _, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535 or any(c.isspace() for c in host):
        return None
    return host, int(port)


def udp_target(value: str) -> str | None:
    if split_target(value) is None:
        return f"must be 'host:port' such as '127.0.0.1:39539', got {value!r}"
    return None


def udp_targets(values: tuple[str, ...]) -> str | None:
    """``host:port`` (``[v6 address]:port``) entries, each once."""
    for value in values:
        problem = udp_target(value)
        if problem:
            return problem
    if len(set(values)) != len(values):
        return "names the same target twice"
    return None


def table_point(value: tuple[float, ...]) -> str | None:
    if len(value) == 2:
        return None
    return f"must be a table point [x, y] in mm, got {len(value)} numbers"


def option_type(schema: type, key: str) -> Callable[[str], Any]:
    """An argparse ``type`` for a command-line option that sets the configuration key
    ``key`` of ``schema``: the text is read as that key's type and checked by that key's
    check, so an option never accepts what the configuration file rejects."""
    spec = next(f for f in dataclasses.fields(schema) if f.name == key)
    kind = get_type_hints(schema)[key]
    if get_origin(kind) in (Union, types.UnionType):
        kind = next(a for a in get_args(kind) if a is not type(None))
    return checked(kind, spec.metadata.get("check"))


def checked(kind: type, check: Check | None = None) -> Callable[[str], Any]:
    """An argparse ``type``: text read as ``kind`` (a finite number for float), then ``check``."""

    def convert(text: str) -> Any:
        import argparse

        value = _from_text(kind, text)
        problem = check(value) if check is not None else None
        if problem:
            raise argparse.ArgumentTypeError(problem)
        return value

    convert.__name__ = kind.__name__  # argparse names the type in its "invalid ... value" message
    return convert


def _from_text(kind: type, text: str) -> Any:
    import argparse

    if kind is str:
        return text
    try:
        value = kind(text)
    except ValueError:
        expected = {float: "a number", int: "an integer"}.get(kind, kind.__name__)
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def setting(default: Any = dataclasses.MISSING, check: Check | None = None, *, one_or_many: bool = False,
            **kw: Any) -> Any:
    """A dataclass field with a value check; ``one_or_many``: an array field that also takes
    a single value (``target = "a"`` as well as ``target = ["a", "b"]``)."""
    metadata: dict[str, Any] = {"check": check} if check else {}
    if one_or_many:
        metadata["one_or_many"] = True
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed; use a tuple")
    return field(default=default, metadata=metadata, **kw)


# -- the schema ------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class ServiceSettings:
    log_level: Literal["debug", "info", "warning", "error"] = "info"
    #: how often STATUS= is refreshed for `systemctl status`
    status_interval_s: float = setting(5.0, positive)
    reconnect_initial_s: float = setting(0.5, positive)
    reconnect_max_s: float = setting(30.0, positive)


@dataclass(frozen=True, slots=True)
class DeviceSettings:
    uri: str = setting(check=device_uri)
    #: the device id in topics and logs; defaults to the driver's own
    name: str | None = setting(None, device_name)
    #: physical size of the active area, overriding what the device reports
    width_mm: float | None = setting(None, positive)
    height_mm: float | None = setting(None, positive)
    #: clockwise rotation of the table coordinates, in degrees
    rotation: int = setting(0, one_of(0, 90, 180, 270))
    flip_x: bool = False
    flip_y: bool = False
    #: hid-multitouch quirk names added to (or with "-NAME" removed from) the device's class
    quirks: tuple[str, ...] = setting((), quirk_names)
    #: no data at all for this long means the source is gone: reconnect (for TUIO trackers,
    #: which send alive messages even when idle; a HID digitizer is silent when untouched)
    silence_timeout_s: float | None = setting(None, positive)
    enabled: bool = True


_SEGMENTER = SegmenterOptions()  # the segmenter owns its defaults; the file only checks them


@dataclass(frozen=True, slots=True)
class SegmentationSettings:
    #: a performance ends after this long with no contact (the paper's idle period)
    idle_gap_s: float = setting(_SEGMENTER.idle_gap, positive)
    #: two contacts overlapping by this fraction of either's duration merge into one footprint
    merge_overlap: float = setting(_SEGMENTER.merge_overlap, between(0.01, 1.0))
    #: contacts farther than this from a performer's hand belong to another performer
    hand_radius_mm: float = setting(_SEGMENTER.hand_radius_mm, positive)
    #: shorter touches are bounces, excluded as strays
    min_touch_s: float = setting(_SEGMENTER.min_touch_s, between(0.0, 1.0))
    #: fingers of one walking hand (index and middle); more are excluded
    max_fingers: int = setting(_SEGMENTER.max_fingers, between(1, 10))
    #: a performance with fewer footprints is a stray tap, discarded and counted
    min_footprints: int = setting(_SEGMENTER.min_footprints, between(1, 100))
    #: contacts this far outside the active area are excluded
    area_margin_mm: float = setting(_SEGMENTER.area_margin_mm, between(0.0, 1000.0))


@dataclass(frozen=True, slots=True)
class AnalysisSettings:
    #: a model saved by `fwd train`; unset = the model shipped with fwd
    model: Path | None = None
    #: refit the model's training data with another classifier; unset = the model's own
    classifier: Literal["knn1", "knn3", "knn5", "knn7", "mahalanobis", "svm_linear", "svm_rbf"] | None = None


@dataclass(frozen=True, slots=True)
class MotionSettings:
    #: edit the canonical clip along each performance's path and publish the animation
    animate: bool = True
    #: the world engines read (animation clips, VMC): "human" gives the character a person's
    #: leg, one table mm = human_leg_m / finger length; "finger" keeps table millimetres
    scale: Literal["human", "finger"] = "human"
    #: the character's leg at human scale in metres; unset = the clip's own (0.82 m)
    human_leg_m: float | None = setting(None, between(0.1, 5.0))
    #: the table point (mm) that becomes the world origin
    origin_mm: tuple[float, ...] = setting((0.0, 0.0), table_point)


@dataclass(frozen=True, slots=True)
class LiveSettings:
    #: pose messages per second for each performance under way (0 turns the pose stream off)
    rate_hz: float = setting(60.0, between(0.0, 240.0))


@dataclass(frozen=True, slots=True)
class PublishSettings:
    endpoint: str = setting("tcp://127.0.0.1:5556", zmq_endpoint)
    heartbeat_s: float = setting(1.0, positive)
    #: subscriber connections open at once; past it a new one is turned away at its handshake
    max_connections: int = setting(MAX_CONNECTIONS, between(1, 4096))
    #: CURVE: this server's secret key file (zmq_auth format); enables encryption
    curve_secret_key: Path | None = None
    #: CURVE: folder of client public key files allowed to subscribe
    curve_authorized_keys: Path | None = None


@dataclass(frozen=True, slots=True)
class VmcSettings:
    #: VMC receivers, "host:port" or a list of them (EVMC4U and most listen on 39539); none = off
    target: tuple[str, ...] = setting((), udp_targets, one_or_many=True)
    #: with several performers, the one streamed: the earliest still under way, or the latest
    performer: Literal["first", "latest"] = "first"
    #: stream only performers of this device
    device: str | None = setting(None, device_name)


@dataclass(frozen=True, slots=True)
class OscSettings:
    #: OSC receivers of /fwd/contact, /fwd/footprint, /fwd/performance, /fwd/class, /fwd/root
    target: tuple[str, ...] = setting((), udp_targets, one_or_many=True)


@dataclass(frozen=True, slots=True)
class RecordingSettings:
    enabled: bool = False
    #: defaults to "recordings" in the state directory ($STATE_DIRECTORY, /var/lib/fwd)
    directory: Path | None = None


@dataclass(frozen=True, slots=True)
class ProfileSettings:
    user: str = setting("default", device_name)
    #: index/middle finger length in mm (the character's leg length); None = calibrate
    finger_mm: float | None = setting(None, between(20.0, 200.0))


@dataclass(frozen=True, slots=True)
class Settings:
    service: ServiceSettings = ServiceSettings()
    devices: tuple[DeviceSettings, ...] = ()
    segmentation: SegmentationSettings = SegmentationSettings()
    analysis: AnalysisSettings = AnalysisSettings()
    motion: MotionSettings = MotionSettings()
    live: LiveSettings = LiveSettings()
    publish: PublishSettings = PublishSettings()
    vmc: VmcSettings = VmcSettings()
    osc: OscSettings = OscSettings()
    recording: RecordingSettings = RecordingSettings()
    profile: ProfileSettings = ProfileSettings()
    #: the file these settings came from ("" for defaults)
    source: str = ""

    @property
    def enabled_devices(self) -> tuple[DeviceSettings, ...]:
        return tuple(d for d in self.devices if d.enabled)


def require_devices(settings: Settings) -> None:
    """A service needs something to read: an empty file, or one whose every device is
    disabled, is a mistake (``fwd check-config`` says so, and ``fwd run`` refuses it)."""
    if settings.enabled_devices:
        return
    where = settings.source or "the command line"
    problem = "no devices configured" if not settings.devices else "every device is disabled"
    raise ConfigFileError(where, None, None, f"{problem}: add a [[devices]] table with a uri (or give fwd run --device URI)")


# -- reading ---------------------------------------------------------------------------
def config_path(explicit: str | os.PathLike[str] | None, env: Mapping[str, str]) -> Path:
    """``--config``, else ``$CONFIGURATION_DIRECTORY/fwd.toml`` (systemd), else /etc/fwd."""
    if explicit:
        return Path(explicit)
    directories = env.get("CONFIGURATION_DIRECTORY", "")
    if directories:
        return Path(directories.split(":")[0]) / CONFIG_NAME
    return DEFAULT_CONFIG


def load_settings(path: str | os.PathLike[str]) -> Settings:
    """Read and validate a configuration file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigFileError(str(path), None, None, "configuration file not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigFileError(str(path), None, None, f"not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise ConfigFileError(str(path), None, None, f"cannot read: {exc.strerror}") from None
    return parse_settings(text, str(path))


_TOML_POSITION = re.compile(r"\s*\(at line (\d+), column \d+\)$|\s*\(at end of document\)$")


def parse_settings(text: str, source: str = "<config>") -> Settings:
    """Validate TOML text into :class:`Settings`; pure (``source`` names it in errors)."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        match = _TOML_POSITION.search(message)
        line = int(match.group(1)) if match and match.group(1) else None
        if match and line is None:
            line = max(1, len(text.splitlines()))
        problem = message[: match.start()] if match else message
        raise ConfigFileError(source, line, None, f"invalid TOML: {problem}") from None
    reader = _Reader(source, KeyLocator(text), Path(source).parent)
    settings = reader.table(Settings, document, ())
    settings = dataclasses.replace(settings, source=source)
    reader.check_devices(settings.devices)
    reader.check_publish(settings.publish)
    return settings


_TOML_TYPE_NAMES: dict[type, str] = {
    str: "a string",
    bool: "a boolean",
    int: "an integer",
    float: "a number",
    list: "an array",
    dict: "a table",
}


def _toml_type(value: Any) -> str:
    for kind, name in _TOML_TYPE_NAMES.items():
        if type(value) is kind:
            return name
    return "a date or time"


class _Reader:
    """Walks a parsed document against the schema, raising located errors."""

    def __init__(self, source: str, locator: KeyLocator, base: Path) -> None:
        self.source = source
        self.locator = locator
        self.base = base

    def error(self, path: KeyPath, problem: str, *, name_key: bool = True) -> ConfigFileError:
        key = format_path(path) if name_key else None
        return ConfigFileError(self.source, self.locator.line_of(path), key, problem)

    def table(self, schema: type, data: Any, path: KeyPath) -> Any:
        if not isinstance(data, dict):
            raise self.error(path, f"expected a table, got {_toml_type(data)}")
        hints = get_type_hints(schema)
        known = [f.name for f in dataclasses.fields(schema) if f.name != "source" or path]
        for key in data:
            if key not in known:
                raise self.unknown_key(path, key, known)
        values: dict[str, Any] = {}
        for spec in dataclasses.fields(schema):
            if spec.name not in data:
                if spec.default is dataclasses.MISSING and spec.default_factory is dataclasses.MISSING:
                    raise self.error((*path, spec.name), "required key missing")
                continue
            raw = data[spec.name]
            if spec.metadata.get("one_or_many") and not isinstance(raw, list):
                raw = [raw]
            value = self.value(hints[spec.name], raw, (*path, spec.name))
            check = spec.metadata.get("check")
            if check is not None and value is not None:
                problem = check(value)
                if problem:
                    raise self.error((*path, spec.name), problem)
            values[spec.name] = value
        return schema(**values)

    def unknown_key(self, path: KeyPath, key: str, known: list[str]) -> ConfigFileError:
        section = f"[{format_path(path)}]" if path else "the top level"
        close = difflib.get_close_matches(key, known, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known keys: {', '.join(known)}"
        return self.error((*path, key), f"unknown key {key!r} in {section}; {hint}", name_key=False)

    def value(self, kind: Any, value: Any, path: KeyPath) -> Any:
        origin = get_origin(kind)
        if origin in (Union, types.UnionType):
            options = [a for a in get_args(kind) if a is not type(None)]
            return self.value(options[0], value, path)
        if origin is Literal:
            choices = get_args(kind)
            if not isinstance(value, type(choices[0])) or isinstance(value, bool):
                raise self.error(path, f"expected {_TOML_TYPE_NAMES[type(choices[0])]}, got {_toml_type(value)}")
            problem = one_of(*choices)(value)
            if problem:
                raise self.error(path, problem)
            return value
        if origin is tuple:
            item_kind = get_args(kind)[0]
            if not isinstance(value, list):
                raise self.error(path, f"expected an array, got {_toml_type(value)}")
            return tuple(self.value(item_kind, item, (*path, i)) for i, item in enumerate(value))
        if dataclasses.is_dataclass(kind):
            return self.table(kind, value, path)
        return self.scalar(kind, value, path)

    def scalar(self, kind: Any, value: Any, path: KeyPath) -> Any:
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.error(path, f"expected a number, got {_toml_type(value)}")
            if not math.isfinite(value):
                raise self.error(path, f"must be a finite number, got {value!r}")
            return float(value)
        if kind is Path:
            if not isinstance(value, str):
                raise self.error(path, f"expected a string (a path), got {_toml_type(value)}")
            if not value:
                raise self.error(path, "must be a path, got an empty string")
            return self.base / Path(value).expanduser()
        expected = {int: int, bool: bool, str: str}[kind]
        if type(value) is not expected:
            raise self.error(path, f"expected {_TOML_TYPE_NAMES[expected]}, got {_toml_type(value)}")
        return value

    def check_devices(self, devices: tuple[DeviceSettings, ...]) -> None:
        seen_uris: dict[str, int] = {}
        seen_names: dict[str, int] = {}
        for index, device in enumerate(devices):
            if device.uri in seen_uris:
                raise self.error(
                    ("devices", index, "uri"),
                    f"device {device.uri!r} is already configured as devices[{seen_uris[device.uri]}]",
                )
            seen_uris[device.uri] = index
            if device.name is not None:
                if device.name in seen_names:
                    raise self.error(
                        ("devices", index, "name"),
                        f"name {device.name!r} is already used by devices[{seen_names[device.name]}]",
                    )
                seen_names[device.name] = index
            if (device.width_mm is None) != (device.height_mm is None):
                raise self.error(("devices", index), "width_mm and height_mm must be given together")

    def check_publish(self, publish: PublishSettings) -> None:
        if publish.curve_authorized_keys is not None and publish.curve_secret_key is None:
            raise self.error(
                ("publish", "curve_authorized_keys"),
                "needs curve_secret_key too (clients are authenticated over CURVE)",
            )
