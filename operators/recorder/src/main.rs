//! `ff-recorder`: [`feelforce_recorder::RecorderNode`] as a dora node. Wire every input to
//! record; give them `queue_policy: backpressure` (see the README).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_recorder::RecorderNode>()
}
