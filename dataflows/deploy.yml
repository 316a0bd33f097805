# Deployment on a real Franka Panda: cameras -> scene points -> policy -> force controller + arm.
# Edit the devices, the robot address, the calibration, the annotation and the policy below for
# your rig, then from the repository root after `. ./.env.sh`:
#
#   dora up && dora start dataflows/deploy.yml --name deploy --attach
#   dora stop --name deploy           # the sink stops the arm when its inputs end
#
# camera_1, camera_2 (camera-source) --image--> tracker (point-tracker) --points-->
#     triangulator --object points--> policy <-- robot_state -- arm (franka-sink, FCI)
# finger (glove-source: the AnySkin on the robot fingertip) --force--> policy, force_controller
# policy --ee_pose--> arm (workspace box, step limit, watchdog, e-stop)
# policy --gripper_command (grasp with the predicted force)--> force_controller --gripper--> arm
#
# Without a robot, `dora run dataflows/deploy.yml` stops at once with the sink's error:
# "cannot connect to the robot at 172.16.0.2:1337 ... check FF_SINK_ROBOT_IP".
nodes:
  - id: arm
    build: cargo build --workspace --bins
    path: ff-franka-sink
    env:
      FF_SINK_BACKEND: fci
      FF_SINK_ROBOT_IP: 172.16.0.2
      FF_SINK_CONNECT_TIMEOUT_S: "3"
      # The authors' workspace box (m, base frame); the sink refuses a box outside the Panda's reach.
      FF_SINK_WORKSPACE_MIN: "0.2,-0.4,0.05"
      FF_SINK_WORKSPACE_MAX: "0.75,0.4,0.7"
      FF_SINK_MAX_STEP_M: "0.05"
      FF_SINK_WATCHDOG_S: "0.5"
      FF_SINK_MAX_FORCE_N: "70"
    # Commands with backpressure: dora 1.1 then sends these outputs through its daemon, which
    # delivers every message (with drop_oldest on every consumer it uses its direct path, which
    # may lose one: a lost gripper command would not come again). The recorder's copies drop the
    # oldest, so a stopped recorder holds none of them up (tests/franka.rs).
    inputs:
      pose: { source: policy/ee_pose, queue_size: 10, queue_policy: backpressure }
      gripper: { source: force_controller/gripper, queue_size: 10, queue_policy: backpressure }
      tick: dora/timer/millis/20
      estop: { source: estop/estop, queue_size: 10, queue_policy: backpressure }   # any message latches the e-stop
    outputs: [robot_state, event]

  # The operator's e-stop (a software stop in the command path; keep the robot's hardware
  # e-stop at hand too): any byte from the serial/USB button trips it, and so does the button's
  # adapter going away. To use a key on a terminal instead (or as well), run `tty` there and set
  # FF_ESTOP_TERMINAL to what it prints. The dataflow does not start without its e-stop device.
  - id: estop
    build: cargo build --workspace --bins
    path: ff-estop
    env:
      FF_ESTOP_BUTTON: /dev/ttyACM0
      FF_ESTOP_BUTTON_BAUD: "9600"
    inputs:
      watch: arm/event                  # ends with the sink
      recorder: recorder/report         # a recorder that fails (full disk) or dies trips it
    outputs: [estop]

  - id: camera_1
    build: cargo build --workspace --bins
    path: ff-camera-source
    env: { FF_CAMERA_SOURCE: /dev/video0, FF_CAMERA_ID: camera_1, FF_CAMERA_WIDTH: "640", FF_CAMERA_HEIGHT: "480", FF_CAMERA_FPS: "30" }
    outputs: [image]

  - id: camera_2
    build: cargo build --workspace --bins
    path: ff-camera-source
    env: { FF_CAMERA_SOURCE: /dev/video2, FF_CAMERA_ID: camera_2, FF_CAMERA_WIDTH: "640", FF_CAMERA_HEIGHT: "480", FF_CAMERA_FPS: "30" }
    outputs: [image]

  - id: tracker
    build: cargo build --workspace --bins
    path: ff-point-tracker
    env:
      FF_TRACKER_ANNOTATION: ../examples/scene/scene.yml     # feelforce annotate DEMO --out ...
    inputs:
      camera_1: { source: camera_1/image, queue_size: 2, queue_policy: drop_oldest }
      camera_2: { source: camera_2/image, queue_size: 2, queue_policy: drop_oldest }
    outputs: [points]

  - id: triangulator
    build: cargo build --workspace --bins
    path: ff-triangulator
    env: { FF_TRIANGULATOR_CALIBRATION: ../examples/calibration/two_cameras.yml }
    inputs:
      scene: tracker/points
    outputs: [points]

  - id: finger
    build: cargo build --workspace --bins
    path: ff-glove-source
    env: { FF_GLOVE_PORT: /dev/ttyACM0, FF_GLOVE_SENSOR: robot_finger, FF_GLOVE_RATE_HZ: "100" }
    outputs: [raw, force]

  - id: policy
    build: cargo build --workspace --bins
    path: ff-policy
    env:
      FF_POLICY_MODEL: ../examples/data/policy/policy.onnx    # feelforce train ... --out DIR
      # tick (the timer below), robot_state (every state), or object_points (every camera
      # observation, 30 Hz here: `ff-bench cameras` measures that loop)
      FF_POLICY_TRIGGER: tick
    inputs:
      robot_state: { source: arm/robot_state, queue_size: 1, queue_policy: drop_oldest }
      object_points: { source: triangulator/points, queue_size: 1, queue_policy: drop_oldest }
      force: { source: finger/force, queue_size: 1, queue_policy: drop_oldest }
      # the arm holds while the force controller closes (closing .. converged/timeout/...)
      gripper_events: force_controller/events
      tick: dora/timer/millis/166                               # ~6 Hz, the paper's policy rate
    outputs: [ee_pose, gripper_command, chunk]

  - id: force_controller
    build: cargo build --workspace --bins
    path: ff-force-controller
    inputs:
      policy: policy/gripper_command
      force: finger/force
    outputs: [gripper, events]

  - id: recorder
    build: cargo build --workspace --bins
    path: ff-recorder
    env:
      FF_RECORDER_PATH: out/deploy.mcap
      FF_RECORDER_OVERWRITE: "true"
      FF_RECORDER_CALIBRATION: ../examples/calibration/two_cameras.yml   # Foxglove: the cameras and their poses
    # Telemetry never holds up control: a recorder that falls 1000 messages behind (a slow
    # disk, a stopped process) loses the oldest, counted in the recording's feelforce.recorder
    # metadata (<input>.dropped) and logged. (A backpressure recorder held up its senders when
    # it was stopped, tests/stall.rs; the sink's backpressure inputs keep the commands on dora's
    # reliable path, and these drop_oldest copies hold none of them up, tests/franka.rs.)
    inputs:
      robot_state: { source: arm/robot_state, queue_size: 1000, queue_policy: drop_oldest }
      arm_events: { source: arm/event, queue_size: 1000, queue_policy: drop_oldest }
      ee_pose: { source: policy/ee_pose, queue_size: 1000, queue_policy: drop_oldest }
      chunk: { source: policy/chunk, queue_size: 1000, queue_policy: drop_oldest }
      gripper: { source: force_controller/gripper, queue_size: 1000, queue_policy: drop_oldest }
      force_events: { source: force_controller/events, queue_size: 1000, queue_policy: drop_oldest }
      force: { source: finger/force, queue_size: 1000, queue_policy: drop_oldest }
      object_points: { source: triangulator/points, queue_size: 1000, queue_policy: drop_oldest }
    # `recording` with the counts at each sync (FF_RECORDER_SYNC_MS, fsync), `kept` once closed
    outputs: [report]
