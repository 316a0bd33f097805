# Contract of the ff-triangulator node.
id: ff-triangulator
description: 2D keypoints from two or more calibrated cameras -> 3D points in the calibration's base frame.
inputs:
  "*":
    type: feelforce-schemas `keypoints_2d`; the camera is the message's frame_id (must be in the calibration)
    note: views are matched by stamp_ns within FF_TRIANGULATOR_SYNC_MS, never by arrival order
outputs:
  points:
    type: feelforce-schemas `points_3d` (frame_id = calibration frame, usually `base`; metres)
    keys: stamp_ns = mean of the views' stamps; point_set and seq from the views
    note: a point seen by fewer than two cameras (or failing triangulation) has valid=false and NaN coordinates
env:
  FF_TRIANGULATOR_CALIBRATION: {type: path, required: true, doc: calibration YAML (libs/geometry/src/calibration.rs documents the format)}
  FF_TRIANGULATOR_CAMERAS: {type: comma list, default: all cameras of the calibration, range: "two or more, each once"}
  FF_TRIANGULATOR_SYNC_MS: {type: float, default: 20, range: "0 to 1000"}
  FF_TRIANGULATOR_MIN_CONFIDENCE: {type: float, default: 0.5, range: "0 to 1"}
  FF_TRIANGULATOR_REFINE: {type: bool, default: true, doc: Gauss-Newton on the pixel reprojection error}
  FF_TRIANGULATOR_WEIGHTED: {type: bool, default: true, doc: weight views by detector confidence}
