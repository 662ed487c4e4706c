"""Device diagnostics: what a person checking a touch table needs to know (pure).

Fed the frame stream and the raw-record stream of one source (time is data), it measures
report and frame rates, contacts per frame, timing jitter, late and dropped frames,
contacts released by timeout and stuck ("ghost") contacts, and coverage of the active
area; :meth:`Diagnostics.report` adds the driver's parse errors and decoder facts and
turns everything into verdicts, one line per problem found.

Two derivations need explaining:

- *Late/dropped frames*: while a contact is down a digitizer reports at its scan rate, so
  an interval between frames longer than 1.5 nominal intervals (the median while touched)
  means frames were lost or late; the number lost is ``round(gap / nominal) - 1``.
  Intervals after a frame with no contact are idle time, not jitter.
- *Timeout releases*: when a source has raw records, a frame that arrives with no raw
  record since the previous frame was made by the decoder's timeout (the device never
  reported the lift-off), so the contacts it removes were released by timeout.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from fwd.model import Contact, DeviceInfo, Frame, json_value

Level = Literal["problem", "warning"]

#: an interval this many nominal intervals long means frames were lost or late
LATE_FACTOR = 1.5
#: frame rates under this make finger-walking contacts too coarse (steps last ~100 ms)
MIN_FRAME_RATE_HZ = 50.0
#: jitter above this fraction of the nominal interval is reported
MAX_JITTER_FRACTION = 0.25
#: coverage under this fraction of the grid suggests a wrong size, rotation or a dead zone
MIN_COVERAGE = 0.2
#: samples kept per contact for the plot; diagnosis sessions are short
MAX_SAMPLES = 200_000


@dataclass(slots=True)
class ContactTrack:
    """One contact's life as seen in the frame stream."""

    id: int
    t_first: float
    t_last: float
    x0: float
    y0: float
    max_distance_mm: float = 0.0
    released_by_timeout: bool = False
    samples: list[Contact] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.t_last - self.t_first


@dataclass(frozen=True, slots=True)
class Verdict:
    level: Level
    text: str

    def line(self) -> str:
        return f"{self.level.upper()}: {self.text}"


@dataclass(slots=True)
class DiagReport:
    """Everything :meth:`Diagnostics.report` found; ``to_json`` for ``--json``."""

    device: DeviceInfo | None
    frames: int
    reports: int
    duration_s: float
    frame_rate_hz: float
    mean_frame_rate_hz: float
    report_rate_hz: float
    contacts_per_frame: dict[int, int]
    time_with_contacts: dict[str, float]
    nominal_interval_ms: float
    jitter_ms: float
    interval_p99_ms: float
    late_frames: int
    late_frames_walking: int
    dropped_frames: int
    out_of_order_frames: int
    driver_drops: int
    parse_errors: dict[str, int]
    discarded: dict[str, int]
    contacts: int
    timeout_releases: int
    stuck_contacts: int
    duplicate_ids: int
    unconfident_samples: int
    invalid_positions: int
    outside_area: int
    coverage: float
    extent_mm: tuple[float, float, float, float]
    decoder: dict[str, Any]
    verdicts: list[Verdict]

    def to_json(self) -> dict[str, Any]:
        data = {name: getattr(self, name) for name in self.__slots__}  # type: ignore[attr-defined]
        data["device"] = self.device.to_json() if self.device else None
        data["contacts_per_frame"] = {str(k): v for k, v in self.contacts_per_frame.items()}
        data["verdicts"] = [{"level": v.level, "text": v.text} for v in self.verdicts]
        return json_value(data)

    def lines(self) -> list[str]:
        """The human-readable report."""
        out: list[str] = []
        if self.device is not None:
            d = self.device
            out.append(f"device: {d.name} ({d.uri}) bus {d.bus} {d.vendor_id:04x}:{d.product_id:04x}")
            out.append(
                f"  active area {_mm(d.width_mm)} x {_mm(d.height_mm)}, up to {d.max_contacts} contacts"
                + (f", reports at {d.report_rate_hz:g} Hz" if math.isfinite(d.report_rate_hz) else "")
            )
        out.append(
            f"frames: {self.frames} in {self.duration_s:.2f} s ({self.frame_rate_hz:.1f} Hz while touched, "
            f"{self.mean_frame_rate_hz:.1f} Hz overall); "
            f"raw reports: {self.reports} ({self.report_rate_hz:.1f} Hz while touched)"
        )
        histogram = ", ".join(f"{k}: {v}" for k, v in sorted(self.contacts_per_frame.items()))
        out.append(f"contacts per frame: {histogram or 'none'}")
        shares = ", ".join(f"{k}: {v:.0%}" for k, v in self.time_with_contacts.items())
        out.append(f"time with 0/1/2/3+ contacts: {shares or 'n/a'}")
        out.append(
            f"timing: nominal interval {self.nominal_interval_ms:.2f} ms, jitter {self.jitter_ms:.2f} ms, "
            f"p99 {self.interval_p99_ms:.2f} ms"
        )
        out.append(
            f"late frames: {self.late_frames} ({self.late_frames_walking} with 1-2 contacts; about "
            f"{self.dropped_frames} lost), out of order: "
            f"{self.out_of_order_frames}, dropped by the driver: {self.driver_drops}"
        )
        errors = ", ".join(f"{k}: {v}" for k, v in sorted(self.parse_errors.items()))
        out.append(f"parse errors: {errors or 'none'}")
        discarded = ", ".join(f"{k}: {v}" for k, v in sorted(self.discarded.items()))
        out.append(f"discarded: {discarded or 'none'}")
        out.append(
            f"contacts: {self.contacts}; released by timeout: {self.timeout_releases}; "
            f"stuck: {self.stuck_contacts}; duplicate ids: {self.duplicate_ids}; "
            f"not confident (palm): {self.unconfident_samples} samples"
        )
        x0, y0, x1, y1 = self.extent_mm
        out.append(
            f"coverage: {self.coverage:.0%} of the active area; contacts span "
            f"x {x0:.1f}..{x1:.1f} mm, y {y0:.1f}..{y1:.1f} mm; outside the area: {self.outside_area}"
        )
        if self.decoder:
            out.append("decoder: " + ", ".join(f"{k}: {v}" for k, v in sorted(self.decoder.items())))
        out.extend(v.line() for v in self.verdicts)
        if not any(v.level == "problem" for v in self.verdicts):
            out.append("OK: no problems found")
        return out


def _mm(value: float) -> str:
    return f"{value:.1f} mm" if math.isfinite(value) else "unknown"


class Diagnostics:
    """Accumulates a frame stream and a raw-record stream; pure."""

    def __init__(
        self,
        info: DeviceInfo | None = None,
        *,
        grid: int = 10,
        stuck_after_s: float = 10.0,
        stuck_radius_mm: float = 2.0,
    ) -> None:
        self.info = info
        self.grid = grid
        self.stuck_after_s = stuck_after_s
        self.stuck_radius_mm = stuck_radius_mm
        self.frames = 0
        self.reports = 0
        self.frame_times: list[float] = []
        self.frame_counts: list[int] = []
        self.tracks: dict[int, ContactTrack] = {}
        self.finished: list[ContactTrack] = []
        self.duplicate_ids = 0
        self.unconfident_samples = 0
        self.invalid_positions = 0
        self.out_of_order = 0
        self._raw_since_frame = 0
        self._samples = 0
        #: (x_min, y_min, x_max, y_max) of every valid contact sample
        self.extent: tuple[float, float, float, float] = (math.inf, math.inf, -math.inf, -math.inf)
        self._cells: set[tuple[int, int]] = set()
        self._outside = 0
        self._area: tuple[float, float] | None = None
        self._positioned = 0

    # -- feeding -------------------------------------------------------------------
    def add_raw(self, t: float, kind: str, data: bytes) -> None:
        """One raw record (a HID report, an OSC datagram) as the driver received it."""
        self.reports += 1
        self._raw_since_frame += 1

    def add_frame(self, frame: Frame) -> None:
        if self.frame_times and frame.t < self.frame_times[-1]:
            self.out_of_order += 1
        made_by_timeout = self.reports > 0 and self._raw_since_frame == 0
        self._raw_since_frame = 0
        self.frames += 1
        self.frame_times.append(frame.t)
        self.frame_counts.append(len(frame.contacts))
        present: set[int] = set()
        for contact in frame.contacts:
            if contact.id in present:
                self.duplicate_ids += 1
                continue
            present.add(contact.id)
            self._add_contact(frame.t, contact)
        for gone in [cid for cid in self.tracks if cid not in present]:
            track = self.tracks.pop(gone)
            track.released_by_timeout = made_by_timeout
            self.finished.append(track)

    def _add_contact(self, t: float, contact: Contact) -> None:
        if not contact.confidence:
            self.unconfident_samples += 1
        if not (math.isfinite(contact.x) and math.isfinite(contact.y)):
            self.invalid_positions += 1
            return
        track = self.tracks.get(contact.id)
        if track is None:
            track = ContactTrack(contact.id, t, t, contact.x, contact.y)
            self.tracks[contact.id] = track
        track.t_last = t
        distance = math.hypot(contact.x - track.x0, contact.y - track.y0)
        track.max_distance_mm = max(track.max_distance_mm, distance)
        self._cover(contact.x, contact.y)
        if self._samples < MAX_SAMPLES:
            track.samples.append(contact)
            self._samples += 1

    # -- results -------------------------------------------------------------------
    @property
    def all_tracks(self) -> list[ContactTrack]:
        return [*self.finished, *self.tracks.values()]

    def report(
        self,
        parse_errors: Mapping[str, int] | None = None,
        driver_drops: int = 0,
        decoder: Mapping[str, Any] | None = None,
        discarded: Mapping[str, int] | None = None,
    ) -> DiagReport:
        """The findings so far, with the driver's counters (``discarded``: what its decoder
        threw away, by reason) and the decoder's own facts."""
        parse_errors = dict(parse_errors or {})
        decoder = dict(decoder or {})
        times = np.asarray(self.frame_times, dtype=float)
        duration = float(times.max() - times.min()) if times.size > 1 else 0.0
        timing = _timing(times, np.asarray(self.frame_counts))
        tracks = self.all_tracks
        coverage, outside, extent = self._coverage()
        counts = np.asarray(self.frame_counts)
        touched_s = float(np.diff(times)[counts[:-1] > 0].sum()) if times.size > 1 else 0.0
        timeout_releases = int(decoder.get("timeout_releases", sum(t.released_by_timeout for t in tracks)))
        report = DiagReport(
            device=self.info,
            frames=self.frames,
            reports=self.reports,
            duration_s=duration,
            frame_rate_hz=1.0 / timing["nominal"] if math.isfinite(timing["nominal"]) else 0.0,
            mean_frame_rate_hz=(self.frames - 1) / duration if duration > 0 else 0.0,
            report_rate_hz=self.reports / touched_s if touched_s > 0 and self.reports else 0.0,
            contacts_per_frame=dict(sorted(Counter(self.frame_counts).items())),
            time_with_contacts=_time_shares(times, np.asarray(self.frame_counts)),
            nominal_interval_ms=timing["nominal"] * 1000,
            jitter_ms=timing["jitter"] * 1000,
            interval_p99_ms=timing["p99"] * 1000,
            late_frames=int(timing["late"]),
            late_frames_walking=int(timing["late_walking"]),
            dropped_frames=int(timing["dropped"]),
            out_of_order_frames=self.out_of_order,
            driver_drops=driver_drops,
            parse_errors=parse_errors,
            discarded=dict(discarded or {}),
            contacts=len(tracks),
            timeout_releases=timeout_releases,
            stuck_contacts=sum(
                1 for t in tracks
                if t.duration >= self.stuck_after_s and t.max_distance_mm <= self.stuck_radius_mm
            ),
            duplicate_ids=self.duplicate_ids,
            unconfident_samples=self.unconfident_samples,
            invalid_positions=self.invalid_positions,
            outside_area=outside,
            coverage=coverage,
            extent_mm=extent,
            decoder=decoder,
            verdicts=[],
        )
        report.verdicts = verdicts(report)
        return report

    def _cover(self, x: float, y: float) -> None:
        """Online coverage: constant memory however long the diagnosis runs."""
        x0, y0, x1, y1 = self.extent
        self.extent = (min(x0, x), min(y0, y), max(x1, x), max(y1, y))
        self._positioned += 1
        if self._positioned == 1:
            width = self.info.width_mm if self.info else math.nan
            height = self.info.height_mm if self.info else math.nan
            if math.isfinite(width) and math.isfinite(height) and width > 0 and height > 0:
                self._area = (width, height)
        if self._area is None:
            return
        width, height = self._area
        if not (0 <= x <= width and 0 <= y <= height):
            self._outside += 1
            return
        cell = (min(int(x / width * self.grid), self.grid - 1), min(int(y / height * self.grid), self.grid - 1))
        self._cells.add(cell)

    def _coverage(self) -> tuple[float, int, tuple[float, float, float, float]]:
        if not self._positioned:
            return 0.0, 0, (math.nan,) * 4  # type: ignore[return-value]
        if self._area is None:
            return math.nan, 0, self.extent
        return len(self._cells) / self.grid**2, self._outside, self.extent


def _timing(times: np.ndarray, counts: np.ndarray) -> dict[str, float]:
    """Nominal interval, jitter, p99, late and dropped frames, over touched intervals."""
    empty = {"nominal": math.nan, "jitter": math.nan, "p99": math.nan, "late": 0, "dropped": 0, "late_walking": 0}
    if times.size < 3:
        return empty
    intervals = np.diff(times)
    touched = intervals[(counts[:-1] > 0) & (intervals > 0)]
    if touched.size < 2:
        return empty
    nominal = float(np.median(touched))
    regular = touched[touched <= LATE_FACTOR * nominal]
    late = touched[touched > LATE_FACTOR * nominal]
    held = counts[:-1][(counts[:-1] > 0) & (intervals > 0)]
    return {
        "nominal": nominal,
        "jitter": float(np.std(regular)),
        "p99": float(np.percentile(touched, 99)),
        "late": float(late.size),
        "dropped": float(np.sum(np.maximum(np.round(late / nominal) - 1, 1))),
        # late intervals while at most two fingers were down: what finger walking uses
        "late_walking": float(np.sum((touched > LATE_FACTOR * nominal) & (held <= 2))),
    }


def _time_shares(times: np.ndarray, counts: np.ndarray) -> dict[str, float]:
    """Share of the stream's time with 0, 1, 2 and 3+ contacts (the paper's Figure 5)."""
    if times.size < 2:
        return {}
    held = np.diff(times)
    total = float(held.sum())
    if total <= 0:
        return {}
    bins = np.minimum(counts[:-1], 3)
    return {label: float(held[bins == n].sum() / total) for n, label in enumerate(("0", "1", "2", "3+"))}


#: discard reasons that mean something is wrong, and what each says (the others, such as
#: reports that carry no contacts or duplicates a quirk drops, are the device's normal)
DISCARD_VERDICTS: dict[str, tuple[Level, str]] = {
    "too_many_contacts": ("problem", "{n} contacts beyond the per-frame limit were dropped (a broken or "
                                     "misconfigured sender)"),
    "too_many_sources": ("problem", "{n} frames from sources beyond the limit were dropped (a broken or "
                                    "misconfigured sender)"),
    "out_of_range": ("problem", "{n} positions outside 0..1 were dropped (a broken or misconfigured sender)"),
    "unknown_report_ids": ("problem", "{n} report(s) with an id the descriptor does not declare were ignored "
                                      "(a wrong descriptor, or another device's reports)"),
    "syn_dropped": ("problem", "the kernel's event buffer overflowed {n} time(s) (SYN_DROPPED: fwd read too "
                               "slowly, or the host is busy); the events up to each next report were dropped"),
    "out_of_range_slots": ("problem", "{n} contact slot(s) outside the device's range were ignored (a broken "
                                      "driver or recording)"),
    "torn_last_lines": ("warning", "the recording's last line was cut off and ignored (the recorder was "
                                   "interrupted)"),
}


def verdicts(report: DiagReport) -> list[Verdict]:
    """One line per problem found, with what to do about it."""
    found: list[Verdict] = []

    def add(level: Level, text: str) -> None:
        found.append(Verdict(level, text))

    if report.frames == 0:
        add("problem", "no frames: the source sent nothing (touch the table while diagnosing)")
        return found
    if report.contacts == 0:
        add("problem", "no contacts in any frame: touch the table while diagnosing")
    # compared as printed: a 20.00 ms interval is 50.0 Hz, not a hair under it
    if report.frame_rate_hz and round(report.frame_rate_hz, 1) < MIN_FRAME_RATE_HZ and report.duration_s > 0:
        rate = report.frame_rate_hz
        add("warning", f"frame rate {rate:.1f} Hz is low for finger walking (want {MIN_FRAME_RATE_HZ:g} Hz or more)")
    nominal = report.nominal_interval_ms
    if math.isfinite(nominal) and report.jitter_ms > MAX_JITTER_FRACTION * nominal:
        add("warning", f"timing jitter {report.jitter_ms:.2f} ms is over {MAX_JITTER_FRACTION:.0%} of the "
                       f"{nominal:.2f} ms frame interval (busy host or USB hub?)")
    if report.late_frames_walking:
        add("problem", f"{report.late_frames_walking} late frame(s) with one or two contacts, about "
                       f"{report.dropped_frames} frame(s) lost in all (USB bandwidth, a busy host, or the device "
                       "skipping scans)")
    elif report.late_frames:
        add("warning", f"{report.late_frames} late frame(s), all with three or more contacts: the device "
                       "scans slower with many fingers down (finger walking uses two)")
    if report.out_of_order_frames:
        add("problem", f"{report.out_of_order_frames} frame(s) out of time order")
    if report.driver_drops:
        add("problem", f"the driver dropped {report.driver_drops} late or out-of-sequence frame(s)")
    if report.decoder.get("kernel_drops"):
        add("problem", f"the kernel dropped {report.decoder['kernel_drops']} datagram(s) before fwd read them "
                       "(its receive buffer was full: the sender is faster than fwd reads, or the host is busy)")
    for key in ("scan_time_gaps", "fseq_gaps"):
        if report.decoder.get(key):
            add("problem", f"{report.decoder[key]} {key.replace('_', ' ')} (frames the device made but fwd never saw)")
    facts = report.decoder
    if facts.get("fseq_late_frames"):
        add("problem", f"{facts['fseq_late_frames']} TUIO frame(s) arrived out of order (an older fseq) and "
                       "were dropped (a lossy network, or two trackers sending as one source)")
    if facts.get("restarts"):
        add("warning", f"the TUIO tracker restarted {facts['restarts']} time(s) (fseq went back to the start)")
    for key, (level, text) in DISCARD_VERDICTS.items():
        if report.discarded.get(key):
            add(level, text.format(n=report.discarded[key]))
    if report.decoder.get("scan_time_resyncs"):
        add("warning", f"{report.decoder['scan_time_resyncs']} Scan Time resync(s): device time disagreed "
                       "with host time (a wrong Scan Time unit or wrap point, or reports delayed on the way)")
    if report.parse_errors:
        kinds = ", ".join(f"{k}: {v}" for k, v in sorted(report.parse_errors.items()))
        add("problem", f"{sum(report.parse_errors.values())} malformed record(s) ({kinds})")
    if report.timeout_releases:
        add("problem", f"{report.timeout_releases} contact(s) released by timeout: the device did not report "
                       "their lift-off (try the quirk NOT_SEEN_MEANS_UP)")
    if report.stuck_contacts:
        add("problem", f"{report.stuck_contacts} stuck contact(s) that never moved (ghost touches: dirt, "
                       "a resting object, or a miscalibrated sensor)")
    if report.duplicate_ids:
        add("problem", f"{report.duplicate_ids} contact id(s) repeated within a frame (try IGNORE_DUPLICATES)")
    if report.invalid_positions:
        add("problem", f"{report.invalid_positions} contact sample(s) without a valid position")
    if report.outside_area:
        add("warning", f"{report.outside_area} contact sample(s) outside the active area: its size may be "
                       "wrong (set width_mm/height_mm for the device)")
    if math.isfinite(report.coverage) and report.contacts and report.coverage < MIN_COVERAGE:
        add("warning", f"contacts covered only {report.coverage:.0%} of the active area (touch all of it to "
                       "check for dead zones, size or rotation)")
    if math.isnan(report.coverage) and report.contacts:
        add("warning", "the device's size is unknown: coordinates cannot be checked against its active area")
    max_contacts = report.device.max_contacts if report.device else 0
    if max_contacts and report.contacts_per_frame and max(report.contacts_per_frame) > max_contacts:
        add("problem", f"frames held more contacts ({max(report.contacts_per_frame)}) than the device's "
                       f"maximum ({max_contacts})")
    return found
