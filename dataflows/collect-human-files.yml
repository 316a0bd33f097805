# Human data collection without hardware: the same graph as collect-human.yml, with the two
# cameras read from video files and the glove replaced by an emulated AnySkin board that writes
# real byte frames into a pseudo-terminal (glove-source reads it through the serial API). Runs
# in CI. From the repository root after `. ./.env.sh` (and `feelforce example-data` once):
#
#   dora run dataflows/collect-human-files.yml
#   feelforce inspect dataflows/out/human-files.mcap
nodes:
  - id: camera_1
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: ../examples/data/cam_1.avi
      FF_CAMERA_ID: camera_1
    outputs: [image]

  - id: camera_2
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: ../examples/data/cam_2.avi
      FF_CAMERA_ID: camera_2
    outputs: [image]

  - id: board
    build: cargo build --workspace --bins
    path: ff-anyskin-emulator
    env:
      FF_EMULATOR_LINK: out/anyskin-emulated
      FF_EMULATOR_FRAMES: "800"
      FF_EMULATOR_HZ: "200"

  - id: glove
    build: cargo build --workspace --bins
    path: ff-glove-source
    env:
      FF_GLOVE_PORT: out/anyskin-emulated
      FF_GLOVE_SENSOR: glove
      FF_GLOVE_OPEN_TIMEOUT_S: "30"
      FF_GLOVE_END_AFTER_DISCONNECT_S: "2"
    outputs: [raw, force]

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/human-files.mcap
      FF_RECORDER_OVERWRITE: "true"
    inputs:
      camera_1: { source: camera_1/image, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: camera_2/image, queue_size: 64, queue_policy: backpressure }
      glove: { source: glove/raw, queue_size: 1000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000, queue_policy: backpressure }
