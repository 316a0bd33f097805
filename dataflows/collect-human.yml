# Human data collection, live: two RGB cameras + the AnySkin glove -> one MCAP recording.
# Edit the devices below for your rig (`v4l2-ctl --list-devices`, `ls /dev/serial/by-id/`), then
# from the repository root after `. ./.env.sh`:
#
#   dora up && dora start dataflows/collect-human.yml --name collect --attach
#   # ... demonstrate; the nodes log frame counts every few seconds ...
#   dora stop --name collect        # or Ctrl-C in the attached terminal: the recorder finishes the file
#
# (`dora run dataflows/collect-human.yml` works too and stops on Ctrl-C.)
#
# camera_1 (camera-source) --image--\
# camera_2 (camera-source) --image---> recorder (out/human.mcap)
# glove (glove-source) --raw, force--/
nodes:
  - id: camera_1
    build: cargo build --workspace --bins
    path: ff-camera-source
    env:
      FF_CAMERA_SOURCE: /dev/video0
      FF_CAMERA_ID: camera_1
      FF_CAMERA_WIDTH: "640"
      FF_CAMERA_HEIGHT: "480"
      FF_CAMERA_FPS: "30"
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
    outputs: [image]

  - id: glove
    build: cargo build --workspace --bins
    path: ff-glove-source
    env:
      FF_GLOVE_PORT: /dev/ttyACM0
      FF_GLOVE_SENSOR: glove
      # FF_GLOVE_CALIBRATION: ../calibration/force.yml   # newtons instead of raw norm
    outputs: [raw, force]

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/human.mcap
      FF_RECORDER_OVERWRITE: "true"
    inputs:
      camera_1: { source: camera_1/image, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: camera_2/image, queue_size: 64, queue_policy: backpressure }
      glove: { source: glove/raw, queue_size: 1000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 1000, queue_policy: backpressure }
