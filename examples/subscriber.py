"""A minimal fwd subscriber: prints footprints and classified performances.

    python examples/subscriber.py [tcp://127.0.0.1:5556]

Only pyzmq is needed. Unknown keys are ignored, as the wire format asks of readers.
"""

from __future__ import annotations

import json
import sys

import zmq


def main(endpoint: str = "tcp://127.0.0.1:5556") -> None:
    socket = zmq.Context.instance().socket(zmq.SUB)
    socket.connect(endpoint)
    for prefix in (b"fwd.v1.footprint.", b"fwd.v1.class.", b"fwd.v1.device."):
        socket.setsockopt(zmq.SUBSCRIBE, prefix)
    last_seq: dict[bytes, int] = {}
    while True:
        topic, payload = socket.recv_multipart()
        body = json.loads(payload)
        if body["seq"] > last_seq.get(topic, body["seq"] - 1) + 1:
            print(f"(lost {body['seq'] - last_seq[topic] - 1} messages on {topic.decode()})")
        last_seq[topic] = body["seq"]
        kind = topic.decode().split(".")[2]
        if kind == "footprint" and body["final"]:
            print(f"footprint ({body['x']:.0f}, {body['y']:.0f}) mm{' merged' if body['merged'] else ''}")
        elif kind == "class":
            print(f"performance {body['performance']}: {body['type']}")
        elif kind == "device":
            print(f"device {body['device']}: {body['state']}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
