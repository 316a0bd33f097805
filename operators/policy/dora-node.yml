# dora-hub node manifest of ff-policy, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-policy
namespace: feelforce
description: 'the trained policy (ONNX): observations -> action chunks -> temporal aggregation -> end-effector pose and gripper command'
categories:
- ml-inference
keywords:
- policy
- feelforce
runtime: rust
entrypoint: target/release/ff-policy
build: cargo build --release --target-dir target --bin ff-policy
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  force:
    type: feelforce/msg/v1/force
    required: false
    description: the fingertip force (replaces the robot state's)
  gripper_events:
    type: feelforce/msg/v1/controller_event
    required: false
    description: 'the force controller''s events: closing holds the policy until the episode ends'
  object_points:
    type: feelforce/msg/v1/points_3d
    required: false
    description: triangulated object points (steps it with FF_POLICY_TRIGGER=object_points)
  reset:
    required: false
    description: 'any message: a new episode (any message)'
  robot_state:
    type: feelforce/msg/v1/robot_state
    required: false
    description: the robot (steps the policy with FF_POLICY_TRIGGER=robot_state)
  tick:
    required: false
    description: 'a timer or a clock (ff-sim''s `clock`; steps it with FF_POLICY_TRIGGER=tick) (a timer: `dora/timer/...` or a clock''s ticks)'
outputs:
  chunk:
    type: feelforce/msg/v1/action_chunk
    description: 'the raw prediction; metadata ff.gripper_observed: the gripper state it saw'
  ee_pose:
    type: feelforce/msg/v1/ee_pose
    description: the target pose (base frame)
  gripper_command:
    type: feelforce/msg/v1/gripper_command
    description: 'FTF: grasp with target_force; baselines: their own commands'
  step:
    type: feelforce/msg/v1/tick
    description: 'a tick answered without an action (its stamp; an action''s target answers otherwise): ff-sim''s lockstep'
env:
  FF_POLICY_BINARY_FORCE_N:
    type: float
    default: 70.0
    description: Grasp force of the binary-gripper baseline (it closes as hard as it can), newtons
  FF_POLICY_CLOSE_ABOVE:
    type: float
    default: -0.3
    description: Gripper closes when the aggregated value rises above this (paper -0.3)
  FF_POLICY_GRIPPER_SPEED_M_S:
    type: float
    default: 0.1
    description: Finger speed of gripper commands, m/s
  FF_POLICY_KEYPOINT_OFFSETS:
    type: string
    description: 'Robot keypoints as offsets in the end-effector frame, `x,y,z;x,y,z;...` metres; must be the ones the training data used (default: the authors'' 9 points)'
  FF_POLICY_MAX_FORCE:
    type: float
    default: 200.0
    description: Largest force target passed on (predictions are clamped to [0, this])
  FF_POLICY_MAX_OBSERVATION_AGE_S:
    type: float
    default: 0.5
    description: 'Do not step on a robot state older than this at the step''s time, s: the action would start from where the arm was, not where it is. The action carries the state''s stamp, so the sink can tell its age too'
  FF_POLICY_MAX_POINTS_AGE_S:
    type: float
    default: 2.0
    description: 'Do not step when an object point was last seen (valid) longer ago than this, s (an occluded point keeps its last position until then; `inf`: forever)'
  FF_POLICY_MODEL:
    type: string
    description: The exported policy (`policy.onnx` from `feelforce train`); a path, relative to the dataflow's folder
  FF_POLICY_OPEN_BELOW:
    type: float
    default: -0.5
    description: Gripper opens when the aggregated value falls below this (paper -0.5)
  FF_POLICY_OPEN_WIDTH_M:
    type: float
    default: 0.08
    description: Opening sent with `move` when the gripper opens, metres (Franka Hand 0.08)
  FF_POLICY_TEMPORAL_K:
    type: float
    default: 0.01
    description: Temporal aggregation constant k in exp(-k i) (paper 0.01)
  FF_POLICY_THREADS:
    type: int
    default: 1
    description: ONNX Runtime intra-op threads
  FF_POLICY_TRIGGER:
    type: string
    default: robot_state
    description: 'What triggers a policy step: every `robot_state`, a `tick` input (a dora timer), or every `object_points` (each new camera observation; the action carries its capture stamp)'
types:
  feelforce/msg/v1/action_chunk:
    arrow: Struct
    description: feelforce-schemas message kind `action_chunk` (the `ff.kind` metadata key)
  feelforce/msg/v1/controller_event:
    arrow: Struct
    description: feelforce-schemas message kind `controller_event` (the `ff.kind` metadata key)
  feelforce/msg/v1/ee_pose:
    arrow: Struct
    description: feelforce-schemas message kind `ee_pose` (the `ff.kind` metadata key)
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/gripper_command:
    arrow: Struct
    description: feelforce-schemas message kind `gripper_command` (the `ff.kind` metadata key)
  feelforce/msg/v1/points_3d:
    arrow: Struct
    description: feelforce-schemas message kind `points_3d` (the `ff.kind` metadata key)
  feelforce/msg/v1/robot_state:
    arrow: Struct
    description: feelforce-schemas message kind `robot_state` (the `ff.kind` metadata key)
  feelforce/msg/v1/tick:
    arrow: Struct
    description: feelforce-schemas message kind `tick` (the `ff.kind` metadata key)
