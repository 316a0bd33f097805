//! `ff-glove-source`: [`feelforce_glove_source::GloveNode`] as a dora node. Outputs `raw`
//! (`anyskin_frame`) and `force`; input `rezero` (any payload) re-takes the baseline.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_glove_source::GloveNode>()
}
