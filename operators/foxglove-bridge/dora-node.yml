# dora-hub node manifest of ff-foxglove, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-foxglove
namespace: feelforce
description: 'a Foxglove WebSocket server (ws://127.0.0.1:8765): its inputs, any kind, live in Foxglove as images, calibration, transforms, poses, overlays, 3D points and plots. Inputs of any other id are accepted too (any message)'
keywords:
- foxglove
- feelforce
runtime: rust
entrypoint: target/release/ff-foxglove
build: cargo build --release --target-dir target --bin ff-foxglove
platforms:
- linux-x86_64
dora: ^1.1
env:
  FF_FOXGLOVE_ALLOW_REMOTE:
    type: bool
    default: false
    description: 'Allow an address other machines can reach in FF_FOXGLOVE_HOST (the stream has no password: anyone who reaches the port sees the cameras)'
  FF_FOXGLOVE_CALIBRATION:
    type: string
    description: 'The cameras'' calibration YAML: each camera''s calibration and pose for Foxglove; a path, relative to the dataflow''s folder'
  FF_FOXGLOVE_HOST:
    type: string
    default: 127.0.0.1
    description: 'Address to listen on (the loopback address: this machine only)'
  FF_FOXGLOVE_MAX_CLIENTS:
    type: int
    default: 8
    description: Most viewers at once
  FF_FOXGLOVE_ORIGINS:
    type: string
    default: https://app.foxglove.dev
    description: 'Web origins allowed to connect, comma-separated (`*`: any page; connections without an Origin header, from the desktop app or scripts, are always allowed)'
  FF_FOXGLOVE_PORT:
    type: int
    default: 8765
    description: 'Port (Foxglove''s default 8765; 0: any free port, logged and written to FF_FOXGLOVE_URL_FILE)'
  FF_FOXGLOVE_QUEUE:
    type: int
    default: 256
    description: Messages queued per viewer before its oldest are dropped
  FF_FOXGLOVE_URL_FILE:
    type: string
    description: Write the server's URL into this file once it listens; a path, relative to the dataflow's folder
