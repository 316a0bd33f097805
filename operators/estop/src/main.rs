//! `ff-estop`: [`feelforce_estop::EStopNode`] as a dora node: wire its `estop` output to
//! ff-franka-sink's `estop` input.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_estop::EStopNode>()
}
