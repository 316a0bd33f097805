//! # retargeter: hand keypoints + force -> robot state
//!
//! [`RetargetNode`] turns each triangulated hand (`points_3d`, point set `mediapipe21` or
//! `ftf9`) into a `robot_state` with [`feelforce_geometry::retarget::Retargeter`], and attaches
//! the force aligned by capture stamp: the mean of the force samples since the previous hand
//! frame (paper), or the nearest sample (the authors' code). A hand frame waits until a force
//! sample at or after its stamp arrived (streams are not ordered against each other), so the
//! alignment is the same live and offline. A frame that cannot be retargeted (tips missing,
//! too few points) or has no force within `force_max_gap_ms` is skipped with its reason.
#![warn(missing_docs)]

use std::collections::VecDeque;

use clap::{Parser, ValueEnum};
use feelforce_geometry::GeometryError;
use feelforce_geometry::retarget::{
    GripperPoint, HandLayout, RetargetConfig, Retargeter, default_keypoint_offsets,
};
use feelforce_node::{Ctx, Flow, Message, Node, NodeDef, Port};
use feelforce_schemas::{ForceSample, ForceUnit, Header, Points3d, RobotState};
use nalgebra::Vector3;

/// Gripper position rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum GripperRule {
    /// Midpoint of index and thumb tips (paper).
    Midpoint,
    /// Closest pair of index DIP/tip and thumb IP/tip (authors' code).
    ClosestPair,
}

/// Force aggregation to the camera rate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ForceAggregation {
    /// Mean of the samples since the previous hand frame (paper).
    Mean,
    /// The sample nearest to the hand frame (authors' code).
    Nearest,
}

/// Configuration (env `FF_RETARGET_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-retargeter")]
pub struct Config {
    /// Gripper position rule.
    #[arg(long, env = "FF_RETARGET_GRIPPER_POINT", value_enum, default_value_t = GripperRule::Midpoint)]
    pub gripper_point: GripperRule,
    /// Closed below this index-thumb distance in metres (paper 0.07, authors' code 0.09).
    #[arg(long, env = "FF_RETARGET_CLOSE_M", default_value_t = 0.07)]
    pub close_m: f64,
    /// Gripper point -> end-effector origin in the end-effector frame, "x,y,z" metres.
    #[arg(long, env = "FF_RETARGET_TOOL_OFFSET_M", default_value = "0,0,-0.127")]
    pub tool_offset_m: String,
    /// Robot keypoint offsets in the end-effector frame, "x,y,z;x,y,z;..." (default: the
    /// authors' 9 points, wrist first).
    #[arg(long, env = "FF_RETARGET_KEYPOINTS_M")]
    pub keypoints_m: Option<String>,
    /// Force aggregation.
    #[arg(long, env = "FF_RETARGET_FORCE_AGG", value_enum, default_value_t = ForceAggregation::Mean)]
    pub force_agg: ForceAggregation,
    /// Index-thumb tip distance read as a closed gripper, metres (the authors' rescaling of
    /// the human's distance onto the gripper's range; 0: the distance as it is).
    #[arg(long, env = "FF_RETARGET_WIDTH_CLOSED_M", default_value_t = 0.0)]
    pub width_closed_m: f64,
    /// Tip distance read as the gripper fully open (0.08 m), metres.
    #[arg(long, env = "FF_RETARGET_WIDTH_OPEN_M", default_value_t = 0.08)]
    pub width_open_m: f64,
    /// Largest gap between a hand frame and a usable force sample, milliseconds.
    #[arg(long, env = "FF_RETARGET_FORCE_MAX_GAP_MS", default_value_t = 100.0)]
    pub force_max_gap_ms: f64,
}

/// Errors of the retargeter configuration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RetargeterError {
    /// A vector setting does not parse.
    #[error("{var}: `{value}` is not {expected}")]
    BadVector {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// The expected form.
        expected: &'static str,
    },
    /// The geometry refused the configuration.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// A number setting is out of range (the message names its variable).
    #[error("{0}")]
    Config(String),
}

fn parse_vec3(var: &'static str, s: &str) -> Result<Vector3<f64>, RetargeterError> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| RetargeterError::BadVector {
            var,
            value: s.into(),
            expected: "three comma-separated numbers",
        })?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vector3::new(x, y, z)),
        _ => Err(RetargeterError::BadVector {
            var,
            value: s.into(),
            expected: "three finite comma-separated numbers",
        }),
    }
}

impl Config {
    /// Checks every value before the node starts: an error names the variable, the value
    /// given and the allowed range.
    pub fn validate(&self) -> Result<(), RetargeterError> {
        use feelforce_node::check;
        check::above_up_to("FF_RETARGET_CLOSE_M", self.close_m, 0.0, 1.0)
            .and(check::in_range(
                "FF_RETARGET_WIDTH_CLOSED_M",
                self.width_closed_m,
                0.0,
                1.0,
            ))
            .and(check::above_up_to(
                "FF_RETARGET_WIDTH_OPEN_M",
                self.width_open_m,
                0.0,
                1.0,
            ))
            .and(check::in_range(
                "FF_RETARGET_FORCE_MAX_GAP_MS",
                self.force_max_gap_ms,
                0.0,
                60_000.0,
            ))
            .map_err(RetargeterError::Config)?;
        if self.width_open_m <= self.width_closed_m {
            return Err(RetargeterError::Config(format!(
                "FF_RETARGET_WIDTH_OPEN_M={} must be above FF_RETARGET_WIDTH_CLOSED_M={} (the tip distances read as open and as closed)",
                self.width_open_m, self.width_closed_m
            )));
        }
        // the vectors parse, and the geometry accepts them
        self.retarget_config().map(|_| ())
    }

    /// The geometry configuration this node config describes.
    pub fn retarget_config(&self) -> Result<RetargetConfig, RetargeterError> {
        let keypoints = match &self.keypoints_m {
            None => default_keypoint_offsets(),
            Some(s) => s
                .split(';')
                .map(|p| parse_vec3("FF_RETARGET_KEYPOINTS_M", p))
                .collect::<Result<_, _>>()?,
        };
        let cfg = RetargetConfig {
            gripper_point: match self.gripper_point {
                GripperRule::Midpoint => GripperPoint::Midpoint,
                GripperRule::ClosestPair => GripperPoint::ClosestPair,
            },
            close_threshold_m: self.close_m,
            tool_offset_m: parse_vec3("FF_RETARGET_TOOL_OFFSET_M", &self.tool_offset_m)?,
            keypoint_offsets_m: keypoints,
            width_closed_m: self.width_closed_m,
            width_open_m: self.width_open_m,
            ..Default::default()
        };
        cfg.validate()?;
        Ok(cfg)
    }
}

/// What a hand frame became.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// A robot state to send.
    State(RobotState),
    /// The frame was skipped.
    Skipped {
        /// Stamp of the hand frame.
        stamp_ns: i64,
        /// Why.
        reason: String,
    },
}

/// Stateful core of the node.
pub struct RetargetNode {
    cfg: RetargetConfig,
    agg: ForceAggregation,
    max_gap_ns: i64,
    retargeter: Option<(HandLayout, Retargeter)>,
    forces: VecDeque<ForceSample>,
    hands: VecDeque<Points3d>,
    prev_hand_ns: Option<i64>,
    skipped: u64,
}

const MAX_PENDING_HANDS: usize = 64;

impl RetargetNode {
    /// Builds the node core from its configuration.
    pub fn new(cfg: &Config) -> Result<Self, RetargeterError> {
        cfg.validate()?;
        Ok(Self {
            cfg: cfg.retarget_config()?,
            agg: cfg.force_agg,
            max_gap_ns: (cfg.force_max_gap_ms.max(0.0) * 1e6) as i64,
            retargeter: None,
            forces: VecDeque::new(),
            hands: VecDeque::new(),
            prev_hand_ns: None,
            skipped: 0,
        })
    }

    /// Adds a force sample; returns hand frames it completes.
    pub fn push_force(&mut self, f: ForceSample) -> Vec<Outcome> {
        self.forces.push_back(f);
        self.release(false)
    }

    /// Adds a triangulated hand; returns frames that are complete.
    pub fn push_hand(&mut self, hand: Points3d) -> Vec<Outcome> {
        self.hands.push_back(hand);
        self.release(false)
    }

    /// Releases every pending frame with the forces there are (the force input closed).
    pub fn flush(&mut self) -> Vec<Outcome> {
        self.release(true)
    }

    fn release(&mut self, all: bool) -> Vec<Outcome> {
        let mut out = Vec::new();
        while let Some(h) = self.hands.front() {
            let t = h.header.stamp_ns;
            let covered = self.forces.back().is_some_and(|f| f.header.stamp_ns >= t);
            if !(covered || all || self.hands.len() > MAX_PENDING_HANDS) {
                break;
            }
            let Some(hand) = self.hands.pop_front() else {
                break;
            };
            out.push(self.process(hand));
        }
        // Keep only forces that a future frame can still use.
        if let Some(prev) = self.prev_hand_ns {
            let keep_from = prev.saturating_sub(self.max_gap_ns);
            while self.forces.len() > 1 && self.forces[0].header.stamp_ns < keep_from {
                self.forces.pop_front();
            }
        }
        out
    }

    fn force_at(&self, t: i64) -> Option<(f64, ForceUnit)> {
        let nearest = self
            .forces
            .iter()
            .min_by_key(|f| f.header.stamp_ns.abs_diff(t))
            .filter(|f| f.header.stamp_ns.abs_diff(t) <= self.max_gap_ns.unsigned_abs())
            .map(|f| (f.force, f.unit));
        match self.agg {
            ForceAggregation::Nearest => nearest,
            ForceAggregation::Mean => {
                let from = self
                    .prev_hand_ns
                    .unwrap_or(t.saturating_sub(self.max_gap_ns));
                let window: Vec<_> = self
                    .forces
                    .iter()
                    .filter(|f| f.header.stamp_ns > from && f.header.stamp_ns <= t)
                    .collect();
                match window.first() {
                    Some(first) => Some((
                        window.iter().map(|f| f.force).sum::<f64>() / window.len() as f64,
                        first.unit,
                    )),
                    None => nearest,
                }
            }
        }
    }

    fn process(&mut self, hand: Points3d) -> Outcome {
        let t = hand.header.stamp_ns;
        let skip = |reason: String| Outcome::Skipped {
            stamp_ns: t,
            reason,
        };
        let Some(layout) = HandLayout::parse(&hand.point_set) else {
            return skip(format!(
                "point set `{}` is not a hand (expected mediapipe21 or ftf9)",
                hand.point_set
            ));
        };
        if self.retargeter.as_ref().is_none_or(|(l, _)| *l != layout) {
            match Retargeter::new(self.cfg.clone(), layout) {
                Ok(r) => self.retargeter = Some((layout, r)),
                Err(e) => return skip(e.to_string()),
            }
        }
        let force = self.force_at(t);
        self.prev_hand_ns = Some(t);
        let Some((force, force_unit)) = force else {
            return skip(format!(
                "no force sample within {} ms",
                self.max_gap_ns as f64 / 1e6
            ));
        };
        let pts: Vec<_> = hand
            .points
            .iter()
            .map(|p| p.valid.then_some(p.position_m))
            .collect();
        let Some((_, r)) = self.retargeter.as_mut() else {
            return skip("retargeter not initialised".into());
        };
        match r.retarget(&pts) {
            Ok(s) => Outcome::State(RobotState {
                header: Header {
                    stamp_ns: t,
                    frame_id: hand.header.frame_id.clone(),
                    seq: hand.header.seq,
                },
                base_from_ee: s.base_from_ee,
                gripper_closed: s.gripper_closed,
                gripper_width_m: s.gripper_width_m,
                force,
                force_unit,
                keypoints: s.keypoints,
            }),
            Err(e) => skip(e.to_string()),
        }
    }
}

impl RetargetNode {
    fn emit(&mut self, ctx: &mut Ctx, out: Vec<Outcome>) -> feelforce_node::Result<()> {
        for o in out {
            match o {
                Outcome::State(s) => ctx.send("state", &s)?,
                Outcome::Skipped { stamp_ns, reason } => {
                    self.skipped += 1;
                    tracing::warn!(stamp_ns, "hand frame skipped: {reason}");
                }
            }
        }
        Ok(())
    }
}

impl Node for RetargetNode {
    fn on_input(
        &mut self,
        ctx: &mut Ctx,
        input: &str,
        msg: &Message,
    ) -> feelforce_node::Result<Flow> {
        let out = match input {
            "hand" => self.push_hand(msg.decode(input)?),
            _ => self.push_force(msg.decode(input)?),
        };
        self.emit(ctx, out)?;
        Ok(Flow::Continue)
    }

    fn on_input_closed(&mut self, ctx: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        if input == "force" {
            let out = self.flush();
            self.emit(ctx, out)?;
        }
        Ok(Flow::Continue)
    }

    fn finish(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<()> {
        // frames still waiting for force when the stream ended: send what can be sent
        let out = self.flush();
        self.emit(ctx, out)?;
        tracing::info!(skipped = self.skipped, "retargeter finished");
        Ok(())
    }
}

impl NodeDef for RetargetNode {
    type Config = Config;
    const NAME: &'static str = "ff-retargeter";
    const ABOUT: &'static str = "triangulated hand keypoints + fingertip force -> robot states (end-effector pose, keypoints, gripper state, force)";

    fn inputs() -> Vec<Port> {
        vec![
            Port::of::<Points3d>("hand", "triangulated hand keypoints (mediapipe21 or ftf9)"),
            Port::of::<ForceSample>("force", "the glove's force, aligned by capture stamp"),
        ]
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<RobotState>(
            "state",
            "one robot state per retargeted hand frame",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        RetargetNode::new(&cfg).map_err(|e| feelforce_node::NodeError::config(Self::NAME, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_schemas::Point3dObs;
    use nalgebra::Point3;

    fn cfg(extra: &[&str]) -> Config {
        let mut args = vec!["x"];
        args.extend_from_slice(extra);
        Config::parse_from(args)
    }

    fn hand(stamp: i64, gap: f64) -> Points3d {
        let mut pts: Vec<Point3<f64>> = (0..21)
            .map(|i| {
                Point3::new(
                    0.4 + 0.01 * i as f64,
                    0.002 * (i * i) as f64,
                    0.1 + 0.003 * (i % 5) as f64,
                )
            })
            .collect();
        pts[4] = pts[8] + Vector3::new(0.0, gap, 0.0);
        Points3d {
            header: Header::new(stamp, "base"),
            point_set: "mediapipe21".into(),
            points: pts
                .into_iter()
                .map(|p| Point3dObs {
                    position_m: p,
                    valid: true,
                    reprojection_error_px: Some(0.2),
                })
                .collect(),
        }
    }

    fn force(stamp: i64, v: f64) -> ForceSample {
        ForceSample {
            header: Header::new(stamp, "glove"),
            force: v,
            unit: ForceUnit::RawNorm,
        }
    }

    fn states(o: Vec<Outcome>) -> Vec<RobotState> {
        o.into_iter()
            .filter_map(|o| match o {
                Outcome::State(s) => Some(s),
                Outcome::Skipped { .. } => None,
            })
            .collect()
    }

    #[test]
    fn hand_waits_for_force_and_gets_the_mean_since_the_previous_frame() {
        let mut n = RetargetNode::new(&cfg(&[])).unwrap();
        let ms = 1_000_000;
        for (t, v) in [(0, 10.0), (10, 20.0), (20, 30.0)] {
            assert!(n.push_force(force(t * ms, v)).is_empty());
        }
        assert!(
            states(n.push_hand(hand(33 * ms, 0.05))).is_empty(),
            "waits for force >= 33 ms"
        );
        let s = states(n.push_force(force(40 * ms, 40.0)));
        assert_eq!(s.len(), 1);
        // First frame: window (33 - 100, 33] ms holds 10, 20, 30.
        assert!((s[0].force - 20.0).abs() < 1e-12);
        assert!(s[0].gripper_closed);
        assert_eq!(s[0].keypoints.len(), 9);
        n.push_force(force(50 * ms, 50.0));
        n.push_force(force(60 * ms, 60.0));
        assert!(n.push_hand(hand(66 * ms, 0.12)).is_empty());
        let s = states(n.push_force(force(70 * ms, 70.0)));
        // (33, 66] ms holds 40, 50, 60.
        assert!((s[0].force - 50.0).abs() < 1e-12);
        assert!(!s[0].gripper_closed);
    }

    #[test]
    fn nearest_aggregation_takes_the_nearest_sample() {
        let mut n = RetargetNode::new(&cfg(&["--force-agg", "nearest"])).unwrap();
        let ms = 1_000_000;
        n.push_force(force(0, 1.0));
        n.push_force(force(30 * ms, 2.0));
        n.push_hand(hand(31 * ms, 0.05));
        let s = states(n.push_force(force(45 * ms, 3.0)));
        assert_eq!(s[0].force, 2.0);
    }

    #[test]
    fn a_frame_without_force_nearby_is_skipped_with_the_reason() {
        let mut n = RetargetNode::new(&cfg(&[])).unwrap();
        n.push_hand(hand(0, 0.05));
        let out = n.flush();
        assert!(matches!(&out[0], Outcome::Skipped { reason, .. } if reason.contains("no force")));
    }

    #[test]
    fn bad_vectors_in_the_config_name_the_variable() {
        let c = cfg(&["--tool-offset-m", "0,0"]);
        let err = RetargetNode::new(&c).err().unwrap().to_string();
        assert!(err.contains("FF_RETARGET_TOOL_OFFSET_M"), "{err}");
        let c = cfg(&["--keypoints-m", "0,0,0;1,2,x"]);
        assert!(RetargetNode::new(&c).is_err());
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (args, var) in [
            (&["--close-m", "nan"][..], "FF_RETARGET_CLOSE_M=NaN"),
            (&["--close-m", "0"][..], "FF_RETARGET_CLOSE_M=0"),
            (
                &["--force-max-gap-ms=-1"][..],
                "FF_RETARGET_FORCE_MAX_GAP_MS=-1",
            ),
            (
                &["--force-max-gap-ms", "nan"][..],
                "FF_RETARGET_FORCE_MAX_GAP_MS=NaN",
            ),
            (
                &["--force-max-gap-ms", "1e300"][..],
                "FF_RETARGET_FORCE_MAX_GAP_MS",
            ),
            (
                &["--tool-offset-m", "0,0,inf"][..],
                "FF_RETARGET_TOOL_OFFSET_M",
            ),
            (&["--keypoints-m", "0,0"][..], "FF_RETARGET_KEYPOINTS_M"),
        ] {
            let e = cfg(args).validate().unwrap_err().to_string();
            assert!(e.contains(var), "{args:?}: {e}");
            assert!(RetargetNode::new(&cfg(args)).is_err());
        }
        assert!(cfg(&[]).validate().is_ok());
    }
}
