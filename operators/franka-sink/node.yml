# Contract of the ff-franka-sink node.
id: ff-franka-sink
description: >
  End-effector pose targets and gripper commands -> a Franka Panda (backend fci, through
  franka-rs: Cartesian target control at 1 kHz with jerk-limited smoothing, the Franka Hand on its
  own thread) or the simulator (backend sim: the filtered commands go out on sim_pose /
  sim_gripper, the simulator's state comes back on sim_state). Every command passes the limits
  first: workspace box (default the authors' x 0.2-0.75, y -0.4-0.4, z 0.05-0.7 m; a box outside
  the Panda's reach is refused at start), largest step per command (5 cm, 0.3 rad), non-finite
  targets refused, gripper width/speed/force clamped to the hand (0.08 m, 0.1 m/s, 70 N). A
  watchdog stops the arm when targets stop coming; the e-stop input stops arm and hand and
  refuses every later command until restart. With backend fci and no robot, the node fails
  within FF_SINK_CONNECT_TIMEOUT_S with the address it tried; a reflex or lost connection while
  running stops the node with the robot's reason.
inputs:
  pose: {type: feelforce-schemas `ee_pose`, doc: target base_from_ee (ff-policy ee_pose)}
  gripper: {type: feelforce-schemas `gripper_command`, doc: "from ff-force-controller (or ff-policy for the baselines)"}
  tick: {type: any, doc: "a timer for the watchdog, e.g. dora/timer/millis/20"}
  estop: {type: any, optional: true, doc: any message latches the e-stop}
  sim_state: {type: feelforce-schemas `robot_state`, optional: true, doc: backend sim - the simulator's state}
  sync: {type: feelforce-schemas `tick`, optional: true, doc: "ff-policy's step, passed on to the simulator after the target that came before it: as sim_pose (the target again, stamped with the step's time), or on the sync output before any target (ff-sim's lockstep)"}
outputs:
  robot_state: {type: feelforce-schemas `robot_state`, doc: "backend fci: pose, gripper width/closed at <= 30 Hz (no keypoints: ff-policy adds them from the pose)"}
  sim_pose: {type: feelforce-schemas `ee_pose`, doc: backend sim - the filtered target}
  sim_gripper: {type: feelforce-schemas `gripper_command`, doc: backend sim - the filtered gripper command}
  event: {type: feelforce-schemas `controller_event`, doc: "clamped, refused, watchdog, estop, fault (with the reason in detail)"}
  sync: {type: feelforce-schemas `tick`, doc: "the sync input passed on while there is no target yet"}
env:
  FF_SINK_BACKEND: {type: "sim | fci", default: sim}
  FF_SINK_CLOCK: {type: "host | sim", default: host, doc: "what time the watchdog and the speed limits count: the host's, or the simulator's (sim_state's stamps; sim backend, for a simulator in lockstep that may run slower than real time)", range: "sim only with FF_SINK_BACKEND=sim"}
  FF_SINK_ROBOT_IP: {type: "host or host:port", default: 172.16.0.2, range: "not empty"}
  FF_SINK_GRIPPER_IP: {type: "host, host:port or none", default: the robot's host, port 1338}
  FF_SINK_CONNECT_TIMEOUT_S: {type: float, default: 3, range: "> 0, <= 60"}
  FF_SINK_REALTIME: {type: bool, default: true, doc: "require realtime scheduling (PREEMPT_RT kernel), as Franka advises"}
  FF_SINK_WORKSPACE_MIN: {type: "x,y,z", default: "0.2,-0.4,0.05", range: "three values in the Panda's reach (x, y -0.855 to 0.855; z -0.36 to 1.19), each below FF_SINK_WORKSPACE_MAX's"}
  FF_SINK_WORKSPACE_MAX: {type: "x,y,z", default: "0.75,0.4,0.7", range: "three values in the Panda's reach, each above FF_SINK_WORKSPACE_MIN's"}
  FF_SINK_MAX_STEP_M: {type: float, default: 0.05, range: "> 0, <= 0.2"}
  FF_SINK_MAX_STEP_RAD: {type: float, default: 0.3, range: "> 0, <= 1"}
  FF_SINK_MAX_SPEED_M_S: {type: float, default: 1.0, doc: "speed over time: a step is at most this times the time since the last command (a flood is slow)", range: "> 0, <= 1"}
  FF_SINK_MAX_SPEED_RAD_S: {type: float, default: 2.5, doc: "rotational speed over time", range: "> 0, <= 2.5"}
  FF_SINK_MAX_COMMAND_AGE_S: {type: float, default: 0.5, doc: "refuse targets and gripper commands (not stops) stamped further than this from the sink's clock", range: "> 0, <= 10"}
  FF_SINK_WATCHDOG_S: {type: float, default: 0.5, range: "> 0, <= 5"}
  FF_SINK_MAX_WIDTH_M: {type: float, default: 0.08, range: "> 0, <= 0.08"}
  FF_SINK_MAX_GRIPPER_SPEED_M_S: {type: float, default: 0.1, range: "> 0, <= 0.1"}
  FF_SINK_MAX_FORCE_N: {type: float, default: 70, range: "> 0, <= 70"}
  FF_SINK_MAX_VELOCITY_M_S: {type: float, default: 0.3, doc: "Cartesian speed of the 1 kHz interpolation", range: "> 0, <= 1"}
