"""How fast commands start, against `python -c "import numpy"` on the same machine.

python bench/startup.py [--runs N]

Each command runs N times as a fresh process, interleaved with the references (`python -c
pass` and `python -c "import numpy"`) so that load from other processes hits all alike;
the table gives the fastest and the median wall time and the median's ratio to the numpy
reference (the target is under 2x). On a shared machine the medians are noisy: compare
ratios from one run.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zmq

DESCRIPTOR_HEX = "05 0d 09 04 a1 01 09 22 a1 02 09 42 15 00 25 01 75 01 95 01 81 02 c0 c0"


def commands(folder: Path, endpoint: str) -> dict[str, list[str]]:
    recording = folder / "tiny.fwdrec"
    recording.write_text('{"fwdrec": 1, "device": {"name": "t", "width_mm": 300, "height_mm": 200}}\n'
                         '{"t": 0.1, "contacts": [{"id": 1, "x": 10, "y": 10}]}\n')
    config = folder / "fwd.toml"
    config.write_text(f'[[devices]]\nuri = "replay:{recording}"\n')
    (folder / "root").mkdir(exist_ok=True)
    python = [sys.executable]
    fwd = [*python, "-m", "fwd"]
    return {
        "python -c pass": [*python, "-c", "pass"],
        "python -c 'import numpy'": [*python, "-c", "import numpy"],
        "fwd --help": [*fwd, "--help"],
        "fwd listen (connected)": [*fwd, "listen", endpoint, "--seconds", "0"],
        "fwd contacts FILE": [*fwd, "contacts", str(recording)],
        "fwd describe HEX": [*fwd, "describe", DESCRIPTOR_HEX],
        "fwd devices": [*fwd, "devices", "--root", str(folder / "root")],
        "fwd check-config": [*fwd, "check-config", "--config", str(config)],
    }


def timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False, timeout=120)
    return time.perf_counter() - start


class Publisher:
    """A bound PUB socket for `fwd listen` to connect to (it waits for one otherwise)."""

    def __init__(self) -> None:
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.PUB)
        port = self.socket.bind_to_random_port("tcp://127.0.0.1")
        self.endpoint = f"tcp://127.0.0.1:{port}"

    def close(self) -> None:
        self.socket.close(0)
        self.context.term()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs of each command (default 7)")
    args = parser.parse_args(argv)
    publisher = Publisher()
    try:
        with tempfile.TemporaryDirectory() as folder:
            table = commands(Path(folder), publisher.endpoint)
            times: dict[str, list[float]] = {name: [] for name in table}
            for command in table.values():
                timed(command)  # warm the file cache and compile the bytecode once
            for _ in range(args.runs):
                for name, command in table.items():
                    times[name].append(timed(command))
    finally:
        publisher.close()
    reference = statistics.median(times["python -c 'import numpy'"])
    print(f"start-up, {args.runs} runs each (wall seconds; ratio = median / median of import numpy)")
    print(f"{'command':<28}{'fastest':>9}{'median':>9}{'ratio':>8}")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:<28}{min(values):>9.3f}{median:>9.3f}{median / reference:>8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
