"""The wire's encoder: compact UTF-8 JSON that reads back as the standard library's would."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np

from fwd import wire
from fwd.model import Contact, TouchEvent, json_value


def stdlib(body: dict) -> bytes:
    return json.dumps(body, separators=(",", ":"), allow_nan=False).encode()


def test_a_contact_body_reads_back_as_json_writes_it() -> None:
    events = [TouchEvent("move", Contact(i, 1.5, 10.0 * i + 0.1, 2.0 / 3.0, 11.0, 9.0, 0.5, math.nan), "tuio-x")
              for i in range(10)]
    body = {"v": wire.MINOR, "seq": 7, "device": "tuio-x", **wire.contact_body(1.5, events)}
    encoded = wire.encode(body)
    assert json.loads(encoded) == json.loads(stdlib(body))
    assert json.loads(encoded)["contacts"][3]["pressure"] is None and b" " not in encoded


def contact_of(event: TouchEvent) -> dict:
    """The one contact of a body made of ``event`` alone."""
    (body,) = wire.contact_body(event.contact.t, [event])["contacts"]
    return body


def test_a_contact_s_shape_is_null_exactly_where_json_value_makes_it_so() -> None:
    values = [1.25, 0.0, -2.0, math.nan, math.inf, -math.inf, 3, np.float64(math.nan), np.float64(0.5)]
    for value in values:
        body = contact_of(TouchEvent("move", Contact(1, 0.0, 1.0, 2.0, value, value, value, value), "d"))
        assert [body[key] for key in ("major", "minor", "angle", "pressure")] == [json_value(value)] * 4, value


def test_text_is_utf8_and_keys_need_not_be_strings() -> None:
    body = {"device": "tisch-é", "probabilities": {1: 0.5}, "nested": [(1, 2)]}
    encoded = wire.encode(body)
    assert encoded.decode("utf-8") == '{"device":"tisch-é","probabilities":{"1":0.5},"nested":[[1,2]]}'


def test_nan_becomes_null_and_what_orjson_refuses_goes_through_json() -> None:
    assert json.loads(wire.encode({"x": math.nan, "y": math.inf})) == {"x": None, "y": None}
    body = {"mean": np.float64(1.5), "big": 2**70}  # a float subclass, an integer past 64 bits
    assert json.loads(wire.encode(body)) == {"mean": 1.5, "big": 2**70}


def test_a_contact_with_some_of_its_shape_unknown_has_null_there_alone() -> None:
    values = [1.25, math.nan, math.inf, 3, np.float64(math.nan)]
    for shape in itertools.product(values, repeat=4):
        body = contact_of(TouchEvent("move", Contact(1, 0.0, 1.0, 2.0, *shape), "d"))
        assert [body[key] for key in ("major", "minor", "angle", "pressure")] == [json_value(v) for v in shape], shape
