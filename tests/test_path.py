"""Path estimation geometry on cases solved by hand (Appendix A)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwd.analysis.body import Polyline, duty_factor, foot_parity
from fwd.analysis.cpa import closest_points, orient_pairs, project_footprints
from fwd.analysis.path import DEFAULT_BODY, METHODS, distance_to_polyline, estimate_path, project_onto_path
from fwd.errors import AnalysisError
from fwd.model import Footprint


def fp(x: float, y: float, t: float, merged: bool = False, dur: float = 0.6) -> Footprint:
    """A footprint; by default a walk's (each contact outlasts the 0.5 s between landings)."""
    return Footprint(x, y, t, t + dur, (int(t * 10),), merged)


def straight_walk(count: int = 8, step: float = 40.0, half_gap: float = 10.0) -> list[Footprint]:
    return [fp(step * i, half_gap if i % 2 else -half_gap, 0.5 * i) for i in range(count)]


def arc_walk(turn_deg: float, count: int, radius: float = 150.0, half_gap: float = 10.0,
             dt: float = 20.0, duty: float = 1.2) -> list[Footprint]:
    """Alternate feet at radius R ± half_gap around the origin (a left turn); slow by
    default, so no lean. ``duty``: contact time over the time between landings."""
    out = []
    for i in range(count):
        angle = math.radians(turn_deg) * i / (count - 1)
        r = radius + (half_gap if i % 2 else -half_gap)
        out.append(fp(r * math.cos(angle), r * math.sin(angle), dt * i, dur=duty * dt))
    return out


def mirrored(footprints: list[Footprint]) -> list[Footprint]:
    """The same walk reflected in the x axis: a right turn."""
    return [Footprint(f.x, -f.y, f.t_down, f.t_up, f.touches, f.merged) for f in footprints]


def test_cpa_pair_solved_by_hand_lands_on_the_midline() -> None:
    p, q = np.array([[0.0, 10.0]]), np.array([[40.0, -10.0]])
    u, v = np.array([[0.0, 1.0]]), np.array([[0.0, 1.0]])
    u = orient_pairs(p, q, u, v, "paper")  # same sign of u·(p-q) and v·(p-q): negate u
    assert u.tolist() == [[0.0, -1.0]]
    a, b = closest_points(p, q, u, v)
    # minimiser t = -(p-q)·(u-v)/||u-v||² = 10: both points move 10 mm toward y = 0
    assert a.tolist() == [[0.0, 0.0]] and b.tolist() == [[40.0, 0.0]]


def test_paper_sign_rule_fails_when_gap_is_small_against_turn() -> None:
    # lateral gap 2 mm, step 40 mm, normals differ by 20 degrees: the two signs differ
    p, q = np.array([[0.0, 1.0]]), np.array([[40.0, -1.0]])
    ang = math.radians(10.0)
    u = np.array([[math.sin(ang), math.cos(ang)]])
    v = np.array([[-math.sin(ang), math.cos(ang)]])
    paper = orient_pairs(p, q, u, v, "paper")
    assert np.allclose(paper, u)  # not negated: u and v stay nearly parallel
    a, _ = closest_points(p, q, paper, v)
    assert np.linalg.norm(a - p) > 50.0  # flies off far beyond the 1 mm lateral offset
    anti = orient_pairs(p, q, u, v, "antiparallel")
    a, b = closest_points(p, q, anti, v)
    assert np.linalg.norm(a - p) < 5.0 and np.linalg.norm(b - q) < 5.0


def test_parallel_directions_keep_points() -> None:
    p, q = np.array([[0.0, 0.0]]), np.array([[10.0, 3.0]])
    u = np.array([[0.0, 1.0]])
    a, b = closest_points(p, q, u, u)
    assert a.tolist() == p.tolist() and b.tolist() == q.tolist()


def test_interior_footprints_average_their_two_estimates() -> None:
    positions = np.array([[0.0, 10.0], [40.0, -10.0], [80.0, 10.0]])
    lateral = np.array([[0.0, 1.0]] * 3)
    projected = project_footprints(positions, lateral, np.zeros(3, dtype=bool), "antiparallel")
    assert np.allclose(projected, [[0, 0], [40, 0], [80, 0]])


@pytest.mark.parametrize("method", ["body_centre", "cpa_lean", "cpa_paper"])
def test_straight_walk_gives_straight_midline(method: str) -> None:
    path = estimate_path(straight_walk(), method)
    assert path.iterations == 1
    assert np.abs(path.points[:, 1]).max() < 1e-6
    assert path.points[0, 0] == pytest.approx(0.0) and path.points[-1, 0] == pytest.approx(280.0)
    assert path.length_mm == pytest.approx(280.0, abs=1e-6)
    assert np.allclose(path.projected[:, 1], 0.0, atol=1e-6)
    assert np.allclose(path.arc_lengths, 40.0 * np.arange(8), atol=1e-6)
    assert np.linalg.norm(np.diff(path.points, axis=0), axis=1).max() <= 2.0 + 1e-9


def test_default_sways_toward_the_feet_and_continues_past_the_ends() -> None:
    path = estimate_path(straight_walk())  # feet at y = ±10, 40 mm steps, no turn
    # a fifth of the way from the centre line (y = 0) back to each footprint
    assert np.allclose(path.projected[:, 1], [-2.0 if i % 2 == 0 else 2.0 for i in range(8)], atol=1e-6)
    assert np.allclose(path.projected[:, 0], 40.0 * np.arange(8), atol=1e-6)
    # and on by 0.2 of the end step (40 mm) beyond each end, straight on as the walk heads
    assert path.points[0].tolist() == pytest.approx([-8.0, -2.0], abs=1e-6)
    assert path.points[-1].tolist() == pytest.approx([288.0, 2.0], abs=1e-6)
    assert path.arc_lengths[0] == pytest.approx(8.0, abs=1e-2)
    assert path.iterations == 1 and path.converged


@pytest.mark.parametrize("method", ["body_centre", "cpa_lean"])
@pytest.mark.parametrize("turn_deg,count", [(90.0, 9), (180.0, 15)])
def test_turns_project_onto_the_central_radius(turn_deg: float, count: int, method: str) -> None:
    path = estimate_path(arc_walk(turn_deg, count), method)
    radii = np.linalg.norm(path.projected, axis=1)
    assert np.abs(radii[2:-2] - 150.0).max() < 0.2
    # the natural end condition (zero curvature) tilts the end normals a little
    assert np.abs(radii - 150.0).max() < 1.5
    arcs = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path.points, axis=0), axis=1))))
    middle = (arcs >= path.arc_lengths[2]) & (arcs <= path.arc_lengths[-3])
    assert np.abs(np.linalg.norm(path.points[middle], axis=1) - 150.0).max() < 0.5
    assert path.length_mm == pytest.approx(math.radians(turn_deg) * 150.0, rel=0.02)
    assert path.iterations <= 5


def test_cpa_lean_fast_turn_leans_inward() -> None:
    slow = estimate_path(arc_walk(90.0, 9, dt=20.0), "cpa_lean")
    fast = estimate_path(arc_walk(90.0, 9, dt=0.25), "cpa_lean")  # ~118 mm/s on a 150 mm radius
    inner = np.linalg.norm(fast.projected[2:-2], axis=1)
    # lean (h/g)·v²·κ = 0.09·118²/150 ≈ 8 mm toward the centre
    assert np.all(inner < 150.0 - 6.0)
    assert np.abs(np.linalg.norm(slow.projected, axis=1) - 150.0).max() < 1.0


def expected_lean_mm(radius: float, turn_deg: float, count: int, dt: float) -> float:
    """gain·(h/g)·v²·κ for feet spread evenly over a circular turn, v = step chord / dt."""
    chord = 2.0 * radius * math.sin(math.radians(turn_deg) / (count - 1) / 2.0)
    return DEFAULT_BODY.lean_gain * DEFAULT_BODY.pelvis_time_s2 * (chord / dt) ** 2 / radius


@pytest.mark.parametrize("turn", ["left", "right"])
@pytest.mark.parametrize("dt", [0.25, 0.35])
def test_body_path_leans_inward_of_the_footprint_centre_line_by_h_over_g_v2_kappa(turn: str, dt: float) -> None:
    walk = arc_walk(90.0, 9, dt=dt)  # feet at 150 ± 10 mm: their centre line is the 150 mm circle
    path = estimate_path(walk if turn == "left" else mirrored(walk), "body_centre")
    lean = expected_lean_mm(150.0, 90.0, 9, dt)
    assert 4.0 < lean < 10.0  # the walk is fast enough for a clear lean, and under the cap
    inward = 150.0 - np.linalg.norm(path.projected, axis=1)
    # inward, by the expected amount: within 1 mm on the turn; less exactly near the ends, where
    # nine footprints leave the width fit a little room to take some of the turn
    assert np.abs(inward[2:-2] - lean).max() < 1.0
    assert np.abs(inward[1:-1].mean() - lean) < 0.6
    assert np.all(inward > 0.5 * lean)  # the end footprints lean with their neighbours' curvature
    assert path.converged and path.iterations <= 3


def test_lean_grows_with_the_square_of_the_local_speed() -> None:
    """Slow first half, fast second half: each footprint leans by its own speed, not the mean."""
    walk = arc_walk(180.0, 17, dt=0.25)
    slow_start = [fp(f.x, f.y, 2.0 * f.t_down if i <= 8 else f.t_down + 2.0, dur=0.6)
                  for i, f in enumerate(walk)]
    path = estimate_path(slow_start, "body_centre")
    inward = 150.0 - np.linalg.norm(path.projected, axis=1)
    fast = expected_lean_mm(150.0, 180.0, 17, 0.25)
    assert inward[10:-2] == pytest.approx(np.full(5, fast), abs=1.0)
    assert inward[2:7] == pytest.approx(np.full(5, fast / 4.0), abs=0.5)  # half the speed: a quarter


def test_run_caps_the_step_width_and_keeps_its_turn() -> None:
    """Three footprints on a turning arc are also a straight, wide stance: a walk's fit takes
    the stance; a run (no double support) may only be 0.08 step wide, so it keeps the turn."""
    arc = arc_walk(60.0, 3, radius=100.0, half_gap=0.0, dt=20.0)  # feet exactly on the 100 mm circle
    step = math.hypot(arc[1].x - arc[0].x, arc[1].y - arc[0].y)
    walk = estimate_path(arc, "body_centre")
    run = estimate_path(arc_walk(60.0, 3, radius=100.0, half_gap=0.0, dt=20.0, duty=0.3), "body_centre")
    middle = np.array([arc[1].x, arc[1].y])
    walk_shift = np.linalg.norm(walk.projected[1] - middle)
    run_shift = np.linalg.norm(run.projected[1] - middle)
    assert walk_shift > 0.1 * step
    assert run_shift == pytest.approx(DEFAULT_BODY.run_width_cap * step, rel=1e-3)  # at the cap

    def bulge(points: np.ndarray) -> float:  # the middle point's distance from the end-to-end chord
        chord = points[2] - points[0]
        side = points[1] - points[0]
        return abs(float(chord[0] * side[1] - chord[1] * side[0])) / float(np.linalg.norm(chord))

    assert bulge(np.array([[f.x, f.y] for f in arc])) > 0.25 * step  # the footprints turn
    assert bulge(walk.projected) < 0.01 * step  # the walk's fit straightens the three
    assert bulge(run.projected) > 0.08 * step  # the run's centre keeps its turn


def test_duty_factor_and_foot_parity() -> None:
    run = [fp(40.0 * i, 0.0, 0.3 * i, dur=0.1) for i in range(5)]
    times = np.array([[f.t_down, f.t_up] for f in run])
    assert duty_factor(times[:, 0], times[:, 1], np.zeros(5, dtype=bool)) == pytest.approx(1.0 / 3.0)
    # contacts not lifted yet (a live performance passes t_up = t_down) and merged double
    # stances have no contact time of their own: they do not make a walk look like a run
    walk = np.array([[0.0, 0.6], [0.5, 1.1], [1.0, 1.6], [1.5, 1.5], [2.0, 2.0]])
    assert duty_factor(walk[:, 0], walk[:, 1], np.zeros(5, dtype=bool)) == pytest.approx(1.2)
    fixed = np.array([False, False, True, False, False])
    merged = np.array([[0.0, 0.6], [0.5, 1.1], [1.0, 1.9], [1.5, 2.1], [2.0, 2.6]])
    assert duty_factor(merged[:, 0], merged[:, 1], fixed) == pytest.approx(1.2)
    # a merged double stance is two feet: the alternation skips one there
    steady, free = 0.5 * np.arange(5), np.zeros(5, dtype=bool)
    zigzag = Polyline.of(np.array([0.0, 40.0 + 20.0j, 80.0, 120.0 + 20.0j, 160.0]))
    assert foot_parity(np.array([1, 1, 2, 1, 1]), steady, zigzag, fixed).tolist() == [1.0, -1.0, 1.0, 1.0, -1.0]
    assert foot_parity(np.array([1, 1, 1]), steady[:3], Polyline.of(zigzag.points[:3]), free[:3]).tolist() == [1.0, -1.0, 1.0]
    # a landing two step periods after the one before, on its side of the walk, is the same
    # foot: the other foot's step between them went unseen
    late, ones = np.array([0.0, 0.5, 1.5, 2.0, 2.5]), np.ones(5, dtype=int)
    missed = Polyline.of(np.array([0.0, 40.0 + 20.0j, 120.0 + 20.0j, 160.0, 200.0 + 20.0j]))
    assert foot_parity(ones, late, missed, free).tolist() == [1.0, -1.0, -1.0, 1.0, -1.0]
    # as late, but on the other side: a slow step, the other foot
    assert foot_parity(ones, late, zigzag, free).tolist() == [1.0, -1.0, 1.0, -1.0, 1.0]
    # a double stance takes its time with both feet down: it is counted as two feet, no more
    double = np.array([1, 2, 1, 1, 1])
    assert foot_parity(double, late, missed, np.arange(5) == 1).tolist() == [1.0, -1.0, -1.0, 1.0, -1.0]


@pytest.mark.parametrize("missed", [3, 6])
def test_a_missed_step_leaves_the_later_footprints_on_their_side(missed: int) -> None:
    # a straight walk along y = 0 whose finger touched too lightly once: every later
    # footprint is still the foot it was, so the path keeps to the walk's centre line
    walk = straight_walk(count=12)  # feet 10 mm either side
    footprints = walk[:missed] + walk[missed + 1:]
    assert np.abs(estimate_path(footprints, "body_centre").points[:, 1]).max() < 0.1
    # the root sways a fifth of the way toward each foot, twice toward the one landed twice
    assert np.abs(estimate_path(footprints).points[:, 1]).max() < 5.0


def test_noisy_walks_converge() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        heading, x, y, walk = 0.0, 0.0, 0.0, []
        for i in range(int(rng.integers(3, 40))):
            heading += rng.normal(0.0, 0.25)
            x, y = x + 40.0 * math.cos(heading), y + 40.0 * math.sin(heading)
            side = 10.0 if i % 2 else -10.0
            walk.append(fp(x - math.sin(heading) * side + rng.normal(0, 2), y + math.cos(heading) * side
                           + rng.normal(0, 2), 0.5 * i, dur=float(rng.choice([0.3, 0.6]))))
        path = estimate_path(walk)
        assert path.converged and path.iterations <= 6, len(walk)
        assert distance_to_polyline(path.points, path.footprint_positions).max() < 40.0


def test_merged_double_stance_is_passed_exactly() -> None:
    walk = straight_walk(9)
    walk[4] = fp(160.0, 3.0, 2.0, merged=True)  # off the midline on purpose
    path = estimate_path(walk)
    assert path.projected[4].tolist() == [160.0, 3.0]
    assert distance_to_polyline(path.points, np.array([[160.0, 3.0]]))[0] < 1e-9


def test_zero_one_and_two_footprints() -> None:
    empty = estimate_path([])
    assert empty.points.shape == (0, 2) and empty.length_mm == 0.0 and empty.iterations == 0
    one = estimate_path([fp(5.0, 6.0, 0.0)])
    assert one.points.tolist() == [[5.0, 6.0]] and one.length_mm == 0.0
    for method in ("body_centre", "cpa_lean"):
        two = estimate_path([fp(0.0, 0.0, 0.0), fp(30.0, 40.0, 0.5)], method)
        assert two.length_mm == pytest.approx(50.0)
        assert two.arc_lengths.tolist() == pytest.approx([0.0, 50.0])
        assert two.to_json()["points"][0] == pytest.approx([0.0, 0.0], abs=1e-9)
    # the default continues past both ends by 0.2 step, straight on
    two = estimate_path([fp(0.0, 0.0, 0.0), fp(30.0, 40.0, 0.5)])
    assert two.length_mm == pytest.approx(70.0)
    assert two.arc_lengths.tolist() == pytest.approx([10.0, 60.0])
    assert two.points[0].tolist() == pytest.approx([-6.0, -8.0], abs=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_all_footprints_on_one_spot(method: str) -> None:
    path = estimate_path([fp(7.0, 7.0, 0.5 * i) for i in range(4)], method)
    assert path.points.tolist() == [[7.0, 7.0]]
    assert path.length_mm == 0.0


def test_repeated_positions_are_defined() -> None:
    walk = straight_walk(6)
    walk.insert(3, fp(walk[2].x, walk[2].y, walk[2].t_down + 0.1))
    walk = sorted(walk, key=lambda f: f.t_down)
    path = estimate_path(walk)
    assert np.isfinite(path.points).all()
    assert np.abs(path.points[:, 1]).max() < 10.0


def test_back_and_forth_steps_turn_back_at_the_reversal() -> None:
    forward = [fp(40.0 * i, 10.0 if i % 2 else -10.0, 0.5 * i) for i in range(6)]
    back = [fp(200.0 - 40.0 * i, 10.0 if i % 2 else -10.0, 3.0 + 0.5 * i) for i in range(1, 6)]
    path = estimate_path(forward + back)
    assert np.isfinite(path.points).all()
    assert path.iterations <= 5
    assert path.points[:, 0].max() == pytest.approx(200.0, abs=1.0)  # reversal footprint is passed
    assert distance_to_polyline(path.points, path.footprint_positions).max() <= 10.0 + 1e-6


def test_nan_coordinates_raise() -> None:
    with pytest.raises(AnalysisError, match="footprint 1"):
        estimate_path([fp(0.0, 0.0, 0.0), fp(float("nan"), 1.0, 0.5), fp(2.0, 2.0, 1.0)])


def test_unknown_method_raises() -> None:
    with pytest.raises(AnalysisError, match="unknown path method"):
        estimate_path(straight_walk(), "spline")


def test_project_onto_path_measures_arc_length() -> None:
    path = estimate_path(straight_walk(), "body_centre")
    assert project_onto_path(path, (100.0, 7.0)) == pytest.approx(100.0)
    assert project_onto_path(path, [[0.0, 0.0], [-50.0, 0.0], [400.0, 3.0]]).tolist() == pytest.approx(
        [0.0, 0.0, 280.0]
    )


@pytest.mark.parametrize("method", METHODS)
def test_every_method_samples_at_most_2_mm(method: str) -> None:
    path = estimate_path(arc_walk(180.0, 12, dt=0.3), method)
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert steps.max() <= 2.0 + 1e-9
    assert path.method == method
    assert len(path.projected) == 12 and len(path.arc_lengths) == 12
    assert np.all(np.diff(path.arc_lengths) >= -1e-9) or method == "cpa_paper"


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

coordinate = st.floats(-500.0, 500.0, allow_nan=False)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(coordinate, coordinate, st.booleans()), min_size=0, max_size=25),
       st.sampled_from(METHODS), st.sampled_from([0.1, 0.6]))
def test_any_footprints_give_a_defined_path(points: list[tuple[float, float, bool]], method: str,
                                            contact_s: float) -> None:
    # contacts of 0.1 s every 0.5 s are a run (width capped, no smoothing), of 0.6 s a walk
    footprints = [fp(x, y, 0.5 * i, merged, dur=contact_s) for i, (x, y, merged) in enumerate(points)]
    path = estimate_path(footprints, method)
    assert np.isfinite(path.points).all()
    assert len(path.projected) == len(footprints) == len(path.arc_lengths)
    if len(path.points) > 1:
        assert np.linalg.norm(np.diff(path.points, axis=0), axis=1).max() <= 2.0 + 1e-9
    assert 0.0 <= path.length_mm < math.inf
    assert np.all(path.arc_lengths >= -1e-9) and np.all(path.arc_lengths <= path.length_mm + 1e-6)
    assert 0 <= path.iterations <= 10
    if method == "default":
        for footprint, projected in zip(footprints, path.projected):
            if footprint.merged:  # exactly, unless all footprints lie within 1e-6 mm (one spot)
                assert projected.tolist() == pytest.approx([footprint.x, footprint.y], abs=1e-6)


def test_pivot_on_a_double_stance_is_a_corner() -> None:
    east = [fp(40.0 * i, 10.0 if i % 2 else -10.0, 0.5 * i) for i in range(5)]  # up to x = 160
    pivot = fp(190.0, 0.0, 2.5, merged=True, dur=1.0)
    north = [fp(190.0 + (10.0 if i % 2 else -10.0), -40.0 * i, 3.5 + 0.5 * i) for i in range(1, 5)]
    path = estimate_path(east + [pivot] + north)
    assert path.iterations <= 5
    assert path.projected[5].tolist() == [190.0, 0.0]
    assert np.abs(path.projected[:5, 1]).max() < 4.0  # the east leg stays near its midline (feet at ±10)
    assert np.abs(path.projected[6:, 0] - 190.0).max() < 4.0  # and the north leg near its own


def test_distance_to_polyline_matches_every_segment_by_brute_force() -> None:
    rng = np.random.default_rng(3)
    angle = np.linspace(0.0, 6.0 * math.pi, 900)  # a dense spiral that passes near itself
    points = np.column_stack((angle * np.cos(angle), angle * np.sin(angle))) * 10.0
    points[400:420] += rng.normal(0.0, 3.0, (20, 2))  # and a kinked stretch with long segments
    query = rng.uniform(-200.0, 200.0, (300, 2))
    a, ab = points[:-1], np.diff(points, axis=0)
    rel = query[:, None, :] - a[None]
    t = np.clip((rel * ab).sum(axis=2) / (ab**2).sum(axis=1), 0.0, 1.0)
    brute = np.sqrt(((rel - t[..., None] * ab) ** 2).sum(axis=2)).min(axis=1)
    assert np.allclose(distance_to_polyline(points, query), brute, rtol=0.0, atol=1e-9)
    assert distance_to_polyline(points[:1], query[:2]).tolist() == pytest.approx(
        np.linalg.norm(query[:2] - points[0], axis=1).tolist())


def test_a_new_footprint_barely_moves_the_path_behind_it() -> None:
    """The live character re-estimates the path at every footprint and blends the change:
    what a new footprint moves must be near the end, not all along the walk."""
    rng = np.random.default_rng(11)
    heading, x, y, walk = 0.0, 0.0, 0.0, []
    for i in range(40):
        heading += 0.15 * math.sin(i / 7.0)
        x, y = x + 40.0 * math.cos(heading), y + 40.0 * math.sin(heading)
        side = 8.0 if i % 2 else -8.0
        walk.append(fp(x - math.sin(heading) * side + rng.normal(0, 1.5),
                       y + math.cos(heading) * side + rng.normal(0, 1.5), 0.3 * i, dur=0.35))
    for count in range(5, len(walk)):
        before = estimate_path(walk[:count]).projected
        after = estimate_path(walk[:count + 1]).projected
        moved = np.linalg.norm(before - after[:count], axis=1)
        assert moved[:-4].max() < 2.0, count  # mm, against 40 mm steps


# Pinned outputs of the default estimator (mm), computed once by the implementation this
# test was written against. Restructuring the computation for speed must keep them: path
# points (every ``step``-th sample and the last), each footprint's projection and arc length.
PINNED_PATHS = {
    "walk": dict(
        footprints=[(42.8, -6.7, 0.0, 0.6, False), (76.8, 22.5, 0.5, 1.1, False), (118.7, 19.7, 1.0, 1.6, False),
                    (145.3, 54.6, 1.5, 2.1, False), (188.7, 65.3, 2.0, 2.6, False), (208.9, 102.2, 2.5, 3.1, False),
                    (247.7, 118.9, 3.0, 3.6, False), (255.8, 163.1, 3.5, 4.1, False), (291.5, 189.2, 4.0, 4.6, False),
                    (290.1, 234.0, 4.5, 5.1, False), (316.2, 269.0, 5.0, 5.6, False), (304.3, 310.0, 5.5, 6.1, False)],
        count=262, iterations=2, length=456.0547, step=21,
        points=[(32.7408, -1.4543), (66.9189, 11.6594), (102.1881, 23.1518), (134.0358, 40.0134),
                (165.1257, 59.3481), (194.2443, 79.9014), (220.1546, 105.725), (245.7948, 131.7064),
                (264.0097, 164.0916), (284.0946, 194.8112), (294.39, 230.6942), (307.009, 265.3152),
                (310.2041, 302.0571), (311.2302, 316.8662)],
        projected=[(40.6375, 0.5994), (78.5099, 16.4264), (115.1729, 27.9088), (148.3419, 50.1593),
                   (184.2135, 70.7691), (212.0935, 98.7104), (240.799, 124.6601), (261.1053, 159.631),
                   (283.3754, 193.2237), (294.9225, 232.4101), (308.2227, 270.3401), (310.5288, 309.1553)],
        arcs=[8.1604, 49.2379, 87.7016, 127.6954, 169.111, 208.6236, 247.375, 287.8737, 328.2294, 369.1397,
              409.3798, 448.3115],
    ),
    "run": dict(  # contacts a third of the time between landings: capped width, no smoothing
        footprints=[(57.8, 16.1, 0.0, 0.1, False), (106.7, 53.1, 0.3, 0.4, False), (145.6, 97.9, 0.6, 0.7, False),
                    (163.6, 155.1, 0.9, 1.0, False), (172.6, 214.5, 1.2, 1.3, False), (154.6, 272.7, 1.5, 1.6, False)],
        count=175, iterations=2, length=305.8734, step=14,
        points=[(36.2743, 27.9336), (58.1882, 37.753), (79.2185, 51.1368), (98.5684, 67.0339), (115.8971, 84.6424),
                (130.5122, 104.3179), (141.5046, 126.0867), (149.0615, 149.4452), (153.592, 173.9318),
                (154.9252, 198.868), (152.7211, 223.5357), (147.1239, 247.5045), (138.6882, 270.4844),
                (134.7013, 279.4117)],
        projected=[(47.0242, 32.2991), (95.9327, 64.6694), (131.4245, 105.8104), (151.0043, 158.018),
                   (154.1032, 213.0943), (139.3298, 268.9846)],
        arcs=[11.6033, 70.4925, 125.0377, 181.0658, 236.4382, 294.4648],
    ),
    "pivot": dict(  # a double stance where the walk turns by 118 degrees: two stretches
        footprints=[(37.2, -8.0, 0.0, 0.6, False), (79.0, 7.3, 0.5, 1.1, False), (120.3, -8.3, 1.0, 1.6, False),
                    (159.6, 7.9, 1.5, 2.1, False), (200.0, -9.1, 2.0, 2.6, False), (230.0, -9.1, 2.5, 3.4, True),
                    (220.0, 9.9, 3.0, 3.6, False), (192.0, 55.9, 3.5, 4.1, False), (164.0, 65.9, 4.0, 4.6, False),
                    (136.0, 111.9, 4.5, 5.1, False)],
        count=211, iterations=2, length=364.5909, step=17,
        points=[(28.8558, -2.0948), (58.1257, -0.3015), (87.5764, 0.7899), (116.7614, -1.7125), (146.2361, 0.2535),
                (175.4237, -0.819), (204.3754, -6.1674), (228.1733, -6.044), (212.5287, 19.7622), (195.272, 43.9493),
                (173.8029, 64.623), (153.418, 86.2116), (134.6542, 109.2438), (128.1717, 116.2759)],
        projected=[(37.2135, -2.0685), (79.0037, 1.1421), (120.2006, -1.7551), (160.0625, 0.788),
                   (199.2669, -5.3467), (230.0, -9.1), (217.1303, 12.2957), (190.6012, 49.1074),
                   (166.1138, 71.8503), (134.6542, 109.2438)],
        arcs=[8.3581, 50.2907, 91.6097, 131.5764, 171.3036, 202.2726, 227.2408, 272.7104, 306.1379, 355.0264],
    ),
}


@pytest.mark.parametrize("name", sorted(PINNED_PATHS))
def test_default_path_keeps_its_pinned_values(name: str) -> None:
    case = PINNED_PATHS[name]
    footprints = [Footprint(x, y, down, up, (i, 100 + i) if merged else (i,), merged)
                  for i, (x, y, down, up, merged) in enumerate(case["footprints"])]
    path = estimate_path(footprints)
    assert len(path.points) == case["count"] and path.iterations == case["iterations"] and path.converged
    rows = [*range(0, case["count"], case["step"]), case["count"] - 1]
    assert path.points[rows] == pytest.approx(np.array(case["points"]), abs=0.01)
    assert path.projected == pytest.approx(np.array(case["projected"]), abs=0.01)
    assert path.arc_lengths == pytest.approx(np.array(case["arcs"]), abs=0.01)
    assert path.length_mm == pytest.approx(case["length"], abs=0.01)
