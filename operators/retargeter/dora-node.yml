# dora-hub node manifest of ff-retargeter, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-retargeter
namespace: feelforce
description: triangulated hand keypoints + fingertip force -> robot states (end-effector pose, keypoints, gripper state, force)
categories:
- transform
keywords:
- retargeter
- feelforce
runtime: rust
entrypoint: target/release/ff-retargeter
build: cargo build --release --target-dir target --bin ff-retargeter
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  force:
    type: feelforce/msg/v1/force
    required: false
    description: the glove's force, aligned by capture stamp
  hand:
    type: feelforce/msg/v1/points_3d
    required: false
    description: triangulated hand keypoints (mediapipe21 or ftf9)
outputs:
  state:
    type: feelforce/msg/v1/robot_state
    description: one robot state per retargeted hand frame
env:
  FF_RETARGET_CLOSE_M:
    type: float
    default: 0.07
    description: Closed below this index-thumb distance in metres (paper 0.07, authors' code 0.09)
  FF_RETARGET_FORCE_AGG:
    type: string
    default: mean
    description: 'Force aggregation; one of: mean, nearest'
  FF_RETARGET_FORCE_MAX_GAP_MS:
    type: float
    default: 100.0
    description: Largest gap between a hand frame and a usable force sample, milliseconds
  FF_RETARGET_GRIPPER_POINT:
    type: string
    default: midpoint
    description: 'Gripper position rule; one of: midpoint, closest-pair'
  FF_RETARGET_KEYPOINTS_M:
    type: string
    description: 'Robot keypoint offsets in the end-effector frame, "x,y,z;x,y,z;..." (default: the authors'' 9 points, wrist first)'
  FF_RETARGET_TOOL_OFFSET_M:
    type: string
    default: 0,0,-0.127
    description: Gripper point -> end-effector origin in the end-effector frame, "x,y,z" metres
  FF_RETARGET_WIDTH_CLOSED_M:
    type: float
    default: 0.0
    description: 'Index-thumb tip distance read as a closed gripper, metres (the authors'' rescaling of the human''s distance onto the gripper''s range; 0: the distance as it is)'
  FF_RETARGET_WIDTH_OPEN_M:
    type: float
    default: 0.08
    description: Tip distance read as the gripper fully open (0.08 m), metres
types:
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/points_3d:
    arrow: Struct
    description: feelforce-schemas message kind `points_3d` (the `ff.kind` metadata key)
  feelforce/msg/v1/robot_state:
    arrow: Struct
    description: feelforce-schemas message kind `robot_state` (the `ff.kind` metadata key)
