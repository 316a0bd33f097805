//! Gripper commands and force-controller events.
//!
//! [`GripperCommand`] payload: struct, one row: `action` (Utf8: `move`, `grasp`, `stop`,
//! `homing`), `width_m` (Float64, target opening), `speed_m_s` (Float64), `force_n` (Float64,
//! grasp force; 0 for move/stop/homing). Every command an operator emits is already clamped by
//! that operator's safety limits; sinks clamp again against the hardware's own.
//!
//! [`ControllerEvent`] payload: struct, one row: `event` (Utf8: `converged`, `timeout`,
//! `ceiling`, `saturated`, `iteration_cap`, `opened`, `trace`), `target_force`,
//! `measured_force`, `gripper_width_m` (Float64), `iteration` (UInt32), `detail` (Utf8). Key `unit`
//! gives the force unit.

use arrow::array::{Array, ArrayRef};
use arrow::datatypes::{DataType, Fields};

use crate::columns::{Columns, build_struct, f64_col, field, u32_col, utf8_col};
use crate::force::{ForceUnit, parse_unit};
use crate::meta::{MetaReader, MetaValue, header_meta, keys};
use crate::{ArrowMessage, Header, Meta, Result, SchemaError};

/// What the gripper should do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperAction {
    /// Move the fingers to `width_m` at `speed_m_s`.
    Move,
    /// Close until an object is held with `force_n`.
    Grasp,
    /// Stop any motion now.
    Stop,
    /// Re-home (calibrate the width).
    Homing,
}

impl GripperAction {
    /// The wire string.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Move => "move",
            Self::Grasp => "grasp",
            Self::Stop => "stop",
            Self::Homing => "homing",
        }
    }

    /// Parses the wire string.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "move" => Self::Move,
            "grasp" => Self::Grasp,
            "stop" => Self::Stop,
            "homing" => Self::Homing,
            _ => return None,
        })
    }
}

/// A command to a gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperCommand {
    /// Stamp of the decision.
    pub header: Header,
    /// Action.
    pub action: GripperAction,
    /// Target opening in metres.
    pub width_m: f64,
    /// Finger speed in m/s.
    pub speed_m_s: f64,
    /// Grasp force in newtons (the gripper's own grasp; 0 with `target_force`).
    pub force_n: f64,
    /// FTF's decision: close until the fingertip force stream reads this (its unit, e.g. raw
    /// AnySkin norm), for a force controller; `None` for every other command (which a force
    /// controller passes on unchanged). Metadata key `target_force`.
    pub target_force: Option<f64>,
}

fn cmd_fields() -> Fields {
    Fields::from(vec![
        field("action", DataType::Utf8),
        field("width_m", DataType::Float64),
        field("speed_m_s", DataType::Float64),
        field("force_n", DataType::Float64),
    ])
}

fn check_non_negative(kind: &'static str, vals: &[(&'static str, f64)]) -> Result<()> {
    for &(f, v) in vals {
        if !v.is_finite() || v < 0.0 {
            return Err(SchemaError::BadValue {
                kind,
                field: f,
                row: 0,
                reason: format!("must be finite and >= 0, got {v}"),
            });
        }
    }
    Ok(())
}

impl ArrowMessage for GripperCommand {
    const KIND: &'static str = "gripper_command";

    fn data_type() -> DataType {
        DataType::Struct(cmd_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        check_non_negative(
            Self::KIND,
            &[
                ("width_m", self.width_m),
                ("speed_m_s", self.speed_m_s),
                ("force_n", self.force_n),
            ],
        )?;
        let arr = build_struct(
            Self::KIND,
            cmd_fields(),
            vec![
                utf8_col([self.action.as_str()]),
                f64_col([self.width_m]),
                f64_col([self.speed_m_s]),
                f64_col([self.force_n]),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        if let Some(t) = self.target_force {
            check_non_negative(Self::KIND, &[("target_force", t)])?;
            meta.insert("target_force".into(), MetaValue::Float(t));
        }
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let target_force = r.opt_f64("target_force")?;
        if let Some(t) = target_force {
            check_non_negative(Self::KIND, &[("target_force", t)])?;
        }
        let c = Columns::new(Self::KIND, array, &cmd_fields())?;
        c.expect_rows(1)?;
        let a = c.utf8("action")?.remove(0);
        let action = GripperAction::parse(&a).ok_or_else(|| SchemaError::BadValue {
            kind: Self::KIND,
            field: "action",
            row: 0,
            reason: format!("unknown action `{a}` (expected move, grasp, stop or homing)"),
        })?;
        let cmd = Self {
            header: r.header()?,
            action,
            width_m: c.f64("width_m")?[0],
            speed_m_s: c.f64("speed_m_s")?[0],
            force_n: c.f64("force_n")?[0],
            target_force,
        };
        check_non_negative(
            Self::KIND,
            &[
                ("width_m", cmd.width_m),
                ("speed_m_s", cmd.speed_m_s),
                ("force_n", cmd.force_n),
            ],
        )?;
        Ok(cmd)
    }
}

/// What the force controller reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerEventKind {
    /// A closing episode started (the policy said grasp with a new force target): the arm
    /// holds its pose until the episode ends (any of the next five).
    Closing,
    /// |F_hat - F| <= eps.
    Converged,
    /// The time budget ran out before convergence.
    Timeout,
    /// The measured force exceeded the hard ceiling; closing stopped and backed off.
    Ceiling,
    /// The gripper reached a width limit before the target force.
    Saturated,
    /// The iteration cap was reached.
    IterationCap,
    /// The gripper was opened (policy said open).
    Opened,
    /// One control iteration, for plotting (F_hat, F, g).
    Trace,
    /// Arm sink: a command was clamped to the limits (workspace box, step, gripper limits).
    Clamped,
    /// Arm sink: a command was refused (non-finite, e-stop latched).
    Refused,
    /// Arm sink: commands stopped coming; the arm was stopped.
    Watchdog,
    /// Arm sink: the e-stop input fired; the arm was stopped and commands are refused.
    EStop,
    /// Arm sink: the robot reported an error (reflex, connection loss).
    Fault,
}

impl ControllerEventKind {
    /// The wire string.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Closing => "closing",
            Self::Converged => "converged",
            Self::Timeout => "timeout",
            Self::Ceiling => "ceiling",
            Self::Saturated => "saturated",
            Self::IterationCap => "iteration_cap",
            Self::Opened => "opened",
            Self::Trace => "trace",
            Self::Clamped => "clamped",
            Self::Refused => "refused",
            Self::Watchdog => "watchdog",
            Self::EStop => "estop",
            Self::Fault => "fault",
        }
    }

    /// Parses the wire string.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "closing" => Self::Closing,
            "converged" => Self::Converged,
            "timeout" => Self::Timeout,
            "ceiling" => Self::Ceiling,
            "saturated" => Self::Saturated,
            "iteration_cap" => Self::IterationCap,
            "opened" => Self::Opened,
            "trace" => Self::Trace,
            "clamped" => Self::Clamped,
            "refused" => Self::Refused,
            "watchdog" => Self::Watchdog,
            "estop" => Self::EStop,
            "fault" => Self::Fault,
            _ => return None,
        })
    }
}

/// One force-controller event.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerEvent {
    /// Stamp.
    pub header: Header,
    /// What happened.
    pub event: ControllerEventKind,
    /// Target force F_hat.
    pub target_force: f64,
    /// Measured force F.
    pub measured_force: f64,
    /// Commanded gripper opening g, metres.
    pub gripper_width_m: f64,
    /// Iteration count in the current closing episode.
    pub iteration: u32,
    /// Unit of the forces.
    pub force_unit: ForceUnit,
    /// Free text for people.
    pub detail: String,
}

fn event_fields() -> Fields {
    Fields::from(vec![
        field("event", DataType::Utf8),
        field("target_force", DataType::Float64),
        field("measured_force", DataType::Float64),
        field("gripper_width_m", DataType::Float64),
        field("iteration", DataType::UInt32),
        field("detail", DataType::Utf8),
    ])
}

impl ArrowMessage for ControllerEvent {
    const KIND: &'static str = "controller_event";

    fn data_type() -> DataType {
        DataType::Struct(event_fields())
    }

    fn to_arrow(&self) -> Result<(ArrayRef, Meta)> {
        let arr = build_struct(
            Self::KIND,
            event_fields(),
            vec![
                utf8_col([self.event.as_str()]),
                f64_col([self.target_force]),
                f64_col([self.measured_force]),
                f64_col([self.gripper_width_m]),
                u32_col([self.iteration]),
                utf8_col([self.detail.as_str()]),
            ],
        )?;
        let mut meta = header_meta(Self::KIND, &self.header);
        meta.insert(
            keys::UNIT.into(),
            MetaValue::Str(self.force_unit.as_str().into()),
        );
        Ok((arr, meta))
    }

    fn from_arrow(array: &dyn Array, meta: &Meta) -> Result<Self> {
        let r = MetaReader::new(Self::KIND, meta)?;
        let c = Columns::new(Self::KIND, array, &event_fields())?;
        c.expect_rows(1)?;
        let e = c.utf8("event")?.remove(0);
        let event = ControllerEventKind::parse(&e).ok_or_else(|| SchemaError::BadValue {
            kind: Self::KIND,
            field: "event",
            row: 0,
            reason: format!("unknown event `{e}`"),
        })?;
        Ok(Self {
            header: r.header()?,
            event,
            target_force: c.f64("target_force")?[0],
            measured_force: c.f64("measured_force")?[0],
            gripper_width_m: c.f64("gripper_width_m")?[0],
            iteration: c.u32("iteration")?[0],
            force_unit: parse_unit(&r)?,
            detail: c.utf8("detail")?.remove(0),
        })
    }
}
