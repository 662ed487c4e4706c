"""Publishing: schema-checked messages of every kind, seq, late joiners, slow subscribers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zmq

from fwd import wire
from fwd.daemon import Daemon
from fwd.errors import PublishError
from fwd.publish import Publisher

FOUNDATION_KINDS = {"contact", "footprint", "performance", "device", "hb"}


def subscriber(context: zmq.Context, endpoint: str) -> zmq.Socket:
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.LINGER, 0)
    sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
    sub.connect(endpoint)
    return sub


def await_subscription(publisher: Publisher) -> None:
    """Wait (bounded) until the publisher has seen a subscription, so nothing early is lost."""
    deadline = time.monotonic() + 5
    while publisher.subscriptions == 0 and time.monotonic() < deadline:
        publisher.pump(timeout=0.1)  # waits on the socket, not on a clock


def drain(sub: zmq.Socket, wait_ms: int = 200) -> list[tuple[str, dict]]:
    messages = []
    while sub.poll(wait_ms):
        topic, payload = sub.recv_multipart()
        kind, _ = wire.parse_topic(topic)
        messages.append((kind, json.loads(payload)))
        wait_ms = 50
    return messages


def check(messages: list[tuple[str, dict]]) -> None:
    for kind, body in messages:
        assert wire.validate(kind, body) == [], (kind, body)


def test_early_and_late_subscribers_get_valid_messages(zmq_context: zmq.Context) -> None:
    context = zmq_context
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    endpoint = publisher.bound_endpoint
    early = subscriber(context, endpoint)
    await_subscription(publisher)
    daemon = Daemon(["sim:?type=walk&count=2&seed=3"], publisher)
    daemon.start()
    daemon.run(seconds=20)
    publisher.heartbeat(1)
    got = drain(early)
    kinds = {k for k, _ in got}
    assert FOUNDATION_KINDS <= kinds
    check(got)
    seqs: dict[tuple[str, str], list[int]] = {}
    for kind, body in got:
        seqs.setdefault((kind, body["device"]), []).append(body["seq"])
    for key, values in seqs.items():
        assert values == list(range(1, len(values) + 1)), key  # nothing lost, increasing
    ends = [b for k, b in got if k == "performance" and b["state"] == "end"]
    assert len(ends) == 2 and all(len(b["footprints"]) >= 5 for b in ends)

    late = subscriber(context, endpoint)
    deadline = time.monotonic() + 5
    late_got: list = []
    while time.monotonic() < deadline and not late_got:
        publisher.pump()
        late_got = drain(late, 50)
    late_kinds = {k for k, _ in late_got}
    assert {"device", "performance"} <= late_kinds  # the last-value cache
    check(late_got)
    last_perf = [b for k, b in late_got if k == "performance"][-1]
    assert last_perf["state"] == "end" and last_perf["performance"] == ends[-1]["performance"]


def test_a_subscriber_that_reads_nothing_does_not_slow_the_pipeline(zmq_context: zmq.Context) -> None:
    # inproc, not tcp: a TCP connection buffers megabytes in the kernel, so whether anything is
    # dropped would depend on how fast that machine's io thread is. Over inproc the queue between
    # the two sockets is exactly the two high-water marks, so the stuck reader must lose messages.
    publisher = Publisher("inproc://stuck-reader", context=zmq_context, high_water_mark=50)
    stuck = zmq_context.socket(zmq.SUB)
    stuck.setsockopt(zmq.RCVHWM, 10)
    stuck.setsockopt(zmq.SUBSCRIBE, b"")
    stuck.connect(publisher.bound_endpoint)
    await_subscription(publisher)
    daemon = Daemon(["sim:?type=run&count=40&seed=1"], publisher)
    daemon.start()
    daemon.run(seconds=60)  # the whole source, while the reader reads nothing
    driver = next(iter(daemon.slots.values())).driver
    assert daemon.frames == driver.stats.frames > 2000  # every frame was processed
    assert daemon.performances == 40
    # the publisher never waited: each message was handed over or refused at once, and counted
    published = sum(publisher.sent.values()) + sum(publisher.dropped.values())
    assert published > 3000
    received = drain(stuck, 200)  # the reader wakes once: what its queue held, then sleeps again
    # what ZeroMQ kept for the stuck reader is bounded by the high-water marks, not by the stream
    assert 0 < len(received) <= 50 + 10 < published
    more = Daemon(["sim:?type=run&count=2&seed=2"], publisher)  # the same topics, later
    more.start()
    more.run(seconds=60)
    received += drain(stuck, 200)
    contact_seqs = [b["seq"] for k, b in received if k == "contact"]
    assert contact_seqs == sorted(contact_seqs) and contact_seqs[0] == 1  # the oldest first, in order
    assert max(contact_seqs) > len(contact_seqs)  # it sees the gaps in seq


def test_bind_failure_is_a_clear_error() -> None:
    with pytest.raises(PublishError, match=r"cannot publish on tcp://192\.0\.2\.1:5556"):
        Publisher("tcp://192.0.2.1:5556")  # an address this machine does not have: bind fails


def test_run_subprocess_with_listen_and_sigterm(tmp_path: Path) -> None:
    port = _free_port()
    endpoint = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    daemon = subprocess.Popen(
        [sys.executable, "-m", "fwd", "run", "--device", "sim:?type=walk&count=0&realtime=1&steps=4&gap=2.5", "--publish", endpoint],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )
    listen = subprocess.Popen(
        [sys.executable, "-m", "fwd", "listen", endpoint, "--json", "--check", "--connect-timeout", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )
    wanted = {"contact", "footprint", "performance", "device", "hb"}
    kinds: set[str] = set()
    try:
        # read until every kind has arrived (bounded), not for a fixed window: a loaded
        # machine starts the daemon later, it does not publish less
        deadline = time.monotonic() + 90
        assert listen.stdout is not None
        for line in listen.stdout:
            kinds.add(json.loads(line)["topic"].split(".")[2])
            if wanted <= kinds or time.monotonic() > deadline:
                break
    finally:
        listen.send_signal(signal.SIGTERM)
        _, listen_err = listen.communicate(timeout=20)
        daemon.send_signal(signal.SIGTERM)
        out, err = daemon.communicate(timeout=20)
    assert wanted <= kinds, kinds
    assert listen.returncode == 0, listen_err  # with --check: no invalid body, no seq gap
    assert "schema:" not in listen_err and "gap:" not in listen_err, listen_err
    assert daemon.returncode == 0, err
    assert "footprint at" in out


def test_listen_without_publisher_fails_in_one_line() -> None:
    port = _free_port()
    result = subprocess.run(
        [sys.executable, "-m", "fwd", "listen", f"tcp://127.0.0.1:{port}", "--connect-timeout", "0.5"],
        capture_output=True, text=True, timeout=180,  # a bound for a loaded machine; starting takes seconds
    )
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == [
        f"fwd listen: error: no publisher reachable at tcp://127.0.0.1:{port} within 0.5 s (is `fwd run` running?)"
    ]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
