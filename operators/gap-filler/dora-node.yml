# dora-hub node manifest of ff-gap-filler, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-gap-filler
namespace: feelforce
description: 'offline: keypoint streams (any input ids) -> the same streams with outliers dropped and gaps interpolated, sent when the inputs end. Inputs of any other id are accepted too (`keypoints_2d`)'
categories:
- filter
keywords:
- gap
- filler
- feelforce
runtime: rust
entrypoint: target/release/ff-gap-filler
build: cargo build --release --target-dir target --bin ff-gap-filler
platforms:
- linux-x86_64
dora: ^1.1
outputs:
  keypoints:
    type: feelforce/msg/v1/keypoints_2d
    description: every message, filled, in stamp order
env:
  FF_GAPFILL_MAX_GAP_FRAMES:
    type: int
    description: 'Leave gaps longer than this many frames unfilled (unset: fill all)'
  FF_GAPFILL_MAX_MESSAGES:
    type: int
    default: 1000000
    description: Most messages buffered before the node refuses more (memory guard)
  FF_GAPFILL_MIN_RESIDUAL_PX:
    type: float
    default: 3.0
    description: Residuals below this are never outliers (pixels)
  FF_GAPFILL_WINDOW:
    type: int
    default: 10
    description: Samples in the sliding window of the outlier test
  FF_GAPFILL_Z:
    type: float
    default: 1.0
    description: Residual z-score above which a detection is an outlier
types:
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
