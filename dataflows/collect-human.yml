# Human data collection, live: two RGB cameras + the AnySkin glove, a whole session of
# demonstrations with the hardware open throughout -> one MCAP file per episode.
# Edit the devices below for your rig (`v4l2-ctl --list-devices`, `ls /dev/serial/by-id/`), then
# from the repository root after `. ./.env.sh`:
#
#   feelforce collect --task "pick the bread" --episodes 30 --out data/bread
#     # countdown (hand off the object: the glove's baseline), episode, reset; keys in the
#     # terminal: space = next, r = re-record, f = failed, p = pause, q = quit
#   feelforce preprocess data/bread --calibration ... --annotation ... --out datasets/bread
#
# (`dora run dataflows/collect-human.yml` runs the same session without keys: timed episodes,
# spoken cues, ff-session's defaults below or in its node.yml.)
#
# camera_1 (camera-source) --image----------\
# camera_2 (camera-source) --image-----------> recorder (one file per episode) --report--> session
# glove (glove-source) --raw, force---------/                                    session --control--> recorder
# session --rezero--> glove (the baseline at each countdown); session --stop--> the sources
# camera_1, camera_2 --image--> hands (keypoint detector) --keypoints--> session (hand in view?)
nodes:
  - id: session
    build: cargo build --workspace --bins
    path: ff-session
    env:
      FF_SESSION_OUT: out/human
      # FF_SESSION_TASK, FF_SESSION_EPISODES, _EPISODE_S, _RESET_S, _COUNTDOWN_S: feelforce
      # collect's flags set them; FF_SESSION_CALIBRATION: ../calibration/cameras.yml (its hash
      # goes into every episode); FF_SESSION_PEDAL: /dev/serial/by-id/... (a foot pedal)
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
      FF_CAMERA_SOURCE: /dev/video0
      FF_CAMERA_ID: camera_1
      FF_CAMERA_WIDTH: "640"
      FF_CAMERA_HEIGHT: "480"
      FF_CAMERA_FPS: "30"
    inputs:
      stop: session/stop
    outputs: [image]

  - id: camera_2
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: /dev/video2
      FF_CAMERA_ID: camera_2
      FF_CAMERA_WIDTH: "640"
      FF_CAMERA_HEIGHT: "480"
      FF_CAMERA_FPS: "30"
    inputs:
      stop: session/stop
    outputs: [image]

  - id: glove
    build: cargo build --workspace --bins
    path: ff-glove-source
    env:
      FF_GLOVE_PORT: /dev/ttyACM0
      FF_GLOVE_SENSOR: glove
      # FF_GLOVE_CALIBRATION: ../calibration/force.yml   # newtons instead of raw norm
    inputs:
      rezero: session/rezero
      stop: session/stop
    outputs: [raw, force]

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    # env: FF_RECORDER_CALIBRATION: the cameras' calibration in every episode's file (Foxglove
    # shows each camera's calibration and pose); `feelforce collect --calibration` sets it
    inputs:
      control: { source: session/control, queue_size: 100, queue_policy: backpressure }
      camera_1: { source: camera_1/image, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: camera_2/image, queue_size: 64, queue_policy: backpressure }
      glove: { source: glove/raw, queue_size: 1000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000, queue_policy: backpressure }
    outputs: [report]
