# dora-hub node manifest of ff-view, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-view
namespace: feelforce
description: 'a live local page (127.0.0.1, token): the cameras with the detected hand, the force, a session''s cues. Inputs of any other id are accepted too (`image`)'
categories:
- visualization
keywords:
- view
- feelforce
runtime: rust
entrypoint: target/release/ff-view
build: cargo build --release --target-dir target --bin ff-view
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  force:
    type: feelforce/msg/v1/force
    required: false
    description: plotted over the last FF_VIEW_FORCE_S seconds
  hands:
    type: feelforce/msg/v1/keypoints_2d
    required: false
    description: a hand detector's keypoints, drawn on their camera
  status:
    required: false
    description: Utf8 lines (ff-session's cues and episode lines) (any message)
env:
  FF_VIEW_FORCE_S:
    type: float
    default: 10.0
    description: Seconds of force the plot shows
  FF_VIEW_PORT:
    type: int
    default: 0
    description: 'Port on 127.0.0.1 (0: any free port; the URL is logged and written to FF_VIEW_URL_FILE)'
  FF_VIEW_TOKEN:
    type: string
    description: 'The token the URL carries (default: a random one per start)'
  FF_VIEW_URL_FILE:
    type: string
    description: Write the page's URL into this file once it serves (`feelforce collect` prints it); a path, relative to the dataflow's folder
types:
  feelforce/msg/v1/force:
    arrow: Struct
    description: feelforce-schemas message kind `force` (the `ff.kind` metadata key)
  feelforce/msg/v1/keypoints_2d:
    arrow: Struct
    description: feelforce-schemas message kind `keypoints_2d` (the `ff.kind` metadata key)
