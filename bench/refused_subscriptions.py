"""What refused subscriptions cost the publisher's process, with and without its budget.

ZeroMQ keeps every subscription a connection sent, refused ones too, until the connection
ends. A hostile local process (its own process, so its memory is not counted) connects an
XSUB and sends N distinct refused prefixes of L bytes, then keeps its socket in use, so it
sends them all again whenever it reconnects (as any ZeroMQ subscriber does). The publisher's
process pumps until N refusals were counted, then the attacker goes away. One run per budget,
each publisher in a fresh process; the table gives its RSS before, after the N refusals and
after the attacker went, and how many times the socket was rebuilt.
Run: python bench/refused_subscriptions.py [--prefixes N] [--length L]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import zmq

#: a budget no attack reaches: the publisher as it was without one
UNBOUNDED = 1 << 62


def rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def attack(endpoint: str, count: int, length: int) -> None:
    context = zmq.Context()
    sock = context.socket(zmq.XSUB)
    sock.setsockopt(zmq.SNDHWM, 0)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(endpoint)
    for n in range(count):
        sock.send(b"\x01junk" + b"%08d" % n + b"z" * (length - 12))
    while True:  # in use, so a reconnect sends everything again; killed by the bench
        sock.poll(100)


def serve(budget: int, count: int, length: int) -> dict[str, float]:
    from fwd.publish import Publisher

    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context, refused_budget=budget)
    before = rss_mb()
    attacker = subprocess.Popen([sys.executable, __file__, "--attack", publisher.bound_endpoint,
                                 "--prefixes", str(count), "--length", str(length)])
    deadline = time.monotonic() + 600
    try:
        while sum(publisher.refused.values()) < count and time.monotonic() < deadline:
            publisher.pump(timeout=0.1)
        attacked = rss_mb()
    finally:
        attacker.kill()
        attacker.wait()
    end = time.monotonic() + 3
    while time.monotonic() < end:
        publisher.pump(timeout=0.1)
    result = {"before": before, "attacked": attacked, "gone": rss_mb(), "rebuilds": publisher.rebuilds,
              "refused": sum(publisher.refused.values())}
    publisher.close()
    context.term()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--prefixes", type=int, default=20_000, help="distinct refused prefixes sent (20000)")
    parser.add_argument("--length", type=int, default=243, help="bytes per prefix (243)")
    parser.add_argument("--attack", metavar="ENDPOINT", help=argparse.SUPPRESS)
    parser.add_argument("--serve", type=int, metavar="BUDGET", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.attack:
        attack(args.attack, args.prefixes, args.length)
        return
    if args.serve is not None:
        print(json.dumps(serve(args.serve, args.prefixes, args.length)))
        return
    from fwd.publish import REFUSED_BUDGET

    print(f"{args.prefixes} distinct refused prefixes of {args.length} bytes from one connection")
    print(f"{'budget':>14} | {'RSS before':>10} | {'after N':>8} | {'attacker gone':>13} | {'rebuilds':>8}")
    for budget, name in ((REFUSED_BUDGET, f"{REFUSED_BUDGET // 1024} KiB"), (UNBOUNDED, "none")):
        out = subprocess.run([sys.executable, __file__, "--serve", str(budget), "--prefixes", str(args.prefixes),
                              "--length", str(args.length)], capture_output=True, text=True, check=True)
        row = json.loads(out.stdout.splitlines()[-1])
        print(f"{name:>14} | {row['before']:>7.0f} MB | {row['attacked']:>5.0f} MB | {row['gone']:>10.0f} MB "
              f"| {row['rebuilds']:>8}")


if __name__ == "__main__":
    main()
