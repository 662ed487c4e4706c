"""The browser view: the page is served and fwd messages arrive as server-sent events."""

from __future__ import annotations

import json
import threading
import time
import urllib.request

import zmq

from fwd.publish import Publisher
from fwd.viewer import Relay, serve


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
        # the relay subscribes to six kinds: wait on the socket until all six have arrived
        deadline = time.monotonic() + 10
        while publisher.subscriptions < 6 and time.monotonic() < deadline:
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
