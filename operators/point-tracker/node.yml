# ff-point-tracker: camera images -> 2D scene points per camera.
# Annotate once with `feelforce annotate RECORDING --out scene.yml`; the tracker moves the points
# to the first frame of each camera (propagation), then tracks them (Lucas-Kanade by default).
- id: point-tracker
  path: ff-point-tracker
  inputs:
    camera_1: camera_1/image
    camera_2: camera_2/image
    # reset: replay/episode     # any message: start over on the next frames
  outputs:
    - points                    # keypoints_2d, point set `scene`, frame_id = camera
  env:
    FF_TRACKER_ANNOTATION: scene.yml
    FF_TRACKER_BACKEND: lk      # or onnx with FF_TRACKER_MODEL (CoTracker-style online model)
    # FF_TRACKER_PROPAGATION_MODEL: dift.onnx   # optional learned features for propagation
    # FF_TRACKER_PROPAGATE: "false"             # stream = the annotated recording itself
