"""Path accuracy on real motion-capture footfalls (corpus mocap/derived), scaled to a finger.

The default estimator must beat every baseline (the previous default cpa_lean among them),
overall and on the turning clips alone, and converge within 5 iterations on every clip
(bench/path_accuracy.py prints the full table, with leave-one-clip-out figures).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fwd.analysis.mocap import evaluate_clip, load_clips
from fwd.analysis.path import METHODS

BASELINES = ("cpa_lean", "cpa_paper", "midpoint_spline", "footprint_spline")


@pytest.fixture(scope="module")
def results(corpus: Path) -> list[tuple[object, dict[str, tuple[float, int]]]]:
    clips = [clip for clip in load_clips(corpus / "mocap") if len(clip.footprints) >= 2]
    assert len(clips) >= 20
    return [(clip, evaluate_clip(clip, METHODS)) for clip in clips]


def mean_error(rows: list, method: str) -> float:
    return float(np.mean([r[1][method][0] for r in rows]))


def test_footprints_are_finger_scale(corpus: Path) -> None:
    clips = {c.name: c for c in load_clips(corpus / "mocap")}
    walk = clips["walk__cmu16_15"]
    steps = np.linalg.norm(np.diff([[f.x, f.y] for f in walk.footprints], axis=0), axis=1)
    # a walking step is about 0.6-0.8 leg lengths: 45-60 mm for a 75 mm finger
    assert 40.0 < np.median(steps) < 65.0
    assert not any(f.merged for f in walk.footprints)
    assert clips["jump_up__cmu16_01"].footprints == []  # every contact runs into an edge


def test_default_beats_every_baseline_overall(results: list) -> None:
    default = mean_error(results, "default")
    for baseline in BASELINES:
        assert default < mean_error(results, baseline), baseline
    assert default < 0.032  # finger lengths


def test_default_beats_every_baseline_on_turning_clips(results: list) -> None:
    turning = [r for r in results if r[0].turning]
    assert len(turning) >= 10
    default = mean_error(turning, "default")
    for baseline in BASELINES:
        assert default < mean_error(turning, baseline), baseline
    assert default < 0.04


def test_default_converges_within_5_iterations_on_every_clip(results: list) -> None:
    worst = {r[0].name: r[1]["default"][1] for r in results}
    assert max(worst.values()) <= 5, worst
    assert all(r[1]["default"][2] for r in results)  # converged, not stopped by the limit


def test_literal_paper_method_fails_to_converge_in_turns(results: list) -> None:
    """The printed sign rule picks the wrong case in turns: cpa_paper hits the iteration limit."""
    turning = [r for r in results if r[0].turning]
    stuck = [r for r in turning if r[1]["cpa_paper"][1] == 10 and not r[1]["cpa_paper"][2]]
    assert len(stuck) >= len(turning) // 2
    straight = [r for r in results if r[0].group == "straight_walk"]
    assert all(r[1]["cpa_paper"][1] == 1 for r in straight)


def test_leave_one_clip_out_picks_the_setting_best_on_the_other_clips() -> None:
    from fwd.analysis.mocap import leave_one_clip_out

    # setting 0 suits clips 0 and 1, setting 1 only clip 2 (which it suits a lot)
    errors = np.array([[0.1, 0.3], [0.1, 0.3], [0.9, 0.0]])
    chosen, held_out = leave_one_clip_out(errors)
    # without clip 0: means (0.5, 0.15) -> 1; without clip 1: the same; without clip 2: (0.1, 0.3) -> 0
    assert chosen.tolist() == [1, 1, 0]
    assert held_out.tolist() == pytest.approx([0.3, 0.3, 0.9])
    with pytest.raises(ValueError):
        leave_one_clip_out(errors[:1])
