//! `ff-synthetic-source`: [`feelforce_synthetic_source::SyntheticSource`] as a dora node.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_synthetic_source::SyntheticSource>()
}
