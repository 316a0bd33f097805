# dora-hub node manifest of ff-camera-source, generated from its NodeDef and clap Config:
# do not edit; after changing the code run
#   FF_BLESS=1 cargo test -p feelforce-nodes --test contracts
apiVersion: 1
name: ff-camera-source
namespace: feelforce
description: 'frames from a camera, a video file or a folder of images, stamped at capture and numbered. A source: it produces on its own'
categories:
- sensor
keywords:
- camera
- source
- feelforce
runtime: rust
entrypoint: target/release/ff-camera-source
build: cargo build --release --target-dir target --bin ff-camera-source
platforms:
- linux-x86_64
dora: ^1.1
inputs:
  stop:
    required: false
    description: 'any message, or its sender ending (a collection session): close the camera and end (any message)'
outputs:
  image:
    type: feelforce/msg/v1/image
    description: frame_id = FF_CAMERA_ID; metadata dropped_frames
env:
  FF_CAMERA_ENCODING:
    type: string
    default: bgr8
    description: 'Output encoding: bgr8 (OpenCV''s order), rgb8, or jpeg'
  FF_CAMERA_FPS:
    type: float
    default: 0.0
    description: 'Frame rate: requested from a live camera; the playback rate of files and folders (0 = the file''s own rate, 30 for folders)'
  FF_CAMERA_HEIGHT:
    type: int
    default: 480
    description: Requested height of a live camera (0 = its default)
  FF_CAMERA_ID:
    type: string
    default: camera_1
    description: 'Camera id: the images'' `frame_id` (the calibration''s camera name)'
  FF_CAMERA_LOOP:
    type: bool
    default: false
    description: 'Files and folders: start again at the end instead of ending the node'
  FF_CAMERA_MAX_FRAMES:
    type: int
    default: 0
    description: Stop after this many frames (0 = no limit)
  FF_CAMERA_PACE:
    type: string
    default: realtime
    description: 'Files and folders: `realtime` (paced at `fps`) or `unpaced` (as fast as read); one of: realtime, unpaced'
  FF_CAMERA_SOURCE:
    type: string
    description: '`0` (camera index), `/dev/video2`, a video file, or a folder of images (a relative file or folder is in the dataflow''s folder); a file or folder of that name in the dataflow''s folder is a path'
  FF_CAMERA_WIDTH:
    type: int
    default: 640
    description: Requested width of a live camera (0 = its default)
types:
  feelforce/msg/v1/image:
    arrow: Struct
    description: feelforce-schemas message kind `image` (the `ff.kind` metadata key)
