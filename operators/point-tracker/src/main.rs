//! `ff-point-tracker`: [`feelforce_point_tracker::TrackerNode`] as a dora node. Inputs:
//! images of any input id (the camera is the image's `frame_id`), `reset` (any payload: start
//! over, e.g. between episodes). Output: `points` (`keypoints_2d`, point set `scene`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_point_tracker::TrackerNode>()
}
