# Contract of the ff-glove-source node (and its test companion ff-anyskin-emulator).
id: ff-glove-source
description: >
  An AnySkin board over USB serial (binary burst frames or the ASCII variant) -> raw
  magnetometer frames and a baseline-subtracted force stream. Opens the port exclusively, asserts
  DTR, resynchronises on bad bytes, rejects implausible frames (counted), reopens the port with
  backoff after an unplug. Every frame is stamped on arrival with the host monotonic clock.
inputs:
  rezero: {type: any, doc: re-take the force baseline from the next FF_GLOVE_BASELINE_FRAMES frames}
  stop: {type: any, doc: "a message, or its sender ending (ff-session's stop): close the port and end"}
outputs:
  raw:
    type: feelforce-schemas `anyskin_frame` (one row per magnetometer, board order)
    keys: >
      seq counts accepted frames; frame_id = FF_GLOVE_SENSOR; cumulative counters
      frames_rejected, bytes_discarded, resyncs, reconnects
  force:
    type: feelforce-schemas `force`
    keys: unit raw_norm, or N with FF_GLOVE_CALIBRATION; stamp = frame arrival, or the tick at FF_GLOVE_RATE_HZ
env:
  FF_GLOVE_PORT: {type: path, required: true, doc: "/dev/ttyACM0, /dev/serial/by-id/..."}
  FF_GLOVE_BAUD: {type: int, default: 115200, range: "1 to 4000000"}
  FF_GLOVE_FORMAT: {type: "binary | ascii", default: binary}
  FF_GLOVE_MAGNETOMETERS: {type: int, default: 5, range: "1 to 64"}
  FF_GLOVE_SENSOR: {type: string, default: glove, doc: frame_id of the messages (glove, robot_finger), range: "not empty"}
  FF_GLOVE_FORCE_MAGNETOMETER: {type: int, default: 0, doc: "0 = centre magnetometer (authors' ordering)", range: "0 to FF_GLOVE_MAGNETOMETERS - 1"}
  FF_GLOVE_BASELINE_FRAMES: {type: int, default: 5, range: "1 to 100000"}
  FF_GLOVE_RATE_HZ: {type: float, default: 0, doc: 0 = one force sample per frame, range: "0, or 0.01 to 1000000"}
  FF_GLOVE_AGGREGATE: {type: "average | nearest", default: average, doc: "average = the paper; nearest = the authors' code"}
  FF_GLOVE_CALIBRATION: {type: path, doc: "force calibration YAML (feelforce force-calibration); force in N"}
  FF_GLOVE_TEMPERATURE_MIN_C: {type: float, default: 0, range: "-273 to 500, below FF_GLOVE_TEMPERATURE_MAX_C"}
  FF_GLOVE_TEMPERATURE_MAX_C: {type: float, default: 85, range: "-273 to 500"}
  FF_GLOVE_OPEN_TIMEOUT_S: {type: float, default: 10, doc: a port that never opens within this is an error naming it, range: "0 to 1000000"}
  FF_GLOVE_MAX_BACKOFF_S: {type: float, default: 2, doc: longest wait between reopen attempts, range: "0 to 60"}
  FF_GLOVE_END_AFTER_DISCONNECT_S: {type: float, doc: "end cleanly when the port stays away this long (emulated runs); unset = wait forever", range: "0 to 1000000"}
emulator:
  id: ff-anyskin-emulator
  description: An AnySkin board in software; publishes a pty at FF_EMULATOR_LINK and streams real frames once a reader opens it.
  env:
    FF_EMULATOR_LINK: {type: path, required: true}
    FF_EMULATOR_FRAMES: {type: int, default: 1000, doc: "0 = until the reader closes the port"}
    FF_EMULATOR_HZ: {type: float, default: 200}
    FF_EMULATOR_FORMAT: {type: "binary | ascii", default: binary}
    FF_EMULATOR_MAGNETOMETERS: {type: int, default: 5}
    FF_EMULATOR_FAULTS: {type: string, doc: "garbage@10,truncated@20,crlf@25,nan@30,hot@40,disconnect@50:200 (ms)"}
    FF_EMULATOR_READER_TIMEOUT_S: {type: float, default: 30}
