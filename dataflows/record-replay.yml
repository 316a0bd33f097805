# Replay a recording through the recorder: the file-sourced round trip every pipeline test
# builds on. Run from the repository root after `. ./.env.sh`:
#
#   dora run dataflows/record-replay.yml
#
# replay (examples/data/demo.mcap) --camera_1, camera_2, glove, force--> recorder (out/replayed.mcap)
nodes:
  - id: replay
    build: cargo build --workspace --bins
    path: ff-replay
    env:
      FF_REPLAY_PATH: ../examples/data/demo.mcap
      FF_REPLAY_SPEED: "1"
    outputs:
      - camera_1
      - camera_2
      - glove
      - force
    output_types:
      camera_1: std/core/v1/UInt8
      camera_2: std/core/v1/UInt8

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/replayed.mcap
      FF_RECORDER_OVERWRITE: "true"
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 64, queue_policy: backpressure }
      glove: { source: replay/glove, queue_size: 1000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 1000, queue_policy: backpressure }
