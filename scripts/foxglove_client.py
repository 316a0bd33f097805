#!/usr/bin/env python3
"""A Foxglove WebSocket client (the `websockets` package, Foxglove's published protobuf
classes; no feelforce code) for checking a running ff-foxglove: connects with the
foxglove.websocket.v1 subprotocol, waits for TOPIC to be advertised, subscribes, decodes N
messages with foxglove_schemas_protobuf, then checks that a web page of another origin is
refused. Prints one JSON object.

    .venv/bin/python scripts/foxglove_client.py ws://127.0.0.1:8765 foxglove/camera_1/image 5
"""
import importlib
import json
import struct
import sys
import time

from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

PROTOCOL = "foxglove.websocket.v1"


def official(schema_name):
    short = schema_name.split(".", 1)[1]
    return getattr(importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2"), short)


def main(url, topic, n):
    out = {"url": url, "topic": topic}
    deadline = time.time() + 60
    with connect(url, subprotocols=[PROTOCOL], open_timeout=10, max_size=None) as ws:
        assert ws.subprotocol == PROTOCOL, ws.subprotocol
        info = json.loads(ws.recv(timeout=10))
        assert info["op"] == "serverInfo", info
        out["server"] = info["name"]
        channel = None
        topics = set()
        while channel is None:
            assert time.time() < deadline, f"{topic} never advertised (saw {sorted(topics)})"
            m = ws.recv(timeout=30)
            if isinstance(m, str):
                msg = json.loads(m)
                if msg["op"] == "advertise":
                    for c in msg["channels"]:
                        topics.add(c["topic"])
                        if c["topic"] == topic:
                            channel = c
        out["schema"] = channel["schemaName"]
        ws.send(json.dumps({"op": "subscribe",
                            "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
        cls = official(channel["schemaName"]) if channel["encoding"] == "protobuf" else None
        got, stamps = 0, []
        while got < n:
            assert time.time() < deadline, f"{got} of {n} messages"
            m = ws.recv(timeout=30)
            if isinstance(m, str):
                continue
            assert m[0] == 0x01, m[0]
            sub, log_ns = struct.unpack_from("<IQ", m, 1)
            assert sub == 7, sub
            payload = m[13:]
            if cls is not None:
                msg = cls()
                msg.ParseFromString(payload)
                if channel["schemaName"] == "foxglove.RawImage":
                    assert len(msg.data) == msg.step * msg.height
                    out["width"], out["height"], out["encoding"] = msg.width, msg.height, msg.encoding
            else:
                json.loads(payload)
            stamps.append(log_ns)
            got += 1
        out["received"] = got
        out["log_times_increase"] = all(a <= b for a, b in zip(stamps, stamps[1:]))
    try:
        with connect(url, subprotocols=[PROTOCOL], open_timeout=10,
                     origin="https://evil.example"):
            out["other_origin"] = "accepted"
    except InvalidStatus as e:
        out["other_origin"] = e.response.status_code
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
