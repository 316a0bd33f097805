# Contract of the ff-force-controller node (and its test companion ff-gripper-model).
id: ff-force-controller
description: >
  The paper's force-feedback gripper control with limits: on a grasp decision, close until the
  fingertip force is within eps of the predicted force (the paper's g <- g + kp (F_hat - F) on
  the authors' command g in -1 open .. +1 closed, i.e. the closure 0-1 moves by kp / 2 per force
  unit), averaging settle samples per iteration; in contact, steps sized by the stiffness fitted
  from its own steps and readings so the predicted force stays inside the target's band and below
  the ceiling; at most max_step per iteration, ending an episode at the iteration cap or the
  timeout (closure held), and backing off when a reading passes the hard force ceiling; once
  converged it keeps regulating (a step toward the target for each settled window outside the
  band; contact lost starts a new episode). Only
  FTF's decisions are its own (grasp with `target_force`); every other command (FTF's open
  move, a baseline's grasp in newtons, a continuous opening) goes to `gripper` unchanged and
  ends a closing episode.
inputs:
  policy: {type: feelforce-schemas `gripper_command`, doc: "grasp with target_force = close until the fingertip reads it (unit of the force stream); anything else passes on unchanged"}
  force: {type: feelforce-schemas `force`, doc: the fingertip AnySkin (glove-source with FF_GLOVE_SENSOR robot_finger)}
outputs:
  gripper: {type: feelforce-schemas `gripper_command`, doc: "move to width_m = (1 - g) * FF_FORCE_MAX_WIDTH_M"}
  events: {type: feelforce-schemas `controller_event`, doc: "closing (an episode starts: wire to ff-policy's gripper_events so the arm holds), converged, timeout, iteration_cap, ceiling, saturated (once), opened; trace per iteration with FF_FORCE_TRACE"}
env:
  FF_FORCE_KP: {type: float, default: 0.001, doc: "paper, in its units: command (-1 open .. +1 closed) per force unit", range: "> 0"}
  FF_FORCE_KD: {type: float, default: 0, doc: "paper calls it PD; the authors' code is P only", range: ">= 0"}
  FF_FORCE_EPS: {type: float, default: 5, doc: paper, sensor units, range: "> 0"}
  FF_FORCE_CEILING: {type: float, default: 250, range: "> 3 x FF_FORCE_EPS"}
  FF_FORCE_BACKOFF: {type: float, default: 0.05, range: "0 to 1"}
  FF_FORCE_MAX_STEP: {type: float, default: 0.02, range: "> 0, <= 1"}
  FF_FORCE_SETTLE_SAMPLES: {type: int, default: 10, doc: "the authors' code averages 200 readings per iteration", range: "1 to 10000"}
  FF_FORCE_MAX_ITERATIONS: {type: int, default: 300, range: "1 to 1000000"}
  FF_FORCE_TIMEOUT_S: {type: float, default: 8, range: "> 0, <= 1000000"}
  FF_FORCE_MAX_STIFFNESS: {type: float, default: 15000, doc: "stiffest contact expected, force units per unit of closure: bounds the step before contact", range: "> 0"}
  FF_FORCE_MAX_WIDTH_M: {type: float, default: 0.08, range: "> 0, <= 1"}
  FF_FORCE_SPEED_M_S: {type: float, default: 0.05, range: "> 0, <= 1"}
  FF_FORCE_TRACE: {type: bool, default: false}
  FF_FORCE_STALE_S: {type: float, default: 0.2, doc: "while closing, hold the gripper (stop + fault event) when no force sample came for this long (the runner's clock)", range: "> 0, <= 1000000"}
gripper_model:
  id: ff-gripper-model
  description: A gripper squeezing a spring-like object; sends one grasp, then the fingertip force at 200 Hz; opens and ends after FF_MODEL_SECONDS.
  env: {FF_MODEL_TARGET: 80, FF_MODEL_STIFFNESS: 8000, FF_MODEL_OBJECT_WIDTH_M: 0.05, FF_MODEL_NOISE: 1, FF_MODEL_HZ: 200, FF_MODEL_SECONDS: 4}
