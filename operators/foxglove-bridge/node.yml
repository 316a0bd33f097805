# Contract of the ff-foxglove node.
id: ff-foxglove
description: >
  A Foxglove WebSocket server (subprotocol foxglove.websocket.v1) on ws://127.0.0.1:8765:
  every input, any kind, is streamed live as Foxglove's messages, translated as the recorder
  writes them into files (feelforce-foxglove). Open Foxglove's "Foxglove WebSocket"
  connection to the URL it logs.
inputs:
  "*":
    type: any feelforce-schemas message
    note: >
      Wire any outputs (images, keypoints, points, robot state, poses, force, gripper,
      controller events) with a small drop_oldest queue: a viewer never slows the dataflow.
      Messages are translated only while a viewer is connected.
outputs: {}
env:
  FF_FOXGLOVE_HOST: {type: string, default: 127.0.0.1, doc: "the address to listen on; one other machines reach needs FF_FOXGLOVE_ALLOW_REMOTE=true"}
  FF_FOXGLOVE_PORT: {type: int, default: 8765, doc: "0: any free port (logged, and written to FF_FOXGLOVE_URL_FILE)"}
  FF_FOXGLOVE_ALLOW_REMOTE: {type: bool, default: false, doc: "allow a non-loopback FF_FOXGLOVE_HOST (the stream has no password)"}
  FF_FOXGLOVE_ORIGINS: {type: string, default: "https://app.foxglove.dev", doc: "web origins allowed to connect, comma-separated (`*` any); connections without Origin (desktop app, scripts) are always allowed"}
  FF_FOXGLOVE_CALIBRATION: {type: path, doc: "the cameras' calibration YAML: their calibration and poses"}
  FF_FOXGLOVE_MAX_CLIENTS: {type: int, default: 8, range: "1..=64", doc: most viewers at once}
  FF_FOXGLOVE_QUEUE: {type: int, default: 256, range: "1..=100000", doc: "messages queued per viewer before its oldest are dropped"}
  FF_FOXGLOVE_URL_FILE: {type: path, doc: "write the server's URL here once it listens"}
access: >
  Bound to the loopback address. A connection must name this host and port in `Host` (DNS
  rebinding is refused, 403), come from no web page or from one of FF_FOXGLOVE_ORIGINS (403
  otherwise), offer the foxglove.websocket.v1 subprotocol (400 otherwise); past
  FF_FOXGLOVE_MAX_CLIENTS it is refused with 503. Client messages are at most 64 KiB; what the
  server cannot follow is answered with a status message.
