"""Glue between the pipeline and the analysis / motion stages.

A performance's JSON form is what ``fwd analyze --json`` prints and what the demo writes;
the stages fill ``Performance.analysis`` (path, features, type, animation), called directly:
they are part of fwd, and a broken import is an error, not "no analysis".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fwd.model import Performance, json_value

if TYPE_CHECKING:
    from fwd.motion.world import WorldScale

DEFAULT_FINGER_MM = 75.0  # a typical adult index/middle finger; calibrate for real users


def performance_json(perf: Performance) -> dict[str, Any]:
    body: dict[str, Any] = {
        "performance": perf.index,
        "device": perf.device or None,
        "t_begin": perf.t_begin,
        "t_end": perf.t_end,
        "footprints": [f.to_json() for f in perf.footprints],
        "touches": sum(1 for t in perf.touches if not t.excluded),
        "excluded": dict(perf.excluded),
    }
    if perf.discarded:
        body["discarded"] = perf.discarded
    body.update(perf.analysis.to_json())
    return json_value(body)


def make_analyzer(
    finger_mm: float | None = None, model: Any = None, animate: bool = False, world: WorldScale | None = None,
) -> Callable[[Performance], None]:
    """A hook that analyses one performance in place (``perf.analysis``); the animation's
    JSON clip is in ``world`` (human scale by default)."""
    from fwd.analysis.analyze import analyse  # the analysis stack, imported by the commands that analyse

    def run(perf: Performance) -> None:
        finger = finger_mm if finger_mm and math.isfinite(finger_mm) else perf.finger_mm
        if not finger or not math.isfinite(finger):
            finger = DEFAULT_FINGER_MM
        perf.finger_mm = finger
        if perf.footprints:
            perf.analysis = analyse(perf, finger, model)
        if animate:
            _animate(perf, finger, world)

    return run


def _animate(perf: Performance, finger_mm: float, world: WorldScale | None) -> None:
    analysis = perf.analysis
    if analysis.path is None or len(analysis.path.points) < 2 or analysis.type is None:
        return
    from fwd.errors import MotionError
    from fwd.motion.edit import animate_along_path

    try:
        animation = animate_along_path(analysis.path.points, analysis.type, finger_mm, perf.footprints)
    except MotionError as exc:  # e.g. a path shorter than one step: the performance stands, unanimated
        analysis.animation_error = str(exc)
        return
    analysis.animation = animation
    analysis.animation_clip = animation.to_json() if world is None else animation.to_json(world)
