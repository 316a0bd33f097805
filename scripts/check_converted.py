"""Checks converted ONNX hand models against their TFLite originals (run by hand-models.sh).

usage: check_converted.py MEDIAPIPE_MODULES_DIR ONNX_DIR

For each model, 4 random inputs (uniform in [0, 1], the models' input range) go through the TFLite
interpreter and ONNX Runtime; every output must agree to 2e-3 absolute (observed ~1e-5).
"""
import sys

import numpy as np
import onnxruntime as ort
import tensorflow as tf

MODELS = {
    "palm_detection_full": "palm_detection/palm_detection_full.tflite",
    "palm_detection_lite": "palm_detection/palm_detection_lite.tflite",
    "hand_landmark_full": "hand_landmark/hand_landmark_full.tflite",
    "hand_landmark_lite": "hand_landmark/hand_landmark_lite.tflite",
}


def main() -> int:
    mods, onnx_dir = sys.argv[1], sys.argv[2]
    rng = np.random.default_rng(7)
    bad = 0
    for name, rel in MODELS.items():
        interp = tf.lite.Interpreter(model_path=f"{mods}/{rel}")
        interp.allocate_tensors()
        inp = interp.get_input_details()[0]
        outs = interp.get_output_details()
        sess = ort.InferenceSession(f"{onnx_dir}/{name}.onnx", providers=["CPUExecutionProvider"])
        names = [o.name for o in sess.get_outputs()]
        missing = [d["name"] for d in outs if d["name"] not in names]
        if missing:
            print(f"{name}: ONNX model lacks outputs {missing} (has {names})", file=sys.stderr)
            return 1
        worst = 0.0
        for _ in range(4):
            x = rng.random(inp["shape"], dtype=np.float32)
            interp.set_tensor(inp["index"], x)
            interp.invoke()
            got = dict(zip(names, sess.run(None, {sess.get_inputs()[0].name: x})))
            for d in outs:
                r, g = interp.get_tensor(d["index"]), got[d["name"]]
                if r.shape != g.shape:
                    print(f"{name}/{d['name']}: shapes differ {r.shape} vs {g.shape}", file=sys.stderr)
                    return 1
                worst = max(worst, float(np.max(np.abs(r - g))))
        status = "ok" if worst <= 2e-3 else "MISMATCH"
        print(f"  {name}: max |tflite - onnx| = {worst:.2e} ({status})")
        bad += status != "ok"
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
