# Preprocessing of a synthetic human demonstration (collect-sim.yml) -> a one-episode LeRobot
# v3 dataset. The same graph as preprocess.yml from the 2D keypoints on: the simulator already
# projected the hand's keypoints and the scene points into both cameras (with a detector's
# noise and misses), so the hand detector and the point tracker are bypassed.
#
#   feelforce preprocess --synthetic DEMOS... --calibration C --out DATASET
#                                              (or `dora run` beside the files, see below)
#
# Files, relative to this YAML's folder:
#   demo.mcap        a recording of collect-sim.yml (hand_keypoints, scene_keypoints, force)
#   calibration.yml  the simulated cameras (`feelforce sim calibration`)
# Output: episode/ (must not exist), keypoints.mcap (the 3D keypoints, for inspection).
#
# replay --hand_keypoints--> gap_filler --> hand_3d --> retargeter --state--> writer
#        --scene_keypoints------------------> scene_3d -------------------------^
#        --force------------------------------------------> retargeter, writer
nodes:
  - id: replay
    path: ff-replay
    env:
      FF_REPLAY_PATH: demo.mcap
      FF_REPLAY_SPEED: "0"
      FF_REPLAY_TOPICS: hand_keypoints,scene_keypoints,force
    outputs: [hand_keypoints, scene_keypoints, force]

  - id: gap_filler
    path: ff-gap-filler
    inputs:
      keypoints: { source: replay/hand_keypoints, queue_size: 100000, queue_policy: backpressure }
    outputs: [keypoints]

  - id: hand_3d
    path: ff-triangulator
    env:
      FF_TRIANGULATOR_CALIBRATION: calibration.yml
    inputs:
      hand: { source: gap_filler/keypoints, queue_size: 100000, queue_policy: backpressure }
    outputs: [points]

  - id: scene_3d
    path: ff-triangulator
    env:
      FF_TRIANGULATOR_CALIBRATION: calibration.yml
    inputs:
      scene: { source: replay/scene_keypoints, queue_size: 100000, queue_policy: backpressure }
    outputs: [points]

  - id: retargeter
    path: ff-retargeter
    env:
      # the continuous gripper's opening: the human's range onto the gripper's, as the
      # authors rescale it (the tips' keypoints sit on the finger axes: touching pads are
      # 2 x 8 mm apart; the simulated hand opens its pads 10 cm)
      FF_RETARGET_WIDTH_CLOSED_M: "0.016"
      FF_RETARGET_WIDTH_OPEN_M: "0.116"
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

  - id: keypoints_log
    path: ff-recorder
    env:
      FF_RECORDER_PATH: keypoints.mcap
      FF_RECORDER_OVERWRITE: "true"
    inputs:
      hand_3d: { source: hand_3d/points, queue_size: 100000, queue_policy: backpressure }
      scene_3d: { source: scene_3d/points, queue_size: 100000, queue_policy: backpressure }
