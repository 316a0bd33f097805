# Contract of the ff-camera-source node.
id: ff-camera-source
description: >
  Frames from a camera (index or /dev/video*), a video file, or a folder of images, stamped on
  the host monotonic clock right after capture and numbered. A live camera's dropped frames
  (gaps in the capture stamps) are counted; files are paced at their frame rate and can loop.
  Two cameras are two nodes; downstream operators match frames by stamp.
inputs:
  stop: {type: any, doc: "a message, or its sender ending (ff-session's stop): close the camera and end"}
outputs:
  image:
    type: feelforce-schemas `image` (bgr8 by default)
    keys: >
      frame_id = FF_CAMERA_ID; seq counts frames from 0 (continuing across loops);
      stamp_ns = host monotonic capture time; dropped_frames = running count (live cameras)
env:
  FF_CAMERA_SOURCE: {type: string, required: true, doc: "0 | /dev/video2 | file.avi | folder/ (relative to the YAML's folder)", range: "not empty"}
  FF_CAMERA_ID: {type: string, default: camera_1, doc: the calibration's camera name, range: "not empty"}
  FF_CAMERA_WIDTH: {type: int, default: 640, doc: requested from a live camera, range: "0 to 16384"}
  FF_CAMERA_HEIGHT: {type: int, default: 480, doc: requested from a live camera, range: "0 to 16384"}
  FF_CAMERA_FPS: {type: float, default: 0, doc: "live: requested rate; files: playback rate (0 = the file's own, 30 for folders)", range: "0, or 0.01 to 1000"}
  FF_CAMERA_PACE: {type: "realtime | unpaced", default: realtime, doc: files and folders}
  FF_CAMERA_LOOP: {type: bool, default: false, doc: "files: start again at the end instead of ending the node"}
  FF_CAMERA_MAX_FRAMES: {type: int, default: 0, doc: 0 = no limit}
  FF_CAMERA_ENCODING: {type: "bgr8 | rgb8 | jpeg", default: bgr8}
errors: >
  A missing or busy device names it and lists /dev/video*; an unreadable file or an empty folder
  names the path; a live camera that stops delivering ends the node with an error.
