//! One demonstration's streams -> one LeRobot episode: [`Episode`] collects robot states
//! (the reference, one per camera frame), object points and optionally a separate force
//! stream; [`Episode::frames`] aligns them by capture stamp (never by arrival order): every
//! `subsample`-th reference frame is kept, each takes the object points and force sample
//! nearest in time within `sync_ms`; invalid object points keep their last valid position;
//! frames before the first object points are dropped and counted. Camera images, when given,
//! become video features `observation.images.<camera>`: each kept frame takes the camera's
//! image nearest in capture time (one further than `sync_ms` is counted in the report), so
//! every video has exactly one frame per data row. [`write_episode`] writes it as a
//! one-episode dataset (`ftf_features`, `observation.state` and `action` filled in). The
//! dataset-writer node and the CLI's robot demos both use it.

use std::collections::BTreeMap;
use std::path::PathBuf;

use feelforce_schemas::{ForceSample, Image, Points3d, RobotState};

use crate::{
    DatasetWriter, EpisodeFrames, EpisodeVideo, Feature, LeRobotError, Result, add_state_action,
    ftf_features,
};

/// The video feature of a camera: `observation.images.<camera>`.
pub fn camera_key(camera: &str) -> String {
    format!("observation.images.{camera}")
}

/// How an episode is aligned and written.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOptions {
    /// Dataset folder to create (must not hold a dataset).
    pub out: PathBuf,
    /// Rate of the reference stream (robot states), Hz.
    pub reference_hz: f64,
    /// Keep every N-th reference frame (the authors: 3).
    pub subsample: usize,
    /// Largest stamp difference when pairing streams, ms.
    pub sync_ms: f64,
    /// Task description stored with the episode.
    pub task: String,
    /// Robot type in info.json.
    pub robot_type: String,
}

impl EpisodeOptions {
    /// The authors' settings (30 fps reference, every 3rd frame, 50 ms pairing) for `out`.
    pub fn new(out: impl Into<PathBuf>, task: impl Into<String>) -> Self {
        EpisodeOptions {
            out: out.into(),
            reference_hz: 30.0,
            subsample: 3,
            sync_ms: 50.0,
            task: task.into(),
            robot_type: "franka_panda".into(),
        }
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        if !(self.reference_hz.is_finite() && self.reference_hz > 0.0) {
            return Err(LeRobotError::Invalid(format!(
                "reference_hz {} must be > 0",
                self.reference_hz
            )));
        }
        if self.subsample == 0 {
            return Err(LeRobotError::Invalid("subsample must be at least 1".into()));
        }
        if !(self.sync_ms.is_finite() && self.sync_ms >= 0.0) {
            return Err(LeRobotError::Invalid(format!(
                "sync_ms {} must be >= 0",
                self.sync_ms
            )));
        }
        Ok(())
    }

    /// The dataset's frame rate: reference rate / subsample, rounded (LeRobot stores an integer).
    pub fn fps(&self) -> u32 {
        (self.reference_hz / self.subsample as f64).round().max(1.0) as u32
    }
}

/// The streams of one demonstration.
#[derive(Debug, Default, Clone)]
pub struct Episode {
    /// Robot states (reference).
    pub states: Vec<RobotState>,
    /// Object points.
    pub objects: Vec<Points3d>,
    /// Force samples (when the force is not taken from the robot state).
    pub forces: Vec<ForceSample>,
    /// Camera images by camera name (each becomes `observation.images.<camera>`).
    pub images: BTreeMap<String, Vec<Image>>,
}

/// What aligning dropped.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct AlignReport {
    /// Kept frames.
    pub frames: usize,
    /// Leading frames dropped because no object point had been seen yet.
    pub dropped_leading: usize,
    /// Frames whose object points came from an earlier frame (no set within sync_ms).
    pub held_objects: usize,
    /// Frames whose force came from the robot state (no force sample within sync_ms).
    pub state_force: usize,
    /// Per camera: frames whose nearest image was further than sync_ms away.
    pub far_images: BTreeMap<String, usize>,
}

fn nearest<T>(items: &[T], stamp: i64, tol_ns: i64, key: impl Fn(&T) -> i64) -> Option<&T> {
    let i = items.partition_point(|x| key(x) < stamp);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| items.get(j))
        .filter(|x| (key(x) - stamp).abs() <= tol_ns)
        .min_by_key(|x| (key(x) - stamp).abs())
}

impl Episode {
    /// Aligns and subsamples into LeRobot frames (feature layout `ftf_features`).
    pub fn frames(&mut self, cfg: &EpisodeOptions) -> Result<(EpisodeFrames, AlignReport)> {
        self.states.sort_by_key(|s| s.header.stamp_ns);
        self.objects.sort_by_key(|o| o.header.stamp_ns);
        self.forces.sort_by_key(|f| f.header.stamp_ns);
        for v in self.images.values_mut() {
            v.sort_by_key(|i| i.header.stamp_ns);
        }
        let mut videos: BTreeMap<String, Vec<Image>> = BTreeMap::new();
        let Some(first) = self.states.first() else {
            return Err(LeRobotError::Invalid(
                "no robot states arrived: nothing to write".into(),
            ));
        };
        let nr = first.keypoints.len();
        if nr == 0 {
            return Err(LeRobotError::Invalid(
                "robot states carry no keypoints".into(),
            ));
        }
        let no = self.objects.first().map_or(0, |o| o.points.len());
        let tol = (cfg.sync_ms * 1e6) as i64;
        let mut f: std::collections::BTreeMap<String, Vec<f32>> = Default::default();
        let mut report = AlignReport::default();
        let mut last_objects: Option<Vec<[f32; 3]>> = None;
        let mut len = 0;
        for (k, s) in self.states.iter().enumerate() {
            if k % cfg.subsample != 0 {
                continue;
            }
            if s.keypoints.len() != nr {
                return Err(LeRobotError::Invalid(format!(
                    "robot state at {} ns has {} keypoints, the first had {nr}",
                    s.header.stamp_ns,
                    s.keypoints.len()
                )));
            }
            let stamp = s.header.stamp_ns;
            if no > 0 {
                let found = nearest(&self.objects, stamp, tol, |o| o.header.stamp_ns);
                match found {
                    Some(set) => {
                        if set.points.len() != no {
                            return Err(LeRobotError::Invalid(format!(
                                "object points at {} ns: {} points, the first set had {no}",
                                set.header.stamp_ns,
                                set.points.len()
                            )));
                        }
                        let prev = last_objects.clone();
                        let now: Vec<[f32; 3]> = set
                            .points
                            .iter()
                            .enumerate()
                            .map(|(i, p)| {
                                if p.valid {
                                    Some([
                                        p.position_m.x as f32,
                                        p.position_m.y as f32,
                                        p.position_m.z as f32,
                                    ])
                                } else {
                                    prev.as_ref().map(|v| v[i])
                                }
                            })
                            .collect::<Option<Vec<_>>>()
                            .unwrap_or_default();
                        if now.len() == no {
                            last_objects = Some(now);
                        }
                    }
                    None => report.held_objects += usize::from(last_objects.is_some()),
                }
                let Some(objs) = &last_objects else {
                    report.dropped_leading += 1;
                    continue;
                };
                f.entry("observation.object_points".into())
                    .or_default()
                    .extend(objs.iter().flatten());
            }
            f.entry("observation.robot_points".into())
                .or_default()
                .extend(
                    s.keypoints
                        .iter()
                        .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]),
                );
            f.entry("observation.gripper".into())
                .or_default()
                .push(if s.gripper_closed { 1.0 } else { -1.0 });
            f.entry("observation.gripper_width".into())
                .or_default()
                .push(s.gripper_width_m as f32);
            let force = match nearest(&self.forces, stamp, tol, |x| x.header.stamp_ns) {
                Some(x) => x.force,
                None => {
                    report.state_force += 1;
                    s.force
                }
            };
            f.entry("observation.force".into())
                .or_default()
                .push(force as f32);
            let p = s.base_from_ee.translation.vector;
            let q = s.base_from_ee.rotation.quaternion();
            f.entry("observation.ee_pose".into())
                .or_default()
                .extend([p.x, p.y, p.z, q.w, q.i, q.j, q.k].map(|v| v as f32));
            for (camera, images) in &self.images {
                let Some(im) = nearest(images, stamp, i64::MAX, |i| i.header.stamp_ns) else {
                    continue;
                };
                if (im.header.stamp_ns - stamp).abs() > tol {
                    *report.far_images.entry(camera.clone()).or_default() += 1;
                }
                videos.entry(camera.clone()).or_default().push(im.clone());
            }
            len += 1;
        }
        if len == 0 {
            return Err(LeRobotError::Invalid(format!(
                "no frame has object points ({} robot states, {} object point sets): is the point tracker wired?",
                self.states.len(),
                self.objects.len()
            )));
        }
        report.frames = len;
        let mut frames = EpisodeFrames {
            len,
            task: cfg.task.clone(),
            features: f,
            videos: videos
                .into_iter()
                .map(|(c, v)| (camera_key(&c), EpisodeVideo::Images(v)))
                .collect(),
        };
        add_state_action(&mut frames)?;
        Ok((frames, report))
    }

    /// The video features of the cameras that sent images: `(key, feature)`, sized by each
    /// camera's first image.
    pub fn video_features(&self) -> Vec<(String, Feature)> {
        self.images
            .iter()
            .filter_map(|(c, v)| {
                let first = v.first()?;
                Some((camera_key(c), Feature::video(first.width, first.height)))
            })
            .collect()
    }

    /// Robot keypoints and object points per frame (for the feature table).
    pub fn sizes(&self) -> (usize, usize) {
        (
            self.states.first().map_or(0, |s| s.keypoints.len()),
            self.objects.first().map_or(0, |o| o.points.len()),
        )
    }
}

/// Writes `episode` as a one-episode dataset at `opts.out`.
pub fn write_episode(opts: &EpisodeOptions, episode: &mut Episode) -> Result<AlignReport> {
    opts.validate()?;
    let (frames, report) = episode.frames(opts)?;
    let (nr, no) = episode.sizes();
    let mut features = ftf_features(nr, no);
    features.extend(episode.video_features());
    let mut w = DatasetWriter::create(&opts.out, opts.fps(), Some(&opts.robot_type), features)?;
    w.add_episode(&frames)?;
    w.finish()?;
    Ok(report)
}
