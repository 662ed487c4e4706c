"""The descriptor parser against hand-made descriptors and the hid-tools oracle."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from fwd.drivers.hid.descriptor import ReportDescriptor, iter_items, parse_hex
from fwd.drivers.hid.summary import summarize
from fwd.drivers.hid.units import extent_mm
from fwd.errors import DescriptorError

TOP_KEYS = [
    "input_report_ids",
    "feature_report_ids",
    "output_report_ids",
    "contact_count_max_feature",
    "input_mode_feature",
    "win8_certification_blob",
]
REPORT_KEYS = [
    "report_id",
    "application",
    "report_size_bytes",
    "contact_collections",
    "has_contact_count",
    "has_scan_time",
    "has_tip_switch",
    "has_in_range",
    "has_confidence",
    "has_width",
    "has_height",
    "has_azimuth",
    "has_pressure",
]
AXIS_KEYS = ["logical_min", "logical_max", "physical_min", "physical_max", "unit_exponent", "physical_extent_mm"]

# Where fwd and the oracle (hid-tools 0.12) disagree and fwd is right:
# 1. Unit 0x33 ("English linear, length^3"): hid-tools gives no physical extent. The value is
#    a firmware slip for inch (0x13); recent kernels accept any length exponent nibble
#    (hidinput_calc_abs_res), and the inch reading gives the panels' real sizes (3M 0596:0500
#    15.94 x 10 in, a 19" 16:10 monitor). fwd converts it as inch.
# 2. Sitronix 1403:5001 declares Unit Exponent 0x0F then Unit 0x11 (cm): the exponent is -1,
#    the unit cm, so X spans 22.5 cm. hid-tools reports unit -1 and exponent 0.
INCH_CUBED = 0x33


def _oracle_axis_is_wrong(name: str, axis: dict[str, Any]) -> bool:
    return axis["unit_raw"] == INCH_CUBED or name.startswith("Sitronix")


@pytest.fixture(scope="module")
def corpus_pairs(corpus: Path) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    descriptors = json.loads((corpus / "hid" / "descriptors.json").read_text())
    oracle = json.loads((corpus / "hid" / "parsed_summary.json").read_text())["devices"]
    assert len(descriptors) == len(oracle)
    return list(zip(descriptors, oracle, strict=True))


def test_every_corpus_descriptor_parses(corpus_pairs: list) -> None:
    for device, _ in corpus_pairs:
        descriptor = ReportDescriptor.parse(parse_hex(device["descriptor_hex"]))
        assert len(descriptor.raw) == device["descriptor_len"]
        assert descriptor.reports, device["name"]


def test_summary_matches_oracle_for_every_device(corpus_pairs: list) -> None:
    disagreements: list[str] = []
    checked = 0
    for device, expected in corpus_pairs:
        name = expected["name"]
        ours = summarize(ReportDescriptor.parse(parse_hex(device["descriptor_hex"])))
        for key in TOP_KEYS:
            checked += 1
            if ours[key] != expected[key]:
                disagreements.append(f"{name}: {key}: {ours[key]!r} != {expected[key]!r}")
        assert len(ours["touch_reports"]) == len(expected["touch_reports"]), name
        for mine, theirs in zip(ours["touch_reports"], expected["touch_reports"], strict=True):
            for key in REPORT_KEYS:
                checked += 1
                if mine[key] != theirs[key]:
                    disagreements.append(f"{name} report {theirs['report_id']}: {key}: {mine[key]!r} != {theirs[key]!r}")
            for axis in ("x", "y"):
                assert (axis in mine) == (axis in theirs), f"{name}: {axis} presence"
                if axis not in theirs or _oracle_axis_is_wrong(name, theirs[axis]):
                    continue
                for key in AXIS_KEYS:
                    checked += 1
                    a, b = mine[axis][key], theirs[axis][key]
                    same = a == b or (a is not None and b is not None and math.isclose(a, b, abs_tol=0.011))
                    if not same:
                        disagreements.append(f"{name} report {theirs['report_id']}: {axis}.{key}: {a!r} != {b!r}")
    assert checked > 2000
    assert disagreements == []


def test_documented_disagreements_are_what_fwd_claims(corpus_pairs: list) -> None:
    by_ids = {(d["vendor_id"], d["product_id"]): (d, o) for d, o in corpus_pairs}
    device, _ = by_ids[("1403", "5001")]
    x = summarize(ReportDescriptor.parse(parse_hex(device["descriptor_hex"])))["touch_reports"][0]["x"]
    assert (x["unit_raw"], x["unit_exponent"], x["physical_extent_mm"]) == (0x11, -1, 225.0)
    device, theirs = by_ids[("0596", "0500")]
    x = summarize(ReportDescriptor.parse(parse_hex(device["descriptor_hex"])))["touch_reports"][0]["x"]
    assert theirs["touch_reports"][0]["x"]["physical_extent_mm"] is None
    assert x["physical_extent_mm"] == pytest.approx(1594 * 0.01 * 25.4, abs=0.01)


# -- hand-made descriptors ------------------------------------------------------------
TWO_FINGER = parse_hex(
    """
    05 0d 09 04 a1 01 85 03
      09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03
        09 51 75 08 95 01 81 02
        05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02
        46 8a 03 09 31 81 02 c0
      05 0d 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 95 07 81 03
        09 51 75 08 95 01 81 02
        05 01 26 ff 0f 75 10 55 0e 65 11 09 30 35 00 46 b5 04 81 02
        46 8a 03 09 31 81 02 c0
      05 0d 09 54 25 7f 95 01 75 08 81 02
      85 04 09 55 25 0a b1 02
    c0
    """
)


def test_fields_have_offsets_ranges_and_units() -> None:
    d = ReportDescriptor.parse(TWO_FINGER)
    assert d.uses_report_ids
    assert d.report_ids("input") == [3] and d.report_ids("feature") == [4]
    report = d.reports[("input", 3)]
    xs = [f for f in report.fields if f.usages == (0x00010030,)]
    assert [f.bit_offset for f in xs] == [16, 64]
    assert xs[0].logical_max == 4095 and xs[0].physical_max == 1205
    assert xs[0].unit == 0x11 and xs[0].unit_exponent == -2
    assert report.size_bytes(with_id=True) == 1 + 6 + 6 + 1
    assert extent_mm(0, 1205, 0x11, -2) == pytest.approx(120.5)


def test_signed_logical_minimum_makes_maximum_signed() -> None:
    # logical min -127 (0x81), max 0xff in one byte: with a negative min the max is signed
    d = ReportDescriptor.parse(parse_hex("05 01 09 02 a1 01 09 30 15 81 25 7f 75 08 95 01 81 06 c0"))
    f = d.fields("input")[0]
    assert (f.logical_min, f.logical_max) == (-127, 127)
    d = ReportDescriptor.parse(parse_hex("05 01 09 02 a1 01 09 30 15 00 25 ff 75 08 95 01 81 02 c0"))
    assert d.fields("input")[0].logical_max == 255


def test_push_pop_restore_globals() -> None:
    d = ReportDescriptor.parse(
        parse_hex("05 01 09 02 a1 01 75 08 95 01 a4 75 10 09 30 81 02 b4 09 31 81 02 c0")
    )
    sizes = [f.size for f in d.fields("input")]
    assert sizes == [16, 8]


def test_extended_usage_and_usage_range() -> None:
    d = ReportDescriptor.parse(
        parse_hex("05 01 09 02 a1 01 0b 42 00 0d 00 19 01 29 03 75 01 95 04 81 02 c0")
    )
    f = d.fields("input")[0]
    assert f.usages == (0x000D0042, 0x00010001, 0x00010002, 0x00010003)


def test_usage_page_after_usage_applies_to_it() -> None:
    d = ReportDescriptor.parse(parse_hex("09 04 05 0d a1 01 09 42 75 01 95 01 81 02 c0"))
    assert d.collections[0].usage == 0x000D0004


def test_long_items_are_skipped() -> None:
    d = ReportDescriptor.parse(parse_hex("fe 02 10 aa bb 05 01 09 02 a1 01 09 30 75 08 95 01 81 02 c0"))
    assert [i.tag for i in iter_items(d.raw)][0] == 15
    assert d.fields("input")[0].usages == (0x00010030,)


@pytest.mark.parametrize(
    ("hex_text", "message"),
    [
        ("05", "needs 1 data bytes"),
        ("c0", "without an open collection"),
        ("a1 01", "not closed"),
        ("b4", "pop"),
        ("85 00", "invalid report id"),
        ("76 01 01", "exceeds 256 bits"),
        ("96 01 40", "exceeds 12288"),
        ("fe 05 01 00", "runs past the end"),
        ("", "empty"),
    ],
)
def test_malformed_descriptors_raise_descriptor_error(hex_text: str, message: str) -> None:
    with pytest.raises(DescriptorError, match=message):
        ReportDescriptor.parse(parse_hex(hex_text))


def test_unit_exponent_is_a_signed_nibble() -> None:
    d = ReportDescriptor.parse(parse_hex("05 01 09 02 a1 01 55 0d 65 13 09 30 75 08 95 01 81 02 c0"))
    f = d.fields("input")[0]
    assert (f.unit, f.unit_exponent) == (0x13, -3)
