//! Temporal aggregation of overlapping action chunks and the gripper hysteresis (paper,
//! Algorithm "FTF Policy Inference").
//!
//! The chunk predicted at policy step `s` holds the actions for steps `s, s+1, ..., s+C-1`
//! (row 0 is the action to send after the observation of step `s`, i.e. the target of the next
//! frame, as in training). At step `t` every stored chunk that covers `t` votes
//! with weight `exp(-k i)`, `i = 0` for the oldest, and the weights are normalised.

use std::collections::VecDeque;

/// One step of an action chunk in raw units.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionStep {
    /// Robot keypoints, xyz each, metres.
    pub robot_points: Vec<[f64; 3]>,
    pub gripper: f64,
    pub force: f64,
}

/// Keeps the last `C` chunks and blends them.
#[derive(Debug, Clone)]
pub struct TemporalAggregator {
    k: f64,
    chunks: VecDeque<(u64, Vec<ActionStep>)>,
    max_chunk: usize,
}

impl TemporalAggregator {
    /// `k`: the decay constant (paper 0.01); 0 weighs all votes equally.
    pub fn new(k: f64) -> Self {
        TemporalAggregator {
            k: if k.is_finite() { k.max(0.0) } else { 0.0 },
            chunks: VecDeque::new(),
            max_chunk: 0,
        }
    }

    pub fn reset(&mut self) {
        self.chunks.clear();
    }

    /// Stores the chunk predicted at `step` and returns the blended action for `step`.
    /// Steps must not go backwards; a step that does resets the history.
    pub fn push(&mut self, step: u64, chunk: Vec<ActionStep>) -> Option<ActionStep> {
        if self.chunks.back().is_some_and(|(s, _)| *s >= step) {
            self.chunks.clear();
        }
        self.max_chunk = self.max_chunk.max(chunk.len());
        if !chunk.is_empty() {
            self.chunks.push_back((step, chunk));
        }
        let horizon = self.max_chunk as u64;
        while self
            .chunks
            .front()
            .is_some_and(|(s, c)| *s + (c.len() as u64) <= step || step - *s >= horizon)
        {
            self.chunks.pop_front();
        }
        self.at(step)
    }

    /// The blended action for `step` from the chunks stored so far.
    pub fn at(&self, step: u64) -> Option<ActionStep> {
        let votes: Vec<&ActionStep> = self
            .chunks
            .iter()
            .filter_map(|(s, c)| step.checked_sub(*s).and_then(|i| c.get(i as usize)))
            .collect();
        let first = votes.first()?;
        let weights: Vec<f64> = (0..votes.len())
            .map(|i| (-self.k * i as f64).exp())
            .collect();
        let total: f64 = weights.iter().sum();
        let mut out = ActionStep {
            robot_points: vec![[0.0; 3]; first.robot_points.len()],
            gripper: 0.0,
            force: 0.0,
        };
        for (w, v) in weights.iter().zip(&votes) {
            let w = w / total;
            for (o, p) in out.robot_points.iter_mut().zip(&v.robot_points) {
                for a in 0..3 {
                    o[a] += w * p[a];
                }
            }
            out.gripper += w * v.gripper;
            out.force += w * v.force;
        }
        Some(out)
    }

    /// How many chunks vote at the latest step.
    pub fn len(&self) -> usize {
        self.chunks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.chunks.is_empty()
    }
}

/// Binary gripper decision with hysteresis: closes above `close_above`, opens below
/// `open_below` (paper -0.3 / -0.5, gripper values in [-1 open, 1 closed]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperHysteresis {
    pub close_above: f64,
    pub open_below: f64,
    closed: bool,
}

impl GripperHysteresis {
    pub fn new(close_above: f64, open_below: f64) -> Self {
        GripperHysteresis {
            close_above,
            open_below: open_below.min(close_above),
            closed: false,
        }
    }

    /// Feeds one value; returns whether the gripper is closed now. NaN keeps the state.
    pub fn update(&mut self, value: f64) -> bool {
        if value > self.close_above {
            self.closed = true;
        } else if value < self.open_below {
            self.closed = false;
        }
        self.closed
    }

    pub fn closed(&self) -> bool {
        self.closed
    }
}

impl Default for GripperHysteresis {
    fn default() -> Self {
        GripperHysteresis::new(-0.3, -0.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(v: f64) -> ActionStep {
        ActionStep {
            robot_points: vec![[v, 2.0 * v, 0.0]],
            gripper: v,
            force: 10.0 * v,
        }
    }

    #[test]
    fn weights_favour_the_oldest_chunk_and_are_normalised() {
        let mut agg = TemporalAggregator::new(0.5);
        // chunk at step 0 says 1.0 for steps 0..3, chunk at step 1 says 3.0 for steps 1..4
        assert_eq!(agg.push(0, vec![step(1.0); 3]).unwrap().gripper, 1.0);
        let a = agg.push(1, vec![step(3.0); 3]).unwrap();
        let w0 = 1.0;
        let w1 = (-0.5f64).exp();
        let want = (w0 * 1.0 + w1 * 3.0) / (w0 + w1);
        assert!((a.gripper - want).abs() < 1e-12);
        assert!((a.force - 10.0 * want).abs() < 1e-12);
        assert!((a.robot_points[0][1] - 2.0 * want).abs() < 1e-12);
        // at step 3 the first chunk no longer covers the step
        agg.push(2, vec![step(5.0); 3]);
        let a = agg.push(3, vec![step(7.0); 3]).unwrap();
        let ws: Vec<f64> = (0..3).map(|i| (-0.5 * i as f64).exp()).collect();
        let want = (ws[0] * 3.0 + ws[1] * 5.0 + ws[2] * 7.0) / ws.iter().sum::<f64>();
        assert!((a.gripper - want).abs() < 1e-12, "{} {want}", a.gripper);
        assert_eq!(agg.len(), 3);
    }

    #[test]
    fn k_zero_is_a_plain_mean_and_going_back_resets() {
        let mut agg = TemporalAggregator::new(0.0);
        agg.push(10, vec![step(0.0); 5]);
        let a = agg.push(11, vec![step(2.0); 5]).unwrap();
        assert!((a.gripper - 1.0).abs() < 1e-12);
        let a = agg.push(3, vec![step(4.0); 5]).unwrap();
        assert_eq!(a.gripper, 4.0);
        assert_eq!(agg.len(), 1);
    }

    #[test]
    fn hysteresis_holds_between_thresholds() {
        let mut h = GripperHysteresis::default();
        let seq = [-1.0, -0.4, -0.2, -0.4, -0.45, -0.6, -0.35, f64::NAN, 0.9];
        let got: Vec<bool> = seq.iter().map(|&v| h.update(v)).collect();
        assert_eq!(
            got,
            [false, false, true, true, true, false, false, false, true]
        );
    }
}
