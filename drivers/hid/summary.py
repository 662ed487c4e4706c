"""What a descriptor says about a digitizer, as JSON and as a readable datasheet.

The JSON keys and meanings match ``corpus/hid/parsed_summary.json`` (computed there with
hid-tools), so the two can be compared key by key; extra keys are fwd's own.
"""

from __future__ import annotations

from typing import Any

from fwd.drivers.hid import usages as U
from fwd.drivers.hid.descriptor import Field, Report, ReportDescriptor
from fwd.drivers.hid.digitizer import Digitizer, FeatureRef
from fwd.drivers.hid.units import extent_mm, unit_label

_FLAG_USAGES = {
    "has_contact_count": U.DG_CONTACT_COUNT,
    "has_scan_time": U.DG_SCAN_TIME,
    "has_tip_switch": U.DG_TIP_SWITCH,
    "has_in_range": U.DG_IN_RANGE,
    "has_confidence": U.DG_CONFIDENCE,
    "has_width": U.DG_WIDTH,
    "has_height": U.DG_HEIGHT,
    "has_azimuth": U.DG_AZIMUTH,
    "has_pressure": U.DG_TIP_PRESSURE,
}


def _elements(report: Report) -> list[tuple[Field, int, int]]:
    """(field, element index, usage) for every usage-bearing element of a report."""
    out: list[tuple[Field, int, int]] = []
    for f in report.fields:
        if not f.usages:
            continue
        if f.is_variable:
            out.extend((f, i, f.usage_at(i)) for i in range(f.count))
        else:
            out.extend((f, i, u) for i, u in enumerate(f.usages))
    return out


def _is_touch_report(report: Report) -> bool:
    if report.application in U.DIGITIZER_APPLICATIONS:
        return True
    return any(
        f.in_collection(U.DG_FINGER) is not None or {U.DG_CONTACT_ID, U.DG_TIP_SWITCH} & set(f.usages)
        for f in report.fields
    )


def _axis(f: Field) -> dict[str, Any]:
    extent = extent_mm(f.physical_min, f.physical_max, f.unit, f.unit_exponent)
    logical = f.logical_max - f.logical_min
    return {
        "logical_min": f.logical_min,
        "logical_max": f.logical_max,
        "physical_min": f.physical_min,
        "physical_max": f.physical_max,
        "unit_raw": f.unit,
        "unit_exponent": f.unit_exponent,
        "unit": unit_label(f.unit),
        "physical_extent_mm": None if extent is None else round(extent, 2),
        "resolution_units_per_mm": None if not extent else round(logical / extent, 2),
    }


def _touch_report(report: Report, uses_ids: bool) -> dict[str, Any]:
    elements = _elements(report)
    present = {u for _, _, u in elements}
    # a contact collection is one holding a Contact Identifier (Finger usage is often omitted)
    contacts = {f.collection.index for f, _, u in elements if u == U.DG_CONTACT_ID and f.collection}
    entry: dict[str, Any] = {
        "report_id": report.report_id if uses_ids else -1,
        "application": U.usage_name(report.application),
        "report_size_bytes": report.size_bytes(uses_ids),
        "contact_id_fields": sum(1 for _, _, u in elements if u == U.DG_CONTACT_ID),
        "contact_collections": len(contacts),
    }
    entry.update({key: usage in present for key, usage in _FLAG_USAGES.items()})
    entry["stylus_collection"] = any(f.in_collection(U.DG_STYLUS) is not None for f in report.fields)
    for f, _, u in elements:
        if u == U.DG_CONTACT_COUNT:
            entry["contact_count_logical_max"] = f.logical_max
            break
    for f, _, u in elements:
        if u == U.DG_SCAN_TIME:
            entry["scan_time"] = {
                "bits": f.size,
                "logical_max": f.logical_max,
                "unit_raw": f.unit,
                "unit_exponent": f.unit_exponent,
            }
            break
    for axis, usage in (("x", U.GD_X), ("y", U.GD_Y)):
        found = next((f for f, _, u in elements if u == usage), None)
        if found is not None:
            entry[axis] = _axis(found)
    return entry


def _feature(ref: FeatureRef | None, uses_ids: bool) -> dict[str, Any] | None:
    if ref is None:
        return None
    return {
        "report_id": ref.report_id if uses_ids else -1,
        "logical_max": ref.value.logical_max,
        "application": U.usage_name(ref.application),
    }


def summarize(descriptor: ReportDescriptor) -> dict[str, Any]:
    """The parsed_summary.json view of one descriptor, plus fwd's digitizer facts."""
    digitizer = Digitizer.from_descriptor(descriptor)
    ids = descriptor.uses_report_ids

    def id_list(kind: str) -> list[int]:
        return [rid if ids else -1 for rid in descriptor.report_ids(kind)]  # type: ignore[arg-type]

    touch = [_touch_report(r, ids) for r in descriptor.reports_of("input") if _is_touch_report(r)]
    applications = sorted(
        {U.usage_name(c.usage) for c in descriptor.collections if c.kind == 1 and c.parent is None}
    )
    features = digitizer.features
    summary: dict[str, Any] = {
        "size": len(descriptor.raw),
        "input_report_ids": id_list("input"),
        "feature_report_ids": id_list("feature"),
        "output_report_ids": id_list("output"),
        "reports": [
            {"type": r.report_type, "report_id": r.report_id if ids else -1, "application": U.usage_name(r.application)}
            for kind in ("feature", "input", "output")
            for r in descriptor.reports_of(kind)  # type: ignore[arg-type]
        ],
        "win8_certification_blob": digitizer.win8_blob,
        "contact_count_max_feature": _feature(digitizer.contact_count_max, ids),
        "input_mode_feature": _feature(digitizer.input_mode, ids),
        "latency_mode_feature": U.DG_LATENCY_MODE in features,
        "pad_type_feature": U.DG_PAD_TYPE in features,
        "surface_switch_feature": U.DG_SURFACE_SWITCH in features,
        "button_switch_feature": U.DG_BUTTON_SWITCH in features,
        "touch_reports": touch,
        "finger_slots_per_report": max((t["contact_collections"] for t in touch), default=0),
        "has_contact_count": any(t["has_contact_count"] for t in touch),
        "has_scan_time": any(t["has_scan_time"] for t in touch),
        "has_contact_count_max": digitizer.contact_count_max is not None,
        "applications": applications,
        # fwd's own view: what the decoder will do with this descriptor
        "fwd": _fwd_view(digitizer),
    }
    return summary


def _fwd_view(digitizer: Digitizer) -> dict[str, Any]:
    layouts = []
    for rid, lay in sorted(digitizer.inputs.items()):
        layouts.append(
            {
                "report_id": rid,
                "kind": lay.kind,
                "slots": len(lay.slots),
                "contact_count": lay.contact_count is not None,
                "scan_time": lay.scan_time is not None,
            }
        )
    return {"max_contacts": digitizer.max_contacts, "slots_per_report": digitizer.slots_per_report, "layouts": layouts}
