"""Seeded property tests of the core: random frames and damaged recordings never break it."""

from __future__ import annotations

import json
import random
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from fwd.drivers.registry import open_driver
from fwd.errors import RecordingError
from fwd.model import Contact, Frame
from fwd.pipeline import Pipeline, ended_performances

coordinate = st.floats(-50, 1100, allow_nan=False)
contact_sets = st.lists(
    st.tuples(st.integers(0, 5), coordinate, coordinate, st.booleans()), max_size=6
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.lists(st.tuples(st.floats(0.0, 0.5), contact_sets), max_size=80))
def test_random_frames_keep_the_pipeline_consistent(script: list) -> None:
    pipeline = Pipeline()
    t = 0.0
    downs: set[int] = set()
    ups: set[int] = set()
    ended = []
    for dt, contacts in script:
        t += dt
        frame = Frame(t, "fuzz", tuple(Contact(i, t, x, y, confidence=ok) for i, x, y, ok in contacts))
        step = pipeline.feed(frame)
        for event in step.touch_events:
            (downs if event.kind == "down" else ups if event.kind == "up" else set()).add(event.contact.id)
        ended += ended_performances(step)
    final = pipeline.flush()
    ups |= {e.contact.id for e in final.touch_events if e.kind == "up"}
    ended += ended_performances(final)
    assert downs == ups  # every down has an up
    for perf in ended:
        accepted = [t for t in perf.touches if not t.excluded]
        assert sum(len(f.touches) for f in perf.footprints) == len(accepted)
        assert all(a.t_down <= b.t_down for a, b in zip(perf.footprints, perf.footprints[1:]))
        assert perf.t_begin <= perf.t_end


def test_damaged_recordings_give_recording_errors_only(tmp_path: Path) -> None:
    source = tmp_path / "good.fwdrec"
    from fwd.cli import main

    assert main(["record", "sim:?type=walk&seed=2", "-o", str(source)]) == 0
    lines = source.read_text().splitlines()
    rng = random.Random(7)
    outcomes = {"ok": 0, "error": 0}
    for trial in range(60):
        damaged = list(lines)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(damaged))
            line = damaged[i]
            cut = rng.randrange(len(line) + 1)
            damaged[i] = rng.choice([
                line[:cut], line[:cut] + "\x00garbage" + line[cut:], line.replace("1", "-1e999", 1),
                json.dumps({"t": "soon"}), "[]", "{}", line.replace('"contacts"', '"contacts_"'),
            ])
        path = tmp_path / f"bad{trial}.fwdrec"
        path.write_text("\n".join(damaged) + "\n")
        try:
            with open_driver(f"replay:{path}?strict={trial % 2}") as driver:
                while driver.read(None) is not None:
                    pass
            outcomes["ok"] += 1
        except RecordingError as exc:
            assert str(path) in str(exc)
            outcomes["error"] += 1
    assert outcomes["error"] > 0 and outcomes["ok"] > 0
