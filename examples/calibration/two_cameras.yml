# Example calibration: two 640x480 cameras around a tabletop workspace (base frame = robot base).
# camera_1 looks straight down from 0.9 m; camera_2 looks along -x from x = 1.2 m.
# Format: libs/geometry/src/calibration.rs. Used by the tests and the examples.
cameras:
  camera_1:
    width: 640
    height: 480
    k: [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]]
    dist: [0.05, -0.02, 0.0, 0.0, 0.0]
    base_from_camera:
      - [1.0, 0.0, 0.0, 0.4]
      - [0.0, -1.0, 0.0, 0.0]
      - [0.0, 0.0, -1.0, 0.9]
      - [0.0, 0.0, 0.0, 1.0]
  camera_2:
    width: 640
    height: 480
    k: [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]]
    base_from_camera:
      - [0.0, 0.0, -1.0, 1.2]
      - [1.0, 0.0, 0.0, 0.0]
      - [0.0, -1.0, 0.0, 0.2]
      - [0.0, 0.0, 0.0, 1.0]
