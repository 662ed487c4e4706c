"""How long `fwd run` takes from SIGTERM to exit, with a device open and recording on.

Each run starts `fwd run` on the simulated walker with session recording enabled, as a
service manager would (NOTIFY_SOCKET): it waits for READY=1 and a few watchdog pings so
frames are flowing, sends SIGTERM, and times the exit. It checks the exit status and that
the session recording is complete (every line parses, nothing torn). A service manager
expects an exit within a second; the tests check the clean exit, this measures the time.
Run: python bench/sigterm_exit.py [RUNS]
"""

from __future__ import annotations

import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fwd.record import RecordingReader

WALKER = "sim:?type=walk&count=0&realtime=1&steps=6&gap=1.0&seed=2&name=walker"
READY_TIMEOUT_S = 60.0


def config(directory: Path) -> str:
    return (
        f'[[devices]]\nuri = "{WALKER}"\nname = "walker"\n'
        '[publish]\nendpoint = "tcp://127.0.0.1:0"\n'
        f'[recording]\nenabled = true\ndirectory = "{directory / "recordings"}"\n'
    )


def wait_for(sock: socket.socket, wanted: str, count: int = 1) -> None:
    deadline = time.monotonic() + READY_TIMEOUT_S
    seen = 0
    while seen < count:
        if time.monotonic() > deadline:
            raise SystemExit(f"no {wanted!r} notification within {READY_TIMEOUT_S} s")
        if sock.recv(4096).decode().startswith(wanted):
            seen += 1


def one_run(directory: Path) -> tuple[float, int, int]:
    """Seconds from SIGTERM to exit, the exit status, the frames recorded."""
    (directory / "fwd.toml").write_text(config(directory))
    notify_path = str(directory / "notify")
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(notify_path)
        sock.settimeout(READY_TIMEOUT_S)
        env = {**os.environ, "NOTIFY_SOCKET": notify_path, "WATCHDOG_USEC": "200000"}
        process = subprocess.Popen(
            [sys.executable, "-m", "fwd", "run", "--config", str(directory / "fwd.toml"), "--quiet"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        )
        try:
            wait_for(sock, "READY=1")
            wait_for(sock, "WATCHDOG=1", count=10)  # two seconds of frames
            sent = time.monotonic()
            process.send_signal(signal.SIGTERM)
            status = process.wait(timeout=30)
            took = time.monotonic() - sent
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    recordings = sorted((directory / "recordings").glob("walker-*.fwdrec"))
    frames = 0
    for path in recordings:
        with RecordingReader(path) as reader:
            frames += sum(1 for _ in reader.records())
            if reader.torn_last_line:
                raise SystemExit(f"{path}: the recording's last line is torn")
    return took, status, frames


def main() -> int:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    times: list[float] = []
    print(f"{'run':>4}{'SIGTERM to exit (s)':>22}{'exit status':>13}{'records':>10}")
    for run in range(1, runs + 1):
        with tempfile.TemporaryDirectory(prefix="fwd-sigterm-") as folder:
            took, status, frames = one_run(Path(folder))
        times.append(took)
        print(f"{run:>4}{took:>22.3f}{status:>13}{frames:>10}")
    print(f"min {min(times):.3f} s, median {statistics.median(times):.3f} s, max {max(times):.3f} s over {runs} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
