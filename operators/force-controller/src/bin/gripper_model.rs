//! `ff-gripper-model`: a gripper squeezing a spring-like object (feelforce-control's model) as a
//! dora node, standing in for a robot and its fingertip AnySkin in tests and demos. At start it
//! sends one `policy` grasp with FF_MODEL_TARGET, then at FF_MODEL_HZ it applies the latest
//! `gripper` command and emits the fingertip `force`; after FF_MODEL_SECONDS it sends an open
//! and ends.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use feelforce_control::model::{GripperModel, Plant};
use feelforce_dora::dora_node_api::{DoraNode, Event};
use feelforce_schemas::{ForceSample, ForceUnit, GripperAction, GripperCommand, Header};

#[derive(Debug, Parser)]
struct Args {
    #[arg(long, env = "FF_MODEL_TARGET", default_value_t = 80.0)]
    target: f64,
    #[arg(long, env = "FF_MODEL_STIFFNESS", default_value_t = 8000.0)]
    stiffness: f64,
    #[arg(long, env = "FF_MODEL_OBJECT_WIDTH_M", default_value_t = 0.05)]
    object_width_m: f64,
    #[arg(long, env = "FF_MODEL_NOISE", default_value_t = 1.0)]
    noise: f64,
    #[arg(long, env = "FF_MODEL_HZ", default_value_t = 200.0)]
    hz: f64,
    #[arg(long, env = "FF_MODEL_SECONDS", default_value_t = 4.0)]
    seconds: f64,
}

fn main() -> ExitCode {
    feelforce_dora::node_main("ff-gripper-model", || -> anyhow::Result<()> {
        let a = Args::parse();
        let model = GripperModel {
            stiffness: a.stiffness,
            object_width_m: a.object_width_m,
            noise: a.noise,
            ..GripperModel::default()
        };
        let mut plant = Plant::new(model, 1);
        let (mut node, mut events) = DoraNode::init_from_env().context("connecting to dora")?;
        let cmd = |action, target: f64| GripperCommand {
            header: Header {
                stamp_ns: feelforce_dora::monotonic_ns(),
                frame_id: "policy".into(),
                seq: None,
            },
            action,
            width_m: model.max_width_m,
            speed_m_s: 0.05,
            force_n: 0.0,
            target_force: Some(target),
        };
        feelforce_dora::send(&mut node, "policy", &cmd(GripperAction::Grasp, a.target))?;
        let period = Duration::from_secs_f64(1.0 / a.hz);
        let dt = period.as_secs_f64();
        let mut closure = 0.0;
        let start = Instant::now();
        let mut next = start;
        let mut seq = 0i64;
        while start.elapsed().as_secs_f64() < a.seconds {
            while let Ok(ev) = events.try_recv() {
                match ev {
                    Event::Input { id, metadata, data } if id.as_str() == "gripper" => {
                        let g: GripperCommand = feelforce_dora::decode(&id, &metadata, &data)?;
                        closure = 1.0 - g.width_m / model.max_width_m;
                    }
                    Event::Stop(feelforce_dora::dora_node_api::StopCause::Manual) => return Ok(()),
                    _ => {}
                }
            }
            let reading = plant.step(dt, closure);
            let f = ForceSample {
                header: Header {
                    stamp_ns: feelforce_dora::monotonic_ns(),
                    frame_id: "robot_finger".into(),
                    seq: Some(seq),
                },
                force: reading,
                unit: ForceUnit::RawNorm,
            };
            seq += 1;
            feelforce_dora::send(&mut node, "force", &f)?;
            next += period;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
        feelforce_dora::send(&mut node, "policy", &cmd(GripperAction::Move, 0.0))?;
        tracing::info!(
            peak_force = plant.peak_force,
            final_force = plant.true_force(),
            "gripper model done"
        );
        std::thread::sleep(Duration::from_millis(200));
        Ok(())
    })
}
