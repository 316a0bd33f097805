//! Limits every arm command goes through before it reaches a robot or the simulator.
//!
//! [`ArmGuard::filter`] takes a target end-effector pose (`base_from_ee`) and returns the pose to
//! send: position clamped into the workspace box (default: the authors' x 0.2-0.75, y -0.4-0.4,
//! z 0.05-0.7 m), then moved at most `max_step_m` and rotated at most `max_step_rad` from the
//! last sent pose, and at most `max_speed_m_s` / `max_speed_rad_s` times the time since it: a
//! flood of targets moves the arm no faster than one target every so often would (in any
//! window of T seconds the arm moves at most `max_step_m + max_speed_m_s * T`). A non-finite
//! target or time is refused. [`ArmGuard::watchdog`] says when commands
//! stopped coming for longer than `watchdog_s` (the sink must then stop the arm). An e-stop
//! latches: every command is refused until [`ArmGuard::reset`].

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// The limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLimits {
    /// Workspace box, lower corner (base frame, metres).
    pub min_m: [f64; 3],
    /// Workspace box, upper corner.
    pub max_m: [f64; 3],
    /// Largest translation per command, metres.
    pub max_step_m: f64,
    /// Largest rotation per command, radians.
    pub max_step_rad: f64,
    /// Largest speed over time, metres per second (the step allowed is this times the time
    /// since the last command, at most `max_step_m`).
    pub max_speed_m_s: f64,
    /// Largest rotational speed over time, radians per second.
    pub max_speed_rad_s: f64,
    /// Longest silence between commands before the arm is stopped, seconds.
    pub watchdog_s: f64,
}

impl Default for ArmLimits {
    fn default() -> Self {
        Self {
            min_m: [0.2, -0.4, 0.05],
            max_m: [0.75, 0.4, 0.7],
            max_step_m: 0.05,
            max_step_rad: 0.3,
            max_speed_m_s: 1.0,
            max_speed_rad_s: 2.5,
            watchdog_s: 0.5,
        }
    }
}

/// Why a command was refused or changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Limited {
    /// Sent as asked.
    No,
    /// Clamped into the box and/or shortened to the step limits.
    Clamped,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The target has NaN or infinite values (or the time does).
    #[error("the target pose is not finite")]
    NonFinite,
    /// The e-stop is latched.
    #[error("e-stop latched: reset before commanding the arm")]
    EStop,
}

/// The guard; one per arm.
#[derive(Debug, Clone)]
pub struct ArmGuard {
    limits: ArmLimits,
    last: Option<Isometry3<f64>>,
    last_t: Option<f64>,
    estop: bool,
}

impl ArmGuard {
    /// A guard with `limits`; `current` is the arm's pose now (the first step is measured from it).
    pub fn new(limits: ArmLimits, current: Option<Isometry3<f64>>) -> Self {
        Self {
            limits,
            last: current,
            last_t: None,
            estop: false,
        }
    }

    /// The limits.
    pub fn limits(&self) -> &ArmLimits {
        &self.limits
    }

    /// Latch the e-stop.
    pub fn estop(&mut self) {
        self.estop = true;
    }

    /// Release the e-stop; the next step is measured from `current`.
    pub fn reset(&mut self, current: Isometry3<f64>) {
        self.estop = false;
        self.last = Some(current);
    }

    /// Whether the e-stop is latched.
    pub fn is_stopped(&self) -> bool {
        self.estop
    }

    /// The pose to send for `target` at time `t_s`.
    pub fn filter(
        &mut self,
        t_s: f64,
        target: &Isometry3<f64>,
    ) -> Result<(Isometry3<f64>, Limited), Refusal> {
        if self.estop {
            return Err(Refusal::EStop);
        }
        let p = target.translation.vector;
        let q = target.rotation;
        if !(p.iter().all(|v| v.is_finite()) && q.coords.iter().all(|v| v.is_finite())) {
            return Err(Refusal::NonFinite);
        }
        if !t_s.is_finite() {
            return Err(Refusal::NonFinite);
        }
        let l = &self.limits;
        // the time since the last command (none yet: the per-command step alone); a clock
        // that ran back gives no motion
        let dt = self.last_t.map_or(f64::INFINITY, |t0| (t_s - t0).max(0.0));
        let max_m = l.max_step_m.min(l.max_speed_m_s * dt);
        let max_rad = l.max_step_rad.min(l.max_speed_rad_s * dt);
        let boxed = Vector3::new(
            p.x.clamp(l.min_m[0], l.max_m[0]),
            p.y.clamp(l.min_m[1], l.max_m[1]),
            p.z.clamp(l.min_m[2], l.max_m[2]),
        );
        let mut limited = if boxed != p {
            Limited::Clamped
        } else {
            Limited::No
        };
        let (pos, rot) = match self.last {
            None => (boxed, q),
            Some(last) => {
                let from = last.translation.vector;
                let d = boxed - from;
                let pos = if d.norm() > max_m {
                    limited = Limited::Clamped;
                    from + d * (max_m / d.norm())
                } else {
                    boxed
                };
                let angle = last.rotation.angle_to(&q);
                let rot = if angle > max_rad {
                    limited = Limited::Clamped;
                    // A half-turn away has no unique path (slerp would panic): hold this step.
                    last.rotation
                        .try_slerp(&q, max_rad / angle, 1e-9)
                        .unwrap_or(last.rotation)
                } else {
                    q
                };
                (pos, rot)
            }
        };
        let out = Isometry3::from_parts(
            Translation3::from(pos),
            UnitQuaternion::new_normalize(rot.into_inner()),
        );
        self.last = Some(out);
        // never back: a command stamped earlier cannot earn its step a second time
        self.last_t = Some(self.last_t.map_or(t_s, |t0| t0.max(t_s)));
        Ok((out, limited))
    }

    /// True when the last command is older than the watchdog period at `t_s` (or none came yet
    /// and `t_s` is past the period since `started_s`).
    pub fn watchdog(&self, t_s: f64, started_s: f64) -> bool {
        t_s - self.last_t.unwrap_or(started_s) > self.limits.watchdog_s
    }
}
