# dora-hub node manifest of ff-estop, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-estop
namespace: feelforce
description: 'the operator''s e-stop: a terminal key, a serial button or a message trips it; latched; a device that goes away trips it. A source: it produces on its own'
categories:
- robot
keywords:
- estop
- feelforce
runtime: rust
entrypoint: target/release/ff-estop
build: cargo build --release --target-dir target --bin ff-estop
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  recorder:
    type: feelforce/msg/v1/episode_report
    required: false
    description: 'the recorder''s report: when it closes before a `kept` report (the recorder failed or was killed), the e-stop trips'
  trigger:
    required: false
    description: any message trips the e-stop (a software stop) (any message)
  watch:
    required: false
    description: 'any output of the node it protects (the sink''s event): when it closes, the e-stop ends; its messages are ignored (any message)'
outputs:
  estop:
    type: feelforce/msg/v1/tick
    description: 'sent when tripped and every FF_ESTOP_REPEAT_MS after: wire to ff-franka-sink''s estop'
env:
  FF_ESTOP_BUTTON:
    type: string
    description: 'A serial/USB button: any byte it sends trips the stop, and so does its end; a path, relative to the dataflow''s folder'
  FF_ESTOP_BUTTON_BAUD:
    type: int
    default: 9600
    description: The button's baud rate
  FF_ESTOP_REPEAT_MS:
    type: int
    default: 200
    description: Once tripped, `estop` again every this many milliseconds
  FF_ESTOP_TERMINAL:
    type: string
    description: 'The operator''s terminal: any key trips the stop (find yours with `tty`); a path, relative to the dataflow''s folder'
types:
  feelforce/msg/v1/episode_report:
    arrow: Struct
    description: feelforce-schemas message kind `episode_report` (the `ff.kind` metadata key)
  feelforce/msg/v1/tick:
    arrow: Struct
    description: feelforce-schemas message kind `tick` (the `ff.kind` metadata key)
