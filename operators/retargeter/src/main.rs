//! `ff-retargeter`: [`feelforce_retargeter::RetargetNode`] as a dora node. Inputs: `hand`
//! (`points_3d`, mediapipe21 or ftf9), `force` (`force`). Output: `state` (`robot_state`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_retargeter::RetargetNode>()
}
