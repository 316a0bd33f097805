//! `ff-keypoint-detector`: [`feelforce_keypoint_detector::DetectorNode`] as a dora node.
//! Inputs: images of any input id (the camera is the image's `frame_id`), `reset` (any
//! payload: forget tracked hands). Output: `keypoints` (`keypoints_2d`, point set
//! `mediapipe21` or `ftf9`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_keypoint_detector::DetectorNode>()
}
