//! `ff-camera-source`: [`feelforce_camera_source::CameraNode`] as a dora node. Output
//! `image`; metadata key `dropped_frames` carries the running count of frames a live camera
//! dropped.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_camera_source::CameraNode>()
}
