//! `ff-sim`: [`feelforce_sim_node::SimNode`] as a dora node. Inputs: `tick` (a dora timer:
//! one physics tick each), `pose` (ee targets, base frame), `gripper` (gripper commands).
//! Outputs: `robot_state`, `camera_1`, `camera_2` (images), `skin` (AnySkin frames), `force`
//! (the fingertip force), `scene_keypoints` (with a task), `hand_keypoints` (human mode).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_sim_node::SimNode>()
}
