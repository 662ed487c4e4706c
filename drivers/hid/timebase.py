"""Frame times for HID digitizers: host receive time, refined by the device's Scan Time.

Scan Time counts in 100 us whatever unit the descriptor declares (the Linux kernel's
hid-multitouch reads it the same way). Deltas are unwrapped modulo ``logical_max + 1`` and applied to the
previous frame time while they agree with the host clock; after a silence longer than
:data:`RESYNC_AFTER_S` or a disagreement beyond :data:`MAX_DRIFT_S` fwd resynchronises to
host time. Time never goes backwards.
"""

from __future__ import annotations

from dataclasses import dataclass

SCAN_TIME_UNIT_S = 100e-6
RESYNC_AFTER_S = 1.0  # kernel MAX_TIMESTAMP_INTERVAL
MAX_DRIFT_S = 0.05


@dataclass(slots=True)
class Timebase:
    unit_s: float = SCAN_TIME_UNIT_S
    last_t: float | None = None
    last_host: float | None = None
    last_scan: int | None = None
    resyncs: int = 0

    def frame_time(self, host_t: float, scan: int | None, modulus: int) -> float:
        """The time of a frame received at ``host_t`` carrying Scan Time ``scan``."""
        t = host_t
        last_t, last_host, last_scan = self.last_t, self.last_host, self.last_scan
        if (
            scan is not None
            and last_scan is not None
            and last_t is not None
            and last_host is not None
            and 0.0 <= host_t - last_host <= RESYNC_AFTER_S
        ):
            delta = (scan - last_scan) % modulus if modulus > 0 else 0
            device_t = last_t + delta * self.unit_s
            if abs(device_t - host_t) <= MAX_DRIFT_S:
                t = device_t
            else:
                self.resyncs += 1
        self.last_host = host_t
        self.last_scan = scan
        if last_t is not None and t < last_t:  # advance(), inline: this runs once a frame
            t = last_t
        self.last_t = t
        return t

    def advance(self, t: float) -> float:
        """Move to ``t`` or stay where we are: the clock is monotonic."""
        if self.last_t is not None and t < self.last_t:
            t = self.last_t
        self.last_t = t
        return t
