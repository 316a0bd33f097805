"""Loads a feelforce dataset with LeRobot itself (optional; not run in CI).

LeRobot needs Python >= 3.12 and torch, too heavy for CI here (CI uses the pyarrow-only
scripts/check_lerobot.py). In a separate venv:

    python3.12 -m venv /tmp/lerobot && /tmp/lerobot/bin/pip install lerobot
    /tmp/lerobot/bin/python scripts/check_lerobot_torch.py DATASET

Prints the dataset's size and features, checks every episode's frames come back in order with
the right episode index and, for every camera (video feature), a decoded frame of the declared
size (LeRobot seeks from_timestamp + timestamp in the MP4 within its 1e-4 s tolerance), and
draws one batch through a torch DataLoader.
"""
import sys


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    root = sys.argv[1]
    try:
        import torch
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as e:
        print(f"check_lerobot_torch.py: {e}: install lerobot (see the docstring)", file=sys.stderr)
        return 2
    ds = LeRobotDataset("local/feelforce", root=root, video_backend="pyav")
    cameras = [k for k, f in ds.features.items() if f["dtype"] == "video"]
    print(f"{root}: {ds.num_episodes} episodes, {ds.num_frames} frames at {ds.fps} fps")
    for name, f in ds.features.items():
        print(f"  {name}: {f['dtype']} {f['shape']}")
    bad = 0
    for e in range(ds.num_episodes):
        start = int(ds.meta.episodes[e]["dataset_from_index"])
        end = int(ds.meta.episodes[e]["dataset_to_index"])
        for i in range(start, end):
            item = ds[i]
            if int(item["episode_index"]) != e or int(item["frame_index"]) != i - start:
                print(f"  frame {i}: episode {int(item['episode_index'])}, "
                      f"frame index {int(item['frame_index'])}; expected {e}, {i - start}")
                bad += 1
            for key in cameras:
                h, w, c = ds.features[key]["shape"]
                if tuple(item[key].shape) != (c, h, w):
                    print(f"  frame {i}: {key} is {tuple(item[key].shape)}, expected {(c, h, w)}")
                    bad += 1
    loader = torch.utils.data.DataLoader(ds, batch_size=min(8, len(ds)), shuffle=True)
    batch = next(iter(loader))
    print("  batch:", {k: tuple(v.shape) for k, v in batch.items() if hasattr(v, "shape")})
    print("ok" if bad == 0 else f"{bad} frames out of place")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
