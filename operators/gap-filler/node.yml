# Contract of the ff-gap-filler node (offline preprocessing).
id: ff-gap-filler
description: >
  Buffers keypoints_2d messages, one stream per (camera, point set); when every input has ended
  it drops outliers (sliding-window z-score of the residual from the window's linear trend) and
  fills missed or dropped points by linear interpolation in time (flagged interpolated), then
  sends every message in stamp order. For file-sourced dataflows: a live stream never ends.
inputs:
  "*": {type: feelforce-schemas `keypoints_2d`, doc: "queue_policy backpressure"}
outputs:
  keypoints: {type: feelforce-schemas `keypoints_2d`, note: same messages, same order per camera}
env:
  FF_GAPFILL_WINDOW: {type: int, default: 10, doc: the authors' window, range: "3 to 10000"}
  FF_GAPFILL_Z: {type: float, default: 1, doc: the authors' z-score, range: "> 0"}
  FF_GAPFILL_MIN_RESIDUAL_PX: {type: float, default: 3, doc: residuals below this are never outliers, range: ">= 0"}
  FF_GAPFILL_MAX_GAP_FRAMES: {type: int, doc: "leave longer gaps unfilled (default: fill all)"}
  FF_GAPFILL_MAX_MESSAGES: {type: int, default: 1000000, doc: memory guard, range: "1 to 100000000"}
