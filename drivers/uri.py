"""Device URIs: ``scheme:target?key=value&...`` with typed, validated query parameters."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl

from fwd.errors import InvalidParameter, InvalidURI


@dataclass(frozen=True, slots=True)
class DeviceURI:
    scheme: str
    target: str
    params: Mapping[str, str] = field(default_factory=dict)
    text: str = ""

    @classmethod
    def parse(cls, text: str) -> DeviceURI:
        scheme, sep, rest = text.partition(":")
        if not sep or not scheme or not scheme.replace("-", "").replace("_", "").isalnum():
            raise InvalidURI(f"device URI {text!r} has no scheme (expected e.g. 'sim:' or 'replay:FILE')")
        target, _, query = rest.partition("?")
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query))
        except ValueError as exc:
            raise InvalidParameter(f"{text!r}: malformed query string {query!r}") from exc
        params: dict[str, str] = {}
        for key, value in pairs:
            if key in params:
                raise InvalidParameter(f"{text!r}: parameter {key!r} given twice")
            params[key] = value
        return cls(scheme.lower(), target, params, text)


def boolean(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on", ""):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"expected a boolean (1/0, true/false), got {text!r}")


def choice(*options: str) -> Callable[[str], str]:
    def convert(text: str) -> str:
        if text not in options:
            raise ValueError(f"expected one of {', '.join(options)}; got {text!r}")
        return text

    convert.__name__ = "one of " + "/".join(options)
    return convert


def positive(kind: Callable[[str], Any]) -> Callable[[str], Any]:
    def convert(text: str) -> Any:
        value = kind(text)
        if not value > 0:
            raise ValueError(f"expected a positive number, got {text!r}")
        return value

    return convert


def take_params(
    uri: DeviceURI, spec: Mapping[str, Callable[[str], Any]], defaults: Mapping[str, Any]
) -> dict[str, Any]:
    """Convert the URI's query with ``spec``; unknown names and bad values are errors."""
    unknown = sorted(set(uri.params) - set(spec))
    if unknown:
        raise InvalidParameter(
            f"{uri.text!r}: unknown parameter {unknown[0]!r}; "
            f"{uri.scheme}: accepts {', '.join(sorted(spec))}"
        )
    values = dict(defaults)
    for key, raw in uri.params.items():
        try:
            values[key] = spec[key](raw)
        except (TypeError, ValueError) as exc:
            raise InvalidParameter(f"{uri.text!r}: bad value for {key!r}: {exc}") from None
    return values
