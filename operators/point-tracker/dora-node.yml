# dora-hub node manifest of ff-point-tracker, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-point-tracker
namespace: feelforce
description: 'camera images (any input ids) -> 2D scene points per camera: propagated from the annotation, then tracked. Inputs of any other id are accepted too (`image`)'
categories:
- transform
keywords:
- point
- tracker
- feelforce
runtime: rust
entrypoint: target/release/ff-point-tracker
build: cargo build --release --target-dir target --bin ff-point-tracker
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  reset:
    required: false
    description: 'any message: tracks start over on the next frames (any message)'
outputs:
  points:
    type: feelforce/msg/v1/keypoints_2d
    description: the scene points per camera
env:
  FF_TRACKER_ANNOTATION:
    type: string
    description: Annotation YAML (`feelforce annotate`); a path, relative to the dataflow's folder
  FF_TRACKER_BACKEND:
    type: string
    default: lk
    description: 'Tracker backend; one of: lk, onnx'
  FF_TRACKER_MODEL:
    type: string
    description: ONNX model of the `onnx` tracking backend; a path, relative to the dataflow's folder
  FF_TRACKER_POINT_SET:
    type: string
    default: scene
    description: Point set name written into the output
  FF_TRACKER_PROPAGATE:
    type: bool
    default: true
    description: Move the annotated points to the first frame of the stream (turn off when the stream is the annotated recording itself and starts at the annotated frame)
  FF_TRACKER_PROPAGATION_MODEL:
    type: string
    description: 'ONNX feature extractor for propagation (default: SIFT features); a path, relative to the dataflow''s folder'
  FF_TRACKER_THREADS:
    type: int
    default: 1
    description: ONNX Runtime threads
types:
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
