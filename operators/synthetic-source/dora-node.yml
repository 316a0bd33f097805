# dora-hub node manifest of ff-synthetic-source, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-synthetic-source
namespace: feelforce
description: 'a numbered synthetic image or force stream at a fixed rate (tests, benchmarks). A source: it produces on its own'
categories:
- sensor
- simulator
keywords:
- synthetic
- source
- feelforce
runtime: rust
entrypoint: target/release/ff-synthetic-source
build: cargo build --release --target-dir target --bin ff-synthetic-source
platforms:
- linux-x86_64
dora: ^1.1
outputs:
  out:
    description: image (bgr8) or force (raw_norm), by FF_SYNTH_KIND (any message)
env:
  FF_SYNTH_COUNT:
    type: int
    default: 0
    description: Messages to send; 0 = until stopped
  FF_SYNTH_FRAME_ID:
    type: string
    default: camera_1
    description: Frame id of the messages
  FF_SYNTH_HEIGHT:
    type: int
    default: 480
    description: Image height
  FF_SYNTH_HZ:
    type: float
    default: 30.0
    description: Rate in Hz; 0 = unpaced
  FF_SYNTH_KIND:
    type: string
    default: image
    description: 'Stream kind; one of: image, force'
  FF_SYNTH_WIDTH:
    type: int
    default: 640
    description: Image width
