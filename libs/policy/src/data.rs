//! Training windows: `H` frames of history (the first frame repeated at an episode's start) and
//! the next `C` frames as the target chunk (the last frame repeated at its end).

use candle_core::Device;

use crate::config::{ActionSpace, Normalization, PolicyConfig, Range};
use crate::model::{ChunkBatch, ObsBatch, obs_batch};
use crate::rng::Rng;
use crate::{PolicyError, Result};

/// One demonstration in robot-frame tracks, frame-major flat arrays.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Episode {
    pub len: usize,
    /// `len x robot_points x 3`.
    pub robot_points: Vec<f32>,
    /// `len x object_points x 3` (the triangulated points).
    pub object_points: Vec<f32>,
    /// Other estimates of the object points (one per camera, say): training picks one of
    /// `object_points` and these at random per sample (the authors' camera-view augmentation).
    pub object_point_views: Vec<Vec<f32>>,
    /// `len` values: binary gripper in [-1 open, 1 closed], or the opening in metres for the
    /// continuous-gripper action space.
    pub gripper: Vec<f32>,
    /// `len` values.
    pub force: Vec<f32>,
}

impl Episode {
    pub fn validate(&self, cfg: &PolicyConfig, index: usize) -> Result<()> {
        let want = [
            (
                "robot_points",
                self.robot_points.len(),
                self.len * cfg.robot_points * 3,
            ),
            (
                "object_points",
                self.object_points.len(),
                self.len * cfg.object_points * 3,
            ),
            ("gripper", self.gripper.len(), self.len),
            ("force", self.force.len(), self.len),
        ];
        for (name, got, want) in want {
            if got != want {
                return Err(PolicyError::Dataset(format!(
                    "episode {index}: {name} has {got} values, expected {want}"
                )));
            }
        }
        for (v, view) in self.object_point_views.iter().enumerate() {
            if view.len() != self.object_points.len() {
                return Err(PolicyError::Dataset(format!(
                    "episode {index}: object point view {v} has {} values, expected {}",
                    view.len(),
                    self.object_points.len()
                )));
            }
        }
        if self.len == 0 {
            return Err(PolicyError::Dataset(format!("episode {index} is empty")));
        }
        let finite = |xs: &[f32]| xs.iter().all(|x| x.is_finite());
        if !(finite(&self.robot_points)
            && finite(&self.object_points)
            && finite(&self.gripper)
            && finite(&self.force))
        {
            return Err(PolicyError::Dataset(format!(
                "episode {index} holds NaN or infinite values (run `feelforce dataset check`)"
            )));
        }
        Ok(())
    }
}

fn range_of(values: &[f32], width: usize) -> Range {
    let mut min = vec![f64::INFINITY; width];
    let mut max = vec![f64::NEG_INFINITY; width];
    for row in values.chunks(width.max(1)) {
        for (i, &v) in row.iter().enumerate() {
            min[i] = min[i].min(v as f64);
            max[i] = max[i].max(v as f64);
        }
    }
    for i in 0..width {
        if !min[i].is_finite() {
            min[i] = 0.0;
            max[i] = 1.0;
        }
    }
    Range::new(min, max)
}

/// Min-max statistics over a set of episodes (what the dataset's stats.json also holds).
pub fn normalization_of(cfg: &PolicyConfig, episodes: &[Episode]) -> Normalization {
    let cat = |f: &dyn Fn(&Episode) -> &[f32]| -> Vec<f32> {
        episodes.iter().flat_map(|e| f(e).iter().copied()).collect()
    };
    let mut objects = cat(&|e| &e.object_points);
    for e in episodes {
        for v in &e.object_point_views {
            objects.extend_from_slice(v);
        }
    }
    let mut gripper = range_of(&cat(&|e| &e.gripper), 1);
    if cfg.action_space != ActionSpace::ContinuousGripper {
        // binary gripper: always the full [-1, 1] so the hysteresis thresholds keep their meaning
        gripper = Range::new(vec![-1.0], vec![1.0]);
    }
    Normalization {
        robot_points: range_of(&cat(&|e| &e.robot_points), 3 * cfg.robot_points),
        object_points: range_of(&objects, 3 * cfg.object_points),
        gripper,
        force: range_of(&cat(&|e| &e.force), 1),
    }
}

/// A training sample position.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sample {
    pub episode: usize,
    pub frame: usize,
}

/// Episodes plus the sampling of windows.
#[derive(Debug, Clone)]
pub struct Windows<'e> {
    cfg: PolicyConfig,
    episodes: &'e [Episode],
    samples: Vec<Sample>,
}

impl<'e> Windows<'e> {
    /// All frames of the given episodes are samples.
    pub fn new(cfg: &PolicyConfig, episodes: &'e [Episode], which: &[usize]) -> Result<Self> {
        for &i in which {
            episodes
                .get(i)
                .ok_or_else(|| PolicyError::Dataset(format!("no episode {i}")))?
                .validate(cfg, i)?;
        }
        let samples = which
            .iter()
            .flat_map(|&e| (0..episodes[e].len).map(move |frame| Sample { episode: e, frame }))
            .collect();
        Ok(Windows {
            cfg: cfg.clone(),
            episodes,
            samples,
        })
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// A random batch; `augment` picks a random object-point view per sample.
    pub fn random_batch(
        &self,
        rng: &mut Rng,
        size: usize,
        augment: bool,
        dev: &Device,
    ) -> Result<(ObsBatch, ChunkBatch)> {
        let picks: Vec<Sample> = (0..size)
            .map(|_| self.samples[rng.below(self.samples.len())])
            .collect();
        let views: Vec<usize> = picks
            .iter()
            .map(|s| {
                let n = self.episodes[s.episode].object_point_views.len();
                if augment && n > 0 {
                    rng.below(n + 1)
                } else {
                    0
                }
            })
            .collect();
        self.batch(&picks, &views, dev)
    }

    /// The batch of the given samples (`views[i]`: 0 = triangulated, k = view k-1).
    pub fn batch(
        &self,
        picks: &[Sample],
        views: &[usize],
        dev: &Device,
    ) -> Result<(ObsBatch, ChunkBatch)> {
        let c = &self.cfg;
        let (h, ch, nr, no) = (c.history, c.chunk, c.robot_points, c.object_points);
        let b = picks.len();
        let mut robot = Vec::with_capacity(b * h * nr * 3);
        let mut object = Vec::with_capacity(b * h * no * 3);
        let mut grip = Vec::with_capacity(b * h);
        let mut force = Vec::with_capacity(b * h);
        let mut t_robot = Vec::with_capacity(b * ch * nr * 3);
        let mut t_grip = Vec::with_capacity(b * ch);
        let mut t_force = Vec::with_capacity(b * ch);
        for (s, &view) in picks.iter().zip(views) {
            let e = &self.episodes[s.episode];
            let objects = if view == 0 {
                &e.object_points
            } else {
                &e.object_point_views[view - 1]
            };
            for k in 0..h {
                let f = (s.frame + k + 1).saturating_sub(h);
                robot.extend_from_slice(&e.robot_points[f * nr * 3..(f + 1) * nr * 3]);
                object.extend_from_slice(&objects[f * no * 3..(f + 1) * no * 3]);
                grip.push(e.gripper[f]);
                force.push(e.force[f]);
            }
            for k in 0..ch {
                let f = (s.frame + 1 + k).min(e.len - 1);
                t_robot.extend_from_slice(&e.robot_points[f * nr * 3..(f + 1) * nr * 3]);
                t_grip.push(e.gripper[f]);
                t_force.push(e.force[f]);
            }
        }
        let obs = obs_batch(c, b, robot, (no > 0).then_some(object), grip, force, dev)?;
        let target = ChunkBatch {
            robot_points: candle_core::Tensor::from_vec(t_robot, (b, ch, nr, 3), dev)?,
            gripper: candle_core::Tensor::from_vec(t_grip, (b, ch), dev)?,
            force: candle_core::Tensor::from_vec(t_force, (b, ch), dev)?,
        };
        Ok((obs, target))
    }
}
