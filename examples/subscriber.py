"""A minimal fwd subscriber: prints footprints and classified performances.

    python examples/subscriber.py [tcp://127.0.0.1:5556]

Only pyzmq is needed. Unknown keys are ignored, as the wire format asks of readers. fwd
sends a heartbeat every second while idle, so a few silent seconds mean nothing is
publishing there; Ctrl-C stops it.
"""

from __future__ import annotations

import json
import sys

import zmq

SILENCE_S = 3.0  # fwd's heartbeat is 1 s: this long without a message, nobody publishes


def main(endpoint: str = "tcp://127.0.0.1:5556") -> int:
    context = zmq.Context()
    socket = context.socket(zmq.SUB)
    socket.connect(endpoint)
    for prefix in (b"fwd.v1.footprint.", b"fwd.v1.class.", b"fwd.v1.device.", b"fwd.v1.hb."):
        socket.setsockopt(zmq.SUBSCRIBE, prefix)
    print(f"listening to {endpoint} (Ctrl-C stops)", flush=True)
    try:
        listen(socket, endpoint)
    except KeyboardInterrupt:
        print("stopped", flush=True)
    finally:
        socket.close(linger=0)
        context.term()
    return 0


def listen(socket: zmq.Socket, endpoint: str) -> None:
    last_seq: dict[bytes, int] = {}
    silent = False
    while True:
        if not socket.poll(int(SILENCE_S * 1000)):
            if not silent:
                print(f"nothing is publishing on {endpoint} (is `fwd run` running there?); waiting", flush=True)
                silent = True
            continue
        topic, payload = socket.recv_multipart()
        if silent:
            print("fwd is publishing", flush=True)
            silent = False
        body = json.loads(payload)
        if body["seq"] > last_seq.get(topic, body["seq"] - 1) + 1:
            print(f"(lost {body['seq'] - last_seq[topic] - 1} messages on {topic.decode()})")
        last_seq[topic] = body["seq"]
        show(topic.decode().split(".")[2], body)


def show(kind: str, body: dict) -> None:
    if kind == "footprint" and body["final"]:
        print(f"footprint ({body['x']:.0f}, {body['y']:.0f}) mm{' merged' if body['merged'] else ''}", flush=True)
    elif kind == "class":
        print(f"performance {body['performance']}: {body['type']}", flush=True)
    elif kind == "device":
        print(f"device {body['device']}: {body['state']}", flush=True)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))
