"""Where the live character's feet are while the fingers walk (pure: landings in, feet out).

Every finger touch is a foot plant: the foot is on the touch's first point of contact from
the moment the finger lands until it lifts. A lifted foot swings toward where its next plant
is predicted from the walk so far (cadence, stride and heading) and arrives when that plant
is due; it waits there if the finger is late. With a single footprint the direction is
unknown: the character stands on it, the other foot beside it. Feet alternate: a landing goes to the foot that
is not down, or, with both free, to the foot that did not land last.

Positions are table millimetres (x, y as contacts, z up); times are stream seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from operator import attrgetter
from typing import Any, TypeVar

import numpy as np

from fwd.analysis.body import MISSED_STEP_PERIODS

SIDES = ("left", "right")
DEFAULT_PERIOD_S = 0.5  # finger walks land ~1.9 contacts/s until two landings tell
DEFAULT_STEP_FL = 0.5  # contact-to-contact distance, finger lengths, until two landings tell
LATERAL_FL = 0.11  # half the distance between the two fingers' lines, finger lengths
TOGETHER_S = 0.06  # landings closer than this come down together (a jump, a merged stance)
NEARLY_TOGETHER = 0.4  # of the longest recent gap between landings
MIN_STEP_S = 0.15  # a lone gap between the first landings shorter than this is not a step
MIN_SWING_S = 0.08
SWING_DONE = 0.85  # of the predicted swing time
HOVER_FL = 0.035  # a swing foot that is done waits this high (finger lengths) for its finger
MAX_TURN_RAD = 0.5  # a predicted stride turns on by at most this per step period
DEFAULT_HEADING = (0.0, -1.0)  # with one footprint: away from the user, up the table
RECENT = 4  # landings that set cadence and stride
SIDE_CLEAR_FL = 0.5  # a landing this far (in half foot spacings) off the centre line tells its side
STOP_PERIODS = 1.5  # no landing for this many step periods: the walk has stopped
AIRBORNE_GRACE_PERIODS = 0.25  # ... in the air, this long after a landing was due


@dataclass(slots=True)
class Plant:
    touch: int
    x: float
    y: float
    t_down: float
    side: str
    t_up: float | None = None  # None while the finger is down
    #: heading of the foot on it (radians, 0 = +y, toward +x positive): the footprints' when
    #: it landed, unless the character plants it with the heading its foot came down with
    yaw: float = 0.0

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


_T_DOWN = attrgetter("t_down")
_Known = TypeVar("_Known")


@dataclass(frozen=True, slots=True)
class FootState:
    position: np.ndarray  # (3,) table mm, z up
    planted: bool
    plant: Plant | None  # its latest plant (it stands on it when planted)


def left_of(heading: np.ndarray) -> np.ndarray:
    """The character's left in table coordinates when it faces ``heading`` (z up, y toward
    the user: a walker coming toward the user has its left on the user's right)."""
    return np.array([heading[1], -heading[0]])


def smoothstep5(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def _step_gaps(times: tuple[float, ...], recent: int) -> list[float]:
    """Seconds from the step before to each of the last ``recent`` landings of ``times``
    that was a step (the landings before those say where the first of them starts).

    Fingers that came down together count as one landing. One that came down nearly
    together with a step (a short gap beside the recent full steps) is no step of its
    own, and the next step's gap runs from either of the two: from the later as a rule
    (the next finger follows the one put down last), from the step where that agrees
    better with the other steps (touches put down nearly together twice running: run from
    the extra touch, the gap read shorter than a walk's step, and its full steps would
    count as two of it)."""
    tail = times[-(recent + 1):]
    raw = [b - a for a, b in zip(tail, tail[1:]) if b - a >= TOGETHER_S]
    nearly = NEARLY_TOGETHER * max(raw) if len(raw) > 1 else 0.0
    landings = _together(times)
    # per step: the index of its first touch, its gap from the landing before it and,
    # after an extra touch, its gap from the step before that
    steps: list[tuple[int, float, float | None]] = []
    step = landings[0] if landings else (0, 0.0, 0.0)
    extra: tuple[int, float, float] | None = None
    for landing in landings[1:]:
        after = extra or step
        if landing[1] - after[2] < nearly:
            extra = landing  # no step of its own
            continue
        steps.append((landing[0], landing[1] - after[2], None if extra is None else landing[1] - step[2]))
        step, extra = landing, None
    clean = [gap for _, gap, other in steps if other is None]
    usual = float(np.median(clean)) if clean else None
    return [_nearer(gap, other, usual) for first, gap, other in steps if first >= len(times) - recent]


def _together(times: tuple[float, ...]) -> list[tuple[int, float, float]]:
    """(index, first and last time) of each landing: touches less than ``TOGETHER_S``
    apart are one (the gap to it ends at its first, the gap from it starts at its last)."""
    landings: list[tuple[int, float, float]] = []
    for i, t in enumerate(times):
        if landings and t - landings[-1][2] < TOGETHER_S:
            landings[-1] = (landings[-1][0], landings[-1][1], t)
        else:
            landings.append((i, t, t))
    return landings


def _nearer(gap: float, other: float | None, usual: float | None) -> float:
    """``gap``, or ``other`` where there is one nearer the ``usual`` step."""
    if other is None or usual is None:
        return gap
    return other if abs(other - usual) < abs(gap - usual) else gap


class StepModel:
    """The plants so far and what they predict."""

    def __init__(self, finger_mm: float) -> None:
        self.finger_mm = finger_mm
        self.plants: list[Plant] = []
        self._by_touch: dict[int, Plant] = {}
        #: when the walk stopped (no landing came when due), and where each foot comes to rest
        self.stopped_at: float | None = None
        self._rest: dict[str, tuple[np.ndarray, float]] = {}
        #: what the plants say (cadence, stride, each foot's next landing...), worked out
        #: once per change of the plants: every pose asks for it several times, and only a
        #: landing, a foot's side told anew or a stop changes it (a lift changes none of it:
        #: nothing kept here reads when a finger lifted)
        self._known: dict[str, Any] = {}

    # -- events ------------------------------------------------------------------------
    def land(self, touch: int, x: float, y: float, t: float) -> Plant:
        plant = Plant(touch, float(x), float(y), float(t), self._side_for_landing(np.array([x, y], dtype=float), float(t)))
        self.stopped_at = None  # a landing: walking (again)
        self._rest = {}
        self.plants.append(plant)
        self._by_touch[touch] = plant
        if len(self.plants) == 3:
            self._check_sides()
        self._known = {}  # new plants, perhaps their sides told anew
        heading = self.heading()
        plant.yaw = math.atan2(heading[0], heading[1])
        return plant

    def _check_sides(self) -> None:
        """The first feet were labelled by turn, not by place: with three alternating plants
        the middle one's side of the line through the other two says which foot it is."""
        a, b, c = self.plants
        if not (a.side == c.side != b.side):
            return
        heading = c.xy - a.xy
        if float(np.linalg.norm(heading)) < 1e-6:
            return
        on_left = float(np.dot(b.xy - a.xy, left_of(heading))) > 0.0
        if on_left != (b.side == "left"):
            for plant in self.plants:
                plant.side = "right" if plant.side == "left" else "left"

    def lift(self, touch: int, t: float) -> Plant | None:
        plant = self._by_touch.get(touch)
        if plant is not None and plant.t_up is None:
            plant.t_up = max(float(t), plant.t_down)
        return plant

    def should_stop(self, t: float) -> bool:
        """No landing for ``STOP_PERIODS`` step periods (and not stopped yet)."""
        if self.stopped_at is not None or len(self.plants) < 2:
            return False
        on_table, in_air = self._kept("stop after", self._stop_after)
        if any(p.t_up is None or p.t_up > t for p in self.latest_by_side().values()):
            return t > on_table
        return t > in_air

    def _stop_after(self) -> tuple[float, float]:
        """When the walk has stopped with a foot on the table, and with both in the air."""
        period = self.period()
        # in the air: the landing that did not come is soon overdue (the swing foot
        # would otherwise stride on out of reach)
        due = min(self.predict(side)[1] for side in SIDES)
        return self.plants[-1].t_down + STOP_PERIODS * period, due + AIRBORNE_GRACE_PERIODS * period

    def stop(self, t: float) -> None:
        """The walk has stopped: one foot (one that is down, else the one that was down
        last) comes to rest on its footprint, the other closes beside it (feet a stride
        apart would be out of reach). In the air, the landing that did not come is not
        made up: the fingers left off at the last footprint, and so does the character."""
        latest = self.latest_by_side()
        down = [side for side in SIDES if side in latest and (latest[side].t_up is None or latest[side].t_up > t)]
        if down:
            anchor = down[0] if len(down) == 1 else max(down, key=lambda side: latest[side].t_down)
        else:
            anchor = self.plants[-1].side
        place, when = latest[anchor].xy, t
        other = "right" if anchor == "left" else "left"
        sign = 1.0 if other == "left" else -1.0
        beside = place + left_of(self.heading()) * sign * 2 * LATERAL_FL * self.finger_mm
        self._rest = {anchor: (place, when), other: (beside, max(t, when) + 0.5 * self.period())}
        self.stopped_at = t
        self._known = {}

    def resting_centre(self) -> np.ndarray | None:
        """Where the character comes to rest once stopped: between its feet's final places."""
        if self.stopped_at is None:
            return None
        return 0.5 * (self._rest["left"][0] + self._rest["right"][0])

    def owns(self, touch: int) -> bool:
        return touch in self._by_touch

    def _side_for_landing(self, xy: np.ndarray, t: float) -> str:
        """The foot that is not down; with both free, the side of the walk's centre line
        the landing is on (a missed step lands the same foot twice, the time of two steps
        after its last landing), else the foot that did not land last."""
        down = {p.side for p in self.latest_by_side().values() if p.t_up is None}
        if len(down) == 1:
            return "right" if "left" in down else "left"
        if not self.plants:
            return "left"
        alternate = "right" if self.plants[-1].side == "left" else "left"
        if len(self.plants) >= 3 and not down and t - self.plants[-1].t_down > MISSED_STEP_PERIODS * self.period():
            a, b = self.plants[-2], self.plants[-1]
            stride = self.stride()
            length = float(np.linalg.norm(stride))
            if a.side != b.side and length > 1e-6:
                # the centre line runs on from between the last two along the predicted
                # stride (on a curve it has turned on from the recent strides' mean): the
                # alternate foot lands a stride on from the other's plant, on its side
                lateral = float(np.dot(xy - 0.5 * (a.xy + b.xy), left_of(stride / length)))
                if abs(lateral) > SIDE_CLEAR_FL * LATERAL_FL * self.finger_mm:
                    return "left" if lateral > 0 else "right"
        return alternate

    # -- what the plants say ---------------------------------------------------------------
    def _kept(self, name: str, compute: Callable[..., _Known], *args: Any) -> _Known:
        """``compute(*args)``, once per change of the plants (see ``_known``)."""
        try:
            return self._known[name]  # type: ignore[no-any-return]
        except KeyError:
            value = self._known[name] = compute(*args)
            return value

    def latest_by_side(self) -> Mapping[str, Plant]:
        """Each side's latest plant, in ``SIDES`` order (kept: read it, never change it)."""
        return self._kept("latest", self._latest_by_side)

    def _latest_by_side(self) -> Mapping[str, Plant]:
        latest: dict[str, Plant] = {}
        for plant in reversed(self.plants):  # from the end: a performance's plants grow in number
            if plant.side not in latest:
                latest[plant.side] = plant
                if len(latest) == len(SIDES):
                    break
        return {side: latest[side] for side in SIDES if side in latest}

    def all_down(self, t: float) -> bool:
        """Every foot that has landed is down at ``t`` (none in the air)."""
        return all(p.t_up is None or t < p.t_up for p in self.latest_by_side().values())

    def period(self) -> float:
        """Seconds between landings: the median of the recent steps' intervals (landings
        that came down together, or nearly, count as one)."""
        return self._kept("period", self._period)

    def _period(self) -> float:
        gaps = _step_gaps(tuple(map(_T_DOWN, self.plants[-(2 * RECENT + 1):])), RECENT)
        if gaps and not (len(gaps) == 1 and gaps[0] < MIN_STEP_S):
            # a step the fingers left out makes a gap of two periods: count it as two
            base = min(gaps)
            return float(np.median([g / max(1.0, round(g / base)) for g in gaps]))
        return DEFAULT_PERIOD_S

    def heading(self) -> np.ndarray:
        """Unit direction of travel (table xy) from the recent plants (read-only: it is kept)."""
        return self._kept("heading", _read_only_of, self._heading)

    def stride(self) -> np.ndarray:
        """Predicted displacement of a foot from one plant to its next (table mm; read-only)."""
        return self._kept("stride", _read_only_of, self._stride)

    def _heading(self) -> np.ndarray:
        strides = self._strides()
        if len(strides):
            direction = strides.mean(axis=0)
        elif len(self.plants) >= 2:
            # two plants: which foot is which is not known yet, so neither is the sideways
            # offset between them; the step itself is the best direction
            direction = self.plants[-1].xy - self.plants[-2].xy
        else:
            direction = np.array(DEFAULT_HEADING)
        norm = float(np.linalg.norm(direction))
        return direction / norm if norm > 1e-9 else np.array(DEFAULT_HEADING)

    def _strides(self) -> np.ndarray:
        """Recent displacements of a foot from one plant to its next, scaled to a stride of
        two step periods (a step left out in between makes the foot's move longer)."""
        period = self.period()
        out = []
        for side in SIDES:
            own = [p for p in self.plants[-(RECENT + 2):] if p.side == side]
            for a, b in zip(own, own[1:]):
                periods = max(1.0, round((b.t_down - a.t_down) / period))
                out.append((b.t_down, (b.xy - a.xy) * 2.0 / periods))
        out.sort(key=lambda item: item[0])
        return np.array([v for _, v in out]).reshape(-1, 2)

    def _stride(self) -> np.ndarray:
        strides = self._strides()
        if len(strides) >= 3:
            # on a curve the next stride turns on as the last ones did (one period further)
            angles = np.unwrap(np.arctan2(strides[-4:, 1], strides[-4:, 0]))
            turn = float(np.clip(np.mean(np.diff(angles)), -MAX_TURN_RAD, MAX_TURN_RAD))
            length = float(np.linalg.norm(strides[-2:], axis=1).mean())
            return length * np.array([math.cos(angles[-1] + turn), math.sin(angles[-1] + turn)])
        if len(strides):
            return strides[-2:].mean(axis=0)
        heading = self.heading()
        if len(self.plants) >= 2:
            step = float(np.dot(self.plants[-1].xy - self.plants[-2].xy, heading))
            return heading * 2.0 * max(step, 0.0)
        return heading * 2.0 * DEFAULT_STEP_FL * self.finger_mm

    def step_mm(self) -> float:
        return float(np.linalg.norm(self.stride())) / 2.0

    def predict(self, side: str) -> tuple[np.ndarray, float]:
        """Where and when ``side`` lands next (table xy mm, stream seconds; the place
        read-only: it is kept)."""
        return self._kept(side, self._predict, side)

    def _predict(self, side: str) -> tuple[np.ndarray, float]:
        period = self.period()
        if side in self._rest:
            return self._rest[side]
        if not self.plants:
            return np.zeros(2), period
        last = self.plants[-1]
        own = self.latest_by_side().get(side)
        stride = self.stride()
        when = last.t_down + (period if last.side != side else 2.0 * period)
        if own is not None:
            periods = max(1.0, round((when - own.t_down) / period))
            return _read_only(own.xy + stride * periods / 2.0), when
        # the foot that never landed: a step ahead of the first plant, on the other side
        sign = -1.0 if side == "right" else 1.0
        beside = left_of(self.heading()) * sign * 2 * LATERAL_FL * self.finger_mm
        return _read_only(last.xy + stride / 2.0 + beside), when

    # -- feet ---------------------------------------------------------------------------
    def foot(self, side: str, t: float, swing_height_fl: float) -> FootState:
        """Raw position of one foot at ``t``: on its plant, or on its swing arc."""
        if not self.plants:
            sign = 1.0 if side == "left" else -1.0
            xy = left_of(np.array(DEFAULT_HEADING)) * sign * LATERAL_FL * self.finger_mm
            return FootState(np.array([xy[0], xy[1], 0.0]), True, None)
        own = self.latest_by_side().get(side)
        if own is None:
            # one footprint says nothing of the direction: the other foot stands beside it
            first = self.plants[0]
            sign = -1.0 if side == "right" else 1.0
            xy = first.xy + left_of(self.heading()) * sign * 2 * LATERAL_FL * self.finger_mm
            return FootState(np.array([xy[0], xy[1], 0.0]), True, None)
        if own.t_up is None or t < own.t_up:
            return self._kept(f"{side} planted", _planted_state, own)
        t_lift, (tx, ty), duration = self._kept(f"{side} swing", self._swing, side, own)
        # the swing is done a little before the landing is due and the foot waits just
        # above the ground (not on it: it would slide there to the real footprint): a
        # finger that lands early then finds the foot nearly down
        u = min(max((t - t_lift) / (SWING_DONE * duration), 0.0), 1.0)
        along = smoothstep5(u)  # in floats: a swing foot's every pose
        top = swing_height_fl * self.finger_mm
        low = 0.0 if u < 0.5 else min(HOVER_FL * self.finger_mm, top)
        lift = low + (top - low) * math.sin(math.pi * u) ** 1.5
        return FootState(np.array([own.x + (tx - own.x) * along, own.y + (ty - own.y) * along, lift]), False, own)

    def _swing(self, side: str, own: Plant) -> tuple[float, tuple[float, float], float]:
        """(lift-off time, where it lands, seconds it takes) of the swing of ``side`` off
        ``own``: the same at every pose of the swing."""
        assert own.t_up is not None
        t_lift = float(own.t_up)
        target, t_land = self.predict(side)
        if self.stopped_at is not None:  # a closing step lifted late still takes its time
            t_land = max(t_land, t_lift + 0.5 * self.period())
        x, y = target.tolist()
        return t_lift, (x, y), max(t_land - t_lift, MIN_SWING_S)

    def _last_landing(self) -> Plant:
        return max(self.plants, key=_T_DOWN)

    def phase(self, t: float) -> float:
        """Gait-cycle phase in [0, 1): 0 when the left foot lands, 0.5 the right; between
        landings it runs at the cadence and waits just short of the next landing."""
        if len(self.plants) < 2:
            return 0.0  # standing until a second footprint gives the walk a direction
        last = self._kept("last landing", self._last_landing)
        if last.t_down > t:  # a landing stamped later than ``t``: the last one before it
            last = max((p for p in self.plants if p.t_down <= t), key=_T_DOWN, default=self.plants[0])
        base = 0.0 if last.side == "left" else 0.5
        progress = min(max((t - last.t_down) / self.period(), 0.0), 0.98)
        return (base + 0.5 * progress) % 1.0


def _read_only(values: np.ndarray) -> np.ndarray:
    """``values``, which can no longer be changed in place (a kept result is shared)."""
    values.flags.writeable = False
    return values


def _read_only_of(compute: Callable[[], np.ndarray]) -> np.ndarray:
    return _read_only(compute())


def _planted_state(plant: Plant) -> FootState:
    """A foot standing on ``plant`` (the same at every pose until it lifts)."""
    return FootState(_read_only(np.array([plant.x, plant.y, 0.0])), True, plant)
