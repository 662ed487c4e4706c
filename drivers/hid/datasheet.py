"""A report descriptor as a human-readable datasheet (``fwd describe``)."""

from __future__ import annotations

from typing import Any

from fwd.drivers.hid.descriptor import ReportDescriptor
from fwd.drivers.hid.digitizer import Digitizer, InputLayout
from fwd.drivers.hid.geometry import build_geometry
from fwd.drivers.hid.quirks import class_for, quirks_for
from fwd.drivers.hid.summary import summarize
from fwd.drivers.hid.units import unit_label


def _axis_line(name: str, axis: dict[str, Any] | None) -> str:
    if axis is None:
        return f"      {name}: absent"
    extent = axis["physical_extent_mm"]
    size = f"{extent:.1f} mm" if extent is not None else "no physical size"
    res = axis["resolution_units_per_mm"]
    per_mm = f", {res:.2f} units/mm" if res else ""
    unit = unit_label(axis["unit_raw"]) or "no unit"
    if "^" in unit:
        unit += ", read as " + unit.split("^")[0]  # firmware slips such as 0x33 "inch cubed"
    return (
        f"      {name}: logical {axis['logical_min']}..{axis['logical_max']}, physical "
        f"{axis['physical_min']}..{axis['physical_max']} ({unit}, exponent {axis['unit_exponent']}) = {size}{per_mm}"
    )


def _report_lines(report: dict[str, Any], layout: InputLayout | None) -> list[str]:
    rid = report["report_id"]
    flags = [key.removeprefix("has_").replace("_", " ") for key, value in report.items() if key.startswith("has_") and value]
    kind = layout.kind if layout is not None else "not decoded"
    slots = len(layout.slots) if layout is not None else 0
    lines = [
        f"  input report {rid if rid >= 0 else '(no id)'}: {report['application']}, {report['report_size_bytes']} bytes, "
        f"{kind}, {slots} contact slot(s)",
        f"      carries: {', '.join(flags) or 'nothing fwd uses'}",
    ]
    if "scan_time" in report:
        scan = report["scan_time"]
        lines.append(f"      Scan Time: {scan['bits']} bit, wraps after {scan['logical_max']} (read as 100 us ticks)")
    lines.append(_axis_line("X", report.get("x")))
    lines.append(_axis_line("Y", report.get("y")))
    return lines


def datasheet(descriptor: bytes, *, name: str = "", bus: int = 3, vendor_id: int = 0, product_id: int = 0) -> str:
    """Several lines describing the digitizer: surface, contacts, reports, features, quirks."""
    parsed = ReportDescriptor.parse(descriptor)
    digitizer = Digitizer.from_descriptor(parsed)
    summary = summarize(parsed)
    title = name or "HID device"
    ids = f" (bus 0x{bus:02x}, {vendor_id:04x}:{product_id:04x})" if vendor_id or product_id else ""
    lines = [f"{title}{ids}", f"  descriptor: {len(descriptor)} bytes; applications: {', '.join(summary['applications'])}"]
    main = digitizer.main_finger_layout()
    if main is not None and main.slots and main.slots[0].x and main.slots[0].y:
        geometry = build_geometry(main.slots[0].x, main.slots[0].y, {})
        lines.append(
            f"  surface: {geometry.width_mm:.1f} x {geometry.height_mm:.1f} mm ({geometry.size_source}); "
            f"up to {digitizer.max_contacts} contacts, {digitizer.slots_per_report} per report"
            + (" (hybrid: a frame may span reports)" if digitizer.slots_per_report < digitizer.max_contacts else "")
        )
    else:
        lines.append("  surface: no finger report")
    lines.append("reports:")
    for report in summary["touch_reports"]:
        rid = report["report_id"]
        lines.extend(_report_lines(report, digitizer.inputs.get(rid if rid >= 0 else 0)))
    others = [r for r in summary["reports"] if r["type"] == "input" and not any(t["report_id"] == r["report_id"] for t in summary["touch_reports"])]
    for report in others:
        lines.append(f"  input report {report['report_id']}: {report['application']} (not contacts)")
    lines.append("features:")
    for label, key in (("Contact Count Maximum", "contact_count_max_feature"), ("Input Mode", "input_mode_feature")):
        feature = summary[key]
        lines.append(
            f"  {label}: report {feature['report_id']}, logical max {feature['logical_max']} ({feature['application']})"
            if feature
            else f"  {label}: absent"
        )
    lines.append(f"  Win8 certification blob: {'yes' if summary['win8_certification_blob'] else 'no'}")
    extras = [n for n, k in (("Latency Mode", "latency_mode_feature"), ("Surface Switch", "surface_switch_feature"), ("Button Switch", "button_switch_feature")) if summary[k]]
    if extras:
        lines.append(f"  also: {', '.join(extras)}")
    if digitizer.is_touch:
        cls = class_for(digitizer, bus, vendor_id, product_id)
        quirks = sorted(quirks_for(digitizer, bus, vendor_id, product_id))
        lines.append(f"hid-multitouch class {cls}: {', '.join(quirks) or 'no quirks'}")
    pens = [lay for lay in digitizer.inputs.values() if lay.kind == "pen"]
    if pens:
        lines.append(f"pen reports: {', '.join(str(p.report_id) for p in pens)} (contacts of kind 'pen')")
    return "\n".join(lines)
