# dora-hub node manifest of ff-sim, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-sim
namespace: feelforce
description: 'the MuJoCo simulator as a robot and its sensors (or the synthetic human demonstrator): targets in, robot state, cameras, fingertip AnySkin and scene points out'
categories:
- simulator
- robot
keywords:
- sim
- feelforce
runtime: rust
entrypoint: target/release/ff-sim
build: cargo build --release --target-dir target --bin ff-sim
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  gripper:
    type: feelforce/msg/v1/gripper_command
    required: false
    description: gripper commands (ff-franka-sink's sim_gripper)
  pose:
    type: feelforce/msg/v1/ee_pose
    required: false
    description: limited end-effector targets (ff-franka-sink's sim_pose)
  sync:
    type: feelforce/msg/v1/tick
    required: false
    description: 'lockstep: the tick that sent a `clock` tick is simulated when this answer (ff-policy''s step) comes'
  tick:
    required: false
    description: 'one physics tick (FF_SIM_TICK_S) each (a timer: `dora/timer/...` or a clock''s ticks)'
outputs:
  camera_1:
    type: feelforce/msg/v1/image
    description: bgr8 images at FF_SIM_CAMERA_HZ
  camera_2:
    type: feelforce/msg/v1/image
    description: bgr8 images at FF_SIM_CAMERA_HZ
  clock:
    type: feelforce/msg/v1/tick
    description: simulated time at FF_SIM_CLOCK_HZ (a policy's tick), before the next tick's step
  force:
    type: feelforce/msg/v1/force
    description: its force
  hand_keypoints:
    type: feelforce/msg/v1/keypoints_2d
    description: the human hand's keypoints in both cameras (human mode)
  robot_state:
    type: feelforce/msg/v1/robot_state
    description: 'the Panda: TCP in the base frame, opening, fingertip force'
  scene_keypoints:
    type: feelforce/msg/v1/keypoints_2d
    description: the task's object points in both cameras (with a task)
  skin:
    type: feelforce/msg/v1/anyskin_frame
    description: the fingertip (or glove) AnySkin's raw frames
env:
  FF_PANDA_ASSETS:
    type: string
    description: The Panda model folder (.env.sh sets it; a YAML value wins); a path, relative to the dataflow's folder
  FF_SIM_CAMERA_HZ:
    type: float
    default: 30.0
    description: 'Camera image rate, Hz (0: no images)'
  FF_SIM_CLOCK:
    type: string
    default: host
    description: 'What the stamps count: host (monotonic clock) or sim (start + simulated time); one of: host, sim'
  FF_SIM_CLOCK_HZ:
    type: float
    default: 10.0
    description: 'Rate of the `clock` output in simulated time, Hz: the policy''s ticks (0: none)'
  FF_SIM_DISTURBANCE:
    type: string
    description: 'A disturbance by a person''s hand (needs a task): hold (3 N down for a second once the gripper starts closing), press (4 N down for a second, 0.5 s after the lift) or reorient (the object turned 25 degrees before the start)'
  FF_SIM_DURATION_S:
    type: float
    default: 0.0
    description: 'End the node after this many simulated seconds (0: run until stopped)'
  FF_SIM_GLOVE_PORT:
    type: string
    description: 'Human mode: publish a pseudo-terminal at this path and write the glove''s frames into it as an AnySkin board does (binary frames), for ff-glove-source to read; a path, relative to the dataflow''s folder'
  FF_SIM_GLOVE_READER_TIMEOUT_S:
    type: float
    default: 30.0
    description: How long the first tick waits for a reader of FF_SIM_GLOVE_PORT, s
  FF_SIM_HUMAN_HAND:
    type: string
    default: mpl
    description: 'Human mode: how the cameras see the human hand: mpl (the MPL hand, posed at every step on the physical thumb and index, what a hand detector trained on people finds) or capsules (the physical fingers drawn as they are). The physics and the glove are the same either way; the projected hand keypoints are the drawn hand''s; one of: mpl, capsules'
  FF_SIM_HUMAN_HAND_TILT_DEG:
    type: float
    default: -45.0
    description: 'Human mode, the MPL hand: its turn about the pinch axis (the tips'' line), degrees; the wrist toward the cameras'' side (positive) or the robot (negative). The default, -45 (the palm turned up toward the cameras), was chosen by measuring the detector on one rendered bread demo at -60, -45, -30 and 45 (README, issue #21)'
  FF_SIM_KEYPOINT_DROPOUT:
    type: float
    default: 0.02
    description: Chance per camera and frame that the hand is missed (as a detector misses)
  FF_SIM_KEYPOINT_HZ:
    type: float
    default: 30.0
    description: Rate of the projected keypoints, Hz
  FF_SIM_KEYPOINT_NOISE_PX:
    type: float
    default: 1.0
    description: Pixel noise of the projected keypoints (standard deviation)
  FF_SIM_LOCKSTEP_RESEND_S:
    type: float
    default: 1.0
    description: 'Lockstep: a clock tick not answered for this long (host seconds, counted at timer ticks) is sent again: an answer lost on the way or a policy restarted by dora''s `restart_policy` does not stall the simulator for good (0: never)'
  FF_SIM_MODE:
    type: string
    default: robot
    description: 'Who acts: robot or human; one of: robot, human'
  FF_SIM_OUTCOME_FILE:
    type: string
    description: Where to write the task's outcome at the end (JSON), if set; a path, relative to the dataflow's folder
  FF_SIM_RENDER_MESH_RATIO:
    type: float
    default: 0.1
    description: 'Share of the robot meshes'' triangles the cameras draw (1: the model''s own meshes; docs/performance.md, "Simulator")'
  FF_SIM_SEED:
    type: int
    default: 1
    description: Seed of the sensor noise, the task layout and the demonstrator
  FF_SIM_SKIN_CALIBRATION:
    type: string
    description: 'Force calibration of the simulated skin (`feelforce sim force-calibration`, YAML as `feelforce force-calibration` writes): the `force` output and the robot state''s force in N; unset: raw norm units; a path, relative to the dataflow''s folder'
  FF_SIM_SKIN_DRIFT:
    type: float
    description: 'Baseline drift, raw units per second (default: the model''s)'
  FF_SIM_SKIN_GAIN:
    type: float
    description: 'Raw magnetometer units per newton on the pad at small forces (default: the model''s)'
  FF_SIM_SKIN_ID:
    type: string
    description: 'Sensor id of the simulated AnySkin (default: robot_finger for the robot, glove for the human)'
  FF_SIM_SKIN_MODEL:
    type: string
    description: 'Which sensor''s model: robot_finger (the Franka fingertip''s skin) or glove (the thumb''s); default: the one of the mode. The two differ in gain, saturation, shear, offsets, noise and drift (feelforce-sim''s `skin`); one of: robot_finger, glove'
  FF_SIM_SKIN_NOISE:
    type: float
    description: 'Noise of each magnetometer axis, raw units (standard deviation; default: the model''s)'
  FF_SIM_SKIN_SATURATION_N:
    type: float
    description: 'Force at which the pad reads half of its small-force gain times the force, N (default: the model''s)'
  FF_SIM_SKIN_SHEAR_GAIN:
    type: float
    description: 'Raw units per newton of shear on the pad (default: the model''s)'
  FF_SIM_TASK:
    type: string
    description: 'Task scene (bread, cups, egg, chips, cap); unset: a cube on the table'
  FF_SIM_TICK_S:
    type: float
    default: 0.01
    description: Simulated seconds per `tick` input
  FF_SIM_TOOL_OFFSET_M:
    type: string
    default: 0,0,-0.127
    description: 'Where the end effector that `pose` commands and `robot_state` reports sits, in the TCP''s frame (the point between the fingertip pads), "x,y,z" metres. The default is the authors'' (0.127 m behind the pads along the hand''s axis), the retargeter''s default (`FF_RETARGET_TOOL_OFFSET_M`, the same vector): datasets of `preprocess.yml` drive the simulated Panda as they would the real one'
  FF_SIM_TRACE_FILE:
    type: string
    description: 'Where to write the physics of every tick at the end (CSV: t_s, fingertip force, finger force on the object, opening, TCP height, TCP turn), if set; a path, relative to the dataflow''s folder'
types:
  feelforce/msg/v1/anyskin_frame:
    arrow: Struct
    description: feelforce-schemas message kind `anyskin_frame` (the `ff.kind` metadata key)
  feelforce/msg/v1/ee_pose:
    arrow: Struct
    description: feelforce-schemas message kind `ee_pose` (the `ff.kind` metadata key)
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/gripper_command:
    arrow: Struct
    description: feelforce-schemas message kind `gripper_command` (the `ff.kind` metadata key)
  feelforce/msg/v1/image:
    arrow: Struct
    description: feelforce-schemas message kind `image` (the `ff.kind` metadata key)
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
  feelforce/msg/v1/robot_state:
    arrow: Struct
    description: feelforce-schemas message kind `robot_state` (the `ff.kind` metadata key)
  feelforce/msg/v1/tick:
    arrow: Struct
    description: feelforce-schemas message kind `tick` (the `ff.kind` metadata key)
