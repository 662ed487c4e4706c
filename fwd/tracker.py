"""Frames -> touch events (down / move / up) with stable touch ids.

Drivers emit frames that hold every live contact; the tracker diffs consecutive frames of
each device. ``Contact.id`` in a driver's frame is the device's name for a contact while
it is down, and may be reused later (HID slots, TUIO session ids, evdev tracking ids); the
tracker alone gives touch ids (``Touch.id``, and ``Contact.id`` of every sample it emits),
unique within the stream. Nothing downstream sees a driver's contact ids.

Who ends a contact: the driver, when it says so (``Driver.releases_contacts``): a frame
that leaves a contact out ends it, and a silent device keeps its resting fingers down. Only
for drivers that cannot tell a resting finger from a lost one does the tracker release
the touches of a device that sent nothing for ``release_timeout``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from fwd.model import Contact, Frame, Touch, TouchEvent


@dataclass(slots=True)
class _DeviceState:
    live: dict[int, Touch] = field(default_factory=dict)  # device contact id -> touch
    last_t: float = float("-inf")


#: the last resort for a driver that cannot release its own contacts: TUIO-like senders may
#: say nothing while a finger holds still, so a shorter silence is no proof of a lift
RELEASE_TIMEOUT_S = 1.0


class Tracker:
    """A state machine: ``feed(frame) -> events``, ``tick(t)`` and ``flush()``.

    ``release_timeout`` releases a touch whose device went silent (no frame at all for that
    long) so that a lost final report never leaves a ghost finger; ``None`` never does, for
    a driver that releases its own contacts.
    """

    def __init__(self, release_timeout: float | None = RELEASE_TIMEOUT_S) -> None:
        self.release_timeout = release_timeout
        self._devices: dict[str, _DeviceState] = {}
        self._next_id = 1
        self.timeout_releases = 0
        self.backwards_frames = 0

    def feed(self, frame: Frame) -> list[TouchEvent]:
        state = self._devices.get(frame.device)
        if state is None:
            state = self._devices[frame.device] = _DeviceState()
        if frame.t < state.last_t:
            self.backwards_frames += 1  # time never goes backwards in what we emit
            frame = replace(frame, t=state.last_t)
        t, device, live = frame.t, frame.device, state.live
        state.last_t = t
        events: list[TouchEvent] = []
        present: set[int] = set()
        for contact in frame.contacts:
            contact_id = contact.id
            if contact_id in present:
                continue  # a duplicate id within one frame: keep the first
            present.add(contact_id)
            touch = live.get(contact_id)
            if touch is None:
                touch = live[contact_id] = Touch(id=self._next_id, device=device)
                self._next_id += 1
                kind = "down"
            else:
                kind = "move"
            if contact_id == touch.id and contact.t == t:
                sample = contact  # already under the touch's id at the frame's time: a value, shared
            else:
                sample = contact.restamped(touch.id, t)
            touch.samples.append(sample)
            events.append(TouchEvent(kind, sample, device, touch))
        if len(present) != len(live):  # some touch was left out: it is up
            for device_id in [i for i in live if i not in present]:
                events.append(self._release(state, device, device_id, t))
        return events

    def tick(self, t: float) -> list[TouchEvent]:
        """Release touches of devices that have sent nothing for ``release_timeout``."""
        events: list[TouchEvent] = []
        if self.release_timeout is None:
            return events  # the driver ends its own contacts
        for device, state in self._devices.items():
            if state.live and t - state.last_t >= self.release_timeout:
                for device_id in list(state.live):
                    self.timeout_releases += 1
                    events.append(self._release(state, device, device_id, state.last_t))
        return events

    def next_release(self) -> float:
        """The time from which :meth:`tick` releases a silent device's touches; inf if none can be."""
        due = math.inf
        if self.release_timeout is not None:
            for state in self._devices.values():
                if state.live:
                    due = min(due, state.last_t + self.release_timeout)
        return due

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
        last: Contact = touch.samples[-1]
        if t > last.t:
            # the touch was present until somewhere before t; the frame that lost it is the
            # first time we know it is up
            last = replace(last, t=t)
            touch.samples.append(last)
        return TouchEvent("up", last, device, touch)
