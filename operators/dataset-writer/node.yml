# Contract of the ff-dataset-writer node.
id: ff-dataset-writer
description: >
  The streams of one demonstration -> a LeRobot v3.0 dataset with one episode (parquet via arrow
  59, meta/info.json, meta/stats.json, tasks, episodes). Robot states are the reference (one per
  camera frame); every FF_WRITER_SUBSAMPLE-th is kept; object points and force pair with it by
  nearest capture stamp within FF_WRITER_SYNC_MS; invalid object points keep their last valid
  position; leading frames before the first object points are dropped (counted in the log).
  Written when the inputs close. Features: observation.robot_points, observation.object_points,
  observation.gripper (1 closed / -1 open), observation.gripper_width, observation.force,
  observation.ee_pose (what `feelforce train` reads).
inputs:
  state: {type: feelforce-schemas `robot_state`, doc: "from ff-retargeter; queue_policy backpressure"}
  object_points: {type: feelforce-schemas `points_3d`, optional: true, doc: "from ff-triangulator fed by ff-point-tracker; backpressure"}
  force: {type: feelforce-schemas `force`, optional: true, doc: "a force stream; default: the force in the robot state; backpressure"}
  camera_1: {type: feelforce-schemas `image`, optional: true, doc: "a camera's images: observation.images.camera_1 as H.264 MP4 in videos/; backpressure"}
  camera_2: {type: feelforce-schemas `image`, optional: true, doc: "the second camera: observation.images.camera_2"}
env:
  FF_WRITER_OUT: {type: path, required: true, doc: must not hold a dataset}
  FF_WRITER_REFERENCE_HZ: {type: float, default: 30}
  FF_WRITER_SUBSAMPLE: {type: int, default: 3, doc: "the authors' 30 fps / 3"}
  FF_WRITER_SYNC_MS: {type: float, default: 50}
  FF_WRITER_TASK: {type: string, default: demonstration}
  FF_WRITER_ROBOT_TYPE: {type: string, default: franka_panda}
