"""HID report decoding throughput: fwd's decoder against hid-tools, same reports, same run.

Every corpus recording (../shared/corpus/hid/recordings) is decoded by
  fwd         make_hid_decoder(...).feed(t, report): values, quirks, frame assembly, mm,
              through the compiled frame reader (drivers/hid/_framereader.c) when built
  fwd-python  the same decoder kept in pure Python (accelerate=False)
  hid-tools   ReportDescriptor.get(id, size) + HidField.get_values() for every field
              (value extraction only; hid-tools is GPL and is used here as a yardstick)
and the table gives reports/s for each and its ratio to hid-tools.
Run: python bench/hid_decode.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fwd.drivers.hid import fastpath
from fwd.drivers.hid.decoder import make_hid_decoder
from fwd.drivers.hid.hidrecorder import RecordedHidDevice, read_hid_recording
from fwd.errors import FwdError

CORPUS = Path(__file__).resolve().parent.parent.parent / "shared" / "corpus" / "hid" / "recordings"
REPEAT = 3  # best of three passes over all reports


def load() -> list[RecordedHidDevice]:
    devices: list[RecordedHidDevice] = []
    for path in sorted(CORPUS.rglob("*.hid")):
        devices.extend(d for d in read_hid_recording(path) if d.reports)
    return devices


def run_fwd(devices: list[RecordedHidDevice], accelerate: bool = True) -> tuple[float, int]:
    best, count = float("inf"), 0
    for _ in range(REPEAT):
        count = 0
        decoders = [make_hid_decoder(d.descriptor, d.info, "bench", accelerate=accelerate) for d in devices]
        start = time.perf_counter()
        for device, decoder in zip(devices, decoders, strict=True):
            feed = decoder.feed
            for t, report in device.reports:
                try:
                    feed(t, report)
                except FwdError:
                    pass
                count += 1
        best = min(best, time.perf_counter() - start)
    return best, count


def run_hidtools(devices: list[RecordedHidDevice]) -> tuple[float, int]:
    from hidtools.hid import ReportDescriptor

    best, count = float("inf"), 0
    for _ in range(REPEAT):
        count = 0
        parsed = [ReportDescriptor.from_bytes(list(d.descriptor)) for d in devices]
        start = time.perf_counter()
        for device, rdesc in zip(devices, parsed, strict=True):
            numbered = any(r.numbered for r in rdesc.input_reports.values()) if hasattr(rdesc, "input_reports") else True
            for _, report in device.reports:
                data = list(report)
                report_id = data[0] if numbered else 0
                hid_report = rdesc.get(report_id, len(data))
                if hid_report is not None:
                    for field in hid_report.fields:
                        field.get_values(data)
                count += 1
        best = min(best, time.perf_counter() - start)
    return best, count


def main() -> int:
    if not CORPUS.is_dir():
        print(f"corpus not found at {CORPUS}", file=sys.stderr)
        return 1
    devices = load()
    rows = []
    if fastpath._framereader is not None:
        rows.append(("fwd", *run_fwd(devices)))
    else:
        print("the compiled frame reader is not built: fwd runs in pure Python only", file=sys.stderr)
    rows.append(("fwd-python", *run_fwd(devices, accelerate=False)))
    try:
        rows.append(("hid-tools", *run_hidtools(devices)))
    except ImportError:
        print("hid-tools is not installed (pip install hid-tools): no yardstick", file=sys.stderr)
    tools = next((n / s for name, s, n in rows if name == "hid-tools"), None)
    print(f"{len(devices)} devices, {rows[0][2]} reports, best of {REPEAT} passes")
    print(f"{'decoder':<12}{'seconds':>10}{'reports/s':>14}{'us/report':>12}{'x hid-tools':>13}")
    for name, seconds, count in rows:
        rate = count / seconds
        ratio = f"{rate / tools:.1f}x" if tools else "-"
        print(f"{name:<12}{seconds:>10.3f}{rate:>14,.0f}{1e6 / rate:>12.2f}{ratio:>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
