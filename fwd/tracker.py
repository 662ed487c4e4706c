"""Frames -> touch events (down / move / up) with stable touch ids (DESIGN §5).

Drivers emit frames that hold every live contact; the tracker diffs consecutive frames of
each device. Device contact ids are often reused (HID slots, TUIO cursor ids), so the
tracker gives every touch its own id, unique within the stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from fwd.model import Contact, Frame, Touch, TouchEvent


@dataclass(slots=True)
class _DeviceState:
    live: dict[int, Touch] = field(default_factory=dict)  # device contact id -> touch
    last_seen: dict[int, float] = field(default_factory=dict)
    last_t: float = float("-inf")


class Tracker:
    """A state machine: ``feed(frame) -> events``, ``tick(t)`` and ``flush()``.

    ``release_timeout`` releases a touch whose device went silent (no frame at all for that
    long) so that a lost final report never leaves a ghost finger.
    """

    def __init__(self, release_timeout: float = 0.25) -> None:
        self.release_timeout = release_timeout
        self._devices: dict[str, _DeviceState] = {}
        self._next_id = 1
        self.timeout_releases = 0
        self.backwards_frames = 0

    def feed(self, frame: Frame) -> list[TouchEvent]:
        state = self._devices.setdefault(frame.device, _DeviceState())
        if frame.t < state.last_t:
            self.backwards_frames += 1  # time never goes backwards in what we emit
            frame = replace(frame, t=state.last_t)
        state.last_t = frame.t
        events: list[TouchEvent] = []
        present: set[int] = set()
        for contact in frame.contacts:
            if contact.id in present:
                continue  # a duplicate id within one frame: keep the first
            present.add(contact.id)
            touch = state.live.get(contact.id)
            if touch is None:
                touch = Touch(id=self._next_id, device=frame.device)
                self._next_id += 1
                state.live[contact.id] = touch
                kind = "down"
            else:
                kind = "move"
            sample = contact.restamped(touch.id, frame.t)
            touch.samples.append(sample)
            state.last_seen[contact.id] = frame.t
            events.append(TouchEvent(kind, sample, frame.device, touch))
        for device_id in [i for i in state.live if i not in present]:
            events.append(self._release(state, frame.device, device_id, frame.t))
        return events

    def tick(self, t: float) -> list[TouchEvent]:
        """Release touches of devices that have sent nothing for ``release_timeout``."""
        events: list[TouchEvent] = []
        for device, state in self._devices.items():
            if state.live and t - state.last_t >= self.release_timeout:
                for device_id in list(state.live):
                    self.timeout_releases += 1
                    events.append(self._release(state, device, device_id, state.last_t))
        return events

    def flush(self) -> list[TouchEvent]:
        """End of stream: release every live touch at its device's last time."""
        events: list[TouchEvent] = []
        for device, state in self._devices.items():
            for device_id in list(state.live):
                events.append(self._release(state, device, device_id, state.last_t))
        return events

    @property
    def live_count(self) -> int:
        return sum(len(s.live) for s in self._devices.values())

    def _release(self, state: _DeviceState, device: str, device_id: int, t: float) -> TouchEvent:
        touch = state.live.pop(device_id)
        state.last_seen.pop(device_id, None)
        last: Contact = touch.samples[-1]
        if t > last.t:
            # the touch was present until somewhere before t; the frame that lost it is the
            # first time we know it is up
            last = replace(last, t=t)
            touch.samples.append(last)
        return TouchEvent("up", last, device, touch)
