"""Independent check of a LeRobot v3.0 dataset written by feelforce, with pyarrow and PyAV.

Usage: python scripts/check_lerobot.py DATASET_ROOT

Reads meta/info.json, meta/stats.json, meta/tasks.parquet, meta/episodes/*/*.parquet and every
data file named by the episodes; checks the codebase version, that every feature in info.json is
a column of the data with the declared width (and as many names), that indices are contiguous,
that episode ranges match the data, and that stats min/max bound the data. Videos (PyAV): every
file named by the episodes is decoded whole; each episode's frames are those of its file from
`videos/<key>/from_timestamp` to `to_timestamp`, as many as its data rows, and the frame for
each row (from_timestamp + timestamp) is there within LeRobot's tolerance (1e-4 s), at the
declared size; a file holds exactly the frames of its episodes; info's video.codec, pix_fmt and
fps match the stream. The dataset card (README.md) must have front matter tagged LeRobot.
Prints one JSON summary line; exits 1 with the reason on the first violation.
"""
import json
import sys
from pathlib import Path

import pyarrow.parquet as pq

TOLERANCE_S = 1e-4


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
    for name, feat in info["features"].items():
        names = feat.get("names")
        if feat["dtype"] == "float32" and isinstance(names, list) and len(names) != feat["shape"][0]:
            fail(f"{name}: {len(names)} names, shape {feat['shape']}")
    timestamps = [x for t in tables for x in t.column("timestamp").to_pylist()]
    videos = check_videos(root, info, stats, episodes, timestamps)
    check_card(root)
    print(json.dumps({"episodes": len(episodes), "frames": rows, "tasks": tasks.get("task", []),
                      "features": sorted(info["features"]), "video_frames": videos}))


def decode_all(path):
    """Every frame of the first video stream: (time in s, width, height), codec, pix_fmt, fps."""
    import av

    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            frames = [(float(f.pts * s.time_base), f.width, f.height) for f in c.decode(s)]
            return frames, s.codec_context.name, s.pix_fmt, s.base_rate
    except (av.FFmpegError, IndexError, OSError) as e:
        fail(f"{path}: does not decode: {e}")


def check_videos(root, info, stats, episodes, timestamps):
    keys = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    if not keys:
        return {}
    if not info.get("video_path"):
        fail("video features but no video_path in info.json")
    try:
        import av  # noqa: F401
    except ImportError:
        fail("the dataset has videos: install PyAV (`pip install av`)")
    fps = info["fps"]
    out = {}
    for key in keys:
        feat = info["features"][key]
        h, w, ch = feat["shape"]
        vinfo = feat.get("info") or {}
        if key not in stats or len(stats[key]["mean"]) != 3:
            fail(f"{key}: no per-channel stats in stats.json")
        files = {}
        for e in episodes:
            c, f = e[f"videos/{key}/chunk_index"], e[f"videos/{key}/file_index"]
            files.setdefault((c, f), []).append(e)
        total = 0
        for (c, f), eps in sorted(files.items()):
            path = root / info["video_path"].format(video_key=key, chunk_index=c, file_index=f)
            if not path.exists():
                fail(f"{key}: {path} is missing")
            frames, codec, pix_fmt, rate = decode_all(path)
            if vinfo.get("video.codec") not in (None, codec) or vinfo.get("video.pix_fmt") not in (None, pix_fmt):
                fail(f"{path}: {codec} {pix_fmt}, info.json says {vinfo.get('video.codec')} {vinfo.get('video.pix_fmt')}")
            if rate != fps or vinfo.get("video.fps", fps) != fps:
                fail(f"{path}: {rate} fps, the dataset {fps}")
            for k, (t, fw, fh) in enumerate(frames):
                if (fw, fh) != (w, h):
                    fail(f"{path}: frame {k} is {fw}x{fh}, {key} is declared {w}x{h}")
            times = [t for t, _, _ in frames]
            used = 0
            for e in eps:
                lo, hi = e[f"videos/{key}/from_timestamp"], e[f"videos/{key}/to_timestamp"]
                inside = [t for t in times if lo - TOLERANCE_S <= t < hi - TOLERANCE_S]
                if len(inside) != e["length"]:
                    fail(f"{path}: episode {e['episode_index']} has {len(inside)} frames in "
                         f"[{lo}, {hi}), {e['length']} data rows")
                rows = timestamps[e["dataset_from_index"]:e["dataset_to_index"]]
                for i, ts in enumerate(rows):
                    want = lo + ts
                    if abs(inside[i] - want) > TOLERANCE_S:
                        fail(f"{path}: episode {e['episode_index']} frame {i}: timestamp {ts} "
                             f"-> {want:.6f} s in the file, the frame is at {inside[i]:.6f} s")
                used += len(inside)
            if used != len(frames):
                fail(f"{path}: {len(frames)} frames, its episodes have {used}")
            total += len(frames)
        out[key] = total
    return out


def check_card(root):
    card = root / "README.md"
    if not card.exists():
        fail("no dataset card (README.md)")
    text = card.read_text()
    if not text.startswith("---\n") or "\n---\n" not in text[4:]:
        fail("README.md has no YAML front matter")
    front = text[4:text.index("\n---\n", 4)]
    for want in ("license:", "task_categories:", "- robotics", "LeRobot"):
        if want not in front:
            fail(f"README.md front matter lacks {want!r}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        fail("usage: check_lerobot.py DATASET_ROOT")
    main(sys.argv[1])
