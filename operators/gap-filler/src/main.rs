//! `ff-gap-filler`: [`feelforce_gap_filler::GapFillerNode`] as a dora node: buffers keypoint
//! messages (any input id) and, when every input has ended, sends them gap-filled on
//! `keypoints`.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_gap_filler::GapFillerNode>()
}
