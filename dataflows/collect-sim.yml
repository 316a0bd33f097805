# Collection of one synthetic human demonstration: the simulator's scripted person does a task,
# in place of the person of collect-human.yml; the glove's source and the recorder are the same.
#
#   dora run dataflows/collect-sim.yml         (writes out/sim-demo.mcap beside this file)
#   feelforce sim demos --task bread --count 30 --rendered --out demos/   (many, seeded)
#
# The cameras see the MPL hand (MyoSuite's MPL model, skin coloured; FF_SIM_HUMAN_HAND), posed
# at every physics step on the physical thumb and index that grasp (two capsule fingers on
# slides, an AnySkin on the thumb pad), and render both calibrated cameras at 30 Hz (bgr8, as
# ff-camera-source): what dataflows/preprocess.yml's hand detector and point tracker take.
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
# hand_keypoints and scene_keypoints are the drawn hand's landmarks and the objects' points
# projected into both cameras: the truth perception is measured against (`feelforce sim
# perception`), and the input of the oracle-perception ablation (dataflows/preprocess-sim.yml;
# `feelforce sim demos` without --rendered sets FF_SIM_CAMERA_HZ to 0 and keeps the projection's
# 1 px noise and 2% misses).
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
      FF_SIM_CAMERA_HZ: "30"             # both cameras, rendered
      FF_SIM_KEYPOINT_NOISE_PX: "0"      # the projected points: the truth
      FF_SIM_KEYPOINT_DROPOUT: "0"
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
      camera_1: { source: sim/camera_1, queue_size: 64, queue_policy: backpressure }
      camera_2: { source: sim/camera_2, queue_size: 64, queue_policy: backpressure }
