//! `ff-triangulator`: [`feelforce_triangulator::Triangulator`] as a dora node. Inputs:
//! `keypoints_2d` from each camera (any input ids). Output: `points` (`points_3d`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_triangulator::Triangulator>()
}
