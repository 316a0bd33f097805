# Human data collection without hardware: the same graph as collect-human.yml, with the two
# cameras read from video files (looped) and the glove replaced by an emulated AnySkin board
# that writes real byte frames into a pseudo-terminal (glove-source reads it through the serial
# API). Runs in CI. From the repository root after `. ./.env.sh` (and `feelforce example-data`
# once):
#
#   dora run dataflows/collect-human-files.yml      # one 4 s episode, no countdown
#   feelforce inspect dataflows/out/human-files/demo_0000.mcap
#
#   feelforce collect --dataflow dataflows/collect-human-files.yml --episodes 3 --episode-s 5 \
#     --reset-s 3 --task pick --out /tmp/session   # a session with keys, as on the rig
nodes:
  - id: session
    build: cargo build --workspace --bins
    path: ff-session
    env:
      FF_SESSION_OUT: out/human-files
      FF_SESSION_TASK: demo
      FF_SESSION_EPISODES: "1"
      FF_SESSION_EPISODE_S: "4"
      FF_SESSION_RESET_S: "0"
      FF_SESSION_COUNTDOWN_S: "0"
      FF_SESSION_SPEAK: "off"
    inputs:
      report: { source: recorder/report, queue_size: 100, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000 }
      glove: { source: glove/raw, queue_size: 100 }
      hands: { source: hands/keypoints, queue_size: 100 }
    outputs: [control, rezero, stop, status]

  # is the hand in view? the lite models on whatever frames it keeps up with (queue of 1)
  - id: hands
    build: cargo build --workspace --bins
    path: ff-keypoint-detector
    env:
      FF_DETECTOR_COMPLEXITY: "0"
      FF_DETECTOR_WORKERS: "1"
    inputs:
      camera_1: { source: camera_1/image, queue_size: 1 }
      camera_2: { source: camera_2/image, queue_size: 1 }
      reset: session/rezero
    outputs: [keypoints]

  # the live page: both cameras with the hand, the force, the session's lines
  # (feelforce collect prints its URL; 127.0.0.1 only, with a token)
  - id: view
    build: cargo build --workspace --bins
    path: ff-view
    inputs:
      camera_1: { source: camera_1/image, queue_size: 1 }
      camera_2: { source: camera_2/image, queue_size: 1 }
      hands: { source: hands/keypoints, queue_size: 10 }
      force: { source: glove/force, queue_size: 1000 }
      status: { source: session/status, queue_size: 100 }

  - id: camera_1
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: ../examples/data/cam_1.avi
      FF_CAMERA_ID: camera_1
      FF_CAMERA_LOOP: "true"
    inputs:
      stop: session/stop
    outputs: [image]

  - id: camera_2
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: ../examples/data/cam_2.avi
      FF_CAMERA_ID: camera_2
      FF_CAMERA_LOOP: "true"
    inputs:
      stop: session/stop
    outputs: [image]

  - id: board
    build: cargo build --workspace --bins
    path: ff-anyskin-emulator
    env:
      FF_EMULATOR_LINK: out/anyskin-emulated
      # 0: until the glove closes the port (the session's stop)
      FF_EMULATOR_FRAMES: "0"
      FF_EMULATOR_HZ: "200"

  - id: glove
    build: cargo build --workspace --bins
    path: ff-glove-source
    env:
      FF_GLOVE_PORT: out/anyskin-emulated
      FF_GLOVE_SENSOR: glove
      FF_GLOVE_OPEN_TIMEOUT_S: "30"
      FF_GLOVE_END_AFTER_DISCONNECT_S: "2"
    inputs:
      rezero: session/rezero
      stop: session/stop
    outputs: [raw, force]

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    env:
      # the cameras' calibration, in every episode's file (Foxglove: calibration, camera poses)
      FF_RECORDER_CALIBRATION: ../examples/calibration/two_cameras.yml
    inputs:
      control: { source: session/control, queue_size: 100, queue_policy: backpressure }
      camera_1: { source: camera_1/image, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: camera_2/image, queue_size: 64, queue_policy: backpressure }
      glove: { source: glove/raw, queue_size: 1000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000, queue_policy: backpressure }
    outputs: [report]
