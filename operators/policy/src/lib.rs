//! The policy node's logic: observation history -> ONNX policy -> temporal aggregation ->
//! end-effector pose (rigid fit of the predicted keypoints) and a gripper command.
//!
//! Action spaces: `ftf` sends `grasp` with the predicted force (the force controller closes until
//! the fingertip reads it); `binary_gripper` sends `grasp` with a fixed force; the continuous
//! baseline sends `move` to the predicted opening. Closing and opening of the binary channel go
//! through the hysteresis.

use std::path::PathBuf;

use clap::Parser;
use feelforce_geometry::retarget::{default_keypoint_offsets, pose_from_keypoints};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port, PortKind};
use feelforce_policy::aggregate::{GripperHysteresis, TemporalAggregator};
use feelforce_policy::runtime::{ObservationHistory, OrtPolicy};
use feelforce_policy::{ActionSpace, PolicyCard};
use feelforce_schemas::ArrowMessage as _;
use feelforce_schemas::{
    ActionChunk, ActionStep, ControllerEvent, ControllerEventKind, EePose, ForceSample, ForceUnit,
    GripperAction, GripperCommand, Header, Points3d, RobotState, Tick,
};
use nalgebra::{Point3, Vector3};

/// Configuration (command line or `FF_POLICY_*` environment variables from the YAML `env:`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-policy")]
pub struct Config {
    /// The exported policy (`policy.onnx` from `feelforce train`).
    #[arg(long, env = "FF_POLICY_MODEL")]
    pub model: PathBuf,
    /// ONNX Runtime intra-op threads.
    #[arg(long, env = "FF_POLICY_THREADS", default_value_t = 1)]
    pub threads: usize,
    /// Temporal aggregation constant k in exp(-k i) (paper 0.01).
    #[arg(long, env = "FF_POLICY_TEMPORAL_K", default_value_t = 0.01)]
    pub temporal_k: f64,
    /// Gripper closes when the aggregated value rises above this (paper -0.3).
    #[arg(long, env = "FF_POLICY_CLOSE_ABOVE", default_value_t = -0.3, allow_hyphen_values = true)]
    pub close_above: f64,
    /// Gripper opens when the aggregated value falls below this (paper -0.5).
    #[arg(long, env = "FF_POLICY_OPEN_BELOW", default_value_t = -0.5, allow_hyphen_values = true)]
    pub open_below: f64,
    /// Opening sent with `move` when the gripper opens, metres (Franka Hand 0.08).
    #[arg(long, env = "FF_POLICY_OPEN_WIDTH_M", default_value_t = 0.08)]
    pub open_width_m: f64,
    /// Finger speed of gripper commands, m/s.
    #[arg(long, env = "FF_POLICY_GRIPPER_SPEED_M_S", default_value_t = 0.1)]
    pub gripper_speed_m_s: f64,
    /// Largest force target passed on (predictions are clamped to [0, this]).
    #[arg(long, env = "FF_POLICY_MAX_FORCE", default_value_t = 200.0)]
    pub max_force: f64,
    /// Grasp force of the binary-gripper baseline (it closes as hard as it can), newtons.
    #[arg(long, env = "FF_POLICY_BINARY_FORCE_N", default_value_t = 70.0)]
    pub binary_force_n: f64,
    /// Robot keypoints as offsets in the end-effector frame, `x,y,z;x,y,z;...` metres; must be
    /// the ones the training data used (default: the authors' 9 points).
    #[arg(long, env = "FF_POLICY_KEYPOINT_OFFSETS")]
    pub keypoint_offsets: Option<String>,
    /// What triggers a policy step: every `robot_state`, a `tick` input (a dora timer), or
    /// every `object_points` (each new camera observation; the action carries its capture
    /// stamp).
    #[arg(long, env = "FF_POLICY_TRIGGER", default_value = "robot_state")]
    pub trigger: String,
    /// Do not step on a robot state older than this at the step's time, s: the action would
    /// start from where the arm was, not where it is. The action carries the state's stamp,
    /// so the sink can tell its age too.
    #[arg(long, env = "FF_POLICY_MAX_OBSERVATION_AGE_S", default_value_t = 0.5)]
    pub max_observation_age_s: f64,
    /// Do not step when an object point was last seen (valid) longer ago than this, s (an
    /// occluded point keeps its last position until then; `inf`: forever).
    #[arg(long, env = "FF_POLICY_MAX_POINTS_AGE_S", default_value_t = 2.0)]
    pub max_points_age_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Policy(#[from] feelforce_policy::PolicyError),
    #[error("config: {0}")]
    Config(String),
    #[error("observation: {0}")]
    Observation(String),
}

impl Config {
    /// Checks every value before the model is loaded: an error names the variable, the value
    /// given and the allowed range (a NaN or negative bound of the gripper commands panicked
    /// at the first command: a clamp with min > max).
    pub fn validate(&self) -> Result<(), NodeError> {
        use feelforce_node::check;
        if !["robot_state", "tick", "object_points"].contains(&self.trigger.as_str()) {
            return Err(NodeError::Config(format!(
                "FF_POLICY_TRIGGER={:?}: use robot_state, tick or object_points",
                self.trigger
            )));
        }
        let age = |var: &str, v: f64| {
            if v == f64::INFINITY {
                Ok(())
            } else {
                check::seconds(var, v).map_err(|e| format!("{e} (or inf: no limit)"))
            }
        };
        check::int_in_range("FF_POLICY_THREADS", self.threads, 0, 64)
            .and(check::at_least(
                "FF_POLICY_TEMPORAL_K",
                self.temporal_k,
                0.0,
            ))
            .and(check::in_range(
                "FF_POLICY_CLOSE_ABOVE",
                self.close_above,
                -1.0,
                1.0,
            ))
            .and(check::in_range(
                "FF_POLICY_OPEN_BELOW",
                self.open_below,
                -1.0,
                1.0,
            ))
            .and(check::above_up_to(
                "FF_POLICY_OPEN_WIDTH_M",
                self.open_width_m,
                0.0,
                1.0,
            ))
            .and(check::above_up_to(
                "FF_POLICY_GRIPPER_SPEED_M_S",
                self.gripper_speed_m_s,
                0.0,
                1.0,
            ))
            .and(check::above("FF_POLICY_MAX_FORCE", self.max_force, 0.0))
            .and(check::at_least(
                "FF_POLICY_BINARY_FORCE_N",
                self.binary_force_n,
                0.0,
            ))
            .and(age(
                "FF_POLICY_MAX_OBSERVATION_AGE_S",
                self.max_observation_age_s,
            ))
            .and(age("FF_POLICY_MAX_POINTS_AGE_S", self.max_points_age_s))
            .map_err(NodeError::Config)?;
        if self.open_below > self.close_above {
            return Err(NodeError::Config(format!(
                "FF_POLICY_OPEN_BELOW={} is above FF_POLICY_CLOSE_ABOVE={}: the hysteresis needs open_below <= close_above",
                self.open_below, self.close_above
            )));
        }
        if let Some(s) = &self.keypoint_offsets {
            parse_offsets(s)?;
        }
        Ok(())
    }
}

/// What one step emits.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    pub pose: EePose,
    pub gripper: GripperCommand,
    pub chunk: ActionChunk,
    /// The gripper observation this step used (+1 closed, -1 open; the opening for the
    /// continuous baseline): sent with the chunk as metadata [`GRIPPER_OBSERVED`].
    pub gripper_observed: f32,
}

/// Metadata key of `chunk` messages: the gripper observation the step used (see
/// [`Action::gripper_observed`]), so a recording shows what the policy saw.
pub const GRIPPER_OBSERVED: &str = "ff.gripper_observed";

fn parse_offsets(s: &str) -> Result<Vec<Vector3<f64>>, NodeError> {
    s.split(';')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            let v: Vec<f64> = p
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| {
                    NodeError::Config(format!("FF_POLICY_KEYPOINT_OFFSETS: offset {p:?}: {e}"))
                })?;
            match v.as_slice() {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(*x, *y, *z)),
                _ => Err(NodeError::Config(format!(
                    "FF_POLICY_KEYPOINT_OFFSETS: offset {p:?}: need three finite numbers x,y,z (metres)"
                ))),
            }
        })
        .collect()
}

/// The node state.
pub struct PolicyNode {
    cfg: Config,
    policy: OrtPolicy,
    card: PolicyCard,
    offsets: Vec<Vector3<f64>>,
    history: ObservationHistory,
    aggregator: TemporalAggregator,
    hysteresis: GripperHysteresis,
    state: Option<RobotState>,
    objects: Vec<Option<[f32; 3]>>,
    /// When each object point was last seen valid, ns.
    objects_ns: Vec<Option<i64>>,
    /// Object points not used yet (tick trigger), oldest first.
    pending_points: std::collections::VecDeque<Points3d>,
    fingertip: Option<ForceSample>,
    step: u64,
    /// The gripper state the policy last commanded (its gripper observation, as in training:
    /// the force controller squeezes with `move` commands, so a robot's own report says open).
    commanded_closed: Option<bool>,
    /// A force controller is closing to this policy's target: no steps until it ends.
    holding: bool,
    /// The robot's node ended (a timer-stepped node stops at the next tick).
    robot_gone: bool,
    gripper_obs: Option<f32>,
}

impl PolicyNode {
    pub fn new(cfg: Config) -> Result<Self, NodeError> {
        cfg.validate()?;
        let policy = OrtPolicy::load(&cfg.model, cfg.threads)?;
        let card = policy.card().clone();
        let offsets = match &cfg.keypoint_offsets {
            Some(s) => parse_offsets(s)?,
            None => default_keypoint_offsets(),
        };
        if offsets.len() != card.model.robot_points {
            return Err(NodeError::Config(format!(
                "{} predicts {} robot keypoints but {} keypoint offsets are configured (FF_POLICY_KEYPOINT_OFFSETS must match the training data)",
                cfg.model.display(),
                card.model.robot_points,
                offsets.len()
            )));
        }
        Ok(PolicyNode {
            history: ObservationHistory::new(card.model.history),
            aggregator: TemporalAggregator::new(cfg.temporal_k),
            hysteresis: GripperHysteresis::new(cfg.close_above, cfg.open_below),
            objects: vec![None; card.model.object_points],
            objects_ns: vec![None; card.model.object_points],
            pending_points: Default::default(),
            card,
            offsets,
            policy,
            state: None,
            fingertip: None,
            step: 0,
            commanded_closed: None,
            holding: false,
            robot_gone: false,
            gripper_obs: None,
            cfg,
        })
    }

    pub fn card(&self) -> &PolicyCard {
        &self.card
    }

    pub fn triggered_by_state(&self) -> bool {
        self.cfg.trigger == "robot_state"
    }

    /// Latest object points; an invalid point keeps its last valid position. Steps the policy
    /// (at the points' stamp) when the trigger is `object_points`.
    pub fn on_object_points(&mut self, p: &Points3d) -> Result<Option<Action>, NodeError> {
        if p.points.len() != self.objects.len() {
            return Err(NodeError::Observation(format!(
                "object_points has {} points, the policy was trained on {}",
                p.points.len(),
                self.objects.len()
            )));
        }
        if self.cfg.trigger == "tick" {
            // used by the first tick after their capture (see `take_points_before`)
            self.pending_points.push_back(p.clone());
            return Ok(None);
        }
        self.use_points(p);
        if self.cfg.trigger == "object_points" {
            self.step(p.header.stamp_ns)
        } else {
            Ok(None)
        }
    }

    fn use_points(&mut self, p: &Points3d) {
        for ((slot, seen), o) in self
            .objects
            .iter_mut()
            .zip(self.objects_ns.iter_mut())
            .zip(&p.points)
        {
            let q = o.position_m;
            if o.valid && q.coords.iter().all(|c| c.is_finite()) {
                *slot = Some([q.x as f32, q.y as f32, q.z as f32]);
                *seen = Some(seen.map_or(p.header.stamp_ns, |t| t.max(p.header.stamp_ns)));
            }
        }
    }

    /// Why the observation is too old to act on at `now_ns`, if it is.
    fn stale(&self, state: &RobotState, now_ns: i64) -> Option<String> {
        let age_s = |stamp: i64| {
            now_ns
                .checked_sub(stamp)
                .map_or(f64::INFINITY, |a| a as f64 * 1e-9)
        };
        let a = age_s(state.header.stamp_ns);
        if a > self.cfg.max_observation_age_s {
            return Some(format!(
                "the robot state is {a:.3} s old at the step (FF_POLICY_MAX_OBSERVATION_AGE_S = {} s): not acting on it",
                self.cfg.max_observation_age_s
            ));
        }
        for (k, seen) in self.objects_ns.iter().enumerate() {
            if let Some(t) = seen {
                let a = age_s(*t);
                if a > self.cfg.max_points_age_s {
                    return Some(format!(
                        "object point {k} was last seen {a:.3} s ago (FF_POLICY_MAX_POINTS_AGE_S = {} s): not acting on it",
                        self.cfg.max_points_age_s
                    ));
                }
            }
        }
        None
    }

    /// Ticked (`FF_POLICY_TRIGGER=tick`): the object points that have come, captured before
    /// `before_ns` (a clock's tick: its time), or all of them (a timer, whose ticks carry no
    /// time). Points captured at the tick's own instant wait for the next tick: in a simulated
    /// lockstep they may or may not have been triangulated by then, and a step must not
    /// depend on which.
    pub fn take_points_before(&mut self, before_ns: Option<i64>) {
        while let Some(p) = self.pending_points.front() {
            if before_ns.is_some_and(|t| p.header.stamp_ns >= t) {
                break;
            }
            let p = self.pending_points.pop_front().expect("a front");
            self.use_points(&p);
        }
    }

    /// Fingertip force (replaces the robot state's force channel when present).
    pub fn on_force(&mut self, f: &ForceSample) {
        if f.force.is_finite() {
            self.fingertip = Some(f.clone());
        }
    }

    /// Robot state; steps the policy when the trigger is `robot_state`.
    pub fn on_robot_state(&mut self, s: &RobotState) -> Result<Option<Action>, NodeError> {
        // A robot reports only its pose (franka-sink): the keypoints follow from the offsets.
        let filled;
        let s = if s.keypoints.is_empty() && self.offsets.len() == self.card.model.robot_points {
            let mut t = s.clone();
            t.keypoints =
                feelforce_geometry::retarget::keypoints_from_pose(&s.base_from_ee, &self.offsets);
            filled = t;
            &filled
        } else {
            s
        };
        if s.keypoints.len() != self.card.model.robot_points {
            return Err(NodeError::Observation(format!(
                "robot_state has {} keypoints, the policy was trained on {}",
                s.keypoints.len(),
                self.card.model.robot_points
            )));
        }
        self.state = Some(s.clone());
        if self.triggered_by_state() {
            self.step(s.header.stamp_ns)
        } else {
            Ok(None)
        }
    }

    /// One policy step at `now_ns`: `None` until a robot state (and, if the model uses them,
    /// every object point) has been seen; an error when they are too old. The action is
    /// stamped with the robot state's stamp (the observation it starts from).
    pub fn step(&mut self, now_ns: i64) -> Result<Option<Action>, NodeError> {
        if self.holding {
            return Ok(None);
        }
        let Some(state) = &self.state else {
            return Ok(None);
        };
        if let Some(why) = self.stale(state, now_ns) {
            return Err(NodeError::Observation(why));
        }
        let stamp_ns = state.header.stamp_ns;
        let Some(objects) = self
            .objects
            .iter()
            .copied()
            .collect::<Option<Vec<[f32; 3]>>>()
        else {
            return Ok(None);
        };
        let robot: Vec<f32> = state
            .keypoints
            .iter()
            .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        let gripper = match self.card.model.action_space {
            ActionSpace::ContinuousGripper => state.gripper_width_m as f32,
            _ => {
                if self.commanded_closed.unwrap_or(state.gripper_closed) {
                    1.0
                } else {
                    -1.0
                }
            }
        };
        let (force, unit) = match &self.fingertip {
            Some(f) => (f.force, f.unit),
            None => (state.force, state.force_unit),
        };
        self.gripper_obs = Some(gripper);
        self.history
            .push(robot, objects.concat(), gripper, force as f32);
        let Some(window) = self.history.window() else {
            return Ok(None);
        };
        let chunk = self.policy.predict(&window)?;
        let steps = chunk.steps(&self.card, 0);
        let blended = self
            .aggregator
            .push(self.step, steps.clone())
            .ok_or_else(|| NodeError::Observation("empty action chunk".into()))?;
        self.step += 1;
        let points: Vec<Point3<f64>> = blended
            .robot_points
            .iter()
            .map(|p| Point3::new(p[0], p[1], p[2]))
            .collect();
        let base_from_ee = pose_from_keypoints(&points, &self.offsets)
            .map_err(|e| NodeError::Observation(format!("pose from predicted keypoints: {e}")))?;
        let header = Header {
            stamp_ns,
            frame_id: "base".into(),
            seq: Some(self.step as i64),
        };
        let cfg = &self.cfg;
        let command = |action, width_m: f64, force_n: f64, target_force| GripperCommand {
            header: header.clone(),
            action,
            width_m,
            speed_m_s: cfg.gripper_speed_m_s,
            force_n,
            target_force,
        };
        let gripper = match self.card.model.action_space {
            ActionSpace::ContinuousGripper => command(
                GripperAction::Move,
                blended.gripper.clamp(0.0, cfg.open_width_m),
                0.0,
                None,
            ),
            space => {
                if self.hysteresis.update(blended.gripper) {
                    if space == ActionSpace::Ftf {
                        // the force controller closes until the fingertip reads it
                        let target = blended.force.clamp(0.0, cfg.max_force);
                        command(GripperAction::Grasp, 0.0, 0.0, Some(target))
                    } else {
                        command(GripperAction::Grasp, 0.0, cfg.binary_force_n, None)
                    }
                } else {
                    command(GripperAction::Move, cfg.open_width_m, 0.0, None)
                }
            }
        };
        self.commanded_closed = Some(gripper.action == GripperAction::Grasp);
        let chunk = ActionChunk {
            header: header.clone(),
            force_unit: unit,
            steps: steps
                .into_iter()
                .map(|s| ActionStep {
                    robot_points: s
                        .robot_points
                        .iter()
                        .map(|p| Point3::new(p[0], p[1], p[2]))
                        .collect(),
                    gripper: s.gripper,
                    force: s.force,
                })
                .collect(),
        };
        Ok(Some(Action {
            pose: EePose {
                header,
                child_frame_id: "ee".into(),
                base_from_ee,
            },
            gripper,
            chunk,
            gripper_observed: self.gripper_obs.unwrap_or(f32::NAN),
        }))
    }

    /// An event of the force controller: `closing` holds the policy (and so the arm) until
    /// the closing episode ends, as the authors' loop blocks until the fingertip reads the
    /// predicted force.
    pub fn on_controller_event(&mut self, e: &ControllerEvent) {
        use ControllerEventKind as K;
        match e.event {
            K::Closing => self.holding = true,
            K::Converged | K::Timeout | K::Ceiling | K::Saturated | K::IterationCap | K::Opened => {
                self.holding = false
            }
            _ => {}
        }
    }

    /// Whether a closing episode holds the policy.
    pub fn holding(&self) -> bool {
        self.holding
    }

    /// The gripper value of the latest observation (+1 closed, -1 open; the opening for the
    /// continuous baseline), if the policy has stepped.
    pub fn gripper_observation(&self) -> Option<f32> {
        self.gripper_obs
    }

    /// The gripper state the policy last commanded, if it has stepped.
    pub fn commanded_closed(&self) -> Option<bool> {
        self.commanded_closed
    }

    /// Forgets history and votes (a new episode).
    pub fn reset(&mut self) {
        self.commanded_closed = None;
        self.holding = false;
        self.pending_points.clear();
        self.history.clear();
        self.aggregator.reset();
        self.hysteresis = GripperHysteresis::new(self.cfg.close_above, self.cfg.open_below);
        self.step = 0;
    }

    pub fn force_unit(&self) -> ForceUnit {
        self.fingertip
            .as_ref()
            .map_or(ForceUnit::RawNorm, |f| f.unit)
    }
}

impl PolicyNode {
    /// Sends an action; `answers_ns`: the clock tick it answers (ff-sim's lockstep), carried
    /// as metadata since the pose's stamp is its observation's.
    fn send(
        ctx: &mut Ctx,
        a: Option<Action>,
        answers_ns: Option<i64>,
    ) -> feelforce_node::Result<()> {
        if let Some(a) = a {
            let encode = |source| feelforce_node::NodeError::Encode {
                output: "ee_pose".into(),
                source,
            };
            let (data, mut meta) = a.pose.to_arrow().map_err(encode)?;
            if let Some(t) = answers_ns {
                meta.insert(
                    feelforce_schemas::meta::keys::ANSWERS_NS.into(),
                    feelforce_schemas::MetaValue::Int(t),
                );
            }
            ctx.send_raw("ee_pose", data, meta);
            ctx.send("gripper_command", &a.gripper)?;
            let (data, mut meta) =
                a.chunk
                    .to_arrow()
                    .map_err(|source| feelforce_node::NodeError::Encode {
                        output: "chunk".into(),
                        source,
                    })?;
            meta.insert(
                GRIPPER_OBSERVED.into(),
                feelforce_schemas::MetaValue::Float(a.gripper_observed as f64),
            );
            ctx.send_raw("chunk", data, meta);
        }
        Ok(())
    }
}

fn obs(input: &str, e: NodeError) -> feelforce_node::NodeError {
    match e {
        // a bad observation is reported and skipped; nothing is sent for it
        NodeError::Observation(_) => feelforce_node::NodeError::input(input, e),
        other => feelforce_node::NodeError::fatal(other),
    }
}

impl Node for PolicyNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let action = match input {
            "robot_state" => {
                let s: RobotState = msg.decode(input)?;
                self.on_robot_state(&s).map_err(|e| obs(input, e))?
            }
            "object_points" => {
                let p: Points3d = msg.decode(input)?;
                self.on_object_points(&p).map_err(|e| obs(input, e))?
            }
            "force" => {
                let f: ForceSample = msg.decode(input)?;
                self.on_force(&f);
                None
            }
            "gripper_events" => {
                let e: ControllerEvent = msg.decode(input)?;
                self.on_controller_event(&e);
                None
            }
            "tick" if self.robot_gone => {
                tracing::info!("robot_state closed: the robot's node ended; stopping");
                return Ok(Flow::Stop);
            }
            "tick" => {
                // a clock's tick (ff-sim's `clock`) carries the graph's time; a timer does not
                let clock_ns = match msg.kind() {
                    Some(k) if k == Tick::KIND => Some(msg.decode::<Tick>(input)?.header.stamp_ns),
                    _ => None,
                };
                let stamp_ns = clock_ns.unwrap_or_else(|| ctx.now_ns());
                // another trigger steps the policy; a tick wired in anyway is only answered
                let stepped = if self.cfg.trigger == "tick" {
                    self.take_points_before(clock_ns);
                    self.step(stamp_ns).map_err(|e| obs(input, e))
                } else {
                    Ok(None)
                };
                // Every tick is answered (the simulator's lockstep waits on it): by the action's
                // target, or by `step` when there is none. One answer on one path: dora keeps
                // the order within an input, not across inputs, so a second answer on another
                // input could overtake the target.
                let acted = matches!(stepped, Ok(Some(_)));
                let result = match stepped {
                    Ok(a) => Self::send(ctx, a, clock_ns),
                    Err(e) => Err(e),
                };
                if !acted {
                    ctx.send(
                        "step",
                        &Tick {
                            header: Header::new(stamp_ns, "policy"),
                        },
                    )?;
                }
                result?;
                return Ok(Flow::Continue);
            }
            _ => {
                // reset: any message starts a new episode
                self.reset();
                tracing::info!("policy reset: history and votes cleared");
                None
            }
        };
        Self::send(ctx, action, None)?;
        Ok(Flow::Continue)
    }

    fn on_input_closed(&mut self, _ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        // Stepped by robot states, the node ends once every input is closed; stepped by a
        // timer it would run on, so it stops at the next tick (dora may announce the close
        // before the last queued states, which are still handled until then).
        if input == "robot_state" {
            self.robot_gone = true;
        }
        // a clock that ended (the simulator's) will step it no more
        if input == "tick" && self.cfg.trigger == "tick" {
            tracing::info!("tick closed: nothing steps the policy any more; stopping");
            return Ok(Flow::Stop);
        }
        Ok(Flow::Continue)
    }
}

impl NodeDef for PolicyNode {
    type Config = Config;
    const NAME: &'static str = "ff-policy";
    const ABOUT: &'static str = "the trained policy (ONNX): observations -> action chunks -> temporal aggregation -> end-effector pose and gripper command";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<RobotState>(
                "robot_state",
                "the robot (steps the policy with FF_POLICY_TRIGGER=robot_state)",
            ),
            Port::of::<Points3d>(
                "object_points",
                "triangulated object points (steps it with FF_POLICY_TRIGGER=object_points)",
            ),
            Port::of::<ForceSample>("force", "the fingertip force (replaces the robot state's)"),
            Port::of::<ControllerEvent>(
                "gripper_events",
                "the force controller's events: closing holds the policy until the episode ends",
            ),
            Port::timer(
                "tick",
                "a timer or a clock (ff-sim's `clock`; steps it with FF_POLICY_TRIGGER=tick)",
            ),
            Port {
                id: "reset",
                kind: PortKind::Any,
                doc: "any message: a new episode",
            },
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![
            Port::of::<EePose>("ee_pose", "the target pose (base frame)"),
            Port::of::<GripperCommand>(
                "gripper_command",
                "FTF: grasp with target_force; baselines: their own commands",
            ),
            Port::of::<ActionChunk>(
                "chunk",
                "the raw prediction; metadata ff.gripper_observed: the gripper state it saw",
            ),
            Port::of::<Tick>(
                "step",
                "a tick answered without an action (its stamp; an action's target answers otherwise): ff-sim's lockstep",
            ),
        ]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let node =
            PolicyNode::new(cfg).map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))?;
        let card = node.card();
        tracing::info!(
            action_space = card.model.action_space.name(),
            robot_points = card.model.robot_points,
            object_points = card.model.object_points,
            history = card.model.history,
            chunk = card.model.chunk,
            step = card.step,
            "policy loaded"
        );
        Ok(node)
    }
}

#[cfg(test)]
mod tests;
