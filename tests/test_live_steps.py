"""The step model keeps what the plants say between landings: each landing, side told anew
or stop must change what it answers exactly as a model asked for the first time would."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from fwd.motion.live_steps import SIDES, StepModel

FINGER = 75.0
Event = tuple[str, float, int, float, float]  # (kind, t, touch, x, y)


def _answers(model: StepModel, t: float) -> dict[str, object]:
    """Every kept query, as plain values."""
    out: dict[str, object] = {"period": model.period(), "heading": model.heading().tolist(),
                              "stride": model.stride().tolist(), "phase": model.phase(t),
                              "latest": {side: plant.touch for side, plant in model.latest_by_side().items()},
                              "stops": [model.should_stop(t + dt) for dt in (0.0, 0.5, 1.0, 2.0)]}
    for side in SIDES:
        place, when = model.predict(side)
        out[f"predict {side}"] = (np.asarray(place).tolist(), when)
        for at in (t, t + 0.3):  # now, and later: a foot planted now may be in the air then
            foot = model.foot(side, at, 0.2)
            out[f"foot {side} {at}"] = (foot.position.tolist(), foot.planted, foot.plant and foot.plant.touch)
    return out


def _replayed(events: list[Event], until: int) -> StepModel:
    model = StepModel(FINGER)
    for kind, t, touch, x, y in events[:until]:
        _apply(model, kind, t, touch, x, y)
    return model


def _apply(model: StepModel, kind: str, t: float, touch: int, x: float, y: float) -> None:
    if kind == "land":
        model.land(touch, x, y, t)
    elif kind == "lift":
        model.lift(touch, t)
    else:
        model.stop(t)


def _walk(turn_right_first: bool) -> list[Event]:
    """Six steps 0.4 s apart, overlapping; the first finger on the walker's right when
    ``turn_right_first`` (the sides are told anew at the third landing), then a stop."""
    events: list[Event] = []
    for i in range(6):
        side = 1.0 if (i % 2 == 0) == turn_right_first else -1.0
        t = 1.0 + 0.4 * i
        events += [("land", t, i, 100.0 + 8.0 * side, 300.0 - 35.0 * i), ("lift", t + 0.5, i, 0.0, 0.0)]
    events.sort(key=lambda e: (e[1], e[0] == "land"))
    return events + [("stop", 4.5, -1, 0.0, 0.0)]


@pytest.mark.parametrize("turn_right_first", [False, True])
def test_what_the_plants_say_follows_every_landing_lift_and_stop(turn_right_first: bool) -> None:
    events = _walk(turn_right_first)
    asked = StepModel(FINGER)
    seen: list[dict[str, object]] = []
    for k, (kind, t, touch, x, y) in enumerate(events):
        _answers(asked, t)  # asked before the event: the kept answers are the old plants'
        _apply(asked, kind, t, touch, x, y)
        fresh = _replayed(events, k + 1)
        assert _answers(asked, t) == _answers(fresh, t), f"after {kind} at {t}"
        seen.append(_answers(asked, t))
    # and the answers did move: the cadence read off the landings, the stop's resting place
    assert seen[0]["period"] == 0.5 and seen[-2]["period"] == pytest.approx(0.4)
    assert seen[-1]["predict left"] != seen[-2]["predict left"]


def test_a_side_told_anew_at_the_third_landing_changes_the_kept_sides() -> None:
    events = [e for e in _walk(turn_right_first=True) if e[0] == "land"][:3]
    model = _replayed(events, 2)
    before = {side: plant.touch for side, plant in model.latest_by_side().items()}
    _apply(model, *events[2])
    after = {side: plant.touch for side, plant in model.latest_by_side().items()}
    assert before == {"left": 0, "right": 1} and after == {"left": 1, "right": 2}


@pytest.mark.parametrize("query", [lambda m: m.heading(), lambda m: m.stride(), lambda m: m.predict("left")[0]])
def test_kept_answers_cannot_be_changed_by_a_caller(query: Callable[[StepModel], np.ndarray]) -> None:
    model = _replayed([e for e in _walk(False) if e[0] == "land"], 6)
    with pytest.raises(ValueError):
        query(model)[0] = 0.0
