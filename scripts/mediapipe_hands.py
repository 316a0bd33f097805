"""MediaPipe's own Hands pipeline on a folder of frames: the reference of feelforce's detector.

Runs in the mediapipe==0.10.21 venv that scripts/hand-models.sh creates ($FF_MEDIAPIPE_PYTHON).

usage: mediapipe_hands.py FRAMES_DIR OUT.json [--video] [--complexity 0|1] [--repeat N]

Frames are the *.png files of FRAMES_DIR in name order. Options match feelforce's detector
defaults: one hand, min_detection_confidence 0.5, min_tracking_confidence 0.5. --video uses
MediaPipe's tracking mode (static_image_mode=False) over the frames in order. --repeat N times N
passes over the (already decoded) frames and reports seconds per frame of `Hands.process` alone.

OUT.json: {"frames": [{"file", "width", "height", "hand": null | {"landmarks_px": [[u, v, z]
x 21], "handedness": "Left"|"Right", "handedness_score"}}], "seconds_per_frame": s}.
Pixel coordinates are MediaPipe's normalised x, y times the image width, height.
"""
import argparse
import json
import pathlib
import sys
import time

import cv2
import mediapipe as mp


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("frames")
    ap.add_argument("out")
    ap.add_argument("--video", action="store_true")
    ap.add_argument("--complexity", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    files = sorted(pathlib.Path(a.frames).glob("*.png"))
    if not files:
        print(f"mediapipe_hands.py: no .png frames in {a.frames}", file=sys.stderr)
        return 2
    images = []
    for f in files:
        bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
        if bgr is None:
            print(f"mediapipe_hands.py: cannot read {f}", file=sys.stderr)
            return 2
        images.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))

    def make():
        return mp.solutions.hands.Hands(
            static_image_mode=not a.video,
            max_num_hands=1,
            model_complexity=a.complexity,
            min_detection_confidence=0.5,
            min_tracking_confidence=0.5,
        )

    results = []
    with make() as hands:
        for f, rgb in zip(files, images):
            h, w = rgb.shape[:2]
            r = hands.process(rgb)
            hand = None
            if r.multi_hand_landmarks:
                lms = r.multi_hand_landmarks[0].landmark
                cls = r.multi_handedness[0].classification[0]
                hand = {
                    "landmarks_px": [[p.x * w, p.y * h, p.z * w] for p in lms],
                    "handedness": cls.label,
                    "handedness_score": cls.score,
                }
            results.append({"file": f.name, "width": w, "height": h, "hand": hand})
    elapsed = 0.0
    for _ in range(max(0, a.repeat)):
        with make() as hands:
            hands.process(images[0])  # warm-up: graph start, model load
            t0 = time.perf_counter()
            for rgb in images:
                hands.process(rgb)
            elapsed += time.perf_counter() - t0
    spf = elapsed / (len(images) * a.repeat) if a.repeat > 0 else None
    pathlib.Path(a.out).write_text(json.dumps({"frames": results, "seconds_per_frame": spf}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
