"""A seeded model of finger walking on a table (pure: parameters in, touches out).

What it reproduces, from section 3.3 of the paper and the full-body figures in the corpus
(`mocap/FACTS.md`):

- contacts begin with a low-velocity "stomp", then roll forward while accelerating;
  some slip just before lift-off (the fingernail has less friction);
- contact centres are noisy and the ellipse shape and orientation are inconsistent;
- the number of active contacts is irregular: zero-contact gaps during walks, double
  stances, and now and then both fingers down together (merged by the 50% rule);
- running is over-performed in frequency (finger runs at ~4.5 contacts/s where full-body
  runs strike ~3.0-3.7/s); jogging sits between walk and run;
- an occasional step is missing altogether;
- each type has its own timing: contact rate, duty factor (contact time / step period,
  which sets the 0/1/2-contact proportions), step length in finger lengths; jumps land
  both fingers together, with a flight phase, and travel 0 / 0.6 / 1.2 finger lengths;
- every subject has a personal style (cadence, stride, duty) drawn from its name, so
  leave-one-subject-out evaluation has real between-subject variation.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field, replace

import numpy as np

from fwd.model import CYCLIC_TYPES, LOCOMOTION_TYPES, Contact

PATH_SHAPES = ("straight", "turn45", "turn90", "turn180", "curve")


@dataclass(frozen=True, slots=True)
class GaitProfile:
    """Finger-walking timing of one type. Distances in finger lengths, times in seconds."""

    rate: float  # contacts per second
    duty: float  # contact duration / step period: >1 double stance, <1 zero-contact gaps
    duty_jitter: float
    step: float  # contact-to-contact distance
    roll: float  # forward roll during a contact
    steps: int  # contacts in a performance
    together: float  # probability per step that both fingers come down together
    slip: float  # probability of a slip before lift-off


# Full-body cadences from FACTS.md (walk ~1.7, jog 2.65, run ~3.0, sneak 0.83, march 1.38
# footfalls/s) shifted the way the paper reports finger walking departs from them.
PROFILES: dict[str, GaitProfile] = {
    "walk": GaitProfile(1.9, 1.02, 0.22, 0.55, 0.09, 10, 0.05, 0.25),
    "jog": GaitProfile(2.9, 0.78, 0.15, 0.72, 0.10, 12, 0.02, 0.30),
    "run": GaitProfile(4.5, 0.62, 0.12, 0.85, 0.10, 15, 0.0, 0.35),
    "sneak": GaitProfile(0.95, 1.32, 0.18, 0.38, 0.05, 7, 0.08, 0.10),
    "march": GaitProfile(1.5, 0.68, 0.12, 0.45, 0.03, 9, 0.02, 0.10),
}


@dataclass(frozen=True, slots=True)
class JumpProfile:
    travel: float  # finger lengths from take-off to landing
    stance: float  # seconds both fingers are down before take-off
    flight: float  # seconds in the air
    landing: float  # seconds down after landing


# Jump flights in the corpus last 0.40-0.63 s (FACTS.md); fingers hop faster.
JUMPS: dict[str, JumpProfile] = {
    "jump_up": JumpProfile(0.0, 0.45, 0.30, 0.55),
    "jump_short": JumpProfile(0.6, 0.45, 0.33, 0.55),
    "jump_long": JumpProfile(1.2, 0.50, 0.42, 0.60),
}


@dataclass(frozen=True, slots=True)
class SimSettings:
    type: str = "walk"
    path: str = "straight"
    finger_mm: float = 75.0
    speed: float = 1.0
    seed: int = 0
    subject: str = "sim"
    hz: float = 60.0
    width_mm: float = 1000.0
    height_mm: float = 620.0
    noise_mm: float = 0.35
    palm: float = 0.0  # probability per performance of a palm contact
    stray: float = 0.0  # probability per performance of a stray tap far away
    steps: int = 0  # 0: the type's default


@dataclass(slots=True)
class SimTouch:
    """One simulated contact's whole life, before sampling into frames."""

    t_down: float
    t_up: float
    samples: list[tuple[float, float, float, float, float, float, float]]  # t,x,y,maj,min,ang,p
    confidence: bool = True
    role: str = "finger"  # finger, palm, stray


@dataclass(slots=True)
class SimPerformance:
    type: str
    path_shape: str
    t_begin: float
    t_end: float
    true_path: np.ndarray  # K x 2 mm: the centre line the fingers walked along
    touches: list[SimTouch] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class SubjectStyle:
    rate: float
    step: float
    duty: float
    lateral: float

    @classmethod
    def of(cls, subject: str) -> SubjectStyle:
        rng = np.random.default_rng(zlib.crc32(subject.encode()))
        return cls(
            rate=float(np.clip(rng.normal(1.0, 0.12), 0.75, 1.3)),
            step=float(np.clip(rng.normal(1.0, 0.12), 0.75, 1.3)),
            duty=float(np.clip(rng.normal(0.0, 0.07), -0.15, 0.15)),
            lateral=float(np.clip(rng.normal(1.0, 0.15), 0.7, 1.4)),
        )


# -- paths ----------------------------------------------------------------------------------
def centre_line(shape: str, length: float, turn_sign: float, radius: float) -> np.ndarray:
    """A centre line of ``length`` in local coordinates, starting at 0 heading +x, 1 mm steps."""
    n = max(2, int(math.ceil(length)) + 1)
    s = np.linspace(0.0, length, n)
    if shape == "straight":
        heading = np.zeros(n)
    elif shape.startswith("turn"):
        angle = math.radians(float(shape[4:]))
        arc = min(angle * radius, 0.5 * length)
        start = 0.5 * (length - arc)
        heading = turn_sign * angle * np.clip((s - start) / arc, 0.0, 1.0)
    elif shape == "curve":
        heading = turn_sign * 0.9 * np.sin(2 * math.pi * s / length)  # a gentle S
    else:
        raise ValueError(f"unknown path shape {shape!r}; expected one of {', '.join(PATH_SHAPES)}")
    ds = np.diff(s, prepend=0.0)
    x = np.cumsum(np.cos(heading) * ds)
    y = np.cumsum(np.sin(heading) * ds)
    return np.column_stack([x, y])


def place_on_table(line: np.ndarray, width: float, height: float, rng: np.random.Generator) -> np.ndarray:
    """Rotate and move a centre line so it fits the table, trying several headings."""
    best, best_fit = line, -math.inf
    for heading in rng.uniform(0, 2 * math.pi, 24):
        c, s = math.cos(heading), math.sin(heading)
        rotated = line @ np.array([[c, s], [-s, c]])
        extent = rotated.max(0) - rotated.min(0)
        fit = min(width - extent[0], height - extent[1])
        if fit > best_fit:
            best, best_fit = rotated, fit
        if fit > 80:
            break
    lo, hi = best.min(0), best.max(0)
    centre = np.array([width / 2, height / 2])
    slack = np.maximum(np.array([width, height]) - (hi - lo) - 60, 0) / 2
    shift = centre - (lo + hi) / 2 + rng.uniform(-1, 1, 2) * slack * 0.6
    return best + shift


def _arc_index(line: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])


def point_and_frame(line: np.ndarray, arc: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, unit tangent and left normal of the centre line at arc length ``s``
    (continued straight beyond either end)."""
    i = int(np.clip(np.searchsorted(arc, s) - 1, 0, len(arc) - 2))
    seg = line[i + 1] - line[i]
    seg_len = float(np.hypot(*seg)) or 1.0
    tangent = seg / seg_len
    point = line[i] + tangent * (float(s) - arc[i])
    return point, tangent, np.array([-tangent[1], tangent[0]])


# -- contacts -------------------------------------------------------------------------------
def contact_samples(
    t_down: float,
    t_up: float,
    start: np.ndarray,
    forward: np.ndarray,
    settings: SimSettings,
    roll_mm: float,
    slip: bool,
    rng: np.random.Generator,
) -> list[tuple[float, float, float, float, float, float, float]]:
    """Sample one contact at the device rate: stomp, accelerating roll, maybe a slip."""
    dt = 1.0 / settings.hz
    k0, k1 = math.ceil(t_down / dt - 1e-9), math.floor(t_up / dt + 1e-9)
    times = np.arange(k0, k1 + 1) * dt
    if len(times) < 2:
        times = np.array([k0 * dt, (k0 + 1) * dt])
    tau = (times - times[0]) / max(times[-1] - times[0], 1e-9)
    roll = roll_mm * np.clip((tau - 0.3) / 0.6, 0.0, 1.0) ** 2  # stomp, then accelerate
    slip_mm = np.zeros_like(tau)
    slip_dir = forward
    if slip:
        angle = rng.normal(0.0, 0.6)
        c, s = math.cos(angle), math.sin(angle)
        slip_dir = np.array([c * forward[0] - s * forward[1], s * forward[0] + c * forward[1]])
        slip_mm = rng.uniform(3.0, 7.0) * np.clip((tau - 0.88) / 0.12, 0.0, 1.0)
    noise = rng.normal(0.0, settings.noise_mm, (len(tau), 2))
    centres = start + np.outer(roll, forward) + np.outer(slip_mm, slip_dir) + noise
    grow = np.clip(tau / 0.15, 0.6, 1.0) * np.clip((1.0 - tau) / 0.2, 0.55, 1.0)
    major0, minor0 = rng.uniform(10.0, 14.0), rng.uniform(6.5, 9.5)
    base_angle = rng.uniform(0.0, math.pi)
    major = major0 * grow + rng.normal(0, 0.4, len(tau))
    minor = np.minimum(minor0 * grow + rng.normal(0, 0.3, len(tau)), major)
    angle = np.mod(base_angle + rng.normal(0.0, 0.35, len(tau)), math.pi)
    pressure = np.clip(np.sin(np.pi * np.clip(tau, 0.02, 0.98)) * rng.uniform(0.5, 0.9), 0.05, 1.0)
    return [
        (float(t), float(x), float(y), float(a), float(b), float(g), float(p))
        for t, (x, y), a, b, g, p in zip(times, centres, major, minor, angle, pressure)
    ]


def cyclic_touches(
    settings: SimSettings, line: np.ndarray, t0: float, rng: np.random.Generator
) -> list[SimTouch]:
    profile = PROFILES[settings.type]
    style = SubjectStyle.of(settings.subject)
    finger = settings.finger_mm
    period = 1.0 / (profile.rate * style.rate * settings.speed)
    step_mm = profile.step * style.step * finger
    lateral_mm = 0.11 * finger * style.lateral
    arc = _arc_index(line)
    n_steps = settings.steps or profile.steps
    touches: list[SimTouch] = []
    t, s = t0, 0.25 * step_mm
    side = 1.0 if rng.random() < 0.5 else -1.0
    last_up = {1.0: -math.inf, -1.0: -math.inf}  # a finger cannot land while it is still down
    missed = False  # at most one missing step per performance
    for i in range(n_steps):
        t = max(t, last_up[side] + 0.04)
        duty = max(0.35, profile.duty + style.duty + rng.normal(0.0, profile.duty_jitter))
        duration = max(2.5 / settings.hz, duty * period * rng.uniform(0.9, 1.1))
        point, forward, left = point_and_frame(line, arc, s)
        start = point + left * side * lateral_mm * rng.uniform(0.8, 1.2)
        # a missing step must not leave a gap that reads as the end of the performance
        short_gap = period * (2.0 - duty) < 0.6
        missing = short_gap and not missed and 1 < i < n_steps - 1 and rng.random() < 0.05
        missed = missed or missing
        if not missing:
            samples = contact_samples(
                t, t + duration, start, forward, settings,
                profile.roll * finger * rng.uniform(0.6, 1.4), rng.random() < profile.slip, rng,
            )
            touches.append(SimTouch(samples[0][0], samples[-1][0], samples))
            last_up[side] = samples[-1][0]
        together = rng.random() < profile.together and i < n_steps - 1
        if together:
            # both fingers down at once: the next lands while this one barely started
            lag = rng.uniform(0.05, 0.2) * duration
            t += lag
        else:
            t += period * rng.normal(1.0, 0.08)
        s += step_mm * (0.15 if together else rng.normal(1.0, 0.1))
        side = -side
    return touches


def jump_touches(settings: SimSettings, line: np.ndarray, t0: float, rng: np.random.Generator) -> list[SimTouch]:
    profile = JUMPS[settings.type]
    style = SubjectStyle.of(settings.subject)
    finger = settings.finger_mm
    arc = _arc_index(line)
    jumps = 1 + int(rng.random() < 0.5)
    travel = profile.travel * style.step * finger
    lateral_mm = 0.11 * finger * style.lateral
    touches: list[SimTouch] = []
    t, s = t0, 0.0
    stance = profile.stance / style.rate
    for j in range(jumps + 1):
        down = stance if j == 0 else profile.landing / style.rate
        point, forward, left = point_and_frame(line, arc, s)
        for side in (-1.0, 1.0):
            lag = rng.uniform(0.0, 0.06)
            t_down = t + lag
            t_up = t + down + rng.uniform(-0.03, 0.03)
            start = point + left * side * lateral_mm * rng.uniform(0.8, 1.2) + rng.normal(0, 2.0, 2)
            samples = contact_samples(t_down, t_up, start, forward, settings, 0.02 * finger, False, rng)
            touches.append(SimTouch(samples[0][0], samples[-1][0], samples))
        t += down + profile.flight * rng.uniform(0.85, 1.15) / style.rate
        s += travel * rng.normal(1.0, 0.1)
    return touches


def extra_touches(
    settings: SimSettings, line: np.ndarray, fingers: list[SimTouch], rng: np.random.Generator
) -> list[SimTouch]:
    """Palms resting beside the walking fingers and stray taps far away, as configured."""
    extras: list[SimTouch] = []
    t0, t1 = fingers[0].t_down, max(t.t_up for t in fingers)
    if rng.random() < settings.palm:
        t_down = t0 + rng.uniform(0.1, 0.5) * (t1 - t0)
        recent = [t for t in fingers if t.t_down <= t_down][-1]
        hand = np.array(recent.samples[0][1:3])
        centre = hand + rng.normal(0, 1, 2) * 0.4 * settings.finger_mm
        samples = contact_samples(t_down, t_down + 0.4, centre, np.array([1.0, 0.0]), settings, 0.0, False, rng)
        samples = [(t, x, y, a * 3.5, b * 3.5, g, p) for t, x, y, a, b, g, p in samples]
        extras.append(SimTouch(samples[0][0], samples[-1][0], samples, confidence=False, role="palm"))
    if rng.random() < settings.stray:
        inset = 60.0
        corners = np.array([[inset, inset], [settings.width_mm - inset, inset],
                            [inset, settings.height_mm - inset], [settings.width_mm - inset, settings.height_mm - inset]])
        far = corners[np.argmax(np.min(np.linalg.norm(corners[:, None] - line[None], axis=2), axis=1))]
        t_down = t0 + rng.uniform(0.2, 0.8) * (t1 - t0)
        samples = contact_samples(t_down, t_down + 0.12, far, np.array([1.0, 0.0]), settings, 0.0, False, rng)
        extras.append(SimTouch(samples[0][0], samples[-1][0], samples, role="stray"))
    return extras


def simulate_performance(settings: SimSettings, t0: float, rng: np.random.Generator) -> SimPerformance:
    if settings.type not in LOCOMOTION_TYPES:
        raise ValueError(f"unknown type {settings.type!r}; expected one of {', '.join(LOCOMOTION_TYPES)}")
    finger = settings.finger_mm
    if settings.type in CYCLIC_TYPES:
        profile = PROFILES[settings.type]
        style = SubjectStyle.of(settings.subject)
        step_mm = profile.step * style.step * finger
        steps = settings.steps or profile.steps
        # as long as the walk itself (steps that come down together hardly advance), plus a
        # step, so the whole turn or curve is walked rather than left beyond the last step
        walked = (0.25 + (steps - 1) * (1.0 - 0.85 * profile.together)) * step_mm
        length = walked + step_mm
        shape = settings.path
    else:
        length = 3.5 * JUMPS[settings.type].travel * finger + finger
        shape = "straight"  # jumps go straight
    sign = 1.0 if rng.random() < 0.5 else -1.0
    line = centre_line(shape, length, sign, radius=rng.uniform(1.0, 1.6) * finger)
    line = place_on_table(line, settings.width_mm, settings.height_mm, rng)
    make = cyclic_touches if settings.type in CYCLIC_TYPES else jump_touches
    touches = make(settings, line, t0, rng)
    t_end = max(t.t_up for t in touches)
    touches += extra_touches(settings, line, touches, rng)
    return SimPerformance(settings.type, shape, t0, t_end, line, sorted(touches, key=lambda t: t.t_down))


SIDE_BY_SIDE_BAND = 0.38  # of the table's width each of two walkers keeps to
SIDE_BY_SIDE_LAG_S = 0.3  # the second hand starts this much later


def simulate_side_by_side(settings: SimSettings, t0: float, rng: np.random.Generator) -> list[SimPerformance]:
    """Two performers at once: two hands walking in bands at the left and right of the
    table, far enough apart (a quarter of its width) for the segmenter to keep them apart.
    The second has its own subject style and starts a little later."""
    band = settings.width_mm * SIDE_BY_SIDE_BAND
    narrow = replace(settings, width_mm=band)
    left = simulate_performance(narrow, t0, rng)
    right = simulate_performance(replace(narrow, subject=settings.subject + "-2"), t0 + SIDE_BY_SIDE_LAG_S, rng)
    return [left, _shifted(right, settings.width_mm - band)]


def _shifted(perf: SimPerformance, dx: float) -> SimPerformance:
    touches = [
        SimTouch(t.t_down, t.t_up, [(s[0], s[1] + dx, *s[2:]) for s in t.samples], t.confidence, t.role)
        for t in perf.touches
    ]
    return SimPerformance(perf.type, perf.path_shape, perf.t_begin, perf.t_end,
                          perf.true_path + np.array([dx, 0.0]), touches)


def simulate(settings: SimSettings, count: int, gap: float, t0: float = 0.5) -> list[SimPerformance]:
    """``count`` performances separated by ``gap`` seconds of no contact; reproducible."""
    rng = np.random.default_rng(settings.seed)
    performances = []
    t = t0
    for _ in range(count):
        perf = simulate_performance(settings, t, rng)
        performances.append(perf)
        t = perf.t_end + gap
    return performances


def frame_contacts(performances: list[SimPerformance], hz: float) -> list[tuple[float, list[Contact]]]:
    """Sample touches into frames: every live contact at every tick, slot ids like a digitizer.

    An empty frame follows each lift so a reader sees the up even if nothing else happens,
    and a slot is free again only from the frame after the one that left its touch out: a
    finger landing the very next tick on the slot of one that lifted would read as that
    finger jumping there, and its touch would be lost.
    """
    dt = 1.0 / hz
    by_tick: dict[int, list[tuple[SimTouch, tuple]]] = {}
    for perf in performances:
        for touch in perf.touches:
            for sample in touch.samples:
                by_tick.setdefault(round(sample[0] / dt), []).append((touch, sample))
    frames: list[tuple[float, list[Contact]]] = []
    slots: dict[int, int] = {}  # id(touch) -> slot, lowest free first, as digitizers do
    ticks = sorted(by_tick)
    for i, tick in enumerate(ticks):
        present = {id(touch) for touch, _ in by_tick[tick]}
        lifted = {slots.pop(k) for k in [k for k in slots if k not in present]}
        contacts = []
        for touch, (_, x, y, major, minor, angle, pressure) in by_tick[tick]:
            key = id(touch)
            if key not in slots:
                used = set(slots.values()) | lifted
                slots[key] = next(n for n in range(64) if n not in used)
            contacts.append(
                Contact(slots[key], tick * dt, x, y, major, minor, angle, pressure, touch.confidence)
            )
        frames.append((tick * dt, contacts))
        if i + 1 == len(ticks) or ticks[i + 1] > tick + 1:
            frames.append(((tick + 1) * dt, []))
            slots.clear()
    return frames
