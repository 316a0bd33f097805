# Preprocessing: one human demonstration -> a one-episode LeRobot v3 dataset.
#
#   dora run dataflows/preprocess.yml          (files beside this YAML, see below)
#   feelforce preprocess DEMOS... --calibration C --annotation A --out DATASET
#                                              (every demo, in parallel, merged into one dataset)
#
# Files, relative to this YAML's folder (feelforce preprocess links them into a work folder per
# demo and runs this YAML there, unchanged):
#   demo.mcap        a recording of collect-human.yml (camera_1, camera_2, force topics)
#   calibration.yml  the two cameras (feelforce calibrate)
#   scene.yml        the scene points (feelforce annotate; propagated to this demo by the tracker)
# Output: episode/ (must not exist; with both cameras as H.264 videos), keypoints.mcap (the 2D and 3D keypoints, for inspection:
# `feelforce dataset plot DATASET --demo WORK_DIR` draws them on the frames).
#
# replay --camera_1, camera_2--> hands (MediaPipe keypoints) --> gap_filler --> hand_3d
#        --camera_1, camera_2--> scene (tracked points) --> scene_3d ------------------+
#        --force---------------------------------------------> retargeter <-- hand_3d  |
#                                                               |                      v
#                                                               +--state--> writer <---+
#        --camera_1, camera_2 (the videos)-------------------------------------^
nodes:
  - id: replay
    path: ff-replay
    env:
      FF_REPLAY_PATH: demo.mcap
      FF_REPLAY_SPEED: "0"              # as fast as the pipeline takes it (backpressure)
      FF_REPLAY_TOPICS: camera_1,camera_2,force
    outputs: [camera_1, camera_2, force]

  - id: hands
    path: ff-keypoint-detector
    env:
      FF_DETECTOR_POINT_SET: ftf9       # the authors' 9 points
      FF_DETECTOR_MODE: tracking
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 64, queue_policy: backpressure }
    outputs: [keypoints]

  - id: gap_filler                      # offline: sends everything when the demo ends
    path: ff-gap-filler
    inputs:
      keypoints: { source: hands/keypoints, queue_size: 100000, queue_policy: backpressure }
    outputs: [keypoints]

  - id: hand_3d
    path: ff-triangulator
    env:
      FF_TRIANGULATOR_CALIBRATION: calibration.yml
    inputs:
      hand: { source: gap_filler/keypoints, queue_size: 100000, queue_policy: backpressure }
    outputs: [points]

  - id: scene
    path: ff-point-tracker
    env:
      FF_TRACKER_ANNOTATION: scene.yml
    inputs:
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 64, queue_policy: backpressure }
    outputs: [points]

  - id: scene_3d
    path: ff-triangulator
    env:
      FF_TRIANGULATOR_CALIBRATION: calibration.yml
    inputs:
      scene: { source: scene/points, queue_size: 100000, queue_policy: backpressure }
    outputs: [points]

  - id: retargeter
    path: ff-retargeter
    inputs:
      hand: { source: hand_3d/points, queue_size: 100000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 100000, queue_policy: backpressure }
    outputs: [state]

  - id: writer
    path: ff-dataset-writer
    env:
      FF_WRITER_OUT: episode
      FF_WRITER_TASK: demonstration
    inputs:
      state: { source: retargeter/state, queue_size: 100000, queue_policy: backpressure }
      object_points: { source: scene_3d/points, queue_size: 100000, queue_policy: backpressure }
      force: { source: replay/force, queue_size: 100000, queue_policy: backpressure }
      # the frames of each kept row -> H.264 videos observation.images.camera_1 / camera_2
      camera_1: { source: replay/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: replay/camera_2, queue_size: 64, queue_policy: backpressure }

  - id: keypoints_log
    path: ff-recorder
    env:
      FF_RECORDER_PATH: keypoints.mcap
      FF_RECORDER_OVERWRITE: "true"
      # Foxglove: open keypoints.mcap with the demo's recording: the hands and scene points
      # over the images, the cameras, the retargeted robot in 3D
      FF_RECORDER_CALIBRATION: calibration.yml
    inputs:
      hands: { source: gap_filler/keypoints, queue_size: 100000, queue_policy: backpressure }
      state: { source: retargeter/state, queue_size: 100000, queue_policy: backpressure }
      scene: { source: scene/points, queue_size: 100000, queue_policy: backpressure }
      hand_3d: { source: hand_3d/points, queue_size: 100000, queue_policy: backpressure }
      scene_3d: { source: scene_3d/points, queue_size: 100000, queue_policy: backpressure }
