"""Reads MCAP files with the official Python readers, as a Foxglove user's
tooling would: `mcap` for the records, `mcap_protobuf` to decode the
foxglove.* channels with the schemas the files carry (no generated code).

Prints one JSON object per file: per /foxglove/ topic its schema name,
message count, the frame ids seen and the first decoded message's key
figures; per JSON channel its schema name and count.

Usage: python3 foxglove_read.py FILE.mcap...
"""
import json
import math
import struct
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def first_fields(schema, msg):
    if schema == "foxglove.PoseInFrame":
        p = msg.pose.position
        return {"frame_id": msg.frame_id, "position": [p.x, p.y, p.z],
                "t": msg.timestamp.seconds + msg.timestamp.nanos * 1e-9}
    if schema == "foxglove.FrameTransform":
        t = msg.translation
        q = msg.rotation
        return {"parent": msg.parent_frame_id, "child": msg.child_frame_id,
                "translation": [t.x, t.y, t.z], "rotation_norm": q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w}
    if schema == "foxglove.LaserScan":
        return {"frame_id": msg.frame_id, "ranges": list(msg.ranges)}
    if schema == "foxglove.SceneUpdate":
        return {"entities": [{"id": e.id, "frame_id": e.frame_id,
                              "cubes": [[c.size.x, c.size.y, c.size.z] for c in e.cubes],
                              "top_z": [c.pose.position.z + c.size.z / 2 for c in e.cubes]}
                             for e in msg.entities]}
    if schema == "foxglove.Grid":
        field = {f.name: f for f in msg.fields}["elevation"]
        n = len(msg.data) // msg.cell_stride
        z = [struct.unpack_from("<f", msg.data, i * msg.cell_stride + field.offset)[0] for i in range(n)]
        filled = sorted(v for v in z if not math.isnan(v))
        q = lambda p: filled[round((len(filled) - 1) * p)] if filled else None
        return {"frame_id": msg.frame_id, "columns": msg.column_count, "rows": len(msg.data) // msg.row_stride,
                "cell_size": [msg.cell_size.x, msg.cell_size.y],
                "origin": [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z],
                "cells_filled": len(filled), "elevation_q10": q(0.1), "elevation_q90": q(0.9)}
    return {}


def read(path):
    out = {"foxglove": {}, "json": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            schema = summary.schemas[ch.schema_id]
            kind = "foxglove" if schema.encoding == "protobuf" else "json"
            out[kind][ch.topic] = {"schema": schema.name, "encoding": schema.encoding,
                                   "count": summary.statistics.channel_message_counts.get(ch.id, 0)}
        seen = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=[t for t in out["foxglove"]]):
            entry = out["foxglove"][channel.topic]
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            if "first" not in entry:
                entry["first"] = first_fields(schema.name, decoded)
                entry["first_log_time"] = message.log_time
            entry["last_log_time"] = message.log_time
        for topic, n in seen.items():
            out["foxglove"][topic]["decoded"] = n
    return out


if __name__ == "__main__":
    print(json.dumps({p: read(p) for p in sys.argv[1:]}))
