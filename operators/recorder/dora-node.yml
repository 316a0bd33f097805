# dora-hub node manifest of ff-recorder, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-recorder
namespace: feelforce
description: 'records every input into one MCAP file, or one file per episode of a session (give inputs queue_policy: backpressure). Inputs of any other id are accepted too (any message)'
categories:
- recorder
keywords:
- recorder
- feelforce
runtime: rust
entrypoint: target/release/ff-recorder
build: cargo build --release --target-dir target --bin ff-recorder
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  control:
    type: feelforce/msg/v1/episode_control
    required: false
    description: 'a collection session''s episodes (ff-session): one file per episode; FF_RECORDER_PATH unset'
outputs:
  report:
    type: feelforce/msg/v1/episode_report
    description: each episode's counts once recorded, then kept or discarded (sessions); with FF_RECORDER_PATH, `recording` with the counts at each sync and `kept` once the file is closed (a watcher that sees it close without `kept` knows the recorder failed)
env:
  FF_RECORDER_CALIBRATION:
    type: string
    description: 'The cameras'' calibration YAML (`feelforce calibrate`): written once at the start as `foxglove.CameraCalibration` per camera and the `base` -> camera transforms; a path, relative to the dataflow''s folder'
  FF_RECORDER_CHUNK_MB:
    type: int
    default: 4
    description: Close a chunk once it holds this many MiB
  FF_RECORDER_FLUSH_MS:
    type: int
    default: 500
    description: 'Close a chunk at least this often (ms): the most a crash can lose'
  FF_RECORDER_FOXGLOVE:
    type: bool
    default: true
    description: 'Also write each input as Foxglove''s own messages (`foxglove/...` channels: images, calibration, transforms, poses, keypoint overlays, 3D points, plottable force and gripper values; see feelforce-foxglove), next to the lossless Arrow channels, so the file opens in Foxglove. `false`: Arrow channels only (smaller files: images are not written twice)'
  FF_RECORDER_HOLD_S:
    type: float
    default: 0.25
    description: 'Sessions: how long a message waits before it goes into the recording episode (a stop may arrive after messages captured after it), seconds'
  FF_RECORDER_NO_COMPRESSION:
    type: bool
    default: false
    description: Disable zstd compression (faster, larger files)
  FF_RECORDER_OVERWRITE:
    type: bool
    default: false
    description: Replace an existing file instead of refusing to start
  FF_RECORDER_PATH:
    type: string
    description: Output MCAP file (relative paths are relative to the dataflow's working directory). Unset when a session's `control` input says where each episode goes
  FF_RECORDER_PREROLL_S:
    type: float
    default: 2.0
    description: 'Sessions: how long messages wait for an episode''s start (captured before it arrives), seconds'
  FF_RECORDER_SETTLE_S:
    type: float
    default: 1.0
    description: 'Sessions: how long after a stop the recorder waits for messages captured before it (an input is done once it sends one captured after), seconds'
  FF_RECORDER_SYNC_MS:
    type: int
    default: 2000
    description: 'Make the file durable (fsync, with the counters as metadata) at least this often (ms): the most a power loss can lose'
types:
  feelforce/msg/v1/episode_control:
    arrow: Struct
    description: feelforce-schemas message kind `episode_control` (the `ff.kind` metadata key)
  feelforce/msg/v1/episode_report:
    arrow: Struct
    description: feelforce-schemas message kind `episode_report` (the `ff.kind` metadata key)
