# Contract of the ff-view node.
id: ff-view
description: >
  A live local page of a running collection: the latest frame of each camera with the hand
  detector's keypoints drawn on it, the force over the last seconds, a session's cues and
  episode lines. Served on 127.0.0.1 only; every request needs the token in the logged URL, a
  Host of 127.0.0.1:<port> or localhost:<port> (no DNS rebinding), no foreign Origin, and GET.
  Frames are encoded as JPEG when the page asks (about 5 a second). A busy port turns the view
  off (logged), never the dataflow.
inputs:
  "*": {type: feelforce-schemas `image`, doc: "any input id: camera images (the camera is the frame_id)"}
  hands: {type: feelforce-schemas `keypoints_2d`, doc: drawn on their camera (frame_id)}
  force: {type: feelforce-schemas `force`, doc: plotted}
  status: {type: Utf8 array, doc: "lines to show (ff-session's status)"}
outputs: {}
env:
  FF_VIEW_PORT: {type: int, default: 0, doc: "port on 127.0.0.1 (0 = any free one)"}
  FF_VIEW_TOKEN: {type: string, doc: "the URL's token (default: random per start)", range: "16 to 256 of A-Z a-z 0-9 - _ . ~"}
  FF_VIEW_URL_FILE: {type: path, doc: "write the URL into this file once serving (feelforce collect prints it)"}
  FF_VIEW_FORCE_S: {type: float, default: 10, doc: seconds of force plotted, range: "> 0, <= 3600"}
http:
  "GET /?token=T": the page
  "GET /state.json?token=T": "cameras, sizes, hands (u, v, visible per camera), force ([t_s, value]), unit, status"
  "GET /frame/<camera>.jpg?token=T": the camera's latest frame
