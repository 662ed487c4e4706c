"""Footprint helpers for analysis inputs that did not come through the segmenter.

The segmenter merges double stances online; `fwd path` files and motion-capture footfalls
arrive as plain contacts, so they are merged here by the segmenter's rule
(:func:`fwd.segment.overlaps_enough`, Appendix A): two contacts that overlap in time by at
least 50% of the duration of either become one footprint at their midpoint, which the path
must pass through.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fwd.errors import AnalysisError
from fwd.model import Footprint
from fwd.segment import MERGE_OVERLAP, merge_pair, overlaps_enough


def merge_double_stances(footprints: Sequence[Footprint], fraction: float = MERGE_OVERLAP) -> list[Footprint]:
    """Merge consecutive (by landing time) footprints that overlap enough; others pass through."""
    ordered = sorted(footprints, key=lambda fp: fp.t_down)
    merged: list[Footprint] = []
    for footprint in ordered:
        last = merged[-1] if merged else None
        if last is not None and not last.merged and _double_stance(last, footprint, fraction):
            merged[-1] = merge_pair(last, footprint)
        else:
            merged.append(footprint)
    return merged


def _double_stance(a: Footprint, b: Footprint, fraction: float) -> bool:
    return overlaps_enough(a.t_down, a.t_up, b.t_down, b.t_up, fraction)


def footprints_from_json(data: Any, source: str = "input") -> list[Footprint]:
    """Parse ``{"footprints": [{"x", "y", "t_down", "t_up"}, ...]}`` (mm, s)."""
    if not isinstance(data, dict) or not isinstance(data.get("footprints"), list):
        raise AnalysisError(f"{source}: expected an object with a list under 'footprints'")
    result: list[Footprint] = []
    for index, item in enumerate(data["footprints"]):
        result.append(_footprint_from_item(item, index, source))
    return result


def _footprint_from_item(item: Any, index: int, source: str) -> Footprint:
    if not isinstance(item, dict):
        raise AnalysisError(f"{source}: footprint {index} is not an object")
    values: dict[str, float] = {}
    for key in ("x", "y", "t_down", "t_up"):
        value = item.get(key)
        if value is None and key == "t_up":
            value = item.get("t_down")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise AnalysisError(f"{source}: footprint {index} needs a number for {key!r}, got {value!r}")
        values[key] = float(value)
    if values["t_up"] < values["t_down"]:
        raise AnalysisError(f"{source}: footprint {index} lifts (t_up) before it lands (t_down)")
    touches = item.get("touches", [index])
    return Footprint(
        x=values["x"],
        y=values["y"],
        t_down=values["t_down"],
        t_up=values["t_up"],
        touches=tuple(int(t) for t in touches) if isinstance(touches, list) else (index,),
        merged=bool(item.get("merged", False)),
    )
