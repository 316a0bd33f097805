//! `ff-force-controller`: [`feelforce_force_controller::ForceController`] as a dora node.

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_force_controller::ForceController>()
}
