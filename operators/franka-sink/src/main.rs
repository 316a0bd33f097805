//! `ff-franka-sink`: the dora node around [`feelforce_franka_sink::Sink`].
//! Inputs: `pose` (ee_pose targets), `gripper` (gripper_command), `estop` (any message latches
//! the e-stop), `tick` (a timer for the watchdog, e.g. `dora/timer/millis/20`), `sim_state`
//! (robot_state from the simulator, sim backend). Outputs: `sim_pose`, `sim_gripper` (to the
//! simulator), `robot_state` (fci backend), `event` (controller_event: clamped, refused,
//! watchdog, estop, fault).

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_franka_sink::fci::FciArm;
use feelforce_franka_sink::{Arm, BackendKind, Config, SimArm, Sink, SinkError};
use feelforce_schemas::{EePose, GripperCommand, Header, RobotState};

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-franka-sink", run)
}

fn run() -> anyhow::Result<()> {
    let cfg = Config::parse();
    let (arm_limits, gripper_limits) = cfg.limits()?;
    let t0 = Instant::now();
    match cfg.backend {
        BackendKind::Sim => {
            let (mut node, events) = DoraNode::init_from_env().context("connecting to dora")?;
            let sink = Sink::new(SimArm::default(), arm_limits, gripper_limits, 0.0)?;
            tracing::info!(
                backend = "sim",
                ?arm_limits,
                ?gripper_limits,
                "franka-sink ready"
            );
            serve(sink, &mut node, events, t0, true)
        }
        BackendKind::Fci => {
            // Connect before joining the dataflow's loop: no robot means a clear error now.
            let arm = FciArm::connect(&cfg).map_err(anyhow::Error::from)?;
            let (mut node, events) = DoraNode::init_from_env().context("connecting to dora")?;
            let sink = Sink::new(arm, arm_limits, gripper_limits, t0.elapsed().as_secs_f64())?;
            tracing::info!(backend = "fci", robot = %cfg.robot_ip, ?arm_limits, "franka-sink ready");
            serve(sink, &mut node, events, t0, false)
        }
    }
}

trait Outbox {
    fn flush(&mut self, node: &mut DoraNode, t_s: f64) -> anyhow::Result<()>;
    fn observe_sim(&mut self, state: RobotState);
}

impl Outbox for SimArm {
    fn flush(&mut self, node: &mut DoraNode, t_s: f64) -> anyhow::Result<()> {
        for p in std::mem::take(&mut self.poses) {
            let msg = EePose {
                header: Header::new((t_s * 1e9) as i64, "base"),
                child_frame_id: "ee".into(),
                base_from_ee: p,
            };
            feelforce_dora::send(node, "sim_pose", &msg)?;
        }
        for g in std::mem::take(&mut self.grippers) {
            let g: GripperCommand = g;
            feelforce_dora::send(node, "sim_gripper", &g)?;
        }
        Ok(())
    }
    fn observe_sim(&mut self, state: RobotState) {
        self.observe(state);
    }
}

impl Outbox for FciArm {
    fn flush(&mut self, node: &mut DoraNode, _t_s: f64) -> anyhow::Result<()> {
        if let Some(s) = self.state()? {
            feelforce_dora::send(node, "robot_state", &s)?;
        }
        Ok(())
    }
    fn observe_sim(&mut self, _state: RobotState) {}
}

/// How long the sim backend waits for queued commands after the simulator ended.
const SIM_GONE_DRAIN: std::time::Duration = std::time::Duration::from_millis(200);

fn serve<A: Arm + Outbox>(
    mut sink: Sink<A>,
    node: &mut DoraNode,
    mut events: feelforce_dora::dora_node_api::EventStream,
    t0: Instant,
    sim: bool,
) -> anyhow::Result<()> {
    let mut result: Result<(), SinkError> = Ok(());
    let mut sim_gone = false;
    loop {
        // Once the simulator has ended, the commands still queued are handled (dora schedules
        // inputs separately: the close of `sim_state` can overtake queued poses), then the node
        // stops when nothing more arrives for a moment, without waiting for its other inputs.
        let next = if sim_gone {
            events.recv_timeout(SIM_GONE_DRAIN)
        } else {
            events.recv()
        };
        let Some(event) = next else { break };
        let (id, metadata, data) = match event {
            Event::Input { id, metadata, data } => (id, metadata, data),
            // the simulator ended: there is no arm left to command
            Event::InputClosed { id } if sim && id.as_str() == "sim_state" => {
                tracing::info!("sim_state closed: the simulator ended; stopping");
                sim_gone = true;
                continue;
            }
            // nothing arrived within SIM_GONE_DRAIN after the simulator ended
            Event::Error(_) if sim_gone => break,
            _ => continue,
        };
        let t = t0.elapsed().as_secs_f64();
        let step: Result<(), SinkError> = match id.as_str() {
            "estop" => sink.estop(t),
            "tick" => sink.on_tick(t).map(|_| ()),
            "pose" => match feelforce_dora::decode::<EePose>(&id, &metadata, &data) {
                Ok(p) => sink.on_pose(t, &p).map(|_| ()),
                Err(e) => {
                    tracing::error!("{e}");
                    Ok(())
                }
            },
            "gripper" => match feelforce_dora::decode::<GripperCommand>(&id, &metadata, &data) {
                Ok(g) => sink.on_gripper(t, &g).map(|_| ()),
                Err(e) => {
                    tracing::error!("{e}");
                    Ok(())
                }
            },
            "sim_state" if sim => match feelforce_dora::decode::<RobotState>(&id, &metadata, &data)
            {
                Ok(s) => {
                    sink.arm().observe_sim(s);
                    sink.pose_known()
                }
                Err(e) => {
                    tracing::error!("{e}");
                    Ok(())
                }
            },
            other => {
                tracing::warn!(input = other, "unknown input ignored");
                Ok(())
            }
        };
        if let Err(e) = step {
            sink.fault(t, &e);
            result = Err(e);
        }
        sink.arm().flush(node, t)?;
        for ev in sink.take_events() {
            feelforce_dora::send(node, "event", &ev)?;
        }
        if result.is_err() {
            break;
        }
    }
    // Leaving (end of stream or a fault): stop the arm.
    let t = t0.elapsed().as_secs_f64();
    let _ = sink.arm().hold();
    let _ = sink.arm().flush(node, t);
    result.map_err(anyhow::Error::from)
}
