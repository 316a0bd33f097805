//! `ff-view`: [`feelforce_view::ViewNode`] as a dora node: wire camera images, a hand
//! detector's keypoints, the force and ff-session's `status` to it; open the URL it logs.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_view::ViewNode>()
}
