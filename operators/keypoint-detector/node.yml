# ff-keypoint-detector: camera images -> 2D hand keypoints per camera.
# MediaPipe's palm detection + hand landmark models (converted to ONNX by scripts/setup.sh,
# found through FF_HAND_MODELS in .env.sh), one hand, MediaPipe Hands' thresholds.
- id: keypoint-detector
  path: ff-keypoint-detector
  inputs:
    camera_1: camera_1/image
    camera_2: camera_2/image
    # reset: replay/episode          # any message: forget tracked hands
  outputs:
    - keypoints                      # keypoints_2d, frame_id = camera; invisible rows when no hand
  env:
    FF_DETECTOR_POINT_SET: mediapipe21   # or ftf9: wrist, index MCP..tip, thumb CMC..tip
    FF_DETECTOR_MODE: tracking           # or static: palm detection on every frame
    FF_DETECTOR_COMPLEXITY: "1"          # 0 = lite models (faster), 1 = full (MediaPipe's default)
    # FF_DETECTOR_MIN_DETECTION: "0.5"   # palm score threshold
    # FF_DETECTOR_MIN_PRESENCE: "0.5"    # hand presence threshold (tracking)
    # FF_DETECTOR_CAMERAS: camera_1,camera_2   # refuse images of other cameras
    # FF_DETECTOR_IMAGE_SIZE: 640x480          # refuse frames of another size
    # FF_DETECTOR_MODELS: /path/to/models      # default: $FF_HAND_MODELS
