# Contract of the ff-synthetic-source node.
id: ff-synthetic-source
description: A numbered synthetic stream at a fixed rate, for tests, benchmarks and trying pipelines.
inputs: {}
outputs:
  out:
    type: "feelforce-schemas `image` (bgr8, FF_SYNTH_WIDTH x FF_SYNTH_HEIGHT) or `force` (raw_norm)"
    keys: seq counts from 0; stamp_ns is the host monotonic send time
env:
  FF_SYNTH_KIND: {type: "image | force", default: image}
  FF_SYNTH_HZ: {type: float, default: 30, doc: 0 = unpaced, range: "0, or 0.001 to 1000000"}
  FF_SYNTH_COUNT: {type: int, default: 0, doc: 0 = until stopped}
  FF_SYNTH_WIDTH: {type: int, default: 640, range: "2 to 8192"}
  FF_SYNTH_HEIGHT: {type: int, default: 480, range: "2 to 8192"}
  FF_SYNTH_FRAME_ID: {type: string, default: camera_1, range: "not empty"}
