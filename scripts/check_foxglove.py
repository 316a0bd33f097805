#!/usr/bin/env python3
"""Independent check of the Foxglove channels of a feelforce MCAP recording, with no feelforce
code: the reference Python MCAP reader, the protobuf decoder built from the schemas stored in
the file (mcap-protobuf-support), and Foxglove's published message classes
(foxglove-schemas-protobuf), which must parse every protobuf message to the same value. JSON
channels must parse and match their JSON schema's property types.

Prints one JSON line per Foxglove topic (topic, schema, encoding, count and what it holds) and
exits non-zero at the first message that does not decode.

    .venv/bin/python scripts/check_foxglove.py out/deploy-sim.mcap
"""
import importlib
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

JSON_TYPES = {
    "number": (int, float),
    "boolean": (bool,),
    "string": (str,),
    "array": (list,),
    "object": (dict,),
    "null": (type(None),),
}


def official(schema_name: str):
    """Foxglove's own class for `foxglove.X` (foxglove_schemas_protobuf.X_pb2.X)."""
    short = schema_name.split(".", 1)[1]
    module = importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2")
    return getattr(module, short)


def check_json(schema_data: bytes, data: bytes, where: str) -> dict:
    schema = json.loads(schema_data)
    value = json.loads(data)
    assert isinstance(value, dict), f"{where}: not an object"
    for key, prop in schema.get("properties", {}).items():
        if key not in value:
            continue
        kinds = prop["type"] if isinstance(prop["type"], list) else [prop["type"]]
        ok = any(isinstance(value[key], JSON_TYPES[k]) for k in kinds)
        # JSON has no int/bool split: a bool is not a number
        if "number" in kinds and isinstance(value[key], bool):
            ok = "boolean" in kinds
        assert ok, f"{where}: {key}={value[key]!r} is not {kinds}"
        if prop["type"] == "array":
            assert all(v is None or isinstance(v, (int, float)) for v in value[key]), where
    return value


def main(path: str) -> int:
    topics = {}
    factory = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            if not channel.topic.startswith("foxglove/"):
                continue
            where = f"{channel.topic} #{message.sequence}"
            t = topics.setdefault(channel.topic, {
                "topic": channel.topic, "schema": schema.name,
                "schema_encoding": schema.encoding, "encoding": channel.message_encoding,
                "count": 0,
            })
            t["count"] += 1
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf", where
                dec = decoders.get(channel.id)
                if dec is None:
                    dec = decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
                    assert dec is not None, f"{where}: no decoder for {schema.name}"
                from_file = dec(message.data)
                cls = official(schema.name)
                msg = cls()
                msg.ParseFromString(message.data)
                assert msg.SerializeToString(deterministic=True) == \
                    from_file.SerializeToString(deterministic=True), f"{where}: differs"
                summarise(t, schema.name, msg)
            elif channel.message_encoding == "json":
                assert schema.encoding == "jsonschema", where
                value = check_json(schema.data, message.data, where)
                t.setdefault("keys", sorted(value))
                t["last"] = value
            else:
                raise AssertionError(f"{where}: unexpected encoding {channel.message_encoding}")
    for t in topics.values():
        for k in ("frames", "children", "parents", "cameras"):
            if k in t:
                t[k] = sorted(t[k])
        print(json.dumps(t))
    return 0


def summarise(t: dict, name: str, msg) -> None:
    if name == "foxglove.RawImage":
        assert len(msg.data) == msg.step * msg.height, f"{t['topic']}: data length"
        t["width"], t["height"], t["image_encoding"] = msg.width, msg.height, msg.encoding
        t.setdefault("frames", set()).add(msg.frame_id)
    elif name == "foxglove.CompressedImage":
        t["format"] = msg.format
        t.setdefault("frames", set()).add(msg.frame_id)
    elif name == "foxglove.CameraCalibration":
        assert len(msg.K) == 9 and len(msg.P) == 12 and len(msg.R) == 9, t["topic"]
        t["width"], t["height"], t["model"] = msg.width, msg.height, msg.distortion_model
        t.setdefault("frames", set()).add(msg.frame_id)
    elif name == "foxglove.FrameTransform":
        q = msg.rotation
        n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w
        assert abs(n - 1.0) < 1e-6, f"{t['topic']}: rotation not unit ({n})"
        t.setdefault("parents", set()).add(msg.parent_frame_id)
        t.setdefault("children", set()).add(msg.child_frame_id)
    elif name == "foxglove.PoseInFrame":
        t.setdefault("frames", set()).add(msg.frame_id)
    elif name == "foxglove.ImageAnnotations":
        t["points"] = t.get("points", 0) + sum(len(p.points) for p in msg.points)
    elif name == "foxglove.SceneUpdate":
        t["entities"] = t.get("entities", 0) + len(msg.entities)
        t["primitives"] = t.get("primitives", 0) + sum(
            len(e.spheres) + len(e.lines) for e in msg.entities)
        t.setdefault("frames", set()).update(e.frame_id for e in msg.entities)
    elif name == "foxglove.Log":
        t["last"] = msg.message


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
