"""HID facts for ``fwd diag``: hybrid frames, Scan Time wraps, timeout releases.

Only the decoder sees these, so the observer feeds the raw reports a HID source emitted
through a second instance of the decoder the driver itself uses (same descriptor, same
quirks): identical input, identical decoding, and its counters are the driver's facts.
Pure: reports and their times come in as data.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fwd.errors import ParseError
from fwd.model import DeviceInfo


class HidObserver:
    def __init__(
        self, descriptor: bytes, info: DeviceInfo, device_id: str, settings: Mapping[str, Any] | None = None
    ) -> None:
        """``settings``: the driver's decoder settings (its overrides and quirks)."""
        from fwd.drivers.hid.decoder import make_hid_decoder
        from fwd.drivers.orient import SETTINGS_KEY

        overrides = {k: v for k, v in (settings or {}).items() if k != SETTINGS_KEY}  # not the decoder's
        self.decoder = make_hid_decoder(descriptor, info, device_id, overrides)
        self.hybrid_frames = 0
        self.scan_time_wraps = 0
        self._continued_at_last_frame = 0
        self._last_scan: int | None = None

    def feed(self, t: float, kind: str, data: bytes) -> None:
        if kind != "hid":
            return
        try:
            released = self.decoder.tick(t)
            frames = self.decoder.feed(t, data)
        except ParseError:
            return  # the driver counts malformed reports itself
        del released
        if frames:
            continued = self.decoder.stats.continued_frames
            if continued > self._continued_at_last_frame:
                self.hybrid_frames += 1  # this frame was assembled from several reports
            self._continued_at_last_frame = continued
            self._note_scan_time(self.decoder.timebase.last_scan)

    def _note_scan_time(self, scan: int | None) -> None:
        if scan is None:
            return
        if self._last_scan is not None and scan < self._last_scan:
            self.scan_time_wraps += 1
        self._last_scan = scan

    def facts(self) -> dict[str, Any]:
        stats = self.decoder.stats
        return {
            "hybrid_frames": self.hybrid_frames,
            "continuation_reports": stats.continued_frames,
            "scan_time_wraps": self.scan_time_wraps,
            "scan_time_resyncs": self.decoder.timebase.resyncs,
            "timeout_releases": stats.timeout_releases,
            "quirks": ",".join(sorted(self.decoder.quirks)),
            "implementation": self.decoder.implementation,
        }
