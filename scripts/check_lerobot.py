"""Independent check of a LeRobot v3.0 dataset written by feelforce, with pyarrow only.

Usage: python scripts/check_lerobot.py DATASET_ROOT

Reads meta/info.json, meta/stats.json, meta/tasks.parquet, meta/episodes/*/*.parquet and every
data file named by the episodes; checks the codebase version, that every feature in info.json is
a column of the data with the declared width, that indices are contiguous, that episode ranges
match the data, and that stats min/max bound the data. Prints one JSON summary line; exits 1
with the reason on the first violation.
"""
import json
import sys
from pathlib import Path

import pyarrow.parquet as pq


def fail(msg):
    print(f"check_lerobot: {msg}", file=sys.stderr)
    sys.exit(1)


def main(root):
    root = Path(root)
    info = json.loads((root / "meta/info.json").read_text())
    if info.get("codebase_version") != "v3.0":
        fail(f"codebase_version {info.get('codebase_version')!r}, expected 'v3.0'")
    stats = json.loads((root / "meta/stats.json").read_text())
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pydict()
    episodes = [pq.read_table(p).to_pylist() for p in sorted((root / "meta/episodes").glob("*/*.parquet"))]
    episodes = [e for part in episodes for e in part]
    if len(episodes) != info["total_episodes"]:
        fail(f"{len(episodes)} episode rows, info says {info['total_episodes']}")
    files = sorted({(e["data/chunk_index"], e["data/file_index"]) for e in episodes})
    tables = [pq.read_table(root / info["data_path"].format(chunk_index=c, file_index=f)) for c, f in files]
    rows = sum(t.num_rows for t in tables)
    if rows != info["total_frames"]:
        fail(f"{rows} data rows, info says {info['total_frames']}")
    index = []
    for t in tables:
        for name, feat in info["features"].items():
            if feat.get("dtype") == "video":
                continue
            if name not in t.column_names:
                fail(f"feature {name} is not a data column")
            width = 1
            for d in feat["shape"]:
                width *= d
            col = t.column(name).to_pylist()
            for v in col:
                n = len(v) if isinstance(v, list) else 1
                if n != width:
                    fail(f"{name}: a row of {n} values, declared shape {feat['shape']}")
            if name in stats and feat["dtype"] == "float32":
                lo, hi = stats[name]["min"], stats[name]["max"]
                for v in col:
                    vals = v if isinstance(v, list) else [v]
                    for k, x in enumerate(vals):
                        if x < lo[k] - 1e-5 or x > hi[k] + 1e-5:
                            fail(f"{name}[{k}] = {x} outside stats [{lo[k]}, {hi[k]}]")
        index += t.column("index").to_pylist()
    if index != list(range(len(index))):
        fail("index is not 0..N-1 in file order")
    for e in episodes:
        if e["dataset_to_index"] - e["dataset_from_index"] != e["length"]:
            fail(f"episode {e['episode_index']}: range does not match its length")
    print(json.dumps({"episodes": len(episodes), "frames": rows, "tasks": tasks.get("task", []),
                      "features": sorted(info["features"])}))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        fail("usage: check_lerobot.py DATASET_ROOT")
    main(sys.argv[1])
