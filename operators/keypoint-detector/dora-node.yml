# dora-hub node manifest of ff-keypoint-detector, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-keypoint-detector
namespace: feelforce
description: camera images (any input ids) -> 2D hand keypoints per camera (MediaPipe's palm and landmark models on ONNX Runtime). Inputs of any other id are accepted too (`image`)
categories:
- ml-inference
keywords:
- keypoint
- detector
- feelforce
runtime: rust
entrypoint: target/release/ff-keypoint-detector
build: cargo build --release --target-dir target --bin ff-keypoint-detector
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  reset:
    required: false
    description: 'any message: forget tracked hands (any message)'
outputs:
  keypoints:
    type: feelforce/msg/v1/keypoints_2d
    description: frame_id = camera; invisible rows when no hand
env:
  FF_DETECTOR_CAMERAS:
    type: string
    default: ''
    description: 'Cameras this node accepts (comma separated; empty: any)'
  FF_DETECTOR_COMPLEXITY:
    type: string
    default: '1'
    description: 'MediaPipe model complexity: 0 (lite) or 1 (full)'
  FF_DETECTOR_IMAGE_SIZE:
    type: string
    default: ''
    description: 'Frame size every image must have, `WIDTHxHEIGHT` (empty: any size)'
  FF_DETECTOR_MIN_DETECTION:
    type: float
    default: 0.5
    description: Palm detection score threshold (MediaPipe's `min_detection_confidence`)
  FF_DETECTOR_MIN_PRESENCE:
    type: float
    default: 0.5
    description: Hand presence threshold (MediaPipe's `min_tracking_confidence`)
  FF_DETECTOR_MODE:
    type: string
    default: tracking
    description: '`tracking` (video: the last landmarks give the next ROI) or `static` (palm detection on every frame)'
  FF_DETECTOR_MODELS:
    type: string
    description: 'Folder of the converted models (default: FF_HAND_MODELS); a path, relative to the dataflow''s folder'
  FF_DETECTOR_POINT_SET:
    type: string
    default: mediapipe21
    description: 'Keypoints to emit: `mediapipe21` (all) or `ftf9` (wrist, index MCP..tip, thumb CMC..tip)'
  FF_DETECTOR_THREADS:
    type: int
    default: 1
    description: ONNX Runtime threads per model
  FF_DETECTOR_WORKERS:
    type: int
    default: 2
    description: Worker threads, each with its own models; cameras are spread over them (the first camera to the first worker, ...), so two cameras run in parallel on two cores
  FF_HAND_MODELS:
    type: string
    description: The set-up's folder of converted models (.env.sh sets it); FF_DETECTOR_MODELS wins; a path, relative to the dataflow's folder
  ORT_DYLIB_PATH:
    type: string
    description: ONNX Runtime's library, loaded once per process (.env.sh sets it); a path, relative to the dataflow's folder; read from the process environment
types:
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
