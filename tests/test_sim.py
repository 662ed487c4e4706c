"""The simulated finger walker: contract, reproducibility, and the paper's irregularities."""

from __future__ import annotations

import numpy as np
import pytest

from driver_contract import DriverContract
from fwd.drivers.registry import open_driver
from fwd.drivers.sim import SimDriver
from fwd.drivers.simgen import SimPerformance, SimSettings, SimTouch, frame_contacts, simulate
from fwd.errors import InvalidParameter
from fwd.pipeline import performances_from_driver, performances_from_source


class TestSimContract(DriverContract):
    def make_driver(self) -> SimDriver:
        return open_driver("sim:?type=walk&seed=2")


class TestRealtimeSimContract(DriverContract):
    virtual_time = True

    def make_driver(self) -> SimDriver:
        from fwd.drivers.uri import DeviceURI

        return SimDriver(DeviceURI.parse("sim:?type=run&realtime=1"), clock=self.clock, sleep=self.clock.sleep)


def test_seeded_runs_are_reproducible_and_seeds_differ() -> None:
    def xs(uri: str) -> list[float]:
        return [f.x for p in performances_from_source(uri) for f in p.footprints]

    assert xs("sim:?type=walk&seed=4") == xs("sim:?type=walk&seed=4")
    assert xs("sim:?type=walk&seed=4") != xs("sim:?type=walk&seed=5")


def test_bad_parameters_are_clear_errors() -> None:
    with pytest.raises(InvalidParameter, match="unknown parameter 'colour'"):
        open_driver("sim:?colour=red")
    with pytest.raises(InvalidParameter, match="'finger_mm'.*positive"):
        open_driver("sim:?finger_mm=-3")
    with pytest.raises(InvalidParameter, match="'path'.*turn90"):
        open_driver("sim:?path=zigzag")


def _contact_proportions(perf) -> np.ndarray:
    """Time fractions with 0, 1, 2 fingers down, on a 1 ms grid."""
    t = np.arange(perf.t_begin, perf.t_end, 0.001)
    active = sum(((t >= tc.t_down) & (t < tc.t_up)).astype(int) for tc in perf.touches)
    return np.array([(active == k).mean() for k in (0, 1, 2)])


def _stats(kind: str, seeds: range = range(6)) -> dict[str, float]:
    props, rates, steps = [], [], []
    for seed in seeds:
        for perf in simulate(SimSettings(type=kind, seed=seed, subject=f"s{seed}"), 1, 1.5):
            props.append(_contact_proportions(perf))
            downs = sorted(t.t_down for t in perf.touches)
            rates.append((len(downs) - 1) / (downs[-1] - downs[0]))
    p = np.mean(props, axis=0)
    return {"p0": p[0], "p1": p[1], "p2": p[2], "rate": float(np.mean(rates))}


def test_types_differ_the_way_the_paper_reports() -> None:
    walk, run, jog, sneak = (_stats(k) for k in ("walk", "run", "jog", "sneak"))
    # running is over-performed: faster than full-body running (3.0-3.7 strikes/s)
    assert run["rate"] > 3.8 > jog["rate"] > walk["rate"] > sneak["rate"]
    # finger walks hold zero-contact time that full-body walks do not (FACTS: 0.00)
    assert walk["p0"] > 0.05
    # runs have no double stance and much flight; sneaks have the most double stance
    assert run["p2"] < 0.02 and run["p0"] > 0.3
    assert sneak["p2"] > walk["p2"] > run["p2"]
    jump = _stats("jump_long")
    assert jump["p2"] > 0.5


def test_contacts_stomp_then_roll_forward_accelerating() -> None:
    [perf] = simulate(SimSettings(type="walk", seed=3, noise_mm=0.0), 1, 1.5)
    ratios = []
    for touch in perf.touches:
        xy = np.array([(s[1], s[2]) for s in touch.samples])
        if len(xy) < 12:
            continue
        direction = (xy[-1] - xy[0]) / (np.linalg.norm(xy[-1] - xy[0]) + 1e-9)
        progress = (xy - xy[0]) @ direction
        n = len(progress)
        first = progress[n // 4] - progress[0]
        later = progress[3 * n // 4] - progress[n // 2]
        ratios.append(later > 2 * max(first, 0.05))
    assert np.mean(ratios) > 0.8


def test_double_stances_are_merged_and_steps_go_missing_sometimes() -> None:
    merged = total = 0
    missing = 0
    for seed in range(20):
        [perf] = performances_from_source(f"sim:?type=walk&seed={seed}")
        merged += sum(f.merged for f in perf.footprints)
        total += len(perf.footprints)
        touches = len([t for t in perf.touches if not t.excluded])
        missing += touches < 10
    assert 0 < merged < total / 4
    assert 0 < missing < 20


@pytest.mark.parametrize("kind", ["walk", "run", "march"])
@pytest.mark.parametrize("turn", [45, 90, 180])
def test_the_walked_stretch_turns_by_the_requested_angle(kind: str, turn: int) -> None:
    for seed in range(3):
        [perf] = simulate(SimSettings(type=kind, path=f"turn{turn}", seed=seed), 1, 1.5)
        path = perf.true_path
        nearest = [int(np.argmin(np.linalg.norm(path - t.samples[0][1:3], axis=1))) for t in perf.touches]
        first, last = min(nearest), max(nearest)
        d0 = path[first + 10] - path[first]
        d1 = path[last] - path[last - 10]
        angle = np.degrees(np.arccos(np.clip(np.dot(d0, d1) / np.linalg.norm(d0) / np.linalg.norm(d1), -1, 1)))
        assert abs(angle - turn) < 12, (seed, angle)


def test_turns_turn() -> None:
    [perf] = simulate(SimSettings(type="walk", path="turn90", seed=1), 1, 1.5)
    d0 = perf.true_path[20] - perf.true_path[0]
    d1 = perf.true_path[-1] - perf.true_path[-21]
    angle = np.degrees(np.arccos(np.dot(d0, d1) / np.linalg.norm(d0) / np.linalg.norm(d1)))
    assert abs(angle - 90) < 3
    inside = (perf.true_path >= 0).all() and (perf.true_path[:, 0] <= 1000).all() and (perf.true_path[:, 1] <= 620).all()
    assert inside


def test_palm_and_stray_contacts_are_excluded() -> None:
    excluded: dict[str, int] = {}
    for seed in range(6):
        for perf in performances_from_source(f"sim:?type=walk&palm=1&stray=1&seed={seed}"):
            for key, value in perf.excluded.items():
                excluded[key] = excluded.get(key, 0) + value
    assert excluded.get("palm", 0) >= 5


def test_two_performers_walk_at_once_far_apart() -> None:
    from fwd.pipeline import performances_from_source

    performances = performances_from_source("sim:?type=walk&performers=2&seed=3")
    assert len(performances) == 2
    a, b = sorted(performances, key=lambda p: p.footprints[0].x)
    assert a.t_begin < b.t_end and b.t_begin < a.t_end  # at the same time
    assert max(f.x for f in a.footprints) + 200 < min(f.x for f in b.footprints)
    assert len(a.footprints) >= 8 and len(b.footprints) >= 8


def test_a_finger_landing_the_tick_after_another_lifted_is_a_touch_of_its_own() -> None:
    def touch(first: int, last: int, x: float) -> SimTouch:
        samples = [(k / 60.0, x, 300.0, 12.0, 8.0, 0.0, 0.5) for k in range(first, last + 1)]
        return SimTouch(samples[0][0], samples[-1][0], samples)

    # a running finger lifts on tick 20, the other lands 70 mm on at tick 21
    lifted, landed = touch(10, 20, 100.0), touch(21, 30, 170.0)
    frames = dict(frame_contacts([SimPerformance("run", "straight", 0.0, 1.0, np.zeros((2, 2)), [lifted, landed])], 60.0))
    (before,), (after,) = frames[20 / 60.0], frames[21 / 60.0]
    assert before.id != after.id  # the same id would read as one finger jumping 70 mm
    # through the pipeline: every simulated finger touch is a touch of its own (this run's
    # fingers land the tick after the other lifted twice: those touches were lost)
    driver = open_driver("sim:?type=run&seed=9&count=2")
    performances = performances_from_driver(driver)
    simulated = sum(len(p.touches) for p in driver.performances)
    assert sum(len(p.touches) for p in performances) == simulated
