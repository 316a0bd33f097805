# Contract of the ff-point-tracker node: camera images -> 2D scene points per camera.
# Annotate once with `feelforce annotate RECORDING --out scene.yml`; the tracker moves the points
# to the first frame of each camera (propagation), then tracks them (Lucas-Kanade by default).
id: ff-point-tracker
description: >
  Camera images (any input ids; the camera is the image's frame_id) -> the annotated scene
  points in each camera: propagated to the stream's first frame, then tracked (Lucas-Kanade
  with a forward-backward and appearance check and re-acquisition, or an ONNX online tracker);
  lost points are flagged, never invented. A model or annotation that cannot work ends the
  node; a bad frame is reported and skipped.
inputs:
  camera_1: {type: feelforce-schemas `image`, doc: "any input id: e.g. camera_1/image, camera_2/image"}
  reset: {type: any, optional: true, doc: "any message: tracks start over on the next frames (between episodes)"}
outputs:
  points: {type: feelforce-schemas `keypoints_2d`, doc: "point set FF_TRACKER_POINT_SET (scene), frame_id = camera"}
env:
  FF_TRACKER_ANNOTATION: {type: path, required: true, doc: "scene.yml from `feelforce annotate`"}
  FF_TRACKER_BACKEND: {type: "lk | onnx", default: lk}
  FF_TRACKER_MODEL: {type: path, doc: "the online tracker's ONNX model (backend onnx)", range: "required with FF_TRACKER_BACKEND=onnx"}
  FF_TRACKER_PROPAGATION_MODEL: {type: path, doc: "optional learned features for propagation (dift.onnx)"}
  FF_TRACKER_PROPAGATE: {type: bool, default: true, doc: "false: the stream is the annotated recording itself"}
  FF_TRACKER_THREADS: {type: int, default: 1, doc: ONNX Runtime intra-op threads, range: "0 (ONNX Runtime chooses) to 64"}
  FF_TRACKER_POINT_SET: {type: string, default: scene, range: "not empty"}
example: |
  - id: point-tracker
    path: ff-point-tracker
    inputs:
      camera_1: camera_1/image
      camera_2: camera_2/image
    outputs: [points]
    env: { FF_TRACKER_ANNOTATION: scene.yml, FF_TRACKER_BACKEND: lk }
