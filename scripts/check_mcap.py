#!/usr/bin/env python3
"""Independent check of a feelforce MCAP recording with the reference Python MCAP reader and
pyarrow (no feelforce code involved). Prints one JSON line per topic and exits non-zero if a
feelforce message does not decode.

    .venv/bin/python scripts/check_mcap.py out/replayed.mcap
"""
import json
import sys

import pyarrow as pa
from mcap.reader import make_reader


def main(path: str) -> int:
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            t = topics.setdefault(channel.topic, {"topic": channel.topic, "count": 0,
                                                  "encoding": channel.message_encoding,
                                                  "schema": schema.name if schema else "",
                                                  "rows": 0, "meta_keys": []})
            t["count"] += 1
            if channel.message_encoding == "arrow.ipc":
                table = pa.ipc.open_stream(message.data).read_all()
                assert table.column_names == ["data"], table.column_names
                meta = json.loads(table.schema.metadata[b"ff.meta"])
                t["rows"] += table.num_rows
                t["meta_keys"] = sorted(meta)
                t["arrow_type"] = str(table.schema.field("data").type)
    for t in topics.values():
        print(json.dumps(t, sort_keys=True))
    print(json.dumps({"summary": summary is not None,
                      "message_count": summary.statistics.message_count if summary and summary.statistics else None}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
