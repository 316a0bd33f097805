# Collection of one synthetic human demonstration: the simulator's scripted human hand (thumb
# and index finger, an AnySkin on the thumb pad) does a task, in place of the cameras and the
# glove of collect-human.yml; the recorder is the same.
#
#   dora run dataflows/collect-sim.yml         (writes out/sim-demo.mcap beside this file)
#   feelforce sim demos --task bread --count 30 --out demos/   (many, seeded)
#
# What is simulated and what is bypassed: the hand's 9 keypoints and the scene points are
# projected into both calibrated cameras with pixel noise and misses (the hand detector and the
# point tracker are bypassed: their inputs would be rendered pictures of a capsule hand);
# the glove is the simulated AnySkin (magnetometer frames with noise and drift; the force is
# ff-glove-source's baseline rule). Set FF_SIM_CAMERA_HZ to 30 to record the rendered images too.
nodes:
  - id: sim
    path: ff-sim
    inputs:
      tick: dora/timer/millis/2          # 10 ms of simulation per tick: 5x real time
    outputs: [hand_keypoints, scene_keypoints, skin, force, camera_1, camera_2]
    env:
      FF_SIM_MODE: human
      FF_SIM_TASK: bread
      FF_SIM_SEED: "1"
      FF_SIM_CAMERA_HZ: "0"
      FF_SIM_SKIN_ID: glove
      FF_SIM_CLOCK: sim                  # stamps are simulated time: the pace does not matter

  - id: recorder
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/sim-demo.mcap
      FF_RECORDER_OVERWRITE: "true"
      FF_RECORDER_CALIBRATION: sim-calibration.yml   # Foxglove: the cameras and their poses
    inputs:
      hand_keypoints: { source: sim/hand_keypoints, queue_size: 10000, queue_policy: backpressure }
      scene_keypoints: { source: sim/scene_keypoints, queue_size: 10000, queue_policy: backpressure }
      glove: { source: sim/skin, queue_size: 10000, queue_policy: backpressure }
      force: { source: sim/force, queue_size: 10000, queue_policy: backpressure }
