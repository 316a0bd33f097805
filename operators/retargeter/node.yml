# Contract of the ff-retargeter node.
id: ff-retargeter
description: Triangulated hand keypoints + force -> robot state (end-effector pose, gripper, robot keypoints, force).
inputs:
  hand: {type: "feelforce-schemas `points_3d`, point_set mediapipe21 or ftf9, metres in base"}
  force: {type: "feelforce-schemas `force` (raw_norm or N)"}
outputs:
  state:
    type: feelforce-schemas `robot_state`
    note: >
      position = midpoint of index and thumb tips (+ tool offset in the ee frame); orientation =
      Kabsch(frame-0 hand -> frame-t hand) * R_0 (rotvec [pi, 0, 0]); gripper closed below
      FF_RETARGET_CLOSE_M; keypoints = base_from_ee * offsets; force aggregated by stamp.
      A hand frame waits for a force sample at or after its stamp; frames that cannot be
      retargeted are skipped with a warning.
env:
  FF_RETARGET_GRIPPER_POINT: {type: "midpoint | closest-pair", default: midpoint, doc: paper midpoint; closest-pair is the authors' code}
  FF_RETARGET_CLOSE_M: {type: float, default: 0.07, doc: paper 7 cm; authors' code 9 cm, range: "> 0, <= 1"}
  FF_RETARGET_WIDTH_CLOSED_M: {type: float, default: 0, doc: "tip distance read as a closed gripper (the authors rescale the human's distance onto the gripper's range; 0 with the default open value: the distance as it is)", range: "0 to 1"}
  FF_RETARGET_WIDTH_OPEN_M: {type: float, default: 0.08, doc: "tip distance read as the gripper fully open (0.08 m)", range: "> FF_RETARGET_WIDTH_CLOSED_M, <= 1"}
  FF_RETARGET_TOOL_OFFSET_M: {type: "x,y,z", default: "0,0,-0.127", doc: authors' code tool shift, range: "three finite numbers"}
  FF_RETARGET_KEYPOINTS_M: {type: "x,y,z;...", default: "authors' 9 points, wrist first", range: "finite x,y,z triples"}
  FF_RETARGET_FORCE_AGG: {type: "mean | nearest", default: mean, doc: paper averages; the code takes the nearest}
  FF_RETARGET_FORCE_MAX_GAP_MS: {type: float, default: 100, range: "0 to 60000"}
