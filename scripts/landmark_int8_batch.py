"""The two detector speed-ups measured for issue #23 (docs/performance.md, "The hand
detector: 3x MediaPipe not reached"), on MediaPipe's full landmark model as set-up converts it:

1. int8: static QDQ quantisation (per channel, uint8 activations, int8 weights) calibrated on 60
   opencv-doc photos; time at one ONNX Runtime thread and the mean landmark distance to the fp32
   model on the hand photos where the fp32 model finds a hand (224 px crop coordinates).
2. a free batch dimension: both cameras' crops in one call, at 1 and 2 threads.

Not part of the set-up (it needs `onnx` and `pillow`, which the project does not install):

    python -m pip install --target /tmp/pyonnx onnx pillow
    . ./.env.sh && PYTHONPATH=/tmp/pyonnx .venv/bin/python scripts/landmark_int8_batch.py
"""

import glob
import os
import re
import tempfile
import time

import numpy as np
import onnx
import onnxruntime as ort
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
from PIL import Image

MODELS = os.environ["FF_HAND_MODELS"]
PHOTOS = os.environ["FF_HAND_PHOTOS"]
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = "input_1"


def load(path, size=224):
    im = Image.open(path).convert("RGB").resize((size, size))
    return (np.asarray(im, np.float32) / 255.0)[None]


def session(path, threads):
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return ort.InferenceSession(path, so, providers=["CPUExecutionProvider"])


def median_ms(s, x, n=40):
    for _ in range(5):
        s.run(None, {NAME: x})
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        s.run(None, {NAME: x})
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)) * 1e3


class Reader(CalibrationDataReader):
    def __init__(self, files):
        self.it = iter([{NAME: load(f)} for f in files])

    def get_next(self):
        return next(self.it, None)


def main():
    src = os.path.join(MODELS, "hand_landmark_full.onnx")
    photos = sorted(glob.glob(PHOTOS + "/**/*.jpg", recursive=True))
    listed = open(os.path.join(ROOT, "libs/hands/src/photos.rs")).read()
    hand_names = re.findall(r'"([^"]+\.jpg)"', listed.split("HAND_PHOTOS: &[&str] = &[")[1].split("];")[0])
    hands = [g[0] for n in hand_names if (g := glob.glob(PHOTOS + "/**/" + n, recursive=True))]
    tmp = tempfile.mkdtemp()

    # 1. int8
    q = os.path.join(tmp, "hand_landmark_full_int8.onnx")
    calib = [p for p in photos if os.path.basename(p) not in hand_names][::2][:60]
    quantize_static(src, q, Reader(calib), quant_format=QuantFormat.QDQ, per_channel=True,
                    activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
    s32, s8 = session(src, 1), session(q, 1)
    x = load(hands[0])
    t32, t8 = median_ms(s32, x), median_ms(s8, x)
    print(f"landmark model, 1 thread: fp32 {t32:.2f} ms, int8 {t8:.2f} ms ({t32 / t8:.2f}x)")
    errs = []
    for f in hands:
        x = load(f)
        a, b = s32.run(None, {NAME: x}), s8.run(None, {NAME: x})
        if a[1].item() < 0.5:
            continue
        la, lb = a[0].reshape(21, 3)[:, :2], b[0].reshape(21, 3)[:, :2]
        errs.append(np.linalg.norm(la - lb, axis=1).mean())
    print(f"int8 vs fp32 on {len(errs)} of {len(hands)} hand photos with a hand: mean landmark "
          f"distance median {np.median(errs):.2f}, mean {np.mean(errs):.2f}, max {np.max(errs):.2f} px")

    # 2. a free batch dimension
    m = onnx.load(src)
    for t in list(m.graph.input) + list(m.graph.output):
        t.type.tensor_type.shape.dim[0].dim_param = "N"
    b = os.path.join(tmp, "hand_landmark_full_batch.onnx")
    onnx.save(m, b)
    x1 = load(hands[0])
    x2 = np.concatenate([x1, x1[:, ::-1]], 0).copy()
    for th in (1, 2):
        s = session(b, th)
        t1, t2 = median_ms(s, x1), median_ms(s, x2)
        print(f"{th} thread(s): batch 1 {t1:.2f} ms, batch 2 {t2:.2f} ms ({t2 / 2:.2f} ms a frame)")


if __name__ == "__main__":
    main()
