//! `ff-franka-sink`: [`feelforce_franka_sink::SinkNode`] as a dora node (inputs `pose`,
//! `gripper`, `estop`, `tick`, `sim_state`; outputs `sim_pose`, `sim_gripper`, `robot_state`,
//! `event`).

fn main() -> std::process::ExitCode {
    feelforce_dora::run::<feelforce_franka_sink::SinkNode>()
}
