# Collection of one synthetic human demonstration: the simulator's scripted human hand (thumb
# and index finger, an AnySkin on the thumb pad) does a task, in place of the person of
# collect-human.yml; the glove's source and the recorder are the same.
#
#   dora run dataflows/collect-sim.yml         (writes out/sim-demo.mcap beside this file)
#   feelforce sim demos --task bread --count 30 --out demos/   (many, seeded)
#
# The glove goes the real way: the simulator writes the glove skin's magnetometer frames into a
# pseudo-terminal as an AnySkin board does (FF_SIM_GLOVE_PORT), and ff-glove-source reads it
# through the serial API (framing, plausibility, the baseline of the first 5 frames) and turns
# the sensor norm into newtons with the glove's own force calibration (sim-glove-force.yml,
# `feelforce sim force-calibration --sensor glove`). The glove's skin is its own sensor model,
# not the robot fingertip's (other gain, saturation, shear response, offsets, noise and drift).
# A device source stamps frames on arrival with the host clock, so the demonstration runs in
# real time (10 ms ticks) and every stamp is the host's.
#
# Still bypassed: the hand's 9 keypoints and the scene points are projected into both
# calibrated cameras with pixel noise and misses (the hand detector and the point tracker are
# not run). Set FF_SIM_CAMERA_HZ to 30 to record the rendered images too.
nodes:
  - id: sim
    path: ff-sim
    inputs:
      tick: dora/timer/millis/10         # 10 ms of simulation per tick: real time
    outputs: [hand_keypoints, scene_keypoints, skin, force, camera_1, camera_2]
    env:
      FF_SIM_MODE: human
      FF_SIM_TASK: bread
      FF_SIM_SEED: "1"
      FF_SIM_CAMERA_HZ: "0"
      FF_SIM_CLOCK: host                 # the glove's stamps are the host's: so are these
      FF_SIM_GLOVE_PORT: out/sim-glove   # the glove's board (a pty), read by glove below

  - id: glove
    path: ff-glove-source
    env:
      FF_GLOVE_PORT: out/sim-glove
      FF_GLOVE_SENSOR: glove
      FF_GLOVE_CALIBRATION: sim-glove-force.yml
      FF_GLOVE_OPEN_TIMEOUT_S: "30"
      FF_GLOVE_END_AFTER_DISCONNECT_S: "1"   # the demonstration is over when the board goes
    outputs: [raw, force]

  - id: recorder
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/sim-demo.mcap
      FF_RECORDER_OVERWRITE: "true"
      FF_RECORDER_CALIBRATION: sim-calibration.yml   # Foxglove: the cameras and their poses
    inputs:
      hand_keypoints: { source: sim/hand_keypoints, queue_size: 10000, queue_policy: backpressure }
      scene_keypoints: { source: sim/scene_keypoints, queue_size: 10000, queue_policy: backpressure }
      glove: { source: glove/raw, queue_size: 10000, queue_policy: backpressure }
      force: { source: glove/force, queue_size: 10000, queue_policy: backpressure }
