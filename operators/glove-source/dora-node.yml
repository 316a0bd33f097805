# dora-hub node manifest of ff-glove-source, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-glove-source
namespace: feelforce
description: 'an AnySkin board''s serial bytes -> magnetometer frames and a force stream (garbage resynchronised, reconnects survived). A source: it produces on its own'
categories:
- sensor
keywords:
- glove
- source
- feelforce
runtime: rust
entrypoint: target/release/ff-glove-source
build: cargo build --release --target-dir target --bin ff-glove-source
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  rezero:
    required: false
    description: 'any message: re-take the force baseline from the next frames (any message)'
  stop:
    required: false
    description: 'any message, or its sender ending (a collection session): close the port and end (any message)'
outputs:
  force:
    type: feelforce/msg/v1/force
    description: the estimated force
  raw:
    type: feelforce/msg/v1/anyskin_frame
    description: 'magnetometer frames; metadata: parser counters'
env:
  FF_GLOVE_AGGREGATE:
    type: string
    default: average
    description: 'How sensor frames become one force sample at `rate_hz`: average or nearest'
  FF_GLOVE_BASELINE_FRAMES:
    type: int
    default: 5
    description: Frames averaged into the baseline
  FF_GLOVE_BAUD:
    type: int
    default: 115200
    description: Baud rate (USB CDC ignores it; kept for UART bridges)
  FF_GLOVE_CALIBRATION:
    type: string
    description: Sensor norm -> newton calibration YAML; without it the force is in raw norm units; a path, relative to the dataflow's folder
  FF_GLOVE_END_AFTER_DISCONNECT_S:
    type: float
    description: 'After the port goes away, keep trying to reopen it for this many seconds, then end the node cleanly (for emulated and file-sourced runs). Unset: wait for a replug forever'
  FF_GLOVE_FORCE_MAGNETOMETER:
    type: int
    default: 0
    description: Magnetometer whose norm is the force (0 = centre, the authors' ordering)
  FF_GLOVE_FORMAT:
    type: string
    default: binary
    description: 'Wire format: binary (burst frames) or ascii'
  FF_GLOVE_MAGNETOMETERS:
    type: int
    default: 5
    description: Magnetometers per frame
  FF_GLOVE_MAX_BACKOFF_S:
    type: float
    default: 2.0
    description: Longest wait between reopen attempts after an unplug, seconds
  FF_GLOVE_OPEN_TIMEOUT_S:
    type: float
    default: 10.0
    description: How long to wait for the port to appear at start, seconds
  FF_GLOVE_PORT:
    type: string
    description: Serial device of the board (`/dev/ttyACM0`, `/dev/serial/by-id/...`); a path, relative to the dataflow's folder
  FF_GLOVE_RATE_HZ:
    type: float
    default: 0.0
    description: Force output rate in Hz; 0 = one force sample per sensor frame
  FF_GLOVE_SENSOR:
    type: string
    default: glove
    description: 'Sensor name: the messages'' `frame_id` (`glove`, `robot_finger`)'
  FF_GLOVE_TEMPERATURE_MAX_C:
    type: float
    default: 85.0
    description: Highest plausible chip temperature, degC
  FF_GLOVE_TEMPERATURE_MIN_C:
    type: float
    default: 0.0
    description: Lowest plausible chip temperature, degC
types:
  feelforce/msg/v1/anyskin_frame:
    arrow: Struct
    description: feelforce-schemas message kind `anyskin_frame` (the `ff.kind` metadata key)
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
