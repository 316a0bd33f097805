# Contract of the ff-estop node.
id: ff-estop
description: >
  The operator's e-stop as a source: any key on FF_ESTOP_TERMINAL, any byte from a serial/USB
  button on FF_ESTOP_BUTTON, or any message on `trigger` trips it; it sends `estop` at once and
  every FF_ESTOP_REPEAT_MS after, latched until the dataflow restarts. Fail-safe: a device that
  ends or fails (an unplugged adapter, a closed terminal) trips it. A device that cannot be
  opened at start is an error, and so is a node with nothing that can trip it. A software stop
  in the command path; the robot's hardware e-stop stays the one that cuts power.
inputs:
  trigger: {type: any, doc: any message trips the e-stop}
  watch: {type: any, doc: "an output of the node it protects (the sink's event): its close ends the e-stop; messages ignored"}
  recorder: {type: feelforce-schemas `episode_report`, doc: "the recorder's report: closed without a `kept` report (the recorder failed, e.g. a full disk, or was killed), it trips the e-stop: the run would go on unrecorded"}
outputs:
  estop: {type: feelforce-schemas `tick`, doc: "wire to ff-franka-sink's estop (any message latches it)"}
env:
  FF_ESTOP_TERMINAL: {type: path, doc: "the operator's terminal (`tty` names it): any key trips it"}
  FF_ESTOP_BUTTON: {type: path, doc: "a serial/USB button: any byte trips it, its end too"}
  FF_ESTOP_BUTTON_BAUD: {type: int, default: 9600, doc: "the button's baud rate", range: "1200, 2400, 4800, 9600, 19200, 38400, 57600 or 115200"}
  FF_ESTOP_REPEAT_MS: {type: int, default: 200, doc: "repeat interval once tripped", range: "1 to 5000"}
