//! Scripted robot teleoperation in the simulator (`feelforce sim demos --robot`): the Panda
//! does the task with the Franka Hand's fixed grasp force (as a person holding a
//! teleoperation button would), its fingertip AnySkin recorded; the episode goes through the
//! dataset writer like a human demo's. A script, not a graph: the nodes' logic is driven
//! directly (the simulator, the triangulator with the scene's own calibration).

use feelforce_control::safety::{ArmGuard, ArmLimits};
use feelforce_geometry::retarget::{default_keypoint_offsets, keypoints_from_pose};
use feelforce_node::NodeDef;
use feelforce_schemas::{EePose, GripperAction, GripperCommand, Header};
use feelforce_sim::{Grip, Outcome, Script, Style, Task};
use feelforce_sim_node::SimNode;
use feelforce_triangulator::Triangulator;
use nalgebra::Isometry3;

/// The arm limits in the simulator (as dataflows/deploy-sim.yml's ff-franka-sink): the
/// authors' box, but down to the end effector 0.137 m above the table (the fingertips 1 cm
/// above it, pointing down: the end effector is 0.127 m behind them).
fn sim_arm_limits() -> ArmLimits {
    ArmLimits {
        min_m: [0.2, -0.4, 0.137],
        ..ArmLimits::default()
    }
}

fn sim_node(task: Task, seed: u64, calibrated: bool) -> anyhow::Result<SimNode> {
    let mut env = feelforce_node::Env::new();
    env.insert("FF_SIM_TASK".into(), task.name().into());
    env.insert("FF_SIM_SEED".into(), seed.to_string());
    env.insert("FF_SIM_CAMERA_HZ".into(), "0".into());
    env.insert("FF_SIM_CLOCK".into(), "sim".into());
    let mut node = SimNode::from_env(&env, std::path::Path::new("."))?;
    // the fingertip's AnySkin read in newtons, as in deploy-sim.yml (the same calibration
    // step as its shipped sim-finger-force.yml)
    if calibrated {
        node.set_skin_calibration(Some(crate::sim::calibrate_skin("robot_finger")?));
    }
    Ok(node)
}

fn stamp(node: &SimNode) -> i64 {
    // the stamp of what the next tick produces: simulated time at its end
    ((node.time_s() + node.config().tick_s) * 1e9).round() as i64
}

fn pose_msg(stamp_ns: i64, base_from_ee: Isometry3<f64>) -> EePose {
    EePose {
        header: Header::new(stamp_ns, "base"),
        child_frame_id: "ee".into(),
        base_from_ee,
    }
}

/// The streams of one demonstration, ready for the dataset writer.
pub type Episode = feelforce_lerobot::episode::Episode;

/// A scripted robot teleoperation of `task`: the Panda follows the demonstrator's path with
/// the hand grasping at `grasp_force_n` (the Franka Hand's grasp force; the operator's button
/// is binary). Robot states and object points at 30 Hz, the fingertip force at 100 Hz. Also
/// returns the outcome of the demonstration itself.
pub fn robot_demo(
    task: Task,
    seed: u64,
    grasp_force_n: f64,
    calibrated: bool,
) -> anyhow::Result<(Episode, Outcome)> {
    if !(grasp_force_n.is_finite() && grasp_force_n > 0.0 && grasp_force_n <= 70.0) {
        anyhow::bail!(
            "grasp force {grasp_force_n} N: the Franka Hand grasps with more than 0 and at most 70 N"
        );
    }
    let mut node = sim_node(task, seed, calibrated)?;
    let calib = feelforce_sim::observe::calibration(node.spec())?;
    let tcfg = feelforce_node::config_from_env::<feelforce_triangulator::Config>(
        "ff-triangulator",
        &[(
            "FF_TRIANGULATOR_CALIBRATION".to_string(),
            "simulated".to_string(),
        )]
        .into(),
        std::path::Path::new("."),
    )?;
    let mut tri = Triangulator::with_calibration(calib, &tcfg)?;
    let setup = node
        .setup()
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("no task"))?;
    let world_from_base = feelforce_sim::observe::world_from_base(node.spec());
    let base_from_world = world_from_base.inverse();
    let script = Script::demonstrate(
        &setup,
        &node.sim().tcp_pose(),
        Style {
            force_n: Some(grasp_force_n),
            ..Style::default()
        },
        seed,
    );
    // the script moves the TCP; the arm is commanded at its end effector
    let tcp_from_ee = *node.tcp_from_ee();
    let mut guard = ArmGuard::new(
        sim_arm_limits(),
        Some(base_from_world * node.sim().tcp_pose() * tcp_from_ee),
    );
    let offsets = default_keypoint_offsets();
    let mut ep = Episode::default();
    let ticks = ((script.duration_s() + 0.5) / node.config().tick_s).round() as u64;
    let mut last_kp = f64::NEG_INFINITY;
    for tick in 0..ticks {
        let now = stamp(&node);
        let (pose, grip) = script.at(node.time_s());
        let (limited, _) = guard.filter(node.time_s(), &(base_from_world * pose * tcp_from_ee))?;
        node.on_pose(&pose_msg(now, limited));
        let closed = matches!(grip, Grip::Squeeze(_));
        node.on_gripper(&GripperCommand {
            header: Header::new(now, "gripper"),
            action: if closed {
                GripperAction::Grasp
            } else {
                GripperAction::Move
            },
            width_m: 0.08,
            speed_m_s: 0.1,
            force_n: if closed { grasp_force_n } else { 0.0 },
            target_force: None,
        });
        let mut out = node.tick(now, tick as i64)?;
        let had_keypoints = !out.scene_keypoints.is_empty();
        for k in out.scene_keypoints.drain(..) {
            if let Some(p) = tri.push(k)? {
                ep.objects.push(p);
            }
        }
        if let Some(f) = out.force.take() {
            ep.forces.push(f);
        }
        // one state per camera frame, as a human demo's retargeted states
        if had_keypoints
            && node.time_s() > last_kp
            && let Some(mut s) = out.state.take()
        {
            last_kp = node.time_s();
            s.gripper_closed = closed;
            s.keypoints = keypoints_from_pose(&s.base_from_ee, &offsets);
            ep.states.push(s);
        }
    }
    let end = node
        .trial_end()?
        .ok_or_else(|| anyhow::anyhow!("no task loaded"))?;
    Ok((ep, end.outcome))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ff-sim's end effector is FF_SIM_TOOL_OFFSET_M from the TCP (the retargeter's default,
    /// the authors' -0.127 m along the hand's axis): the state reports it, and a pose command
    /// of the reported pose holds the arm where it is.
    #[test]
    fn the_simulated_arm_is_commanded_and_reported_at_its_end_effector() {
        for (offset, want) in [
            (None, nalgebra::Vector3::new(0.0, 0.0, -0.127)),
            (Some("0,0,0"), nalgebra::Vector3::zeros()),
            (Some("0.01,0,-0.1"), nalgebra::Vector3::new(0.01, 0.0, -0.1)),
        ] {
            let mut env = feelforce_node::Env::new();
            env.insert("FF_SIM_CAMERA_HZ".into(), "0".into());
            env.insert("FF_SIM_CLOCK".into(), "sim".into());
            if let Some(o) = offset {
                env.insert("FF_SIM_TOOL_OFFSET_M".into(), o.into());
            }
            let mut node = SimNode::from_env(&env, std::path::Path::new(".")).unwrap();
            let base_from_world = feelforce_sim::observe::world_from_base(node.spec()).inverse();
            let state = |node: &mut SimNode, k: i64| {
                let out = node.tick(stamp(node), k).unwrap();
                let s = out.state.unwrap();
                let tcp = base_from_world * node.sim().tcp_pose();
                (s.base_from_ee, tcp)
            };
            let (ee, tcp) = state(&mut node, 0);
            let expected = tcp.translation.vector + tcp.rotation * want;
            assert!(
                (ee.translation.vector - expected).norm() < 1e-9,
                "{offset:?}: {ee:?} vs {expected}"
            );
            assert!(ee.rotation.angle_to(&tcp.rotation) < 1e-9);
            for k in 1..100 {
                node.on_pose(&pose_msg(stamp(&node), ee));
                state(&mut node, k);
            }
            let (ee_after, tcp_after) = state(&mut node, 100);
            let moved = (tcp_after.translation.vector - tcp.translation.vector).norm();
            assert!(moved < 0.003, "{offset:?}: the TCP moved {moved} m");
            assert!((ee_after.translation.vector - ee.translation.vector).norm() < 0.003);
        }
    }

    #[test]
    fn a_teleoperated_robot_records_states_object_points_and_its_fingertip() {
        // 10 N is a firm grasp: fine for the cap, too much for the stacked cups
        let (ep, outcome) = robot_demo(Task::Cap, 1, 10.0, true).unwrap();
        assert_eq!(outcome, Outcome::Success);
        let secs = (ep.states.last().unwrap().header.stamp_ns - ep.states[0].header.stamp_ns)
            as f64
            * 1e-9;
        let rate = (ep.states.len() - 1) as f64 / secs;
        assert!((rate - 30.0).abs() < 1.0, "{rate} Hz");
        assert!(ep.states.iter().all(|s| s.keypoints.len() == 9));
        assert!(ep.states.iter().any(|s| s.gripper_closed));
        assert!(ep.objects.len() + 5 >= ep.states.len());
        assert!(ep.objects.iter().all(|o| o.points.len() == 2));
        assert!(ep.forces.len() > 3 * ep.states.len());
        let peak = ep.forces.iter().map(|f| f.force).fold(0.0, f64::max);
        // in newtons through the fingertip's calibration: 10 N on the pad (plus the touch
        // transient)
        assert!(
            ep.forces
                .iter()
                .all(|f| f.unit == feelforce_schemas::ForceUnit::Newton)
        );
        assert!((7.5..20.0).contains(&peak), "{peak}");
        let (_, cups) = robot_demo(Task::Cups, 1, 10.0, true).unwrap();
        assert_eq!(cups, Outcome::LiftedStack);
    }

    #[test]
    fn a_grasp_force_out_of_the_hands_range_is_named() {
        let e = robot_demo(Task::Egg, 1, 100.0, true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("at most 70 N"), "{e}");
    }
}
