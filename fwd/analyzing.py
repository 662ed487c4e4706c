"""Glue between the pipeline and the analysis / motion stages.

A performance's JSON form is what ``fwd analyze --json`` prints and what the demo writes;
the stages that exist fill ``Performance.analysis`` (path, features, type, animation).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fwd import wire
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
    body.update(wire.public_analysis(perf.analysis))
    return json_value(body)


def _stage(module: str, name: str) -> Callable[..., Any] | None:
    """A stage function if that capability is installed in this build of fwd."""
    try:
        return getattr(importlib.import_module(module), name, None)
    except ImportError:
        return None


def make_analyzer(
    finger_mm: float | None = None, model: Any = None, animate: bool = False, world: WorldScale | None = None,
) -> Callable[[Performance], None]:
    """A hook that analyses one performance in place (``perf.analysis``); the animation's
    JSON clip is in ``world`` (human scale by default)."""
    analyze = _stage("fwd.analysis", "analyze_performance")

    def run(perf: Performance) -> None:
        finger = finger_mm if finger_mm and math.isfinite(finger_mm) else perf.finger_mm
        if not finger or not math.isfinite(finger):
            finger = DEFAULT_FINGER_MM
        perf.finger_mm = finger
        if analyze is not None and perf.footprints:
            perf.analysis.update(analyze(perf, finger, model))
        if animate:
            _animate(perf, finger, world)

    return run


def _animate(perf: Performance, finger_mm: float, world: WorldScale | None) -> None:
    animate = _stage("fwd.motion.edit", "animate_along_path")
    path = perf.analysis.get("path")
    if animate is None or not path or len(path.get("points", [])) < 2 or "type" not in perf.analysis:
        return
    import numpy as np

    from fwd.errors import MotionError

    try:
        animation = animate(np.asarray(path["points"], float), perf.analysis["type"], finger_mm, perf.footprints)
    except MotionError as exc:  # e.g. a path shorter than one step: the performance stands, unanimated
        perf.analysis["animation"] = {"error": str(exc)}
        return
    perf.analysis["animation"] = animation.summary()
    perf.analysis["animation_clip"] = animation.to_json() if world is None else animation.to_json(world)
    perf.analysis["_animation"] = animation
