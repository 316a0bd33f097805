//! `ff-replay`: [`feelforce_replay::ReplayNode`] as a dora node. Declare one output per
//! recorded topic you want (the topic is the recorder's input id).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_replay::ReplayNode>()
}
