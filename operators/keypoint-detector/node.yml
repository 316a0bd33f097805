# Contract of the ff-keypoint-detector node: camera images -> 2D hand keypoints per camera.
# MediaPipe's palm detection + hand landmark models (converted to ONNX by scripts/setup.sh,
# found through FF_HAND_MODELS in .env.sh), one hand, MediaPipe Hands' thresholds.
id: ff-keypoint-detector
description: >
  Camera images (any input ids; the camera is the image's frame_id) -> 21 or 9 hand keypoints
  per camera in pixels, with MediaPipe Hands' pipeline (palm detection, landmarks, tracking
  from the last landmarks). Frames without a hand give invisible rows. A missing model or
  runtime ends the node at start with the set-up command; a bad frame is reported and skipped.
inputs:
  camera_1: {type: feelforce-schemas `image`, doc: "any input id: e.g. camera_1/image, camera_2/image"}
  reset: {type: any, optional: true, doc: "any message: forget tracked hands (between episodes)"}
outputs:
  keypoints: {type: feelforce-schemas `keypoints_2d`, doc: "point set FF_DETECTOR_POINT_SET, frame_id = camera; invisible rows when no hand"}
env:
  FF_DETECTOR_POINT_SET: {type: "mediapipe21 | ftf9", default: mediapipe21, doc: "ftf9: wrist, index MCP..tip, thumb CMC..tip"}
  FF_DETECTOR_COMPLEXITY: {type: "0 | 1", default: "1", doc: "0 = lite models (faster), 1 = full (MediaPipe's default)"}
  FF_DETECTOR_MODE: {type: "tracking | static", default: tracking, doc: "static: palm detection on every frame"}
  FF_DETECTOR_MIN_DETECTION: {type: float, default: 0.5, doc: palm score threshold, range: "0 to 1"}
  FF_DETECTOR_MIN_PRESENCE: {type: float, default: 0.5, doc: hand presence threshold (tracking), range: "0 to 1"}
  FF_DETECTOR_MODELS: {type: path, doc: "the converted models' folder (default: $FF_HAND_MODELS)"}
  FF_DETECTOR_CAMERAS: {type: comma list, default: "", doc: "refuse images of other cameras (empty: any)"}
  FF_DETECTOR_IMAGE_SIZE: {type: WIDTHxHEIGHT, default: "", doc: "refuse frames of another size (empty: any)"}
  FF_DETECTOR_THREADS: {type: int, default: 1, doc: ONNX Runtime threads per model, range: "0 (ONNX Runtime chooses) to 64"}
  FF_DETECTOR_WORKERS: {type: int, default: 2, doc: "detector threads, cameras spread over them; 1 = on the node's own thread (deterministic)", range: "1 to 16"}
  FF_HAND_MODELS: {type: path, doc: "the set-up's models folder (.env.sh; a YAML value wins over the process's): used when FF_DETECTOR_MODELS is not set"}
example: |
  - id: keypoint-detector
    path: ff-keypoint-detector
    inputs:
      camera_1: camera_1/image
      camera_2: camera_2/image
    outputs: [keypoints]
    env: { FF_DETECTOR_POINT_SET: ftf9, FF_DETECTOR_COMPLEXITY: "1" }
