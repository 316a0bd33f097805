//! From magnetometer frames to a force signal.
//!
//! [`ForceEstimator`]: baseline = mean (x, y, z) of the chosen magnetometer over the first
//! `baseline_frames` frames (5 by default, as the paper and the authors' code); force = L2 norm
//! of (x, y, z) - baseline, in raw sensor units ("raw_norm"). No force is produced while the
//! baseline is being taken; [`ForceEstimator::rezero`] takes it again.
//!
//! [`RateAggregator`]: brings the sensor-rate stream (~200 Hz) to a target rate. `Average` (the
//! paper) emits at every tick the mean of the samples since the previous tick; `Nearest` (the
//! authors' code) emits the sample closest in time to the tick. Ticks sit on a fixed grid
//! `k / rate_hz` of the stamps' clock, so two sensors aggregated at the same rate share ticks.

use feelforce_schemas::Magnetometer;

use crate::{AnySkinError, Result};

/// Baseline-subtracted norm of one magnetometer.
#[derive(Debug, Clone)]
pub struct ForceEstimator {
    index: usize,
    baseline_frames: usize,
    sum: [f64; 3],
    seen: usize,
    baseline: Option<[f64; 3]>,
}

impl ForceEstimator {
    /// Use magnetometer `index` (0 = the centre one in the authors' ordering) and a baseline of
    /// `baseline_frames` frames (at least 1).
    pub fn new(index: usize, baseline_frames: usize) -> Result<Self> {
        if baseline_frames == 0 {
            return Err(AnySkinError::Config {
                name: "baseline_frames",
                why: "must be at least 1 (the paper uses 5)".into(),
            });
        }
        Ok(Self {
            index,
            baseline_frames,
            sum: [0.0; 3],
            seen: 0,
            baseline: None,
        })
    }

    /// The magnetometer used.
    pub fn index(&self) -> usize {
        self.index
    }

    /// The baseline, once taken.
    pub fn baseline(&self) -> Option<[f64; 3]> {
        self.baseline
    }

    /// Start taking the baseline again from the next frame.
    pub fn rezero(&mut self) {
        self.sum = [0.0; 3];
        self.seen = 0;
        self.baseline = None;
    }

    /// Feed one frame; the force in raw norm units once the baseline is known. Errors when the
    /// frame has no magnetometer `index`.
    pub fn push(&mut self, frame: &[Magnetometer]) -> Result<Option<f64>> {
        let m = frame.get(self.index).ok_or_else(|| AnySkinError::Config {
            name: "force_magnetometer",
            why: format!(
                "index {} but the frame has {} magnetometers",
                self.index,
                frame.len()
            ),
        })?;
        let v = [f64::from(m.bx), f64::from(m.by), f64::from(m.bz)];
        if !v.iter().all(|x| x.is_finite()) {
            return Ok(None);
        }
        match self.baseline {
            None => {
                for (s, x) in self.sum.iter_mut().zip(v) {
                    *s += x;
                }
                self.seen += 1;
                if self.seen == self.baseline_frames {
                    let n = self.seen as f64;
                    self.baseline = Some(self.sum.map(|s| s / n));
                }
                Ok(None)
            }
            Some(b) => {
                let d = [v[0] - b[0], v[1] - b[1], v[2] - b[2]];
                Ok(Some((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()))
            }
        }
    }
}

/// How samples between ticks become one value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Aggregation {
    /// Mean of the samples since the previous tick (the paper).
    #[default]
    Average,
    /// The sample nearest in time to the tick (the authors' code).
    Nearest,
}

impl std::str::FromStr for Aggregation {
    type Err = AnySkinError;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "average" | "mean" => Ok(Self::Average),
            "nearest" => Ok(Self::Nearest),
            other => Err(AnySkinError::Config {
                name: "aggregate",
                why: format!("unknown aggregation `{other}` (expected average or nearest)"),
            }),
        }
    }
}

/// One aggregated value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggregated {
    /// Tick stamp (for `Average`) or the chosen sample's stamp (for `Nearest`), nanoseconds.
    pub stamp_ns: u64,
    /// The value.
    pub value: f64,
    /// Samples that went into it.
    pub samples: u32,
}

/// Resamples a stamped stream onto a fixed-rate grid.
#[derive(Debug, Clone)]
pub struct RateAggregator {
    mode: Aggregation,
    period_ns: u64,
    /// End of the current window (the next tick).
    tick: Option<u64>,
    sum: f64,
    count: u32,
    /// Last sample seen (for `Nearest`).
    last: Option<(u64, f64)>,
}

impl RateAggregator {
    /// Aggregate to `rate_hz` (> 0) with `mode`.
    pub fn new(rate_hz: f64, mode: Aggregation) -> Result<Self> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1.0e6) {
            return Err(AnySkinError::Config {
                name: "rate_hz",
                why: format!("{rate_hz} (expected a rate in (0, 1e6] Hz; 0 means no aggregation)"),
            });
        }
        let period_ns = (1.0e9 / rate_hz).round() as u64;
        Ok(Self {
            mode,
            period_ns,
            tick: None,
            sum: 0.0,
            count: 0,
            last: None,
        })
    }

    /// The grid period.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Feed a sample (stamps must not go back; an older one is ignored); completed ticks are
    /// appended to `out`. A tick with no sample in its window is skipped, not invented.
    pub fn push(&mut self, stamp_ns: u64, value: f64, out: &mut Vec<Aggregated>) {
        if !value.is_finite() {
            return;
        }
        if let Some((t, _)) = self.last
            && stamp_ns < t
        {
            return;
        }
        let p = self.period_ns;
        let tick = *self.tick.get_or_insert((stamp_ns / p + 1) * p);
        match self.mode {
            Aggregation::Average => {
                if stamp_ns >= tick {
                    if self.count > 0 {
                        out.push(Aggregated {
                            stamp_ns: tick,
                            value: self.sum / f64::from(self.count),
                            samples: self.count,
                        });
                    }
                    self.sum = 0.0;
                    self.count = 0;
                    self.tick = Some((stamp_ns / p + 1) * p);
                }
                self.sum += value;
                self.count += 1;
            }
            Aggregation::Nearest => {
                // Emit every tick passed, each with the nearer of the samples around it.
                let mut t = tick;
                while stamp_ns >= t {
                    let pick = match self.last {
                        Some((ls, lv)) if t - ls <= stamp_ns - t => Some((ls, lv)),
                        _ => Some((stamp_ns, value)),
                    };
                    if let Some((s, v)) = pick {
                        // Ticks farther than a period from any sample are gaps: skip them.
                        if s.abs_diff(t) < p {
                            out.push(Aggregated {
                                stamp_ns: s,
                                value: v,
                                samples: 1,
                            });
                        }
                    }
                    t += p;
                }
                self.tick = Some(t);
            }
        }
        self.last = Some((stamp_ns, value));
    }
}
