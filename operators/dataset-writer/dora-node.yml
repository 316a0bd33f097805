# dora-hub node manifest of ff-dataset-writer, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-dataset-writer
namespace: feelforce
description: 'one demonstration''s robot states, object points, force and camera images -> a LeRobot v3 episode (cameras as H.264 videos), written when the inputs end (give every input queue_policy: backpressure)'
categories:
- recorder
keywords:
- dataset
- writer
- feelforce
runtime: rust
entrypoint: target/release/ff-dataset-writer
build: cargo build --release --target-dir target --bin ff-dataset-writer
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  camera_1:
    type: feelforce/msg/v1/image
    required: false
    description: camera images -> video observation.images.camera_1 (optional)
  camera_2:
    type: feelforce/msg/v1/image
    required: false
    description: camera images -> video observation.images.camera_2 (optional)
  force:
    type: feelforce/msg/v1/force
    required: false
    description: 'a force stream (default: the states'' force)'
  object_points:
    type: feelforce/msg/v1/points_3d
    required: false
    description: triangulated scene points
  state:
    type: feelforce/msg/v1/robot_state
    required: false
    description: retargeted robot states
env:
  FF_WRITER_OUT:
    type: string
    description: Dataset folder to create (must not hold a dataset); a path, relative to the dataflow's folder
  FF_WRITER_REFERENCE_HZ:
    type: float
    default: 30.0
    description: Rate of the reference stream (robot states, one per camera frame), Hz
  FF_WRITER_ROBOT_TYPE:
    type: string
    default: franka_panda
    description: Robot type in info.json
  FF_WRITER_SUBSAMPLE:
    type: int
    default: 3
    description: 'Keep every N-th reference frame (the authors: 3)'
  FF_WRITER_SYNC_MS:
    type: float
    default: 50.0
    description: Largest stamp difference when pairing streams, ms
  FF_WRITER_TASK:
    type: string
    default: demonstration
    description: Task description stored with the episode
types:
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/image:
    arrow: Struct
    description: feelforce-schemas message kind `image` (the `ff.kind` metadata key)
  feelforce/msg/v1/points_3d:
    arrow: Struct
    description: feelforce-schemas message kind `points_3d` (the `ff.kind` metadata key)
  feelforce/msg/v1/robot_state:
    arrow: Struct
    description: feelforce-schemas message kind `robot_state` (the `ff.kind` metadata key)
