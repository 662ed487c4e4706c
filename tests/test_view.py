"""The browser view: the page is served and fwd messages arrive as server-sent events."""

from __future__ import annotations

import json
import re
import socket
import threading
import time
import urllib.request

import zmq

from fwd.publish import Publisher
from fwd.viewer import RELAYED_KINDS, REPLAYED_POSES, Relay, allowed_hosts, host_allowed, serve

INITIAL = re.compile(r'<script id="initial" type="application/json">(.*?)</script>', re.DOTALL)


def test_page_and_event_stream_relay_published_messages() -> None:
    context = zmq.Context()
    publisher = Publisher("tcp://127.0.0.1:*", context=context)
    relay = Relay(publisher.bound_endpoint, context=context).start()
    server = serve(relay, "127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}"
    try:
        page = urllib.request.urlopen(base + "/", timeout=5).read().decode()
        assert "EventSource" in page and "<canvas" in page
        stream = urllib.request.urlopen(base + "/events", timeout=5)
        assert stream.readline().startswith(b": fwd live view")
        body = {"t": 1.0, "performance": 0, "x": 10.0, "y": 20.0, "t_down": 1.0, "t_up": None,
                "touches": [1], "merged": False, "final": False}
        # the relay subscribes to each relayed kind: wait on the socket until all have arrived
        deadline = time.monotonic() + 10
        while publisher.subscriptions < len(RELAYED_KINDS) and time.monotonic() < deadline:
            publisher.pump(timeout=0.1)
        publisher.publish("hb", "fwd", {"t": 1.0, "uptime": 1.0, "devices": 1})  # not relayed
        publisher.publish("footprint", "sim", body)
        line = stream.readline()
        deadline = time.monotonic() + 10  # keep-alives would otherwise keep a failing wait alive
        while not line.startswith(b"data: ") and time.monotonic() < deadline:
            line = stream.readline()
        received = json.loads(line[6:])
        assert received is not None
        assert received["kind"] == "footprint"
        assert received["body"]["x"] == 10.0 and received["body"]["seq"] >= 1
        assert urllib.request.urlopen(base + "/", timeout=5).status == 200
    finally:
        server.shutdown()
        relay.stop()
        publisher.close()
        context.destroy(linger=0)


def test_a_late_page_gets_the_latest_state_first() -> None:
    relay = Relay("tcp://127.0.0.1:1")
    relay._fan_out(b"fwd.v1.device.sim.", json.dumps({"v": 1, "seq": 1, "device": "sim", "state": "open"}).encode())
    relay._fan_out(b"fwd.v1.contact.sim.", json.dumps({"v": 1, "seq": 1, "device": "sim", "contacts": []}).encode())
    relay._fan_out(b"not-fwd", b"{}")
    page = relay.subscribe()
    first = json.loads(page.get_nowait())
    assert first["kind"] == "device" and first["body"]["state"] == "open"
    assert page.empty()  # contacts are live only, not replayed
    assert relay.malformed == 1


def test_a_late_page_draws_the_latest_pose_of_each_recent_character() -> None:
    relay = Relay("tcp://127.0.0.1:1")
    for performance in range(REPLAYED_POSES + 2):
        for frame in range(3):
            body = {"v": 1, "seq": frame, "device": "sim", "performance": performance, "frame": frame}
            relay._fan_out(b"fwd.v1.pose.sim.", json.dumps(body).encode())
    page = relay.subscribe()
    replayed = [json.loads(page.get_nowait())["body"] for _ in range(page.qsize())]
    # the last pose of the newest characters only, oldest first
    assert [(b["performance"], b["frame"]) for b in replayed] == [(p, 2) for p in range(2, REPLAYED_POSES + 2)]


def test_a_late_page_is_not_given_a_character_whose_performance_has_ended() -> None:
    relay = Relay("tcp://127.0.0.1:1")
    for performance, provisional in ((0, True), (1, True), (0, False)):  # 0's final pose
        body = {"v": 1, "seq": 1, "device": "sim", "performance": performance, "provisional": provisional}
        relay._fan_out(b"fwd.v1.pose.sim.", json.dumps(body).encode())
    live_page = relay.subscribe()
    assert [json.loads(live_page.get_nowait())["body"]["performance"] for _ in range(live_page.qsize())] == [1]
    relay._fan_out(b"fwd.v1.pose.sim.", json.dumps({"v": 1, "seq": 2, "device": "sim", "performance": 1,
                                                      "provisional": False}).encode())
    assert live_page.qsize() == 1  # a page already open is still sent the final pose
    assert relay.subscribe().empty()


def test_the_page_is_served_with_the_latest_state_written_in_for_its_first_paint() -> None:
    relay = Relay("tcp://127.0.0.1:1")
    hostile = "</script><script>alert(1)</script>"  # a device name must not end the page's script
    relay._fan_out(b"fwd.v1.device.sim.", json.dumps({"v": 1, "seq": 1, "device": hostile, "state": "open"}).encode())
    relay._fan_out(b"fwd.v1.pose.sim.", json.dumps({"v": 1, "seq": 2, "device": "sim", "performance": 3,
                                                      "provisional": True, "frame": 7}).encode())
    server = serve(relay, "127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        page = urllib.request.urlopen(f"http://127.0.0.1:{server.server_address[1]}/", timeout=5).read().decode()
    finally:
        server.shutdown()
    assert "<script>alert(1)" not in page
    blocks = INITIAL.findall(page)
    assert len(blocks) == 1
    events = json.loads(blocks[0])
    assert [e["kind"] for e in events] == ["device", "pose"]
    assert events[0]["body"]["device"] == hostile and events[1]["body"]["frame"] == 7
    assert events == [json.loads(e) for e in relay.latest()]


def test_a_page_opened_before_anything_was_published_starts_empty() -> None:
    server = serve(Relay("tcp://127.0.0.1:1"), "127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        page = urllib.request.urlopen(f"http://127.0.0.1:{server.server_address[1]}/", timeout=5).read().decode()
    finally:
        server.shutdown()
    assert INITIAL.findall(page) == ["[]"]


def test_a_body_that_is_not_an_object_is_malformed_and_not_relayed() -> None:
    relay = Relay("tcp://127.0.0.1:1")
    page = relay.subscribe()
    relay._fan_out(b"fwd.v1.pose.sim.", b"[1, 2]")
    relay._fan_out(b"fwd.v1.device.sim.", b"5")
    assert relay.malformed == 2 and page.empty()


def _server(**options: object):
    relay = Relay("tcp://127.0.0.1:1")
    server = serve(relay, "127.0.0.1", 0, **options)  # type: ignore[arg-type]
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return relay, server


def _request(port: int, host: str | None, path: str = "/") -> tuple[int, dict[str, str]]:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as conn:
        head = f"GET {path} HTTP/1.1\r\n" + (f"Host: {host}\r\n" if host is not None else "") + "\r\n"
        conn.sendall(head.encode())
        reader = conn.makefile("rb")
        reply = reader.readline().decode()
        headers = {}
        for line in reader:
            if line in (b"\r\n", b""):
                break
            key, _, value = line.decode().partition(":")
            headers[key.lower()] = value.strip()
    return int(reply.split()[1]), headers


def test_only_requests_naming_this_server_are_answered() -> None:
    relay, server = _server()
    port = server.server_address[1]
    try:
        assert _request(port, f"127.0.0.1:{port}")[0] == 200
        assert _request(port, f"localhost:{port}")[0] == 200
        # a DNS-rebinding page: another name resolved to 127.0.0.1, or no Host at all
        for host in ("evil.example", f"evil.example:{port}", f"127.0.0.1:{port + 1}", None):
            assert _request(port, host, "/events")[0] == 421, host
        assert relay._pages == []  # the refused stream never subscribed
        assert server.refused_hosts == 4
    finally:
        server.shutdown()
        server.server_close()


def test_hosts_bound_to_every_interface_and_named_hosts() -> None:
    assert allowed_hosts("192.168.1.5", 8765) == frozenset({"192.168.1.5:8765"})
    assert "[::1]:8765" in allowed_hosts("127.0.0.1", 8765) and "localhost:8765" in allowed_hosts("127.0.0.1", 8765)
    assert "table.local:8765" in allowed_hosts("0.0.0.0", 8765, ("table.local",))
    # on every interface any address literal of the port will do, never a name
    assert host_allowed("10.0.0.7:8765", frozenset(), 8765)
    assert not host_allowed("10.0.0.7:8766", frozenset(), 8765)
    assert not host_allowed("rebind.example:8765", frozenset(), 8765)


def test_the_server_header_names_no_python_version() -> None:
    relay, server = _server()
    port = server.server_address[1]
    try:
        status, headers = _request(port, f"127.0.0.1:{port}")
        assert status == 200 and headers["server"] == "fwd-view"
        assert server.request_queue_size >= 128  # the listen backlog
    finally:
        server.shutdown()
        server.server_close()


def test_idle_connections_are_bounded_and_refused_beyond_the_bound() -> None:
    relay, server = _server(max_connections=2, timeout=60.0)
    port = server.server_address[1]
    base_threads = threading.active_count()
    held = [socket.create_connection(("127.0.0.1", port), timeout=20) for _ in range(2)]
    try:
        # each held connection has sent nothing: the server handles it, waiting for a request
        held[0].sendall(b"GET / HTTP/1.1\r\n")
        held[1].sendall(b"GET / HTTP/1.1\r\n")
        flood = [socket.create_connection(("127.0.0.1", port), timeout=20) for _ in range(20)]
        for conn in flood:
            assert conn.recv(1) == b""  # closed by the server at once: no thread for it
            conn.close()
        assert server.refused_connections == 20
        assert threading.active_count() - base_threads <= 2
    finally:
        for conn in held:
            conn.close()
    # the held connections ended: their room is free again
    deadline = time.monotonic() + 20
    status = 0
    while status != 200 and time.monotonic() < deadline:
        try:
            status = _request(port, f"127.0.0.1:{port}")[0]
        except (ConnectionError, IndexError):
            status = 0
    server.shutdown()
    server.server_close()
    assert status == 200


def test_a_silent_connection_is_closed_by_the_server() -> None:
    relay, server = _server(timeout=0.2)
    port = server.server_address[1]
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=30) as conn:
            assert conn.recv(1) == b""  # the server gave up on it (the client would wait 30 s)
    finally:
        server.shutdown()
        server.server_close()
