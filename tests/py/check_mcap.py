#!/usr/bin/env python3
"""Reads a handsim MCAP recording back with the `mcap` and `mcap-protobuf-support`
packages and prints what it found as one JSON object (the Rust tests assert on it).

usage: check_mcap.py indexed FILE   # a finished file: summary, indexes, every message decoded
       check_mcap.py stream FILE    # a possibly truncated file: records in order until the data ends

Protobuf messages are decoded with the Foxglove schemas stored in the file
(mcap_protobuf's DecoderFactory builds the classes from the FileDescriptorSet);
JSON messages with json.loads.
"""
import json
import sys

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


def describe(topic, decoded):
    """The parts of a decoded message that the tests check."""
    if topic == "/tf":
        return {"children": [t.child_frame_id for t in decoded.transforms],
                "parents": sorted({t.parent_frame_id for t in decoded.transforms}),
                "translations": [[t.translation.x, t.translation.y, t.translation.z] for t in decoded.transforms],
                "rotations": [[t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w] for t in decoded.transforms],
                "stamp_ns": [t.timestamp.seconds * 10**9 + t.timestamp.nanos for t in decoded.transforms]}
    if topic.endswith(("/bones", "/organs", "/tendons", "/fibers", "/objects")) and not isinstance(decoded, dict):
        return {"entities": [{"id": e.id, "frame_id": e.frame_id, "frame_locked": e.frame_locked,
                              "triangles": [{"points": len(t.points), "indices": len(t.indices),
                                             "colors": len(t.colors), "has_color": t.HasField("color")}
                                            for t in e.triangles],
                              "lines": [{"points": len(l.points), "type": l.type} for l in e.lines],
                              "metadata": {kv.key: kv.value for kv in e.metadata}}
                             for e in decoded.entities]}
    return decoded


class Collector:
    def __init__(self):
        self.factory = DecoderFactory()
        self.schemas, self.channels, self.decoders = {}, {}, {}
        self.out = {"channels": {}, "metadata": {}, "messages": {}}

    def schema(self, s):
        self.schemas[s.id] = s

    def channel(self, c):
        self.channels[c.id] = c
        s = self.schemas.get(c.schema_id)
        self.out["channels"].setdefault(c.topic, {
            "message_encoding": c.message_encoding,
            "schema": s.name if s else None,
            "schema_encoding": s.encoding if s else None,
            "count": 0, "log_times": [], "publish_times": [], "sequences": []})
        if c.message_encoding == "protobuf":
            self.decoders[c.id] = self.factory.decoder_for(c.message_encoding, s)

    def message(self, m):
        c = self.channels[m.channel_id]
        ch = self.out["channels"][c.topic]
        ch["count"] += 1
        ch["log_times"].append(m.log_time)
        ch["publish_times"].append(m.publish_time)
        ch["sequences"].append(m.sequence)
        if c.message_encoding == "json":
            decoded = json.loads(m.data)
        else:
            decoded = self.decoders[c.id](m.data)
        self.out["messages"].setdefault(c.topic, []).append(describe(c.topic, decoded))

    def metadata(self, md):
        self.out["metadata"][md.name] = dict(md.metadata)


def indexed(path):
    col = Collector()
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit("no summary section")
        for s in summary.schemas.values():
            col.schema(s)
        for c in summary.channels.values():
            col.channel(c)
        for _schema, _channel, message in reader.iter_messages(log_time_order=True):
            col.message(message)
        for md in reader.iter_metadata():
            col.metadata(md)
        stats = summary.statistics
        col.out.update({
            "profile": header.profile, "library": header.library,
            "chunk_indexes": len(summary.chunk_indexes),
            "chunk_compression": sorted({ci.compression for ci in summary.chunk_indexes}),
            "chunks_with_message_indexes": sum(1 for ci in summary.chunk_indexes if ci.message_index_offsets),
            "metadata_indexes": len(summary.metadata_indexes),
            "statistics": {"message_count": stats.message_count, "chunk_count": stats.chunk_count,
                           "schema_count": stats.schema_count, "channel_count": stats.channel_count,
                           "message_start_time": stats.message_start_time,
                           "message_end_time": stats.message_end_time,
                           "channel_message_counts": {summary.channels[k].topic: v
                                                      for k, v in stats.channel_message_counts.items()}},
        })
    return col.out


def stream(path):
    col = Collector()
    col.out["error"] = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    col.schema(record)
                elif isinstance(record, Channel):
                    col.channel(record)
                elif isinstance(record, Message):
                    col.message(record)
                elif isinstance(record, Metadata):
                    col.metadata(record)
        except Exception as e:  # the truncated end of the file
            col.out["error"] = f"{type(e).__name__}: {e}"
    return col.out


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("indexed", "stream"):
        raise SystemExit(__doc__)
    print(json.dumps(indexed(sys.argv[2]) if sys.argv[1] == "indexed" else stream(sys.argv[2])))
