//! # sim: the simulator as a robot with sensors
//!
//! Each `tick` advances the physics by `FF_SIM_TICK_S` and sends the robot state (the TCP in the
//! robot's base frame, the opening, the fingertip force); at `FF_SIM_CAMERA_HZ` both cameras'
//! images (bgr8, `frame_id` = camera); at every tick the fingertip AnySkin's raw frame and its
//! force, through the same schema and baseline rule as ff-glove-source. Targets come from
//! ff-franka-sink's sim backend (`pose`, already limited) and its gripper commands (`gripper`).
//!
//! The simulated AnySkin: five magnetometers with fixed offsets; the centre one (index 0, the
//! one the force is read from) moves by `FF_SIM_SKIN_GAIN` raw units per newton of pad contact
//! force, plus Gaussian noise and a slow baseline drift, seeded.
#![warn(missing_docs)]

use clap::Parser;
use feelforce_anyskin::force::ForceEstimator;
use feelforce_schemas::{
    AnySkinFrame, EePose, ForceSample, ForceUnit, GripperAction, GripperCommand, Header, Image,
    ImageEncoding, Magnetometer, RobotState,
};
use feelforce_sim::{HandCommand, PandaAssets, SceneSpec, Sim};
use nalgebra::{Isometry3, Translation3};

/// Configuration (env `FF_SIM_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-sim")]
pub struct Config {
    /// Simulated seconds per `tick` input.
    #[arg(long, env = "FF_SIM_TICK_S", default_value_t = 0.01)]
    pub tick_s: f64,
    /// Camera image rate, Hz (0: no images).
    #[arg(long, env = "FF_SIM_CAMERA_HZ", default_value_t = 30.0)]
    pub camera_hz: f64,
    /// End the node after this many simulated seconds (0: run until stopped).
    #[arg(long, env = "FF_SIM_DURATION_S", default_value_t = 0.0)]
    pub duration_s: f64,
    /// Sensor id of the fingertip AnySkin.
    #[arg(long, env = "FF_SIM_SKIN_ID", default_value = "robot_finger")]
    pub skin_id: String,
    /// Raw magnetometer units per newton on the pad.
    #[arg(long, env = "FF_SIM_SKIN_GAIN", default_value_t = 12.0)]
    pub skin_gain: f64,
    /// Noise of each magnetometer axis, raw units (standard deviation).
    #[arg(long, env = "FF_SIM_SKIN_NOISE", default_value_t = 0.4)]
    pub skin_noise: f64,
    /// Baseline drift, raw units per second.
    #[arg(long, env = "FF_SIM_SKIN_DRIFT", default_value_t = 0.05)]
    pub skin_drift: f64,
    /// Seed of the sensor noise.
    #[arg(long, env = "FF_SIM_SEED", default_value_t = 1)]
    pub seed: u64,
}

/// What one tick produces.
#[derive(Debug, Default)]
pub struct TickOutput {
    /// The robot.
    pub state: Option<RobotState>,
    /// Camera images due this tick.
    pub images: Vec<Image>,
    /// The fingertip AnySkin frame.
    pub skin: Option<AnySkinFrame>,
    /// Its force, once the baseline is known.
    pub force: Option<ForceSample>,
}

/// A small seeded generator (xorshift64*) with Gaussian samples.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let u = self.uniform().max(1e-12);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The simulator node's state.
pub struct SimNode {
    sim: Sim,
    cfg: Config,
    world_from_base: Isometry3<f64>,
    next_frame_s: f64,
    noise: Noise,
    estimator: ForceEstimator,
    closed: bool,
}

const BASELINE: [[f64; 3]; 5] = [
    [112.0, -48.0, 905.0],
    [-60.0, 75.0, 640.0],
    [30.0, 95.0, 700.0],
    [88.0, -20.0, 610.0],
    [-15.0, -70.0, 655.0],
];
/// Direction of the centre magnetometer's change under pressure (mostly along z).
const PRESS_DIR: [f64; 3] = [0.18, -0.1, 0.98];

impl SimNode {
    /// Builds the scene (the Panda model from `$FF_PANDA_ASSETS`).
    pub fn new(cfg: Config) -> anyhow::Result<Self> {
        anyhow::ensure!(
            cfg.tick_s > 0.0 && cfg.tick_s <= 0.1,
            "FF_SIM_TICK_S = {}: use a tick in (0, 0.1] s",
            cfg.tick_s
        );
        anyhow::ensure!(
            (0.0..=120.0).contains(&cfg.camera_hz),
            "FF_SIM_CAMERA_HZ = {}: use 0 to 120",
            cfg.camera_hz
        );
        let spec = SceneSpec::default();
        let b = spec.base_m;
        let sim = Sim::new(&PandaAssets::from_env()?, &spec)?;
        Ok(Self {
            sim,
            world_from_base: Isometry3::from_parts(
                Translation3::new(b[0], b[1], b[2]),
                Default::default(),
            ),
            next_frame_s: 0.0,
            noise: Noise(cfg.seed.max(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1),
            estimator: ForceEstimator::new(0, 5)?,
            closed: false,
            cfg,
        })
    }

    /// Simulated seconds so far.
    pub fn time_s(&self) -> f64 {
        self.sim.time_s()
    }

    /// Whether `FF_SIM_DURATION_S` has passed.
    pub fn finished(&self) -> bool {
        self.cfg.duration_s > 0.0 && self.sim.time_s() >= self.cfg.duration_s - 1e-9
    }

    /// A limited end-effector target (robot base frame).
    pub fn on_pose(&mut self, p: &EePose) {
        self.sim
            .set_tcp_target(&(self.world_from_base * p.base_from_ee));
    }

    /// A gripper command.
    pub fn on_gripper(&mut self, g: &GripperCommand) {
        match g.action {
            GripperAction::Move | GripperAction::Homing => {
                self.closed = false;
                self.sim.set_hand(HandCommand::Width(g.width_m));
            }
            GripperAction::Grasp => {
                self.closed = true;
                self.sim.set_hand(HandCommand::Squeeze(g.force_n));
            }
            GripperAction::Stop => self
                .sim
                .set_hand(HandCommand::Width(self.sim.gripper_width_m())),
        }
    }

    fn skin_frame(&mut self, header: Header) -> AnySkinFrame {
        let t = self.sim.time_s();
        let f = self.sim.fingertip_force_n();
        let magnetometers = BASELINE
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let mut v = [0.0; 3];
                for k in 0..3 {
                    let press = if i == 0 {
                        self.cfg.skin_gain * f * PRESS_DIR[k]
                    } else {
                        0.0
                    };
                    v[k] = b[k]
                        + self.cfg.skin_drift * t
                        + press
                        + self.cfg.skin_noise * self.noise.gauss();
                }
                Magnetometer {
                    temperature_c: 31.5,
                    bx: v[0] as f32,
                    by: v[1] as f32,
                    bz: v[2] as f32,
                }
            })
            .collect();
        AnySkinFrame {
            header,
            magnetometers,
            unit: "raw".into(),
        }
    }

    /// Advances one tick; `stamp_ns` stamps everything produced.
    pub fn tick(&mut self, stamp_ns: i64, seq: i64) -> anyhow::Result<TickOutput> {
        self.sim.advance(self.cfg.tick_s);
        let mut out = TickOutput::default();
        let skin = self.skin_frame(Header::new(stamp_ns, self.cfg.skin_id.clone()).with_seq(seq));
        if let Some(force) = self.estimator.push(&skin.magnetometers)? {
            out.force = Some(ForceSample {
                header: Header::new(stamp_ns, self.cfg.skin_id.clone()),
                force,
                unit: ForceUnit::RawNorm,
            });
        }
        let width = self.sim.gripper_width_m();
        out.state = Some(RobotState {
            header: Header::new(stamp_ns, "base").with_seq(seq),
            base_from_ee: self.world_from_base.inverse() * self.sim.tcp_pose(),
            gripper_closed: self.closed,
            gripper_width_m: width,
            force: out.force.as_ref().map(|f| f.force).unwrap_or(0.0),
            force_unit: ForceUnit::RawNorm,
            keypoints: vec![],
        });
        out.skin = Some(skin);
        if self.cfg.camera_hz > 0.0 && self.sim.time_s() + 1e-9 >= self.next_frame_s {
            self.next_frame_s += 1.0 / self.cfg.camera_hz;
            for cam in self.sim.camera_names() {
                let rgb = self.sim.render(&cam)?;
                // bgr8, like ff-camera-source
                let mut data = rgb;
                for px in data.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
                let (w, h) = SceneSpec::default().image_px;
                out.images.push(Image {
                    header: Header::new(stamp_ns, cam).with_seq(seq),
                    encoding: ImageEncoding::Bgr8,
                    width: w,
                    height: h,
                    data,
                });
            }
        }
        Ok(out)
    }
}
