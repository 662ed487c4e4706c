"""The daemon's live stage: a live character for every performance under way, and its
``pose`` messages at a fixed rate of stream time.

It is fed the pipeline's steps (touch lifts, landings, merges, decided footprints) and asked
for the poses due up to a stream time; it never blocks and keeps no thread. The provisional
type is asked again at every landing and decided footprint; a different guess is taken when
the classifier gives it at least ``SWITCH_PROBABILITY`` or guesses it twice running, so one
odd footprint does not make the character change gait back and forth.

A performer's poses are worked out only while somebody takes them (``wants``, asked with the
performer's pose topic). Meanwhile its pose clock runs on: the poses due are passed over as a
stalled loop's are (counted in ``unwanted``), nothing is computed and the loop is not woken
for them, so a subscriber that comes gets the next pose due, on the same grid of frame
numbers. What the character is told (landings, lifts, types) it is told all along, so that
pose is right; a performance's skeleton and final pose go out whoever listens.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fwd import wire
from fwd.analysis.provisional import Guess, provisional_type
from fwd.analyzing import DEFAULT_FINGER_MM
from fwd.model import Footprint, Performance
from fwd.motion.gaits import LOCOMOTION_TYPES
from fwd.motion.live import GaitSampler, LiveCharacter, LivePose
from fwd.pipeline import Step

Message = tuple[str, str, dict[str, Any]]  # (kind, device, body)
SWITCH_PROBABILITY = 0.5
#: further behind than this (a stalled or starved loop): skip to now. A pose sent late is
#: of no use to a player at the rate, and computing it holds up the frames behind it
MAX_BACKLOG_FRAMES = 1
#: a live source's pose may be worked out this long before its time, or after it, so that it
#: shares a wake of the loop with a frame or another pose instead of waking it alone
POSE_SLACK_S = 0.002
POSITION_DECIMALS = 2  # mm
ROTATION_DECIMALS = 5


@dataclass
class _Performer:
    performance: Performance
    slot: str
    device: str
    character: LiveCharacter
    t0: float
    #: its poses' topic, which ``LiveStage.wants`` is asked with
    topic: bytes
    frame: int = 0
    footprints: dict[tuple[int, ...], Footprint] = field(default_factory=dict)
    last_guess: str = ""
    last_pose: LivePose | None = None
    #: the performance ended and waits for its analysis: no more poses until its final one
    ended: bool = False
    #: the last pose's root, feet and joints as sent (a still character's next pose shares them)
    sent: tuple[list[float], dict[str, list[float]], list[list[float]]] | None = None

    def footprint_list(self) -> list[Footprint]:
        return sorted(self.footprints.values(), key=lambda f: f.t_down)


class LiveStage:
    def __init__(self, rate_hz: float = 60.0, finger_mm: float | None = None, model: Any = None) -> None:
        if not rate_hz > 0:
            raise ValueError(f"a live stage poses at a positive rate, got {rate_hz!r} Hz")
        self.rate_hz = float(rate_hz)
        #: seconds between poses (an attribute: every pass of the loop reads it)
        self.period = 1.0 / self.rate_hz
        self.finger_mm = finger_mm if finger_mm and math.isfinite(finger_mm) else DEFAULT_FINGER_MM
        self.model = model
        self._performers: dict[int, _Performer] = {}
        #: a pose topic -> whether anybody takes its poses now (None: always)
        self.wants: Callable[[bytes], bool] | None = None
        self.poses = 0
        #: poses passed over because nobody took them
        self.unwanted = 0

    def stats(self) -> dict[str, int]:
        return {"poses": self.poses, "unwanted": self.unwanted}

    @staticmethod
    def prepare() -> None:
        """Make every gait type's clip data now (tens of ms each, once per process), so
        the first performer of a type does not hold up the work loop's frames."""
        for locomotion_type in LOCOMOTION_TYPES:
            GaitSampler.of(locomotion_type)

    # -- pipeline input ----------------------------------------------------------------
    def observe(self, slot: str, label: dict[str, str], step: Step) -> list[Message]:
        """Take one pipeline step of device slot ``slot``; returns skeleton messages of the
        performances it began (``label`` maps a driver's device id to its topic name)."""
        out: list[Message] = []
        for event in step.touch_events:
            if event.kind == "up":
                for performer in self._of_slot(slot):
                    performer.character.lift(event.contact.id, event.contact.t)
        for event in step.segment_events:
            perf = event.performance
            if event.kind == "begin":
                out.append(self._begin(slot, label.get(perf.device, perf.device or slot), perf))
                continue
            performer = self._performers.get(perf.index)
            if performer is None or event.footprint is None:
                continue
            if event.kind == "footprint":
                self._land(performer, event.footprint)
            elif event.kind in ("merge", "footprint_final"):
                self._decide(performer, event.footprint, reclassify=event.kind == "footprint_final")
        return out

    def _begin(self, slot: str, device: str, perf: Performance) -> Message:
        character = LiveCharacter(self.finger_mm)
        performer = _Performer(perf, slot, device, character, perf.t_begin, wire.topic("pose", device))
        self._performers[perf.index] = performer
        return "skeleton", device, wire.skeleton_body(perf.t_begin, perf.index, character.skeleton_json())

    def _land(self, performer: _Performer, footprint: Footprint) -> None:
        performer.footprints[footprint.touches] = footprint
        touch = footprint.touches[0]
        performer.character.land(touch, footprint.x, footprint.y, footprint.t_down, performer.footprint_list())
        self._reclassify(performer, footprint.t_down)

    def _decide(self, performer: _Performer, footprint: Footprint, reclassify: bool) -> None:
        for touches in list(performer.footprints):
            if set(touches) & set(footprint.touches):
                del performer.footprints[touches]
        performer.footprints[footprint.touches] = footprint
        t = performer.last_pose.t if performer.last_pose is not None else footprint.t_down
        performer.character.revise(performer.footprint_list(), t)
        if reclassify:
            self._reclassify(performer, t)

    def _reclassify(self, performer: _Performer, t: float) -> None:
        guess = provisional_type(performer.performance, performer.footprint_list(), t, self.finger_mm, self.model)
        character = performer.character
        kind = _chosen_type(character.locomotion_type, guess, performer.last_guess)
        performer.last_guess = guess.locomotion_type
        character.set_type(kind, guess.confidence_of(kind), t)

    # -- poses -------------------------------------------------------------------------
    def next_due(self, slot: str) -> float | None:
        """Stream time at which the loop must wake for the poses of device slot ``slot``, a
        live source (None: nothing under way that anybody takes): ``POSE_SLACK_S`` after the
        earliest is due, so a frame that comes meanwhile wakes the loop for both
        (:meth:`next_pose`)."""
        due = self._earliest(slot)
        return None if due is None else due[0] + POSE_SLACK_S

    def next_pose(self, slot: str, stream_now: float) -> Message | None:
        """The earliest pose of a live source's slot ``slot`` due by ``stream_now``, or due
        within ``POSE_SLACK_S`` after it (worked out a little early rather than in a wake of
        its own); None if there is none. One at a time, so the loop takes the frames that came
        in between (a frame waits behind one pose at most). Its ``t`` is its own time whatever
        the wake. A performer more than ``MAX_BACKLOG_FRAMES`` behind (a stalled or starved
        loop) skips to now: the skipped frame numbers show the gap. One nobody takes skips
        past now, posed or not (:meth:`_earliest`)."""
        due = self._earliest(slot, stream_now)
        if due is None or due[0] > stream_now + POSE_SLACK_S:
            return None
        performer = due[1]
        behind = self._behind(performer, stream_now)
        if behind > MAX_BACKLOG_FRAMES:
            performer.frame += behind
        return self._pose_message(performer, performer.t0 + performer.frame * self.period, True)

    def due(self, slot: str, stream_now: float, *, before: bool = False) -> list[Message]:
        """Every pose of slot ``slot``'s performers due up to ``stream_now`` (``before``: only
        those due before it, e.g. ahead of a frame stamped ``stream_now``), none skipped: for
        a source read faster than real time, whose poses come with its frames. Those of a
        performer nobody takes are passed over."""
        out: list[Message] = []
        for performer in self._of_slot(slot):
            wanted = self._wanted(performer)
            while True:
                t = performer.t0 + performer.frame * self.period
                if t > stream_now or (before and t >= stream_now):
                    break
                if wanted:
                    out.append(self._pose_message(performer, t, True))
                else:
                    performer.frame += 1
                    self.unwanted += 1
        return out

    def _earliest(self, slot: str, stream_now: float | None = None) -> tuple[float, _Performer] | None:
        """The time of slot ``slot``'s next pose that somebody takes, and whose it is. Given
        ``stream_now``, the pose clocks of the performers nobody takes are moved on to it."""
        earliest: tuple[float, _Performer] | None = None
        wants, period = self.wants, self.period
        for performer in self._performers.values():  # asked at every pass of the loop: written out
            if performer.slot != slot or performer.ended:
                continue
            t = performer.t0 + performer.frame * period
            if wants is not None and not wants(performer.topic):
                if stream_now is not None and t <= stream_now + POSE_SLACK_S:  # else nothing is due to pass over
                    self._pass_over(performer, stream_now)
                continue
            if earliest is None or t < earliest[0]:
                earliest = (t, performer)
        return earliest

    def _behind(self, performer: _Performer, stream_now: float) -> int:
        """How many frames the pose due last by ``stream_now`` is past the performer's next."""
        return int((stream_now - performer.t0) / self.period) - performer.frame

    def _pass_over(self, performer: _Performer, stream_now: float) -> None:
        """Nobody takes the performer's poses: as a stalled loop does, it skips to now, and
        the pose due then is passed over too, so the next one is the first due after now."""
        behind = self._behind(performer, stream_now)
        if behind >= 0:
            performer.frame += behind + 1
            self.unwanted += behind + 1

    def _wanted(self, performer: _Performer) -> bool:
        return self.wants is None or self.wants(performer.topic)

    def finish(self, perf: Performance) -> list[Message]:
        """The performance ended: its final pose, of the final type (not provisional)."""
        performer = self._performers.pop(perf.index, None)
        if performer is None:
            return []
        kind = perf.analysis.type
        t = performer.t0 + performer.frame * self.period
        if kind is not None and kind != performer.character.locomotion_type:
            probability = float(perf.analysis.probabilities.get(kind, 0.0))
            performer.character.set_type(kind, probability, t)
        elif kind is not None:
            performer.character.confidence = float(perf.analysis.probabilities.get(kind, 0.0))
        return [self._pose_message(performer, t, False)]

    def end(self, perf: Performance) -> None:
        """The performance ended; its final pose (:meth:`finish`) waits for its analysis, and
        until then it is posed no more, as if the analysis had taken no time."""
        performer = self._performers.get(perf.index)
        if performer is not None:
            performer.ended = True

    def drop(self, perf: Performance) -> None:
        """A discarded performance (a stray tap): no final pose."""
        self._performers.pop(perf.index, None)

    def _pose_message(self, performer: _Performer, t: float, provisional: bool) -> Message:
        pose = performer.character.pose(t)
        last, performer.last_pose = performer.last_pose, pose
        if performer.sent is None or last is None or pose.joints is not last.joints:
            # a still character's pose shares its arrays with the one before: so does the message
            performer.sent = (_rounded_point(pose.root, POSITION_DECIMALS),
                              {side: _rounded_point(p, POSITION_DECIMALS) for side, p in pose.feet.items()},
                              _rounded(pose.joints, ROTATION_DECIMALS))
        body = wire.pose_body(
            t, performer.performance.index, performer.frame, pose.locomotion_type,
            round(min(max(pose.confidence, 0.0), 1.0), 4), provisional, *performer.sent,
        )
        performer.frame += 1
        self.poses += 1
        return "pose", performer.device, body

    def _of_slot(self, slot: str) -> list[_Performer]:
        return [p for p in self._performers.values() if p.slot == slot and not p.ended]


def _chosen_type(current: str, guess: Guess, previous_guess: str) -> str:
    if guess.locomotion_type == current or guess.probability == 0.0:
        return current
    if guess.probability >= SWITCH_PROBABILITY or guess.locomotion_type == previous_guess:
        return guess.locomotion_type
    return current


def _rounded(values: np.ndarray, decimals: int) -> list[Any]:
    """Rounded as Python floats (-0.0 as 0.0), nested as ``values``: one numpy call for a
    whole array (per float, ``round`` on numpy scalars took a tenth of a pose's time)."""
    return (values.round(decimals) + 0.0).tolist()


def _rounded_point(point: np.ndarray, decimals: int) -> list[float]:
    """:func:`_rounded` of a point's three floats, in Python (numpy's cost per call is most
    of theirs): the same rounding, numpy's (the nearest whole number, even at a tie, of the
    value scaled by a power of ten, scaled back), and an integer has no negative zero."""
    scale = 10.0 ** decimals
    x, y, z = point.tolist()  # written out: three numbers, three times a message
    try:
        return [round(x * scale) / scale, round(y * scale) / scale, round(z * scale) / scale]
    except (ValueError, OverflowError):  # not finite: numpy writes it as it is
        return _rounded(point, decimals)
