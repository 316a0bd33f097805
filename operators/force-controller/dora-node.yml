# dora-hub node manifest of ff-force-controller, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-force-controller
namespace: feelforce
description: closes the gripper until the fingertip AnySkin reads the policy's predicted force, within hard limits; passes every other gripper command on
categories:
- robot
- actuator
keywords:
- force
- controller
- feelforce
runtime: rust
entrypoint: target/release/ff-force-controller
build: cargo build --release --target-dir target --bin ff-force-controller
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  force:
    type: feelforce/msg/v1/force
    required: false
    description: the fingertip force (the controller's clock)
  policy:
    type: feelforce/msg/v1/gripper_command
    required: false
    description: the policy's gripper decisions
outputs:
  events:
    type: feelforce/msg/v1/controller_event
    description: closing, converged, timeout, iteration_cap, ceiling, saturated, opened, trace
  gripper:
    type: feelforce/msg/v1/gripper_command
    description: commands to the gripper (through the arm sink)
env:
  FF_FORCE_BACKOFF:
    type: float
    default: 0.05
    description: Closure removed at the ceiling
  FF_FORCE_CEILING:
    type: float
    default: 250.0
    description: 'Hard force ceiling: steps keep the predicted force below it; a reading above it stops closing and backs off'
  FF_FORCE_EPS:
    type: float
    default: 5.0
    description: Converged within this many force units (paper 5)
  FF_FORCE_KD:
    type: float
    default: 0.0
    description: 'Derivative gain, command per (force unit / s) (the authors'' code: 0)'
  FF_FORCE_KP:
    type: float
    default: 0.001
    description: 'Proportional gain in the authors'' units: gripper command (-1 open .. +1 closed) per force unit (paper 0.001; the closure 0-1 moves by half of it)'
  FF_FORCE_MAX_ITERATIONS:
    type: int
    default: 300
    description: Iterations per closing episode
  FF_FORCE_MAX_STEP:
    type: float
    default: 0.02
    description: Largest closure change per iteration (rate limit)
  FF_FORCE_MAX_STIFFNESS:
    type: float
    default: 15000.0
    description: 'The stiffest contact expected, force units per unit of closure (the whole stroke): bounds the closing step before contact, and is assumed until the object''s stiffness is measured'
  FF_FORCE_MAX_WIDTH_M:
    type: float
    default: 0.08
    description: Fully open width, metres (Franka Hand 0.08)
  FF_FORCE_SETTLE_SAMPLES:
    type: int
    default: 10
    description: Force samples per iteration (the later half is averaged)
  FF_FORCE_SPEED_M_S:
    type: float
    default: 0.05
    description: Finger speed of the commands, m/s
  FF_FORCE_STALE_S:
    type: float
    default: 0.2
    description: While closing, hold the gripper where it is when no force sample came for this long, s (the runner's clock; a dead or unplugged sensor must not leave it closing)
  FF_FORCE_TIMEOUT_S:
    type: float
    default: 8.0
    description: Seconds per closing episode
  FF_FORCE_TRACE:
    type: bool
    default: false
    description: Emit a `trace` event per iteration
types:
  feelforce/msg/v1/controller_event:
    arrow: Struct
    description: feelforce-schemas message kind `controller_event` (the `ff.kind` metadata key)
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/gripper_command:
    arrow: Struct
    description: feelforce-schemas message kind `gripper_command` (the `ff.kind` metadata key)
