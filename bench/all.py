"""Every benchmark in one command: python bench/all.py [--skip NAME ...]

Runs each bench/*.py (not the dataset generator) in turn, as its own process so that one
benchmark's warm caches do not flatter the next, streams its tables, and ends with a summary
of what ran, how long it took and whether it succeeded. The exit status is non-zero when
any benchmark failed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
NOT_BENCHMARKS = {"all.py", "make_sim_dataset.py"}  # this runner, and a data generator


def benchmarks() -> list[Path]:
    return sorted(p for p in HERE.glob("*.py") if p.name not in NOT_BENCHMARKS)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip", nargs="*", default=[], metavar="NAME",
                        help="benchmarks to leave out, by file name with or without .py")
    args = parser.parse_args(argv)
    skipped = {name.removesuffix(".py") for name in args.skip}
    chosen = [p for p in benchmarks() if p.stem not in skipped]
    results: list[tuple[str, float, int]] = []
    for number, path in enumerate(chosen, 1):
        print(f"\n== {path.name} ({number}/{len(chosen)}) ==", flush=True)
        start = time.monotonic()
        status = subprocess.call([sys.executable, str(path)])
        results.append((path.name, time.monotonic() - start, status))
    print("\n== summary ==")
    print(f"{'benchmark':<26}{'seconds':>9}  result")
    for name, seconds, status in results:
        print(f"{name:<26}{seconds:>9.1f}  {'ok' if status == 0 else f'failed (exit {status})'}")
    return 0 if all(status == 0 for _, _, status in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
