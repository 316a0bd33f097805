//! # sim: the simulator as a robot with sensors
//!
//! Each `tick` advances the physics by `FF_SIM_TICK_S` and sends the robot state (the TCP in the
//! robot's base frame, the opening, the fingertip force); at `FF_SIM_CAMERA_HZ` both cameras'
//! images (bgr8, `frame_id` = camera); at every tick the fingertip AnySkin's raw frame and its
//! force, through the same schema and baseline rule as ff-glove-source. Targets come from
//! ff-franka-sink's sim backend (`pose`, already limited) and its gripper commands (`gripper`).
//!
//! The simulated AnySkin (feelforce-sim's `skin`): the robot fingertip's model in robot mode,
//! the glove's in human mode (`FF_SIM_SKIN_MODEL`), two different sensors: five magnetometers
//! whose centre one (index 0, the one the force is read from) moves with the pad's normal force
//! (a saturating gain) and its shear, plus Gaussian noise and a slow baseline drift, seeded;
//! `FF_SIM_SKIN_*` override the model's values. The force is the baseline-subtracted norm, in
//! newtons through `FF_SIM_SKIN_CALIBRATION` (else raw norm units). With `FF_SIM_GLOVE_PORT`
//! (human mode) the glove's frames also go into a pseudo-terminal as an AnySkin board's bytes,
//! for ff-glove-source.
//!
//! `FF_SIM_TASK` loads one of the paper's task scenes (feelforce-sim's `tasks`: bread, cups,
//! egg, chips, cap; layout seeded by `FF_SIM_SEED`) and adds `scene_keypoints`: the task's
//! object points projected into both cameras with detector-like noise (the sim's stand-in for
//! the point tracker), at `FF_SIM_KEYPOINT_HZ`. At the end (`FF_SIM_DURATION_S`) the task's
//! outcome, read from the physics, goes to the log and to `FF_SIM_OUTCOME_FILE` (JSON).
//!
//! `FF_SIM_MODE=human` is the synthetic human demonstrator: the scripted human hand (thumb and
//! index finger) does the task with a force from the task's safe window; the node sends
//! `hand_keypoints` (the hand's 9 keypoints projected into both cameras, noise and misses as a
//! detector has), `scene_keypoints`, the glove's AnySkin (on the thumb pad) as `skin` + `force`,
//! and images if `FF_SIM_CAMERA_HZ` > 0; it ends when the demonstration is over.
#![warn(missing_docs)]

use clap::Parser;
use feelforce_anyskin::calibration::ForceCalibration;
use feelforce_anyskin::force::ForceEstimator;
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port};
use feelforce_schemas::Keypoints2d;
use feelforce_schemas::{
    AnySkinFrame, EePose, ForceSample, ForceUnit, GripperAction, GripperCommand, Header, Image,
    ImageEncoding, RobotState, Tick,
};
use feelforce_sim::observe::{Projector, calibration, human_keypoints, world_from_base};
use feelforce_sim::scene::HUMAN_MAX_WIDTH_M;
use feelforce_sim::tasks::Rng;
use feelforce_sim::{
    Disturbance, Grip, HandCommand, Monitor, Outcome, PandaAssets, SceneSpec, Script, Sim,
    SkinModel, Style, Task, TaskSetup, TraceRow,
};
use nalgebra::Isometry3;

/// What the messages' stamps count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Clock {
    /// The host's monotonic clock when the tick was handled (live runs with other nodes).
    Host,
    /// The node's start plus simulated time (recordings: the pace of the ticks does not matter).
    Sim,
}

/// Who acts in the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The Panda, commanded through `pose` and `gripper`.
    Robot,
    /// The synthetic human demonstrator (needs `FF_SIM_TASK`).
    Human,
}

/// How far below the robot's home TCP the person's hand starts a demonstration, metres.
pub const HUMAN_START_BELOW_HOME_M: f64 = 0.12;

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
    /// Share of the robot meshes' triangles the cameras draw (1: the model's own meshes;
    /// docs/performance.md, "Simulator").
    #[arg(long, env = "FF_SIM_RENDER_MESH_RATIO", default_value_t = feelforce_sim::DEFAULT_RENDER_MESH_RATIO)]
    pub render_mesh_ratio: f32,
    /// End the node after this many simulated seconds (0: run until stopped).
    #[arg(long, env = "FF_SIM_DURATION_S", default_value_t = 0.0)]
    pub duration_s: f64,
    /// Sensor id of the simulated AnySkin (default: robot_finger for the robot, glove for the
    /// human).
    #[arg(long, env = "FF_SIM_SKIN_ID")]
    pub skin_id: Option<String>,
    /// Which sensor's model: robot_finger (the Franka fingertip's skin) or glove (the thumb's);
    /// default: the one of the mode. The two differ in gain, saturation, shear, offsets, noise
    /// and drift (feelforce-sim's `skin`).
    #[arg(long, env = "FF_SIM_SKIN_MODEL", value_parser = ["robot_finger", "glove"])]
    pub skin_model: Option<String>,
    /// Raw magnetometer units per newton on the pad at small forces (default: the model's).
    #[arg(long, env = "FF_SIM_SKIN_GAIN")]
    pub skin_gain: Option<f64>,
    /// Raw units per newton of shear on the pad (default: the model's).
    #[arg(long, env = "FF_SIM_SKIN_SHEAR_GAIN")]
    pub skin_shear_gain: Option<f64>,
    /// Force at which the pad reads half of its small-force gain times the force, N (default:
    /// the model's).
    #[arg(long, env = "FF_SIM_SKIN_SATURATION_N")]
    pub skin_saturation_n: Option<f64>,
    /// Noise of each magnetometer axis, raw units (standard deviation; default: the model's).
    #[arg(long, env = "FF_SIM_SKIN_NOISE")]
    pub skin_noise: Option<f64>,
    /// Baseline drift, raw units per second (default: the model's).
    #[arg(long, env = "FF_SIM_SKIN_DRIFT")]
    pub skin_drift: Option<f64>,
    /// Force calibration of the simulated skin (`feelforce sim force-calibration`, YAML as
    /// `feelforce force-calibration` writes): the `force` output and the robot state's force
    /// in N; unset: raw norm units.
    #[arg(long, env = "FF_SIM_SKIN_CALIBRATION")]
    pub skin_calibration: Option<std::path::PathBuf>,
    /// Human mode: publish a pseudo-terminal at this path and write the glove's frames into
    /// it as an AnySkin board does (binary frames), for ff-glove-source to read.
    #[arg(long, env = "FF_SIM_GLOVE_PORT")]
    pub glove_port: Option<std::path::PathBuf>,
    /// How long the first tick waits for a reader of FF_SIM_GLOVE_PORT, s.
    #[arg(long, env = "FF_SIM_GLOVE_READER_TIMEOUT_S", default_value_t = 30.0)]
    pub glove_reader_timeout_s: f64,
    /// Seed of the sensor noise, the task layout and the demonstrator.
    #[arg(long, env = "FF_SIM_SEED", default_value_t = 1)]
    pub seed: u64,
    /// Task scene (bread, cups, egg, chips, cap); unset: a cube on the table.
    #[arg(long, env = "FF_SIM_TASK")]
    pub task: Option<String>,
    /// Human mode: how the cameras see the human hand: mpl (the MPL hand, posed at every step
    /// on the physical thumb and index, what a hand detector trained on people finds) or
    /// capsules (the physical fingers drawn as they are). The physics and the glove are the
    /// same either way; the projected hand keypoints are the drawn hand's.
    #[arg(long, env = "FF_SIM_HUMAN_HAND", default_value = "mpl", value_parser = ["mpl", "capsules"])]
    pub human_hand: String,
    /// Human mode, the MPL hand: its turn about the pinch axis (the tips' line), degrees; the
    /// wrist toward the cameras' side (positive) or the robot (negative).
    /// The default, -45 (the palm turned up toward the cameras), was chosen by measuring the
    /// detector on one rendered bread demo at -60, -45, -30 and 45 (README, issue #21).
    #[arg(long, env = "FF_SIM_HUMAN_HAND_TILT_DEG", default_value_t = feelforce_sim::scene::MPL_TILT_DEG)]
    pub human_hand_tilt_deg: f64,
    /// Where the end effector that `pose` commands and `robot_state` reports sits, in the
    /// TCP's frame (the point between the fingertip pads), "x,y,z" metres. The default is the
    /// authors' (0.127 m behind the pads along the hand's axis), the retargeter's default
    /// (`FF_RETARGET_TOOL_OFFSET_M`, the same vector): datasets of `preprocess.yml` drive the
    /// simulated Panda as they would the real one.
    #[arg(long, env = "FF_SIM_TOOL_OFFSET_M", default_value = "0,0,-0.127")]
    pub tool_offset_m: String,
    /// Who acts: robot or human.
    #[arg(long, env = "FF_SIM_MODE", value_enum, default_value_t = Mode::Robot)]
    pub mode: Mode,
    /// Rate of the projected keypoints, Hz.
    #[arg(long, env = "FF_SIM_KEYPOINT_HZ", default_value_t = 30.0)]
    pub keypoint_hz: f64,
    /// Pixel noise of the projected keypoints (standard deviation).
    #[arg(long, env = "FF_SIM_KEYPOINT_NOISE_PX", default_value_t = 1.0)]
    pub keypoint_noise_px: f64,
    /// Chance per camera and frame that the hand is missed (as a detector misses).
    #[arg(long, env = "FF_SIM_KEYPOINT_DROPOUT", default_value_t = 0.02)]
    pub keypoint_dropout: f64,
    /// Lockstep: a clock tick not answered for this long (host seconds, counted at timer
    /// ticks) is sent again: an answer lost on the way or a policy restarted by dora's
    /// `restart_policy` does not stall the simulator for good (0: never).
    #[arg(long, env = "FF_SIM_LOCKSTEP_RESEND_S", default_value_t = 1.0)]
    pub lockstep_resend_s: f64,
    /// Rate of the `clock` output in simulated time, Hz: the policy's ticks (0: none).
    #[arg(long, env = "FF_SIM_CLOCK_HZ", default_value_t = 10.0)]
    pub clock_hz: f64,
    /// What the stamps count: host (monotonic clock) or sim (start + simulated time).
    #[arg(long, env = "FF_SIM_CLOCK", value_enum, default_value_t = Clock::Host)]
    pub clock: Clock,
    /// The Panda model folder (.env.sh sets it; a YAML value wins).
    #[arg(long, env = "FF_PANDA_ASSETS")]
    pub panda_assets: Option<std::path::PathBuf>,
    /// Where to write the task's outcome at the end (JSON), if set.
    #[arg(long, env = "FF_SIM_OUTCOME_FILE")]
    pub outcome_file: Option<std::path::PathBuf>,
    /// A disturbance by a person's hand (needs a task): hold (3 N down for a second once the
    /// gripper starts closing), press (4 N down for a second, 0.5 s after the lift) or
    /// reorient (the object turned 25 degrees before the start).
    #[arg(long, env = "FF_SIM_DISTURBANCE", value_parser = Disturbance::parse)]
    pub disturbance: Option<Disturbance>,
    /// Where to write the physics of every tick at the end (CSV: t_s, fingertip force,
    /// finger force on the object, opening, TCP height, TCP turn), if set.
    #[arg(long, env = "FF_SIM_TRACE_FILE")]
    pub trace_file: Option<std::path::PathBuf>,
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
    /// The human hand's keypoints per camera (human mode).
    pub hand_keypoints: Vec<Keypoints2d>,
    /// The task's object points per camera.
    pub scene_keypoints: Vec<Keypoints2d>,
}

/// The end of a task trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialEnd {
    /// The task.
    pub task: Task,
    /// The seed.
    pub seed: u64,
    /// What the physics says.
    pub outcome: Outcome,
    /// Largest finger force on the object, N.
    pub max_force_n: f64,
}

impl TrialEnd {
    /// As one line of JSON.
    pub fn to_json(&self) -> String {
        format!(
            "{{\"task\": \"{}\", \"seed\": {}, \"outcome\": \"{}\", \"success\": {}, \"max_force_n\": {:.3}}}",
            self.task,
            self.seed,
            self.outcome.name(),
            self.outcome == Outcome::Success,
            self.max_force_n
        )
    }
}

/// The simulator node's state.
pub struct SimNode {
    sim: Sim,
    cfg: Config,
    spec: SceneSpec,
    world_from_base: Isometry3<f64>,
    /// The end effector of `pose` and `robot_state` in the TCP's frame.
    tcp_from_ee: Isometry3<f64>,
    next_frame_s: f64,
    next_keypoints_s: f64,
    noise: Rng,
    estimator: ForceEstimator,
    /// The simulated AnySkin, its sensor id and its force calibration.
    skin: SkinModel,
    skin_id: String,
    calibration: Option<ForceCalibration>,
    /// The glove's pseudo-terminal (human mode with FF_SIM_GLOVE_PORT), and whether its
    /// reader has attached.
    glove: Option<feelforce_anyskin::emulator::Pty>,
    glove_attached: bool,
    closed: bool,
    task: Option<(TaskSetup, Monitor)>,
    script: Option<Script>,
    projector: Projector,
    hand_projector: Projector,
    /// When the hand was first told to close, s.
    closing_since: Option<f64>,
    /// When the object was first 3 cm above its start, s.
    lifted_at: Option<f64>,
    /// The object's start height and the TCP's start rotation.
    z0: f64,
    tcp0: nalgebra::UnitQuaternion<f64>,
    force_measured: f64,
    trace: Vec<TraceRow>,
    /// Stamp of the first tick (the sim clock's origin) and ticks so far.
    t0_ns: Option<i64>,
    seq: i64,
    /// When the next `clock` tick is due, simulated s.
    next_clock_s: f64,
    /// Lockstep (`sync` wired): the stamp of the `clock` tick not answered yet, if any.
    lockstep: bool,
    awaiting_ns: Option<i64>,
    /// When the awaited clock tick was last sent (the node's clock, ns), and how many were
    /// sent again.
    awaiting_sent_ns: i64,
    resent_ticks: u64,
    /// Timer ticks that found the simulator waiting for `sync` (not simulated).
    held_ticks: u64,
    /// The stamp of the last simulated tick.
    last_stamp_ns: i64,
}

impl Config {
    /// The end effector in the TCP's frame (`FF_SIM_TOOL_OFFSET_M`, at most 0.5 m away).
    pub fn tcp_from_ee(&self) -> anyhow::Result<Isometry3<f64>> {
        let v = feelforce_node::check::vec3("FF_SIM_TOOL_OFFSET_M", &self.tool_offset_m)
            .map_err(anyhow::Error::msg)?;
        let v = nalgebra::Vector3::from(v);
        anyhow::ensure!(
            v.norm() <= 0.5,
            "FF_SIM_TOOL_OFFSET_M={:?}: the end effector must be at most 0.5 m from the TCP",
            self.tool_offset_m
        );
        Ok(Isometry3::from_parts(
            v.into(),
            nalgebra::UnitQuaternion::identity(),
        ))
    }

    /// Checks every value before the model is loaded: an error names the variable, the value
    /// given and the allowed range.
    pub fn validate(&self) -> anyhow::Result<()> {
        use feelforce_node::check;
        check::above_up_to("FF_SIM_TICK_S", self.tick_s, 0.0, 0.1)
            .and(check::in_range(
                "FF_SIM_CAMERA_HZ",
                self.camera_hz,
                0.0,
                120.0,
            ))
            .and(check::in_range(
                "FF_SIM_HUMAN_HAND_TILT_DEG",
                self.human_hand_tilt_deg,
                -90.0,
                90.0,
            ))
            .and(check::above_up_to(
                "FF_SIM_RENDER_MESH_RATIO",
                self.render_mesh_ratio,
                0.0,
                1.0,
            ))
            .and(check::seconds_or_zero("FF_SIM_DURATION_S", self.duration_s))
            .and(check::seconds_or_zero(
                "FF_SIM_LOCKSTEP_RESEND_S",
                self.lockstep_resend_s,
            ))
            .and(check::non_empty(
                "FF_SIM_SKIN_ID",
                self.skin_id.as_deref().unwrap_or("x"),
            ))
            .and(check::in_range(
                "FF_SIM_SKIN_GAIN",
                self.skin_gain.unwrap_or(1.0),
                0.0,
                1.0e4,
            ))
            .and(check::in_range(
                "FF_SIM_SKIN_SHEAR_GAIN",
                self.skin_shear_gain.unwrap_or(1.0),
                0.0,
                1.0e4,
            ))
            .and(check::above_up_to(
                "FF_SIM_SKIN_SATURATION_N",
                self.skin_saturation_n.unwrap_or(1.0),
                0.0,
                1.0e6,
            ))
            .and(check::in_range(
                "FF_SIM_SKIN_NOISE",
                self.skin_noise.unwrap_or(0.0),
                0.0,
                1.0e4,
            ))
            .and(check::in_range(
                "FF_SIM_SKIN_DRIFT",
                self.skin_drift.unwrap_or(0.0),
                -1.0e4,
                1.0e4,
            ))
            .and(check::seconds_or_zero(
                "FF_SIM_GLOVE_READER_TIMEOUT_S",
                self.glove_reader_timeout_s,
            ))
            .and(check::above_up_to(
                "FF_SIM_KEYPOINT_HZ",
                self.keypoint_hz,
                0.0,
                120.0,
            ))
            .and(check::in_range(
                "FF_SIM_KEYPOINT_NOISE_PX",
                self.keypoint_noise_px,
                0.0,
                100.0,
            ))
            .and(check::in_range(
                "FF_SIM_CLOCK_HZ",
                self.clock_hz,
                0.0,
                1000.0,
            ))
            .map_err(anyhow::Error::msg)?;
        self.tcp_from_ee()?;
        anyhow::ensure!(
            (0.0..1.0).contains(&self.keypoint_dropout),
            "FF_SIM_KEYPOINT_DROPOUT={}: must be a probability from 0 to below 1",
            self.keypoint_dropout
        );
        let task = self
            .task
            .as_deref()
            .map(Task::parse)
            .transpose()
            .map_err(|e| anyhow::anyhow!("FF_SIM_TASK: {e}"))?;
        let human = self.mode == Mode::Human;
        anyhow::ensure!(
            task.is_some() || !human,
            "FF_SIM_MODE=human needs a task: set FF_SIM_TASK (bread, cups, egg, chips, cap)"
        );
        anyhow::ensure!(
            self.glove_port.is_none() || human,
            "FF_SIM_GLOVE_PORT is the human's glove: it needs FF_SIM_MODE=human"
        );
        anyhow::ensure!(
            self.disturbance.is_none() || (task.is_some() && !human),
            "FF_SIM_DISTURBANCE needs a task (FF_SIM_TASK) and the robot (FF_SIM_MODE=robot)"
        );
        Ok(())
    }
}

impl SimNode {
    /// Builds the scene (the Panda model from `$FF_PANDA_ASSETS`).
    pub fn new(cfg: Config) -> anyhow::Result<Self> {
        cfg.validate()?;
        let setup = cfg
            .task
            .as_deref()
            .map(|t| Task::parse(t).map(|t| TaskSetup::new(t, cfg.seed)))
            .transpose()
            .map_err(|e| anyhow::anyhow!("FF_SIM_TASK: {e}"))?;
        let human = cfg.mode == Mode::Human;
        let mut spec = match &setup {
            Some(s) => s.scene(human),
            None => SceneSpec::default(),
        };
        spec.render_mesh_ratio = cfg.render_mesh_ratio;
        spec.human_hand_mpl = human && cfg.human_hand == "mpl";
        spec.human_hand_mpl_tilt_rad = cfg.human_hand_tilt_deg.to_radians();
        // the skin's calibration and the glove's port before the model: a bad file is named
        // without the cost of a compile
        let (skin, skin_id, force_calibration, glove) = Self::skin_setup(&cfg)?;
        let assets = match &cfg.panda_assets {
            Some(dir) => PandaAssets::new(dir)?,
            // in-process runs see the YAML's env only: the process's (.env.sh) then
            None => PandaAssets::from_env()?,
        };
        let mut sim = Sim::new(&assets, &spec)?;
        let mut z0 = 0.0;
        if let Some(s) = &setup {
            let body = s.task.grasped_body();
            let p = sim.body_pose(body)?;
            z0 = p.translation.z;
            if cfg.disturbance == Some(Disturbance::Reorient) {
                let turned = Isometry3::from_parts(
                    p.translation,
                    nalgebra::UnitQuaternion::from_axis_angle(
                        &nalgebra::Vector3::z_axis(),
                        25f64.to_radians(),
                    ) * p.rotation,
                );
                sim.set_free_body_pose(body, &turned)?;
            }
        }
        let task = setup
            .map(|s| Monitor::new(&s, &sim).map(|m| (s, m)))
            .transpose()?;
        let script = match (&task, human) {
            (Some((s, _)), true) => {
                // the person's hand starts at rest below the robot's home, where both cameras
                // see all of it (at the home itself the wrist is above the images' top edge)
                let start =
                    Isometry3::translation(0.0, 0.0, -HUMAN_START_BELOW_HOME_M) * sim.tcp_pose();
                sim.place_human(&start)?;
                Some(Script::demonstrate(s, &start, Style::default(), cfg.seed))
            }
            _ => None,
        };
        let calib = calibration(&spec)?;
        Ok(Self {
            world_from_base: world_from_base(&spec),
            tcp_from_ee: cfg.tcp_from_ee()?,
            projector: Projector::new(calib.clone(), cfg.keypoint_noise_px.min(0.5), 0.0, cfg.seed),
            hand_projector: Projector::new(
                calib,
                cfg.keypoint_noise_px,
                cfg.keypoint_dropout,
                cfg.seed.wrapping_add(1),
            ),
            spec,
            next_frame_s: 0.0,
            next_keypoints_s: 0.0,
            noise: Rng::from_state(cfg.seed.max(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1),
            estimator: ForceEstimator::new(0, 5)?,
            skin,
            skin_id,
            calibration: force_calibration,
            glove,
            glove_attached: false,
            closed: false,
            closing_since: None,
            lifted_at: None,
            z0,
            tcp0: sim.tcp_pose().rotation,
            force_measured: f64::NAN,
            trace: Vec::new(),
            t0_ns: None,
            seq: 0,
            // the first after one period, as a timer's
            next_clock_s: if cfg.clock_hz > 0.0 {
                1.0 / cfg.clock_hz
            } else {
                0.0
            },
            lockstep: false,
            awaiting_ns: None,
            awaiting_sent_ns: 0,
            resent_ticks: 0,
            held_ticks: 0,
            last_stamp_ns: 0,
            task,
            script,
            sim,
            cfg,
        })
    }

    /// The skin's model, id and calibration, and the glove's port, from the configuration.
    #[allow(clippy::type_complexity)]
    fn skin_setup(
        cfg: &Config,
    ) -> anyhow::Result<(
        SkinModel,
        String,
        Option<ForceCalibration>,
        Option<feelforce_anyskin::emulator::Pty>,
    )> {
        let default = match cfg.mode {
            Mode::Robot => "robot_finger",
            Mode::Human => "glove",
        };
        let name = cfg.skin_model.as_deref().unwrap_or(default);
        let mut skin = SkinModel::preset(name).ok_or_else(|| {
            anyhow::anyhow!("FF_SIM_SKIN_MODEL={name}: must be robot_finger or glove")
        })?;
        if let Some(g) = cfg.skin_gain {
            skin.gain_per_n = g;
        }
        if let Some(g) = cfg.skin_shear_gain {
            skin.shear_per_n = g;
        }
        if let Some(n) = cfg.skin_saturation_n {
            skin.saturation_n = n;
        }
        if let Some(n) = cfg.skin_noise {
            skin.noise = n;
        }
        if let Some(d) = cfg.skin_drift {
            skin.drift_per_s = d;
        }
        let id = cfg.skin_id.clone().unwrap_or_else(|| default.to_string());
        let calibration = cfg
            .skin_calibration
            .as_deref()
            .map(ForceCalibration::load)
            .transpose()
            .map_err(|e| anyhow::anyhow!("FF_SIM_SKIN_CALIBRATION: {e}"))?;
        let glove = cfg
            .glove_port
            .as_deref()
            .map(|p| {
                if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(d).map_err(|e| {
                        anyhow::anyhow!(
                            "FF_SIM_GLOVE_PORT {}: creating its folder: {e}",
                            p.display()
                        )
                    })?;
                }
                feelforce_anyskin::emulator::Pty::open(p)
                    .map_err(|e| anyhow::anyhow!("FF_SIM_GLOVE_PORT {}: {e}", p.display()))
            })
            .transpose()?;
        Ok((skin, id, calibration, glove))
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The simulator.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The simulator, to push or hold objects (disturbances).
    pub fn sim_mut(&mut self) -> &mut Sim {
        &mut self.sim
    }

    /// The scene.
    pub fn spec(&self) -> &SceneSpec {
        &self.spec
    }

    /// The task's layout, if a task is loaded.
    pub fn setup(&self) -> Option<&TaskSetup> {
        self.task.as_ref().map(|(s, _)| s)
    }

    /// The finger force on the task's object now (filtered), N; 0 without a task.
    pub fn object_force_n(&self) -> f64 {
        self.task.as_ref().map_or(0.0, |(_, m)| m.force_n())
    }

    /// The task's outcome so far (final once the trial is over).
    pub fn trial_end(&self) -> anyhow::Result<Option<TrialEnd>> {
        let Some((setup, monitor)) = &self.task else {
            return Ok(None);
        };
        Ok(Some(TrialEnd {
            task: setup.task,
            seed: setup.seed,
            outcome: monitor.outcome(&self.sim)?,
            max_force_n: monitor.max_force_n(),
        }))
    }

    /// Simulated seconds so far.
    pub fn time_s(&self) -> f64 {
        self.sim.time_s()
    }

    /// Whether `FF_SIM_DURATION_S` has passed, or the human demonstration is over.
    pub fn finished(&self) -> bool {
        let t = self.sim.time_s();
        let over = self
            .script
            .as_ref()
            .is_some_and(|s| t >= s.duration_s() + 0.5);
        over || (self.cfg.duration_s > 0.0 && t >= self.cfg.duration_s - 1e-9)
    }

    /// A limited end-effector target (robot base frame; the end effector is
    /// `FF_SIM_TOOL_OFFSET_M` from the TCP).
    pub fn on_pose(&mut self, p: &EePose) {
        self.sim
            .set_tcp_target(&(self.world_from_base * p.base_from_ee * self.tcp_from_ee.inverse()));
    }

    /// The end effector that `pose` commands and `robot_state` reports, in the TCP's frame.
    pub fn tcp_from_ee(&self) -> &Isometry3<f64> {
        &self.tcp_from_ee
    }

    /// A gripper command.
    pub fn on_gripper(&mut self, g: &GripperCommand) {
        let closing = match g.action {
            GripperAction::Grasp => true,
            GripperAction::Move => g.width_m < feelforce_sim::MAX_WIDTH_M - 1e-4,
            _ => false,
        };
        if closing && self.closing_since.is_none() {
            self.closing_since = Some(self.sim.time_s());
        }
        match g.action {
            GripperAction::Move | GripperAction::Homing => {
                self.closed = false;
                // a move presses at most with the command's force (the sink sets its limit
                // there); a command without one, with the hand's 70 N
                self.sim.set_width_force_cap(if g.force_n > 0.0 {
                    g.force_n
                } else {
                    feelforce_sim::sim::MAX_FINGER_FORCE_N
                });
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

    fn skin_frame(&mut self, header: Header) -> anyhow::Result<AnySkinFrame> {
        let t = self.sim.time_s();
        let pad = match self.cfg.mode {
            Mode::Robot => self.sim.fingertip_pad(),
            Mode::Human => self.sim.thumb_pad()?,
        };
        Ok(AnySkinFrame {
            header,
            magnetometers: self.skin.frame(pad, t, &mut self.noise),
            unit: "raw".into(),
        })
    }

    /// The skin's sensor id.
    pub fn skin_id(&self) -> &str {
        &self.skin_id
    }

    /// The simulated skin's model.
    pub fn skin_model(&self) -> &SkinModel {
        &self.skin
    }

    /// Reads the skin's force through `calibration` (newtons), or in raw norm units.
    pub fn set_skin_calibration(&mut self, calibration: Option<ForceCalibration>) {
        self.calibration = calibration;
    }

    /// The unit of the `force` output.
    pub fn force_unit(&self) -> ForceUnit {
        if self.calibration.is_some() {
            ForceUnit::Newton
        } else {
            ForceUnit::RawNorm
        }
    }

    /// Waits for the glove port's reader (human mode with FF_SIM_GLOVE_PORT), once: up to
    /// FF_SIM_GLOVE_READER_TIMEOUT_S (0: it must be there already).
    fn attach_glove(&mut self) -> anyhow::Result<()> {
        let Some(pty) = &self.glove else {
            return Ok(());
        };
        if !self.glove_attached {
            let timeout = std::time::Duration::from_secs_f64(self.cfg.glove_reader_timeout_s);
            pty.wait_for_reader(timeout).map_err(|e| {
                anyhow::anyhow!(
                    "FF_SIM_GLOVE_PORT {}: {e} (wire ff-glove-source with FF_GLOVE_PORT at this path)",
                    self.cfg.glove_port.as_deref().unwrap_or(std::path::Path::new("")).display()
                )
            })?;
            self.glove_attached = true;
        }
        Ok(())
    }

    /// Writes the glove's frame into its port (human mode with FF_SIM_GLOVE_PORT); an error
    /// when the reader closed the port or stopped reading.
    fn write_glove(&mut self, frame: &AnySkinFrame) -> anyhow::Result<()> {
        self.attach_glove()?;
        let Some(pty) = &mut self.glove else {
            return Ok(());
        };
        let bytes = feelforce_anyskin::parser::encode(
            feelforce_anyskin::parser::WireFormat::Binary,
            &frame.magnetometers,
        );
        pty.write_all(&bytes).map_err(|e| {
            anyhow::anyhow!(
                "FF_SIM_GLOVE_PORT {}: writing a frame: {e}",
                self.cfg
                    .glove_port
                    .as_deref()
                    .unwrap_or(std::path::Path::new(""))
                    .display()
            )
        })
    }

    /// The demonstrator's command for now (human mode).
    fn demonstrate(&mut self) -> anyhow::Result<()> {
        if let Some(script) = &self.script {
            let (pose, grip) = script.at(self.sim.time_s());
            self.sim.set_human_target(&pose)?;
            self.sim.set_human_hand(match grip {
                Grip::Open => HandCommand::Width(HUMAN_MAX_WIDTH_M),
                Grip::Squeeze(f) => HandCommand::Squeeze(f),
            })?;
        }
        Ok(())
    }

    fn keypoints(&mut self, stamp_ns: i64, seq: i64, out: &mut TickOutput) -> anyhow::Result<()> {
        let base_from_world = self.world_from_base.inverse();
        if let Some((setup, _)) = &self.task {
            let pts: Vec<_> = setup
                .object_points(&self.sim)?
                .iter()
                .map(|p| base_from_world * p)
                .collect();
            out.scene_keypoints = self.projector.project(stamp_ns, seq, "scene", &pts);
        }
        if self.cfg.mode == Mode::Human {
            let pts: Vec<_> = human_keypoints(&mut self.sim)?
                .iter()
                .map(|p| base_from_world * p)
                .collect();
            out.hand_keypoints = self.hand_projector.project(stamp_ns, seq, "ftf9", &pts);
        }
        Ok(())
    }

    /// The disturbance's force on the object for the next tick.
    fn disturb(&mut self) -> anyhow::Result<()> {
        let Some(d) = self.cfg.disturbance else {
            return Ok(());
        };
        let Some((setup, _)) = &self.task else {
            return Ok(());
        };
        let body = setup.task.grasped_body();
        let t = self.sim.time_s();
        if self.lifted_at.is_none() && self.sim.body_pose(body)?.translation.z > self.z0 + 0.03 {
            self.lifted_at = Some(t);
        }
        let (push, down_n) = match d {
            Disturbance::HoldDown => (
                self.closing_since.is_some_and(|c| t >= c && t < c + 1.0),
                3.0,
            ),
            Disturbance::Press => (
                self.lifted_at.is_some_and(|l| t >= l + 0.5 && t < l + 1.5),
                4.0,
            ),
            Disturbance::Reorient => (false, 0.0),
        };
        let f = nalgebra::Vector3::new(0.0, 0.0, if push { -down_n } else { 0.0 });
        self.sim.set_external_force(body, f)?;
        Ok(())
    }

    /// The physics trace so far (kept when `FF_SIM_TRACE_FILE` is set).
    pub fn trace(&self) -> &[TraceRow] {
        &self.trace
    }

    /// Advances one tick; `stamp_ns` stamps everything produced.
    pub fn tick(&mut self, stamp_ns: i64, seq: i64) -> anyhow::Result<TickOutput> {
        let n = (self.cfg.tick_s / self.sim.timestep_s()).round().max(1.0) as usize;
        for _ in 0..n {
            self.demonstrate()?;
            self.sim.step();
        }
        if let Some((_, monitor)) = &mut self.task {
            monitor.observe(&mut self.sim)?;
        }
        self.disturb()?;
        let mut out = TickOutput::default();
        // the skin first: the drawn MPL hand's keypoints recompute the kinematics, and the
        // glove must read the step's contacts whichever hand is drawn
        let skin = self.skin_frame(Header::new(stamp_ns, self.skin_id.clone()).with_seq(seq))?;
        if self.sim.time_s() + 1e-9 >= self.next_keypoints_s {
            self.next_keypoints_s += 1.0 / self.cfg.keypoint_hz;
            self.keypoints(stamp_ns, seq, &mut out)?;
        }
        self.write_glove(&skin)?;
        if let Some(norm) = self.estimator.push(&skin.magnetometers)? {
            let force = match &self.calibration {
                Some(c) => c.apply(norm),
                None => Some(norm),
            };
            out.force = force.map(|force| ForceSample {
                header: Header::new(stamp_ns, self.skin_id.clone()),
                force,
                unit: self.force_unit(),
            });
        }
        let width = self.sim.gripper_width_m();
        if let Some(f) = &out.force {
            self.force_measured = f.force;
        }
        if self.cfg.trace_file.is_some() {
            let tcp = self.sim.tcp_pose();
            self.trace.push(TraceRow {
                t_s: self.sim.time_s(),
                force_measured: self.force_measured,
                object_force_n: self.object_force_n(),
                width_m: width,
                tcp_z_m: tcp.translation.z - self.spec.table_top_m,
                tcp_yaw_rad: (tcp.rotation * self.tcp0.inverse()).scaled_axis().z,
            });
        }
        out.state = Some(RobotState {
            header: Header::new(stamp_ns, "base").with_seq(seq),
            base_from_ee: self.world_from_base.inverse() * self.sim.tcp_pose() * self.tcp_from_ee,
            gripper_closed: self.closed,
            gripper_width_m: width,
            force: out.force.as_ref().map(|f| f.force).unwrap_or(0.0),
            force_unit: self.force_unit(),
            keypoints: vec![],
        });
        out.skin = Some(skin);
        if self.cfg.camera_hz > 0.0 && self.sim.time_s() + 1e-9 >= self.next_frame_s {
            self.next_frame_s += 1.0 / self.cfg.camera_hz;
            // bgr8, like ff-camera-source
            let frames = self.sim.render_all(feelforce_sim::Channels::Bgr)?;
            let (w, h) = self.spec.image_px;
            for (cam, data) in self.sim.camera_names().into_iter().zip(frames) {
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

fn fatal(e: impl std::fmt::Display) -> feelforce_node::NodeError {
    feelforce_node::NodeError::fatal(e)
}

impl SimNode {
    /// Writes the outcome and the trace files, if configured.
    pub fn write_files(&self) -> anyhow::Result<()> {
        use anyhow::Context;
        if let Some(end) = self.trial_end()? {
            tracing::info!(task = %end.task, seed = end.seed, outcome = end.outcome.name(), max_force_n = end.max_force_n, "trial");
            if let Some(path) = &self.cfg.outcome_file {
                std::fs::write(path, end.to_json() + "\n")
                    .with_context(|| format!("writing FF_SIM_OUTCOME_FILE {}", path.display()))?;
            }
        }
        if let Some(path) = &self.cfg.trace_file {
            let mut text = String::from(TraceRow::HEADER);
            text.push('\n');
            for r in &self.trace {
                text.push_str(&r.csv());
                text.push('\n');
            }
            std::fs::write(path, text)
                .with_context(|| format!("writing FF_SIM_TRACE_FILE {}", path.display()))?;
        }
        Ok(())
    }
}

impl SimNode {
    /// An answer stamped `stamp_ns` came (lockstep): if it answers the clock tick awaited,
    /// the tick that sent that clock tick, held until now, is simulated.
    fn answered(&mut self, ctx: &mut Ctx, stamp_ns: i64) -> feelforce_node::Result<Flow> {
        if self.awaiting_ns.is_some_and(|a| stamp_ns >= a) {
            self.awaiting_ns = None;
            return self.advance(ctx);
        }
        Ok(Flow::Continue)
    }

    /// One tick of the simulation: step, send what it observed.
    fn advance(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Flow> {
        // the simulated clock's origin: one tick before the first, so that in a simulated run
        // the stamps are the runner's clock
        // the glove's reader first: the first tick's stamp is taken once it reads
        self.attach_glove().map_err(fatal)?;
        let tick_ns = (self.cfg.tick_s * 1e9).round() as i64;
        let t0 = *self.t0_ns.get_or_insert(ctx.now_ns() - tick_ns);
        let stamp = match self.cfg.clock {
            Clock::Host => ctx.now_ns(),
            Clock::Sim => t0 + ((self.time_s() + self.cfg.tick_s) * 1e9).round() as i64,
        };
        let out = self.tick(stamp, self.seq).map_err(fatal)?;
        self.seq += 1;
        self.last_stamp_ns = stamp;
        if let Some(s) = &out.state {
            ctx.send("robot_state", s)?;
        }
        for img in out.images {
            let output = if img.header.frame_id == "camera_2" {
                "camera_2"
            } else {
                "camera_1"
            };
            ctx.send_owned(output, img)?;
        }
        if let Some(s) = &out.skin {
            ctx.send("skin", s)?;
        }
        if let Some(f) = &out.force {
            ctx.send("force", f)?;
        }
        for k in &out.scene_keypoints {
            ctx.send("scene_keypoints", k)?;
        }
        for k in &out.hand_keypoints {
            ctx.send("hand_keypoints", k)?;
        }
        if self.finished() {
            tracing::info!(simulated_s = self.time_s(), "the trial is over");
            // the glove's board goes away once its reader has read the last frames: the
            // reader sees the port hang up
            if let Some(pty) = self.glove.take() {
                pty.close();
            }
            return Ok(Flow::Stop);
        }
        Ok(Flow::Continue)
    }
}

impl Node for SimNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        match input {
            "tick" if self.awaiting_ns.is_some() => {
                // lockstep: the policy has not answered the last clock tick yet
                self.held_ticks += 1;
                let resend_ns = (self.cfg.lockstep_resend_s * 1e9) as i64;
                if resend_ns > 0
                    && ctx.now_ns().saturating_sub(self.awaiting_sent_ns) >= resend_ns
                    && let Some(stamp) = self.awaiting_ns
                {
                    // lost on the way, or the policy restarted: it answers the same tick
                    tracing::warn!(
                        stamp_ns = stamp,
                        after_s = self.cfg.lockstep_resend_s,
                        "lockstep: the clock tick is not answered; sent again (a lost answer, or a restarted policy)"
                    );
                    ctx.send(
                        "clock",
                        &Tick {
                            header: Header::new(stamp, "sim").with_seq(self.seq - 1),
                        },
                    )?;
                    self.awaiting_sent_ns = ctx.now_ns();
                    self.resent_ticks += 1;
                }
            }
            "tick" => {
                // the clock tick for the time simulated so far goes out before the next step,
                // once everything the last step sent has been handled (in-process: its whole
                // cascade; under dora: a timer period later), so the policy sees that step's
                // observations, the triangulated points included
                if self.cfg.clock_hz > 0.0
                    && self.seq > 0
                    && self.time_s() + 1e-9 >= self.next_clock_s
                {
                    self.next_clock_s += 1.0 / self.cfg.clock_hz;
                    ctx.send(
                        "clock",
                        &Tick {
                            header: Header::new(self.last_stamp_ns, "sim").with_seq(self.seq - 1),
                        },
                    )?;
                    if self.lockstep {
                        // this tick is simulated when the answer comes
                        self.awaiting_ns = Some(self.last_stamp_ns);
                        self.awaiting_sent_ns = ctx.now_ns();
                        return Ok(Flow::Continue);
                    }
                }
                return self.advance(ctx);
            }
            "pose" => {
                let p: EePose = msg.decode(input)?;
                self.on_pose(&p);
                // lockstep: the arm passes the policy's answer on with the target, on this
                // input (so that the answer cannot overtake it); the tick it answers is in
                // its metadata (its stamp is its observation's), or its stamp
                let answers =
                    feelforce_schemas::declared_answers_ns(&msg.meta).unwrap_or(p.header.stamp_ns);
                return self.answered(ctx, answers);
            }
            "sync" => {
                let t: Tick = msg.decode(input)?;
                return self.answered(ctx, t.header.stamp_ns);
            }
            _ => {
                let g: GripperCommand = msg.decode(input)?;
                self.on_gripper(&g);
            }
        }
        Ok(Flow::Continue)
    }

    fn declared_inputs(&mut self, inputs: &[String]) -> feelforce_node::Result<()> {
        self.lockstep = inputs.iter().any(|i| i == "sync");
        Ok(())
    }

    fn on_input_closed(&mut self, _ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        if input == "sync" && self.lockstep {
            tracing::warn!("sync closed: the policy ended; the simulator runs on without lockstep");
            self.lockstep = false;
            self.awaiting_ns = None;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, _ctx: &mut Ctx) -> feelforce_node::Result<()> {
        // stopped before the demonstration's end (a dora stop, an error): the board goes too
        if let Some(pty) = self.glove.take() {
            pty.close();
        }
        if self.held_ticks > 0 {
            tracing::info!(
                held_ticks = self.held_ticks,
                resent_clock_ticks = self.resent_ticks,
                "timer ticks that waited for the policy (lockstep)"
            );
        }
        self.write_files().map_err(fatal)
    }
}

impl NodeDef for SimNode {
    type Config = Config;
    const NAME: &'static str = "ff-sim";
    const ABOUT: &'static str = "the MuJoCo simulator as a robot and its sensors (or the synthetic human demonstrator): targets in, robot state, cameras, fingertip AnySkin and scene points out";

    fn inputs() -> Vec<Port> {
        vec![
            Port::timer("tick", "one physics tick (FF_SIM_TICK_S) each"),
            Port::of::<EePose>(
                "pose",
                "limited end-effector targets (ff-franka-sink's sim_pose)",
            ),
            Port::of::<GripperCommand>(
                "gripper",
                "gripper commands (ff-franka-sink's sim_gripper)",
            ),
            Port::of::<Tick>(
                "sync",
                "lockstep: the tick that sent a `clock` tick is simulated when this answer (ff-policy's step) comes",
            ),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<RobotState>(
                "robot_state",
                "the Panda: TCP in the base frame, opening, fingertip force",
            ),
            Port::of::<Keypoints2d>(
                "scene_keypoints",
                "the task's object points in both cameras (with a task)",
            ),
            Port::of::<Keypoints2d>(
                "hand_keypoints",
                "the human hand's keypoints in both cameras (human mode)",
            ),
            Port::of::<AnySkinFrame>("skin", "the fingertip (or glove) AnySkin's raw frames"),
            Port::of::<ForceSample>("force", "its force"),
            Port::of::<Image>("camera_1", "bgr8 images at FF_SIM_CAMERA_HZ"),
            Port::of::<Image>("camera_2", "bgr8 images at FF_SIM_CAMERA_HZ"),
            Port::of::<Tick>(
                "clock",
                "simulated time at FF_SIM_CLOCK_HZ (a policy's tick), before the next tick's step",
            ),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        SimNode::new(cfg).map_err(|e| feelforce_node::NodeError::Config {
            node: Self::NAME.into(),
            reason: format!("{e:#}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`Config::validate`] refuses every value out of range, naming its variable, before
    /// the model is loaded.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (args, var) in [
            (&["--tick-s", "0"][..], "FF_SIM_TICK_S=0"),
            (&["--tick-s", "nan"][..], "FF_SIM_TICK_S=NaN"),
            (&["--camera-hz", "500"][..], "FF_SIM_CAMERA_HZ=500"),
            (
                &["--render-mesh-ratio", "0"][..],
                "FF_SIM_RENDER_MESH_RATIO=0",
            ),
            (
                &["--render-mesh-ratio", "1.5"][..],
                "FF_SIM_RENDER_MESH_RATIO=1.5",
            ),
            (&["--duration-s=-1"][..], "FF_SIM_DURATION_S=-1"),
            (&["--duration-s", "nan"][..], "FF_SIM_DURATION_S=NaN"),
            (&["--skin-id", ""][..], "FF_SIM_SKIN_ID"),
            (&["--skin-gain", "nan"][..], "FF_SIM_SKIN_GAIN=NaN"),
            (&["--skin-noise=-1"][..], "FF_SIM_SKIN_NOISE=-1"),
            (&["--skin-drift", "inf"][..], "FF_SIM_SKIN_DRIFT=inf"),
            (
                &["--skin-shear-gain", "nan"][..],
                "FF_SIM_SKIN_SHEAR_GAIN=NaN",
            ),
            (
                &["--skin-saturation-n", "0"][..],
                "FF_SIM_SKIN_SATURATION_N=0",
            ),
            (
                &["--glove-reader-timeout-s", "nan"][..],
                "FF_SIM_GLOVE_READER_TIMEOUT_S=NaN",
            ),
            (&["--glove-port", "/tmp/x"][..], "FF_SIM_GLOVE_PORT"),
            (&["--keypoint-hz", "0"][..], "FF_SIM_KEYPOINT_HZ=0"),
            (
                &["--keypoint-noise-px", "nan"][..],
                "FF_SIM_KEYPOINT_NOISE_PX=NaN",
            ),
            (
                &["--keypoint-dropout", "1"][..],
                "FF_SIM_KEYPOINT_DROPOUT=1",
            ),
            (&["--clock-hz=-10"][..], "FF_SIM_CLOCK_HZ=-10"),
            (&["--tool-offset-m", "0,0"][..], "FF_SIM_TOOL_OFFSET_M"),
            (&["--tool-offset-m", "0,nan,0"][..], "FF_SIM_TOOL_OFFSET_M"),
            (&["--tool-offset-m", "0,0,-2"][..], "FF_SIM_TOOL_OFFSET_M"),
            (&["--task", "soup"][..], "FF_SIM_TASK"),
            (&["--mode", "human"][..], "FF_SIM_MODE=human"),
        ] {
            let c = Config::parse_from(
                ["ff-sim", "--panda-assets", "/nonexistent"]
                    .into_iter()
                    .chain(args.iter().copied()),
            );
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(var), "{args:?}: {e}");
            let e = format!("{:#}", SimNode::new(c).err().unwrap());
            assert!(e.contains(var), "checked before the model: {e}");
        }
        assert!(Config::parse_from(["ff-sim"]).validate().is_ok());
    }

    /// A skin calibration file that is missing or not one is named, before the model is
    /// compiled (the Panda assets are not even looked at).
    #[test]
    fn a_bad_skin_calibration_is_named_before_the_model() {
        let dir = std::env::temp_dir().join(format!("ff-sim-cal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.yml");
        std::fs::write(&bad, "kind: spline\n").unwrap();
        for (path, want) in [
            (dir.join("missing.yml"), "missing.yml"),
            (bad.clone(), "bad.yml"),
        ] {
            let c = Config::parse_from([
                "ff-sim",
                "--panda-assets",
                "/nonexistent",
                "--skin-calibration",
                path.to_str().unwrap(),
            ]);
            let e = format!("{:#}", SimNode::new(c).err().unwrap());
            assert!(
                e.contains("FF_SIM_SKIN_CALIBRATION") && e.contains(want),
                "{e}"
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
