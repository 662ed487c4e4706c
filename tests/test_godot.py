"""examples/godot, a Godot 3 project, run headless (Debian's godot3-server) against a live
`fwd run` on the simulator: from the project's own output, it received every bone of every
pose frame, and its character's hips walked the simulated path."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zmq
from processes import free_port, read_until

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ROOT / "examples" / "godot"
GODOT = shutil.which("godot3-server")
SIM = "sim:?type=walk&path=turn90&count=1&seed=5&finger_mm=75&realtime=1"

MISSING = "godot3-server is not installed (apt install godot3-server)"


@pytest.fixture(scope="module", autouse=True)
def godot_installed() -> None:
    if GODOT is None:
        if os.environ.get("FWD_REQUIRE_GODOT"):  # CI installs it: missing there is a failure
            pytest.fail(MISSING)
        pytest.skip(MISSING)


def _poses(socket_: zmq.Socket, until: float) -> tuple[dict, list[dict]]:
    skeleton, poses = None, []
    while time.monotonic() < until:
        if not socket_.poll(200):
            if poses and not poses[-1]["provisional"]:
                break  # the final pose came
            continue
        topic, body = socket_.recv_multipart()
        message = json.loads(body)
        if topic.startswith(b"fwd.v1.skeleton."):
            skeleton = message
        else:
            poses.append(message)
    assert skeleton is not None and poses, "fwd published no skeleton or poses"
    return skeleton, poses


def test_the_godot_project_drives_its_character_from_a_live_fwd_run(tmp_path: Path) -> None:
    udp_port, zmq_port = free_port(socket.SOCK_DGRAM), free_port()
    env = {**os.environ, "HOME": str(tmp_path), "XDG_DATA_HOME": str(tmp_path), "XDG_CONFIG_HOME": str(tmp_path),
           "FWD_VMC_PORT": str(udp_port), "FWD_VMC_IDLE_S": "2", "FWD_VMC_TIMEOUT_S": "90"}
    godot = subprocess.Popen([GODOT, "--path", str(PROJECT)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, env=env)
    context = zmq.Context()
    sub = context.socket(zmq.SUB)
    fwd = None
    try:
        read_until(godot, "FWD listening", 60, prefix=True)
        endpoint = f"tcp://127.0.0.1:{zmq_port}"
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.pose.")
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.skeleton.")
        sub.connect(endpoint)
        fwd = subprocess.Popen([sys.executable, "-m", "fwd", "run", "--device", SIM, "--once", "--quiet",
                                "--publish", endpoint, "--vmc", f"127.0.0.1:{udp_port}"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        skeleton, poses = _poses(sub, time.monotonic() + 60)
        assert fwd.wait(timeout=30) == 0, fwd.stderr.read()
        lines = read_until(godot, "FWD done", 30, prefix=True)
        assert godot.wait(timeout=15) == 0
    finally:
        for process in (godot, fwd):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
        sub.close(linger=0)
        context.term()
    assert not [line for line in lines if "SCRIPT ERROR" in line or "Parse Error" in line]
    frames = [line.split()[2:] for line in lines if line.startswith("FWD frame ")]
    assert int(lines[-1].split()[2]) == len(frames)
    # every pose frame fwd published arrived, with every bone
    assert len(frames) == len(poses) > 100
    assert {int(f[1]) for f in frames} == {21}
    times = np.array([float(f[0]) for f in frames])
    assert times == pytest.approx([p["t"] - poses[0]["t"] for p in poses], abs=1e-3)
    # the hips where the pose stream put them: Godot's axes are fwd's, at human scale
    leg_m = 0.82
    m = leg_m / skeleton["finger_mm"]
    hips = np.array([[float(v) for v in f[2:5]] for f in frames])
    expected = np.array([[p["root"][0] * m, p["root"][2] * m, p["root"][1] * m] for p in poses])
    assert np.abs(hips - expected).max() < 0.02
    assert np.ptp(hips[:, 0]) > 1.0 and np.ptp(hips[:, 2]) > 1.0  # it walked the turn, metres each way
    assert 0.7 < np.median(hips[:, 1]) < 1.0
