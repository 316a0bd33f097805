# Contract of the ff-policy node.
id: ff-policy
description: >
  Runs an exported FTF policy (policy.onnx from `feelforce train`) through ONNX Runtime. Keeps the
  last H observations (robot keypoints, object points, gripper, force; the first one repeated
  until H arrive), predicts an action chunk of C steps, blends every chunk that covers the current
  step with weights exp(-k i) (i = 0 the oldest), fits the end-effector pose to the blended robot
  keypoints, and turns the gripper channel into a command: ftf -> grasp with the predicted force
  as `target_force` (feed it to ff-force-controller's `policy` input), binary_gripper -> grasp
  with a fixed force in newtons,
  continuous_gripper -> move to the predicted opening. Binary decisions use the hysteresis
  (close above -0.3, open below -0.5). A malformed or wrong-sized observation is logged and
  skipped; NaN inputs never reach the model. Its gripper observation is the grasp it last
  commanded (as in the training data; a force controller squeezes with `move` commands, so a
  robot's own report says open). While the force controller closes (a `closing` event on
  `gripper_events`) it does not step, so the arm holds its pose, as in the authors' loop.
inputs:
  robot_state: {type: feelforce-schemas `robot_state`, doc: "keypoints (same count and offsets as the training data; a state without keypoints, as franka-sink sends, gets them from its pose and FF_POLICY_KEYPOINT_OFFSETS), gripper state/width, force; steps the policy when FF_POLICY_TRIGGER=robot_state"}
  object_points: {type: feelforce-schemas `points_3d`, doc: "scene points (triangulated tracks), required when the model has object points; invalid points keep their last valid position"}
  force: {type: feelforce-schemas `force`, optional: true, doc: the fingertip AnySkin; replaces robot_state.force}
  gripper_events: {type: feelforce-schemas `controller_event`, optional: true, doc: "ff-force-controller's events: closing holds the policy until converged, timeout, iteration_cap, ceiling, saturated or opened"}
  tick: {type: timer, optional: true, doc: "a dora timer (dora/timer/millis/100 = 10 Hz) or a clock's `tick` messages (ff-sim's clock: the step at the clock's stamp); steps the policy when FF_POLICY_TRIGGER=tick; each tick is answered once, by the action or on step"}
  reset: {type: any, optional: true, doc: new episode - clears history, votes and hysteresis}
outputs:
  ee_pose: {type: feelforce-schemas `ee_pose`, doc: "target pose base_from_ee (to franka-sink, which applies the safety limits), stamped with the robot state it started from; metadata ff.answers_ns: the clock tick it answers"}
  gripper_command: {type: feelforce-schemas `gripper_command`, doc: "ftf: grasp with target_force (sensor units, for ff-force-controller); baselines: grasp with force_n in N, or move to an opening"}
  chunk: {type: feelforce-schemas `action_chunk`, doc: "the raw prediction of this step (step, then point, then xyz); metadata ff.gripper_observed: the gripper observation the step used (+1 closed, -1 open; the opening for the continuous baseline)"}
  step: {type: feelforce-schemas `tick`, doc: "a tick answered without an action (no observation yet, holding), with the tick's stamp; an action's ee_pose answers it otherwise (ff-sim's lockstep, through ff-franka-sink)"}
env:
  FF_POLICY_MODEL: {type: path, required: true}
  FF_POLICY_THREADS: {type: int, default: 1, range: "0 (ONNX Runtime chooses) to 64"}
  FF_POLICY_TEMPORAL_K: {type: float, default: 0.01, doc: paper, range: ">= 0"}
  FF_POLICY_CLOSE_ABOVE: {type: float, default: -0.3, doc: paper, range: "-1 to 1"}
  FF_POLICY_OPEN_BELOW: {type: float, default: -0.5, doc: paper, range: "-1 to FF_POLICY_CLOSE_ABOVE"}
  FF_POLICY_OPEN_WIDTH_M: {type: float, default: 0.08, range: "> 0, <= 1"}
  FF_POLICY_GRIPPER_SPEED_M_S: {type: float, default: 0.1, range: "> 0, <= 1"}
  FF_POLICY_MAX_FORCE: {type: float, default: 200, doc: "predicted force targets are clamped to [0, this]", range: "> 0"}
  FF_POLICY_BINARY_FORCE_N: {type: float, default: 70, doc: grasp force of the binary-gripper baseline, range: ">= 0"}
  FF_POLICY_KEYPOINT_OFFSETS: {type: "x,y,z;x,y,z;...", default: "the authors' 9 points", doc: must match the training data, range: "finite x,y,z triples"}
  FF_POLICY_TRIGGER: {type: "robot_state | tick | object_points", default: robot_state}
  FF_POLICY_MAX_OBSERVATION_AGE_S: {type: float, default: 0.5, doc: "no step on a robot state older than this at the step's time (actions carry the state's stamp)", range: "> 0, <= 1000000, or inf"}
  FF_POLICY_MAX_POINTS_AGE_S: {type: float, default: 2, doc: "no step when an object point was last seen valid longer ago (inf: never)", range: "> 0, <= 1000000, or inf"}
  ORT_DYLIB_PATH: {type: path, doc: libonnxruntime.so (written to .env.sh by scripts/setup.sh)}
