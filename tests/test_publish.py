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
from fwd.publish import MAX_PREFIX_BYTES, MAX_SUBSCRIPTIONS, QUOTA_BYTES, Publisher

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


def drain(sub: zmq.Socket, wait_ms: int = 200, snapshots: list[dict] | None = None) -> list[tuple[str, dict]]:
    """Every message that arrives until the socket is quiet; a snapshot's as if each came alone
    (the snapshots themselves go to ``snapshots``)."""
    messages = []
    while sub.poll(wait_ms):
        topic, payload = sub.recv_multipart()
        kind, _ = wire.parse_topic(topic)
        body = json.loads(payload)
        if kind == "snapshot":
            assert wire.validate(kind, body) == []
            if snapshots is not None:
                snapshots.append(body)
            messages += [(wire.parse_topic(inner)[0], message) for inner, message in wire.unpack_snapshot(body)]
        else:
            messages.append((kind, body))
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
    wanted = {"contact", "footprint", "final footprint", "performance", "device", "hb"}
    kinds: set[str] = set()
    try:
        # read until every kind has arrived (bounded), not for a fixed window: a loaded
        # machine starts the daemon later, it does not publish less. A footprint is published
        # provisionally at touch-down; the console names only a decided one, so wait for that.
        deadline = time.monotonic() + 90
        assert listen.stdout is not None
        for line in listen.stdout:
            message = json.loads(line)
            kind = message["topic"].split(".")[2]
            kinds.add(kind)
            if kind == "footprint" and message["body"]["final"]:
                kinds.add("final footprint")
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


def test_the_cache_goes_to_a_new_subscriber_alone_even_under_a_subscribe_flood() -> None:
    context = zmq.Context()
    publisher = Publisher("inproc://cache-alone", context=context)
    early = subscriber(context, publisher.bound_endpoint)
    await_subscription(publisher)
    daemon = Daemon(["sim:?type=walk&count=1&seed=3"], publisher)
    daemon.start()
    daemon.run(seconds=20)
    seen = drain(early)
    assert {"device", "performance"} <= {k for k, _ in seen}
    flooder = context.socket(zmq.XSUB)  # sends subscriptions as raw frames, as a hostile local process could
    flooder.connect(publisher.bound_endpoint)
    flooder.setsockopt(zmq.SNDHWM, 0)
    for _ in range(2000):
        flooder.send(b"\x01fwd.v1.")
    late_snapshots: list[dict] = []
    late = [subscriber(context, publisher.bound_endpoint) for _ in range(5)]
    deadline = time.monotonic() + 10
    while publisher.subscriptions < 1 + 2000 + 5 and time.monotonic() < deadline:
        publisher.pump(timeout=0.1)
    assert publisher.subscriptions == 1 + 2000 + 5
    for sub in late:
        got = drain(sub, 500, late_snapshots)
        assert {k for k, _ in got} == {"device", "performance"}  # the whole cache, once
    assert len(late_snapshots) == 5
    publisher.pump(timeout=0.2)
    publisher.heartbeat(1)
    after = drain(early)
    assert [k for k, _ in after] == ["hb"]  # no repeat of anything it had, however many subscribed
    keys = [(k, b["device"], b["seq"]) for k, b in seen + after]
    assert len(keys) == len(set(keys))
    for sock in (early, flooder, *late):
        sock.close(0)
    publisher.close(); context.term()


def test_a_subscription_on_one_topic_gets_that_topic_s_last_value() -> None:
    context = zmq.Context()
    publisher = Publisher("inproc://one-topic", context=context)
    publisher.publish("device", "a", {"t": 1.0, "state": "open", "info": {}, "stats": {}})
    publisher.publish("device", "b", {"t": 2.0, "state": "open", "info": {}, "stats": {}})
    sub = context.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.device.a.")
    sub.connect(publisher.bound_endpoint)
    await_subscription(publisher)
    assert [(k, b["device"]) for k, b in drain(sub)] == [("device", "a")]
    sub.close(0); publisher.close(); context.term()


def test_subscriptions_are_bounded_and_what_was_refused_is_counted() -> None:
    context = zmq.Context()
    publisher = Publisher("inproc://bounded", context=context)
    hostile = context.socket(zmq.XSUB)
    hostile.setsockopt(zmq.SNDHWM, 0)
    hostile.connect(publisher.bound_endpoint)
    hostile.send(b"\x01not-fwd")  # can never match an fwd topic
    hostile.send(b"\x01fwd.v1.device." + b"x" * 65536)  # longer than any topic
    for n in range(MAX_SUBSCRIPTIONS + 100):
        hostile.send(b"\x01fwd.v1.device.d%d." % n)
    deadline = time.monotonic() + 10
    while sum(publisher.refused.values()) + publisher.subscriptions < MAX_SUBSCRIPTIONS + 102 and time.monotonic() < deadline:
        publisher.pump(timeout=0.1)
    assert publisher.refused == {"foreign": 1, "too_long": 1, "too_many": 100}
    assert publisher.subscriptions == MAX_SUBSCRIPTIONS
    assert publisher.stats()["refused"] == {"foreign": 1, "too_long": 1, "too_many": 100}
    hostile.close(0)
    # its connection gone, its subscriptions are released: a newcomer is accepted again
    deadline = time.monotonic() + 10
    while publisher.subscriptions == MAX_SUBSCRIPTIONS and time.monotonic() < deadline:
        newcomer = subscriber(context, publisher.bound_endpoint)
        publisher.pump(timeout=0.2)
        newcomer.close(0)
    assert publisher.subscriptions == MAX_SUBSCRIPTIONS + 1
    publisher.close(); context.term()


def test_raw_tcp_junk_is_no_subscriber() -> None:
    import socket

    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    host, port = publisher.bound_endpoint.removeprefix("tcp://").rsplit(":", 1)
    junk = [socket.create_connection((host, int(port))) for _ in range(3)]
    for raw, data in zip(junk, (b"GET / HTTP/1.0\r\n\r\n", b"\x01\x00" * 64, bytes(range(256)))):
        raw.sendall(data)
    publisher.pump(timeout=0.5)
    publisher.pump(timeout=0.2)
    assert publisher.subscriptions == 0  # an old-protocol peer would count as subscribed to everything
    real = subscriber(context, publisher.bound_endpoint)
    await_subscription(publisher)
    assert publisher.subscriptions == 1
    publisher.heartbeat(0)
    assert [k for k, _ in drain(real)] == ["hb"]
    for raw in junk:
        raw.close()
    real.close(0); publisher.close(); context.term()


def _cached_stream(publisher: Publisher) -> dict[tuple[str, str], int]:
    """Publish device, performance and skeleton messages for devices ``dev1`` and ``dev10``
    (and a ``contact``, which is never cached); the last seq of each cached (kind, device)."""
    latest: dict[tuple[str, str], int] = {}
    for round_ in range(3):
        for device in ("dev1", "dev10"):
            publisher.publish("device", device, {"t": 1.0 + round_, "state": "open", "info": {}, "stats": {}})
            publisher.publish("performance", device, {"t": 2.0 + round_, "state": "update", "performance": round_,
                                                      "t_begin": 0.0, "t_end": 1.0, "footprints": [], "excluded": {}})
            publisher.publish("contact", device, {"t": 3.0 + round_, "contacts": []})
            latest[("device", device)] = latest[("performance", device)] = round_ + 1
    publisher.publish("skeleton", "dev1", {"t": 9.0, "performance": 2, "scale": "finger", "joints": [],
                                           "parents": [], "offsets": [], "scale_factor": 1.0, "units": "mm"})
    latest[("skeleton", "dev1")] = 1
    return latest


@pytest.mark.parametrize("prefix", [b"fwd.", b"fwd.v1.", b"fwd.v1.device", b"fwd.v1.device.", b"fwd.v1.device.dev1",
                                    b"fwd.v1.device.dev1.", b"fwd.v1.performance.dev10.", b"fwd.v1.skeleton.",
                                    b"fwd.v1.contact."])
def test_a_late_joiner_gets_the_last_value_of_every_kind_and_device_its_prefix_matches(
        prefix: bytes, zmq_context: zmq.Context) -> None:
    context = zmq_context
    publisher = Publisher("inproc://per-device-cache", context=context)
    early = subscriber(context, publisher.bound_endpoint)
    await_subscription(publisher)
    latest = _cached_stream(publisher)
    before = drain(early)
    late = context.socket(zmq.SUB)
    late.setsockopt(zmq.SUBSCRIBE, prefix)
    late.connect(publisher.bound_endpoint)
    deadline = time.monotonic() + 5
    while publisher.subscriptions < 2 and time.monotonic() < deadline:
        publisher.pump(timeout=0.1)
    got = drain(late, 300)
    expected = {key: seq for key, seq in latest.items() if wire.topic(*key).startswith(prefix)}
    assert sorted((kind, body["device"], body["seq"]) for kind, body in got) == sorted(
        (kind, device, seq) for (kind, device), seq in expected.items())
    check(got)
    publisher.heartbeat(2)
    assert [k for k, _ in drain(early)] == ["hb"]  # the early subscriber sees no repeat
    assert len(before) == 3 * 6 + 1  # every message once, when it was published
    publisher.close()


def test_fwd_listen_unpacks_a_snapshot_on_a_narrow_subscription(capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    from fwd.cli.listen import show

    topic = wire.snapshot_topic(b"fwd.v1.device")
    assert topic == b"fwd.v1.devicesnapshot" and wire.parse_topic(topic) == ("snapshot", "fwd")
    inner = [{"topic": wire.topic("device", name).decode(),
              "body": {"v": 1, "seq": 4, "t": 1.0, "device": name, "state": "open", "info": {"name": name}, "stats": {}}}
             for name in ("a", "b")]
    payload = wire.encode({"v": 1, "seq": 1, "t": 1.0, "device": "fwd", "messages": inner})
    args = argparse.Namespace(check=True, json=False)
    assert show(topic, payload, args, {}) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == ["fwd.v1.device.a.", "fwd.v1.device.b."]


def _pump_until(publisher: Publisher, done, seconds: float = 10.0) -> None:  # type: ignore[no-untyped-def]
    """Pump (waiting on the socket) until ``done()`` or a bounded time has passed."""
    deadline = time.monotonic() + seconds
    while not done() and time.monotonic() < deadline:
        publisher.pump(timeout=0.1)


def _hostile(context: zmq.Context, endpoint: str, prefixes: list[bytes]) -> zmq.Socket:
    """An XSUB sending raw subscribe frames, as a hostile local process could."""
    sock = context.socket(zmq.XSUB)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.SNDHWM, 0)
    sock.connect(endpoint)
    for prefix in prefixes:
        sock.send(b"\x01" + prefix)
    return sock


def test_one_connection_filling_its_subscriptions_locks_nobody_else_out(zmq_context: zmq.Context) -> None:
    context = zmq_context
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    endpoint = publisher.bound_endpoint
    hostile = _hostile(context, endpoint, [b"fwd.v1.device.d%d." % n for n in range(MAX_SUBSCRIPTIONS + 50)])
    _pump_until(publisher, lambda: publisher.subscriptions + sum(publisher.refused.values()) >= MAX_SUBSCRIPTIONS + 50)
    assert publisher.subscriptions == MAX_SUBSCRIPTIONS and publisher.refused == {"too_many": 50}
    honest = subscriber(context, endpoint)
    _pump_until(publisher, lambda: publisher.subscriptions > MAX_SUBSCRIPTIONS)
    assert publisher.subscriptions == MAX_SUBSCRIPTIONS + 1  # its own count is untouched by the other's
    publisher.heartbeat(0)
    assert [k for k, _ in drain(honest)] == ["hb"]
    assert publisher.stats()["subscribers"] == 2
    hostile.close(0)
    # the ended connection's subscriptions come back without a User-Id; its count goes with them
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 1)
    assert publisher.stats()["subscribers"] == 1
    again = _hostile(context, endpoint, [b"fwd.v1.device.e%d." % n for n in range(MAX_SUBSCRIPTIONS)])
    _pump_until(publisher, lambda: publisher.subscriptions >= 2 * MAX_SUBSCRIPTIONS + 1)
    assert publisher.subscriptions == 2 * MAX_SUBSCRIPTIONS + 1 and publisher.refused == {"too_many": 50}
    again.close(0)
    publisher.close()


@pytest.mark.parametrize("leaving", [0, 1])
def test_of_two_connections_holding_the_same_prefixes_the_one_left_keeps_its_count(
        leaving: int, zmq_context: zmq.Context) -> None:
    """Which of two connections with the same subscriptions ended cannot be told from what
    ZeroMQ returns; whichever it was, the one still connected keeps what it holds."""
    context = zmq_context
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    same = [b"fwd.v1.device.d%d." % n for n in range(MAX_SUBSCRIPTIONS - 1)]
    pair = [_hostile(context, publisher.bound_endpoint, same) for _ in range(2)]
    _pump_until(publisher, lambda: publisher.subscriptions >= 2 * len(same))
    assert publisher.stats()["subscribers"] == 2
    pair[leaving].close(0)
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 1)
    assert publisher.stats()["subscribers"] == 1
    staying = pair[1 - leaving]
    staying.send(b"\x01fwd.v1.device.last.")
    staying.send(b"\x01fwd.v1.device.over.")  # one past its bound
    _pump_until(publisher, lambda: publisher.subscriptions + publisher.refused["too_many"] >= 2 * len(same) + 2)
    assert (publisher.subscriptions, dict(publisher.refused)) == (2 * len(same) + 1, {"too_many": 1})
    staying.close(0)
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 0)
    assert publisher.stats()["subscribers"] == 0
    publisher.close()


def test_only_authorized_curve_clients_subscribe_each_on_its_own_count(tmp_path: Path, zmq_context: zmq.Context) -> None:
    import zmq.auth

    from fwd.service.config import parse_settings
    from fwd.service.supervisor import make_publisher

    _, server_secret_file = zmq.auth.create_certificates(str(tmp_path), "server")
    (tmp_path / "clients").mkdir()
    allowed_public_file, allowed_secret_file = zmq.auth.create_certificates(str(tmp_path / "clients"), "allowed")
    _, other_secret_file = zmq.auth.create_certificates(str(tmp_path), "other")
    settings = parse_settings(f'[publish]\nendpoint = "tcp://127.0.0.1:0"\ncurve_secret_key = "{server_secret_file}"\n'
                              f'curve_authorized_keys = "{tmp_path / "clients"}"\n', str(tmp_path / "f.toml"))
    publisher = make_publisher(settings.publish)
    server_public, _ = zmq.auth.load_certificate(server_secret_file)

    def curve_subscriber(secret_file: str) -> zmq.Socket:
        sub = zmq.Context.instance().socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.curve_serverkey = server_public
        sub.curve_publickey, sub.curve_secretkey = zmq.auth.load_certificate(secret_file)
        sub.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
        sub.connect(publisher.bound_endpoint)
        return sub

    allowed = [curve_subscriber(allowed_secret_file) for _ in range(2)]
    other = curve_subscriber(other_secret_file)
    try:
        _pump_until(publisher, lambda: publisher.subscriptions >= 2 and publisher.stats()["refused"].get("unauthorized"))
        publisher.pump(timeout=0.2)
        assert publisher.subscriptions == 2 and publisher.stats()["subscribers"] == 2  # one key, two connections
        assert publisher.stats()["refused"]["unauthorized"] >= 1
        publisher.heartbeat(0)
        assert [[k for k, _ in drain(sub)] for sub in allowed] == [["hb"], ["hb"]]
        assert drain(other, 50) == []
    finally:
        for sock in (*allowed, other):
            sock.close(0)
        publisher.close()


def test_a_peer_speaking_another_security_mechanism_is_turned_away(zmq_context: zmq.Context) -> None:
    publisher = Publisher("tcp://127.0.0.1:*", context=zmq_context)
    plain = zmq_context.socket(zmq.SUB)
    plain.setsockopt(zmq.LINGER, 0)
    plain.plain_username, plain.plain_password = b"user", b"secret"
    plain.setsockopt(zmq.SUBSCRIBE, b"fwd.v1.")
    plain.connect(publisher.bound_endpoint)
    honest = subscriber(zmq_context, publisher.bound_endpoint)
    _pump_until(publisher, lambda: publisher.subscriptions >= 1)
    for _ in range(5):
        publisher.pump(timeout=0.1)
    assert publisher.subscriptions == 1 and publisher.stats()["subscribers"] == 1
    publisher.heartbeat(0)
    assert [k for k, _ in drain(honest)] == ["hb"] and drain(plain, 50) == []
    publisher.close()


def test_publishers_made_one_after_another_in_one_context_each_check_handshakes(zmq_context: zmq.Context) -> None:
    for _ in range(3):  # as a reload does: the handshake checker is handed on, or made again at once
        first = Publisher("tcp://127.0.0.1:*", context=zmq_context)
        second = Publisher("tcp://127.0.0.1:*", context=zmq_context)
        first.close()
        sub = subscriber(zmq_context, second.bound_endpoint)
        _pump_until(second, lambda: second.subscriptions >= 1)
        assert second.stats()["subscribers"] == 1
        sub.close(0)
        second.close()


def test_a_connection_flooding_refused_subscriptions_is_cut_and_what_it_held_freed(zmq_context: zmq.Context) -> None:
    """ZeroMQ keeps every subscription a connection sends until it ends: a connection whose
    refused subscriptions pass what an honest one ever sends is shut down; the honest stay,
    a greedy one holding its whole quota of the longest prefixes too."""
    context = zmq_context
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    endpoint = publisher.bound_endpoint
    longest = [b"fwd.v1.device."] + [(b"fwd.v1.device.%d." % n).ljust(MAX_PREFIX_BYTES, b"d")
                                     for n in range(MAX_SUBSCRIPTIONS + 39)]
    greedy = _hostile(context, endpoint, longest)  # its quota, then 40 refused
    _pump_until(publisher, lambda: publisher.subscriptions + publisher.refused["too_many"] >= len(longest))
    assert (publisher.subscriptions, publisher.refused["too_many"]) == (MAX_SUBSCRIPTIONS, 40)
    honest = subscriber(context, endpoint)
    _pump_until(publisher, lambda: publisher.subscriptions > MAX_SUBSCRIPTIONS)
    flood = [b"x%06d" % n + b"." * 200 for n in range(1000)]  # foreign, 211 wire bytes each at least
    assert sum(len(p) + 3 for p in flood) > QUOTA_BYTES
    hostile = context.socket(zmq.XSUB)
    hostile.setsockopt(zmq.LINGER, 0)
    hostile.setsockopt(zmq.SNDHWM, 0)
    hostile.setsockopt(zmq.RECONNECT_IVL, -1)  # once cut it stays away, so it is cut once
    hostile.connect(endpoint)
    for prefix in flood:
        hostile.send(b"\x01" + prefix)
    _pump_until(publisher, lambda: publisher.cut > 0)
    assert publisher.cut == 1
    assert 1 <= publisher.refused["foreign"] <= len(flood)  # cut as soon as the kernel had its quota's worth
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 2)
    assert publisher.stats()["subscribers"] == 2  # the flooder's record went with its connection
    publisher.publish("device", "d0", {"t": 1.0, "state": "open", "info": {}, "stats": {}})
    publisher.heartbeat(0)
    got = drain(honest)
    assert [k for k, _ in got] == ["device", "hb"] and got[1][1]["publisher"]["cut"] == 1
    assert greedy.poll(2000) and greedy.recv_multipart()[0] == b"fwd.v1.device.d0."  # still served
    for sock in (hostile, greedy, honest):
        sock.close(0)
    publisher.close()


def test_connections_past_the_bound_are_turned_away_at_the_handshake(zmq_context: zmq.Context) -> None:
    context = zmq_context
    publisher = Publisher("tcp://127.0.0.1:*", context=context, max_connections=2)
    endpoint = publisher.bound_endpoint
    first = [subscriber(context, endpoint) for _ in range(2)]
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 2)
    late = subscriber(context, endpoint)
    _pump_until(publisher, lambda: publisher.stats()["refused"].get("too_many_connections", 0) > 0)
    assert publisher.stats()["subscribers"] == 2
    assert publisher.stats()["refused"]["too_many_connections"] == 1  # ZeroMQ does not retry a refused handshake
    first[0].close(0)  # a place comes free: the next to connect is let in
    _pump_until(publisher, lambda: publisher.stats()["subscribers"] == 1)
    again = subscriber(context, endpoint)
    _pump_until(publisher, lambda: publisher.subscriptions == 3)
    assert publisher.subscriptions == 3 and publisher.stats()["subscribers"] == 2
    publisher.publish("device", "d0", {"t": 1.0, "state": "open", "info": {}, "stats": {}})
    assert [k for k, _ in drain(again)] == ["device"]
    assert drain(late) == []
    for sock in (first[1], late, again):
        sock.close(0)
    publisher.close()


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="connections are looked over through /proc (Linux)")
def test_looking_over_connections_leaves_no_descriptor_open_and_cuts_only_heavy_senders() -> None:
    import select
    import socket as sockets

    from fwd import connections

    with sockets.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        light, heavy = sockets.create_connection(("127.0.0.1", port)), sockets.create_connection(("127.0.0.1", port))
        accepted = [listener.accept()[0] for _ in range(2)]
        light.sendall(b"x" * 10)
        heavy.sendall(b"x" * 5000)
        for end in accepted:  # both have their bytes (the counts below are the kernel's)
            assert select.select([end], [], [], 5)[0] == [end]
        before = len(os.listdir("/proc/self/fd"))
        assert connections.count_accepted(("127.0.0.1", port)) == 2
        assert connections.count_accepted(("127.0.0.1", port + 1 if port < 65535 else 1)) == 0
        assert connections.cut_heavy_senders(("127.0.0.1", port), 4096) == 1
        assert len(os.listdir("/proc/self/fd")) == before
        heavy.settimeout(2)
        assert heavy.recv(1) == b""  # its peer shut it down
        light.sendall(b"still open")
        for s in (light, heavy, *accepted):
            s.close()
