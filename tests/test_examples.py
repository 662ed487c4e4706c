"""examples/subscriber.py: says when nothing publishes, prints what fwd sends, and stops
on Ctrl-C without a traceback."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from processes import free_port, read_until

ROOT = Path(__file__).resolve().parent.parent
SUBSCRIBER = ROOT / "examples" / "subscriber.py"


def test_subscriber_waits_for_a_publisher_prints_it_and_stops_on_ctrl_c() -> None:
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    subscriber = subprocess.Popen([sys.executable, str(SUBSCRIBER), endpoint], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
    fwd = None
    try:
        read_until(subscriber, "nothing is publishing on " + endpoint, 30)
        fwd = subprocess.Popen([sys.executable, "-m", "fwd", "run", "--device",
                                "sim:?type=walk&count=1&seed=2&realtime=1", "--publish", endpoint, "--seconds", "20",
                                "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        lines = read_until(subscriber, "footprint (", 60)
        assert "fwd is publishing" in lines and "device sim: open" in lines
        subscriber.send_signal(signal.SIGINT)
        out, err = subscriber.communicate(timeout=20)
    finally:
        for process in (subscriber, fwd):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    assert subscriber.returncode == 0
    assert "Traceback" not in err and out.strip().endswith("stopped")
