"""fwd view in a real browser: the live character is drawn and moves.

A daemon serves the simulator in real time; the page is loaded twice in headless Chromium,
once when the character has appeared and again once its pose stream says it has walked on.
The screenshots must show it (its feet's colours over the table and in the 3/4 view) and
show it somewhere else the second time. Skips without Chromium, except in CI, which installs
Debian's and sets FWD_REQUIRE_CHROMIUM=1.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fwd.analysis.png import decode_png_samples
from fwd.viewer import Relay, serve

BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
# CI (FWD_REQUIRE_CHROMIUM=1) installs the browser: there a missing one is a failure
REQUIRED = os.environ.get("FWD_REQUIRE_CHROMIUM") == "1"
pytestmark = pytest.mark.skipif(BROWSER is None and not REQUIRED, reason="needs Chromium (apt-get install chromium)")
ROOT = Path(__file__).resolve().parent.parent
LEFT_FOOT, RIGHT_FOOT = (0x33, 0xCC, 0xFF), (0xFF, 0x66, 0xAA)  # the page's colours
TABLE_WIDTH_PX = 1000  # the table canvas, left; the 3/4 view beside it
WINDOW = (1400, 700)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(url: str, folder: Path, name: str) -> np.ndarray:
    out = folder / f"{name}.png"
    subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--no-first-run", "--disable-sync", "--disable-component-update",
         f"--user-data-dir={folder / ('profile-' + name)}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
         f"--screenshot={out}", url],
        check=True, timeout=60, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    return decode_png_samples(out.read_bytes(), str(out))[..., :3] * 255.0


def coloured(image: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.linalg.norm(image - np.array(colour, dtype=float), axis=2) < 40.0


def next_pose(page: queue.Queue[str], deadline: float) -> dict:
    while time.monotonic() < deadline:
        try:
            event = json.loads(page.get(timeout=0.5))
        except queue.Empty:
            continue
        if event["kind"] == "pose":
            return event["body"]
    raise AssertionError("no pose message reached the view in time")


def test_the_page_draws_the_live_character_and_it_moves() -> None:
    assert BROWSER is not None, "FWD_REQUIRE_CHROMIUM=1 but no chromium on PATH"
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    daemon = subprocess.Popen(
        [sys.executable, "-m", "fwd", "run", "--device", "sim:?type=walk&count=0&realtime=1&gap=1.0&steps=40",
         "--publish", endpoint, "--quiet"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    relay = Relay(endpoint).start()
    server = serve(relay, "127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{server.server_address[1]}/"
    page = relay.subscribe()  # what a page sees, to know when the character has walked on
    # 40 steps take longer than both screenshots however slowly the browser starts, so both
    # show the first performance (a new one would start where it started)
    deadline = time.monotonic() + 60
    try:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            start = next_pose(page, deadline)
            while next_pose(page, deadline)["frame"] < start["frame"] + 30:
                pass  # half a second in: a few footprints down
            first = screenshot(url, folder, "first")
            where = next_pose(page, deadline)
            pose = where
            while (pose["performance"] == where["performance"]
                   and np.hypot(pose["root"][0] - where["root"][0], pose["root"][1] - where["root"][1]) < 60.0):
                pose = next_pose(page, deadline)
            second = screenshot(url, folder, "second")
    finally:
        server.shutdown()
        relay.stop()
        daemon.terminate()
        daemon.wait(10)
    centres = []
    for image in (first, second):
        feet = coloured(image, LEFT_FOOT) | coloured(image, RIGHT_FOOT)
        table, figure = feet[:, :TABLE_WIDTH_PX], feet[:, TABLE_WIDTH_PX:]
        assert table.sum() > 10, "no feet drawn over the table"
        assert figure.sum() > 100, "no skeleton drawn in the 3/4 view"
        rows, cols = np.nonzero(table)
        centres.append((cols.mean(), rows.mean()))
    moved = np.hypot(centres[1][0] - centres[0][0], centres[1][1] - centres[0][1])
    assert moved > 10.0, f"the character did not move between the screenshots ({moved:.1f} px)"
