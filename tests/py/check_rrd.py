#!/usr/bin/env python3
"""Reads a handsim .rrd back with the rerun Python SDK (rerun-sdk 0.36.3,
rerun.experimental.RrdReader) and prints what it found as one JSON object
(the Rust tests assert on it).

usage: check_rrd.py FILE

Output: the recording and blueprint stores; per entity path its static
components and, per temporal component, the `frame` values it was logged at
and per row the length of its data (number of vertices, strips, ...) or, for
small values (transforms, scalars), the values themselves; the `sim_time`
values (ns) seen per frame.
"""
import json
import sys

import pyarrow as pa
from rerun.experimental import RrdReader

SMALL = ("Transform3D:translation", "Transform3D:quaternion", "Transform3D:child_frame",
         "Transform3D:parent_frame", "Scalars:scalars")


def main(path):
    reader = RrdReader(path)
    recordings = reader.recordings()
    out = {
        "recordings": [{"application_id": r.application_id} for r in recordings],
        "blueprints": len(reader.blueprints()),
        "entities": {},
        "sim_time_ns": {},
        "timelines": [],
    }
    for chunk in reader.stream():
        rb = chunk.to_record_batch()
        out["timelines"] = sorted(set(out["timelines"]) | set(chunk.timeline_names))
        ent = out["entities"].setdefault(chunk.entity_path, {"static": [], "temporal": {}})
        components = [n for n in rb.schema.names if ":" in n and not n.startswith("rerun.")]
        if chunk.is_static:
            ent["static"] = sorted(set(ent["static"]) | set(components))
            continue
        frames = rb.column("frame").to_pylist() if "frame" in rb.schema.names else [None] * rb.num_rows
        if "sim_time" in rb.schema.names:
            for f, t in zip(frames, rb.column("sim_time").cast(pa.int64()).to_pylist()):
                out["sim_time_ns"][str(f)] = t
        for c in components:
            col = ent["temporal"].setdefault(c, {"frames": [], "rows": []})
            for f, v in zip(frames, rb.column(c).to_pylist()):
                if v is None:
                    continue
                col["frames"].append(f)
                col["rows"].append(v if c in SMALL else len(v))
    for ent in out["entities"].values():
        for col in ent["temporal"].values():
            order = sorted(range(len(col["frames"])), key=lambda i: (col["frames"][i] is None, col["frames"][i]))
            col["frames"] = [col["frames"][i] for i in order]
            col["rows"] = [col["rows"][i] for i in order]
    print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
