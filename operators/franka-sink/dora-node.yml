# dora-hub node manifest of ff-franka-sink, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-franka-sink
namespace: feelforce
description: end-effector targets and gripper commands -> a Franka Panda (FCI) or the simulator, behind the safety limits
categories:
- actuator
- robot
keywords:
- franka
- sink
- feelforce
runtime: rust
entrypoint: target/release/ff-franka-sink
build: cargo build --release --target-dir target --bin ff-franka-sink
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  estop:
    required: false
    description: any message latches the e-stop (any message)
  gripper:
    type: feelforce/msg/v1/gripper_command
    required: false
    description: gripper commands
  pose:
    type: feelforce/msg/v1/ee_pose
    required: false
    description: end-effector targets (base frame)
  sim_state:
    type: feelforce/msg/v1/robot_state
    required: false
    description: the simulator's robot state (sim backend)
  sync:
    type: feelforce/msg/v1/tick
    required: false
    description: 'ff-policy''s step: passed on to the simulator after the target before it (on sim_pose, or on sync before any target)'
  tick:
    required: false
    description: 'a timer for the watchdog (optional) (a timer: `dora/timer/...` or a clock''s ticks)'
outputs:
  event:
    type: feelforce/msg/v1/controller_event
    description: clamped, refused, watchdog, estop, fault
  robot_state:
    type: feelforce/msg/v1/robot_state
    description: the robot (fci backend)
  sim_gripper:
    type: feelforce/msg/v1/gripper_command
    description: limited gripper commands to the simulator
  sim_pose:
    type: feelforce/msg/v1/ee_pose
    description: limited targets to the simulator (sim backend)
  sync:
    type: feelforce/msg/v1/tick
    description: 'the `sync` input passed on while there is no target yet: ff-sim''s lockstep'
env:
  FF_SINK_BACKEND:
    type: string
    default: sim
    description: 'Backend; one of: sim, fci'
  FF_SINK_CLOCK:
    type: string
    default: host
    description: 'What time counts for the watchdog and the speed limits: host, or sim (the stamps of `sim_state`, sim backend only); one of: host, sim'
  FF_SINK_CONNECT_TIMEOUT_S:
    type: float
    default: 3.0
    description: Seconds to wait for the robot to answer before giving up
  FF_SINK_GRIPPER_IP:
    type: string
    description: 'Gripper address (Franka Hand), `host` or `host:port`; default: the robot''s host; `none`: no hand'
  FF_SINK_MAX_COMMAND_AGE_S:
    type: float
    default: 0.5
    description: 'Refuse a command whose stamp is more than this older (or newer) than the sink''s clock, s: a queued or delayed target is not applied late'
  FF_SINK_MAX_FORCE_N:
    type: float
    default: 70.0
    description: 'Largest grasp force, N (Franka Hand: 70 continuous)'
  FF_SINK_MAX_GRIPPER_SPEED_M_S:
    type: float
    default: 0.1
    description: 'Largest finger speed, m/s (Franka Hand: 0.1)'
  FF_SINK_MAX_SPEED_M_S:
    type: float
    default: 1.0
    description: 'Largest speed over time, m/s: a target moves the arm at most this times the time since the last one (and at most FF_SINK_MAX_STEP_M), so a flood of targets is slow'
  FF_SINK_MAX_SPEED_RAD_S:
    type: float
    default: 2.5
    description: Largest rotational speed over time, rad/s
  FF_SINK_MAX_STEP_M:
    type: float
    default: 0.05
    description: Largest translation per command, m
  FF_SINK_MAX_STEP_RAD:
    type: float
    default: 0.3
    description: Largest rotation per command, rad
  FF_SINK_MAX_VELOCITY_M_S:
    type: float
    default: 0.3
    description: Cartesian speed limit of the 1 kHz interpolation, m/s (FCI backend)
  FF_SINK_MAX_WIDTH_M:
    type: float
    default: 0.08
    description: 'Largest gripper opening, m (Franka Hand: 0.08)'
  FF_SINK_REALTIME:
    type: bool
    default: true
    description: Require realtime scheduling (FCI backend; needs a PREEMPT_RT kernel, as Franka advises)
  FF_SINK_ROBOT_IP:
    type: string
    default: 172.16.0.2
    description: Robot address (FCI), `host` or `host:port`
  FF_SINK_WATCHDOG_S:
    type: float
    default: 0.5
    description: Stop the arm when no target came for this long, s
  FF_SINK_WORKSPACE_MAX:
    type: string
    default: 0.75,0.4,0.7
    description: Workspace box, upper corner x,y,z
  FF_SINK_WORKSPACE_MIN:
    type: string
    default: 0.2,-0.4,0.05
    description: Workspace box, lower corner x,y,z (m, base frame)
types:
  feelforce/msg/v1/controller_event:
    arrow: Struct
    description: feelforce-schemas message kind `controller_event` (the `ff.kind` metadata key)
  feelforce/msg/v1/ee_pose:
    arrow: Struct
    description: feelforce-schemas message kind `ee_pose` (the `ff.kind` metadata key)
  feelforce/msg/v1/gripper_command:
    arrow: Struct
    description: feelforce-schemas message kind `gripper_command` (the `ff.kind` metadata key)
  feelforce/msg/v1/robot_state:
    arrow: Struct
    description: feelforce-schemas message kind `robot_state` (the `ff.kind` metadata key)
  feelforce/msg/v1/tick:
    arrow: Struct
    description: feelforce-schemas message kind `tick` (the `ff.kind` metadata key)
