# dora-hub node manifest of ff-triangulator, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-triangulator
namespace: feelforce
description: 2D keypoints from several calibrated cameras (any input ids; the camera is the frame_id) -> 3D points in the base frame. Inputs of any other id are accepted too (`keypoints_2d`)
categories:
- transform
keywords:
- triangulator
- feelforce
runtime: rust
entrypoint: target/release/ff-triangulator
build: cargo build --release --target-dir target --bin ff-triangulator
platforms:
- linux-x86_64
dora: ^1.1
outputs:
  points:
    type: feelforce/msg/v1/points_3d
    description: triangulated points (points_3d)
env:
  FF_TRIANGULATOR_CALIBRATION:
    type: string
    description: Calibration YAML (see feelforce-geometry's calibration format); a path, relative to the dataflow's folder
  FF_TRIANGULATOR_CAMERAS:
    type: string
    description: 'Cameras to combine (comma-separated); default: every camera of the calibration'
  FF_TRIANGULATOR_MIN_CONFIDENCE:
    type: float
    default: 0.5
    description: Ignore 2D points below this confidence
  FF_TRIANGULATOR_REFINE:
    type: bool
    default: true
    description: Refine each point by minimising the reprojection error
  FF_TRIANGULATOR_SYNC_MS:
    type: float
    default: 20.0
    description: Largest stamp difference between the views of one set, milliseconds
  FF_TRIANGULATOR_WEIGHTED:
    type: bool
    default: true
    description: Weight views by detector confidence
types:
  feelforce/msg/v1/points_3d:
    arrow: Struct
    description: feelforce-schemas message kind `points_3d` (the `ff.kind` metadata key)
