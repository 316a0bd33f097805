//! Writing a LeRobotDataset v3.0.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Int64Array, ListBuilder, RecordBatch,
    StringArray, StringBuilder,
};
use arrow::datatypes::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde_json::{Value, json};

use feelforce_schemas::Image;
use opencv::prelude::*;

use crate::indexmap_like::OrderedFeatures;
use crate::stats::{FeatureStats, QUANTILES};
use crate::video::{ChannelHistogram, FrameReader, VIDEO_CODEC, VIDEO_PIX_FMT, VideoFile};
use crate::{
    CHUNKS_SIZE, CODEBASE_VERSION, DATA_FILES_SIZE_IN_MB, DATA_PATH, DEFAULT_FEATURES, Feature,
    Info, LeRobotError, Result, VIDEO_FILES_SIZE_IN_MB, VIDEO_PATH, data_file, episodes_file,
    video_file,
};

/// One episode to add: `len` frames, each feature as `len x width` values (frame-major), each
/// video feature (camera) as `len` frames.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeFrames {
    pub len: usize,
    pub task: String,
    pub features: BTreeMap<String, Vec<f32>>,
    /// The frames of each declared video feature, by feature name.
    pub videos: BTreeMap<String, EpisodeVideo>,
}

/// The frames of one camera in one episode.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodeVideo {
    /// One image per frame (any encoding of [`Image`]).
    Images(Vec<Image>),
    /// The episode's frames from frame `from` on of a video file (merging datasets: they are
    /// decoded and encoded again).
    File { path: PathBuf, from: u64 },
}

/// What the dataset card (`README.md`) says beyond the features.
#[derive(Debug, Clone, PartialEq)]
pub struct CardOptions {
    /// A license identifier of the Hugging Face Hub (`apache-2.0`, `cc-by-4.0`, ...).
    pub license: String,
    /// What the dataset is (a paragraph of Markdown).
    pub description: String,
    /// Tags besides `LeRobot` and `feelforce`.
    pub tags: Vec<String>,
}

impl Default for CardOptions {
    fn default() -> Self {
        CardOptions {
            license: "apache-2.0".into(),
            description: "Demonstrations preprocessed by feelforce (human tactile demonstrations retargeted to the robot: robot keypoints, object points, gripper and fingertip force in the robot's base frame).".into(),
            tags: vec!["tactile".into(), "force".into()],
        }
    }
}

/// Where an episode's frames of one camera are.
#[derive(Debug, Clone, Copy, PartialEq)]
struct VideoRow {
    chunk: u64,
    file: u64,
    from_s: f64,
    to_s: f64,
}

/// One camera's files.
#[derive(Debug)]
struct Camera {
    key: String,
    width: u32,
    height: u32,
    open: Option<VideoFile>,
    chunk: u64,
    file: u64,
    hist: ChannelHistogram,
}

#[derive(Debug, Clone)]
struct EpisodeRow {
    index: u64,
    task: String,
    length: u64,
    chunk: u64,
    file: u64,
    from: u64,
    to: u64,
    stats: Vec<(String, FeatureStats)>,
    /// Per camera, in the order of the video features.
    videos: Vec<VideoRow>,
}

/// Rows of the data file being filled.
#[derive(Debug, Default)]
struct FileBuffer {
    features: BTreeMap<String, Vec<f32>>,
    timestamp: Vec<f32>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    index: Vec<i64>,
    task_index: Vec<i64>,
    bytes: usize,
}

/// Writes a dataset; nothing is readable by LeRobot until [`DatasetWriter::finish`].
///
/// Durable and exclusive: the files go into a staging folder beside the root
/// (`.<name>.partial`), each `fsync`ed; `finish` writes `meta/info.json` last and renames the
/// folder into place, so the root holds a complete dataset or none (a writer killed at any
/// point leaves no dataset, and its staging folder is removed by the next writer). A lock
/// (`.<name>.lock`, `flock`, released when the process ends however it ends) keeps a second
/// writer off the same root.
#[derive(Debug)]
pub struct DatasetWriter {
    root: PathBuf,
    /// Where the files are written until `finish`.
    stage: PathBuf,
    /// The lock file and its open, locked handle.
    lock: Option<(PathBuf, File)>,
    finished: bool,
    fps: u32,
    robot_type: Option<String>,
    features: Vec<(String, Feature)>,
    tasks: Vec<String>,
    episodes: Vec<EpisodeRow>,
    buffer: FileBuffer,
    chunk: u64,
    file: u64,
    file_limit_bytes: usize,
    video_limit_bytes: u64,
    totals: BTreeMap<String, Vec<f64>>,
    cameras: Vec<Camera>,
    card: CardOptions,
    /// Set when an episode failed half-way through its videos: the files no longer match
    /// the episodes, so nothing more is written.
    broken: Option<String>,
}

fn io_err(path: &Path, what: &str, e: impl std::fmt::Display) -> LeRobotError {
    LeRobotError::file(path, format!("{what}: {e}"))
}

fn check_name(name: &str) -> Result<()> {
    if name.is_empty() || name.contains('/') {
        return Err(LeRobotError::Invalid(format!(
            "feature name {name:?}: must be non-empty and contain no '/' (LeRobot rejects it)"
        )));
    }
    if DEFAULT_FEATURES.contains(&name) {
        return Err(LeRobotError::Invalid(format!(
            "feature name {name:?} is one LeRobot adds itself"
        )));
    }
    Ok(())
}

impl DatasetWriter {
    /// Starts a dataset in `root` (created; must not hold a dataset already) with float32
    /// vector features and video features ([`Feature::video`]).
    pub fn create(
        root: &Path,
        fps: u32,
        robot_type: Option<&str>,
        features: Vec<(String, Feature)>,
    ) -> Result<Self> {
        if fps == 0 {
            return Err(LeRobotError::Invalid("fps must be at least 1".into()));
        }
        let mut cameras = Vec::new();
        let mut values = Vec::new();
        for (name, f) in features {
            check_name(&name)?;
            if f.dtype == "video" {
                let Some((width, height)) = f.video_size() else {
                    return Err(LeRobotError::Invalid(format!(
                        "video feature {name}: shape {:?}, expected [height, width, 3]",
                        f.shape
                    )));
                };
                // libx264's yuv420p wants even sides
                if width < 2
                    || height < 2
                    || width % 2 != 0
                    || height % 2 != 0
                    || width > 16384
                    || height > 16384
                {
                    return Err(LeRobotError::Invalid(format!(
                        "video feature {name}: {width}x{height} frames; H.264 (yuv420p) needs even sides of 2 to 16384 pixels"
                    )));
                }
                cameras.push(Camera {
                    key: name.clone(),
                    width,
                    height,
                    open: None,
                    chunk: 0,
                    file: 0,
                    hist: ChannelHistogram::default(),
                });
                values.push((name, f));
                continue;
            }
            if f.dtype != "float32" || f.shape.len() != 1 || f.shape[0] == 0 {
                return Err(LeRobotError::Invalid(format!(
                    "feature {name}: only float32 vectors (shape [n], n >= 1) and videos are written, got {} {:?}",
                    f.dtype, f.shape
                )));
            }
            values.push((name, f));
        }
        let features = values;
        let name = root.file_name().ok_or_else(|| {
            LeRobotError::file(
                root,
                "the dataset's root must name a folder (not `.` or `..`)",
            )
        })?;
        let name = name.to_string_lossy();
        let parent = match root.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)
            .map_err(|e| io_err(&parent, "cannot create the dataset's parent folder", e))?;
        let lock_path = parent.join(format!(".{name}.lock"));
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| io_err(&lock_path, "cannot create the dataset's lock file", e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(LeRobotError::file(
                    root,
                    format!(
                        "another writer is writing this dataset now (it holds {}): wait for it, or choose another output",
                        lock_path.display()
                    ),
                ));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(io_err(&lock_path, "cannot lock", e));
            }
        }
        let info = root.join("meta/info.json");
        if info.exists() {
            return Err(LeRobotError::file(
                &info,
                "a dataset already exists here: remove the folder or choose another output",
            ));
        }
        if let Ok(mut entries) = std::fs::read_dir(root)
            && entries.next().is_some()
        {
            return Err(LeRobotError::file(
                root,
                "the folder is not empty and holds no dataset (no meta/info.json): remove it or choose another output",
            ));
        }
        let stage = parent.join(format!(".{name}.partial"));
        if stage.exists() {
            // left by a writer that did not finish (killed): it holds no dataset
            tracing::warn!(path = %stage.display(), "removing an unfinished dataset's staging folder");
            std::fs::remove_dir_all(&stage)
                .map_err(|e| io_err(&stage, "cannot remove an unfinished staging folder", e))?;
        }
        std::fs::create_dir_all(&stage)
            .map_err(|e| io_err(&stage, "cannot create the dataset's staging folder", e))?;
        Ok(DatasetWriter {
            root: root.to_path_buf(),
            stage,
            lock: Some((lock_path, lock)),
            finished: false,
            fps,
            robot_type: robot_type.map(String::from),
            features,
            tasks: Vec::new(),
            episodes: Vec::new(),
            buffer: FileBuffer::default(),
            chunk: 0,
            file: 0,
            file_limit_bytes: (DATA_FILES_SIZE_IN_MB as usize) << 20,
            video_limit_bytes: VIDEO_FILES_SIZE_IN_MB << 20,
            totals: BTreeMap::new(),
            cameras,
            card: CardOptions::default(),
            broken: None,
        })
    }

    /// Overrides the video file size limit (tests use it to exercise file rotation).
    pub fn with_video_limit_bytes(mut self, bytes: u64) -> Self {
        self.video_limit_bytes = bytes.max(1);
        self
    }

    /// The dataset card's license, description and tags.
    pub fn with_card(mut self, card: CardOptions) -> Self {
        self.card = card;
        self
    }

    /// Overrides the data file size limit (tests use it to exercise file rotation).
    pub fn with_file_limit_bytes(mut self, bytes: usize) -> Self {
        self.file_limit_bytes = bytes.max(1);
        self
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn episodes(&self) -> usize {
        self.episodes.len()
    }

    /// Adds one episode. Every declared feature must be present with `len x width` finite
    /// values, every video feature with `len` frames of its size.
    pub fn add_episode(&mut self, ep: &EpisodeFrames) -> Result<()> {
        if let Some(why) = &self.broken {
            return Err(LeRobotError::Invalid(format!(
                "an earlier episode failed while its videos were written ({why}): nothing more is written"
            )));
        }
        let index = self.episodes.len() as u64;
        if ep.len == 0 {
            return Err(LeRobotError::Invalid(format!(
                "episode {index} has no frames"
            )));
        }
        for name in ep.videos.keys() {
            if !self.cameras.iter().any(|c| c.key == *name) {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: video {name} is not declared in the dataset"
                )));
            }
        }
        for c in &self.cameras {
            match ep.videos.get(&c.key) {
                None => {
                    return Err(LeRobotError::Invalid(format!(
                        "episode {index}: camera {} has no frames (every episode of a LeRobot dataset needs every camera; record it, or leave the camera out of the dataset)",
                        c.key
                    )));
                }
                Some(EpisodeVideo::Images(images)) => {
                    if images.len() != ep.len {
                        return Err(LeRobotError::Invalid(format!(
                            "episode {index}: camera {} has {} frames, the episode {}",
                            c.key,
                            images.len(),
                            ep.len
                        )));
                    }
                    if let Some((k, im)) = images
                        .iter()
                        .enumerate()
                        .find(|(_, im)| (im.width, im.height) != (c.width, c.height))
                    {
                        return Err(LeRobotError::Invalid(format!(
                            "episode {index}: camera {} frame {k} is {}x{}, the dataset's {} is {}x{}",
                            c.key, im.width, im.height, c.key, c.width, c.height
                        )));
                    }
                }
                Some(EpisodeVideo::File { .. }) => {}
            }
        }
        for name in ep.features.keys() {
            if !self.features.iter().any(|(n, _)| n == name) {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: feature {name} is not declared in the dataset"
                )));
            }
        }
        for (name, f) in self.features.iter().filter(|(_, f)| f.dtype != "video") {
            let values = ep.features.get(name).ok_or_else(|| {
                LeRobotError::Invalid(format!("episode {index}: feature {name} is missing"))
            })?;
            if values.len() != ep.len * f.width() {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: feature {name} has {} values, expected {} frames x {}",
                    values.len(),
                    ep.len,
                    f.width()
                )));
            }
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: feature {name} frame {} holds {}",
                    i / f.width(),
                    values[i]
                )));
            }
        }
        let task_index = match self.tasks.iter().position(|t| *t == ep.task) {
            Some(i) => i,
            None => {
                self.tasks.push(ep.task.clone());
                self.tasks.len() - 1
            }
        } as i64;

        let row_bytes: usize = self
            .features
            .iter()
            .filter(|(_, f)| f.dtype != "video")
            .map(|(_, f)| 4 * f.width())
            .sum::<usize>()
            + 36;
        if !self.buffer.index.is_empty()
            && self.buffer.bytes + row_bytes * ep.len > self.file_limit_bytes
        {
            self.flush()?;
            self.file += 1;
            if self.file >= CHUNKS_SIZE {
                self.file = 0;
                self.chunk += 1;
            }
        }
        let from = self.episodes.last().map_or(0, |e| e.to);
        let frames: Vec<i64> = (0..ep.len as i64).collect();
        let timestamps: Vec<f32> = frames.iter().map(|&i| i as f32 / self.fps as f32).collect();
        let global: Vec<i64> = (from as i64..(from + ep.len as u64) as i64).collect();

        let videos = self.write_videos(index, ep)?;
        let mut stats = Vec::new();
        for (name, f) in self.features.iter().filter(|(_, f)| f.dtype != "video") {
            let values = &ep.features[name];
            self.buffer
                .features
                .entry(name.clone())
                .or_default()
                .extend_from_slice(values);
            let as_f64: Vec<f64> = values.iter().map(|&v| v as f64).collect();
            stats.push((
                name.clone(),
                FeatureStats::compute(&as_f64, f.width(), false),
            ));
            self.totals.entry(name.clone()).or_default().extend(as_f64);
        }
        let defaults: [(&str, Vec<f64>, bool); 5] = [
            (
                "timestamp",
                timestamps.iter().map(|&t| t as f64).collect(),
                false,
            ),
            (
                "frame_index",
                frames.iter().map(|&i| i as f64).collect(),
                true,
            ),
            ("episode_index", vec![index as f64; ep.len], true),
            ("index", global.iter().map(|&i| i as f64).collect(), true),
            ("task_index", vec![task_index as f64; ep.len], true),
        ];
        for (name, values, integer) in defaults {
            stats.push((name.to_string(), FeatureStats::compute(&values, 1, integer)));
            self.totals
                .entry(name.to_string())
                .or_default()
                .extend(values);
        }
        self.buffer.timestamp.extend(timestamps);
        self.buffer.frame_index.extend(frames);
        self.buffer
            .episode_index
            .extend(std::iter::repeat_n(index as i64, ep.len));
        self.buffer.index.extend(global);
        self.buffer
            .task_index
            .extend(std::iter::repeat_n(task_index, ep.len));
        self.buffer.bytes += row_bytes * ep.len;
        self.episodes.push(EpisodeRow {
            index,
            task: ep.task.clone(),
            length: ep.len as u64,
            chunk: self.chunk,
            file: self.file,
            from,
            to: from + ep.len as u64,
            stats,
            videos,
        });
        Ok(())
    }

    /// Encodes the episode's frames of every camera; returns where they are.
    fn write_videos(&mut self, index: u64, ep: &EpisodeFrames) -> Result<Vec<VideoRow>> {
        let mut rows = Vec::new();
        for k in 0..self.cameras.len() {
            match self.write_camera(k, index, ep) {
                Ok(row) => rows.push(row),
                Err(e) => {
                    self.broken = Some(e.to_string());
                    return Err(e);
                }
            }
        }
        Ok(rows)
    }

    fn write_camera(&mut self, k: usize, index: u64, ep: &EpisodeFrames) -> Result<VideoRow> {
        let fps = self.fps;
        let limit = self.video_limit_bytes;
        let stage = self.stage.clone();
        let c = &mut self.cameras[k];
        if c.open.as_ref().is_some_and(|f| f.size() >= limit) {
            if let Some(f) = c.open.take() {
                f.finish()?;
            }
            c.file += 1;
            if c.file >= CHUNKS_SIZE {
                c.file = 0;
                c.chunk += 1;
            }
        }
        if c.open.is_none() {
            let path = stage.join(video_file(&c.key, c.chunk, c.file));
            c.open = Some(VideoFile::create(&path, c.width, c.height, fps)?);
        }
        let (key, width, height) = (c.key.clone(), c.width, c.height);
        let Some(file) = c.open.as_mut() else {
            unreachable!("opened above")
        };
        let first = file.frames;
        let check = |m: &opencv::core::Mat, f: usize| -> Result<()> {
            let (w, h) = (m.cols() as u32, m.rows() as u32);
            if (w, h) != (width, height) || m.channels() != 3 {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: camera {key} frame {f} is {w}x{h} ({} channels), the dataset's {key} is {width}x{height} (3 channels)",
                    m.channels(),
                )));
            }
            Ok(())
        };
        match &ep.videos[&key] {
            EpisodeVideo::Images(images) => {
                for (f, im) in images.iter().enumerate() {
                    let m = crate::video::frame_mat(im)?;
                    check(&m, f)?;
                    file.write(&m, &mut c.hist)?;
                }
            }
            EpisodeVideo::File { path, from } => {
                let mut r = FrameReader::open(path, *from)?;
                for f in 0..ep.len {
                    let m = r.next_frame()?;
                    check(&m, f)?;
                    file.write(&m, &mut c.hist)?;
                }
            }
        }
        Ok(VideoRow {
            chunk: c.chunk,
            file: c.file,
            from_s: first as f64 / fps as f64,
            to_s: file.frames as f64 / fps as f64,
        })
    }

    fn flush(&mut self) -> Result<()> {
        if self.buffer.index.is_empty() {
            return Ok(());
        }
        let b = std::mem::take(&mut self.buffer);
        let mut fields = Vec::new();
        let mut columns: Vec<ArrayRef> = Vec::new();
        for (name, f) in self.features.iter().filter(|(_, f)| f.dtype != "video") {
            let values = Float32Array::from(b.features.get(name).cloned().unwrap_or_default());
            if f.shape == [1] {
                fields.push(Field::new(name, DataType::Float32, true));
                columns.push(Arc::new(values));
            } else {
                let item = Arc::new(Field::new_list_field(DataType::Float32, true));
                let n = f.width() as i32;
                fields.push(Field::new(
                    name,
                    DataType::FixedSizeList(item.clone(), n),
                    true,
                ));
                columns.push(Arc::new(FixedSizeListArray::try_new(
                    item,
                    n,
                    Arc::new(values),
                    None,
                )?));
            }
        }
        fields.push(Field::new("timestamp", DataType::Float32, true));
        columns.push(Arc::new(Float32Array::from(b.timestamp)));
        for (name, values) in [
            ("frame_index", b.frame_index),
            ("episode_index", b.episode_index),
            ("index", b.index),
            ("task_index", b.task_index),
        ] {
            fields.push(Field::new(name, DataType::Int64, true));
            columns.push(Arc::new(Int64Array::from(values)));
        }
        let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns)?;
        write_parquet(&self.stage.join(data_file(self.chunk, self.file)), &batch)
    }

    /// Writes the last data file and all metadata. Returns the dataset root.
    pub fn finish(mut self) -> Result<PathBuf> {
        if self.episodes.is_empty() {
            return Err(LeRobotError::Invalid(
                "no episodes were added: nothing to write".into(),
            ));
        }
        if let Some(why) = &self.broken {
            return Err(LeRobotError::Invalid(format!(
                "an episode failed while its videos were written ({why}): the dataset is not finished"
            )));
        }
        self.flush()?;
        for c in &mut self.cameras {
            if let Some(f) = c.open.take() {
                f.finish()?;
            }
        }
        self.write_tasks()?;
        self.write_episodes()?;
        let total_frames = self.episodes.last().map_or(0, |e| e.to);
        let mut features: Vec<(String, Feature)> = self.features.clone();
        for (_, f) in &mut features {
            if let Some((w, h)) = f.video_size() {
                f.info = Some(json!({
                    "video.height": h,
                    "video.width": w,
                    "video.codec": VIDEO_CODEC,
                    "video.pix_fmt": VIDEO_PIX_FMT,
                    "video.is_depth_map": false,
                    "video.fps": self.fps,
                    "video.channels": 3,
                    "has_audio": false,
                }));
            }
        }
        for name in DEFAULT_FEATURES {
            features.push((
                name.to_string(),
                Feature {
                    dtype: if name == "timestamp" {
                        "float32"
                    } else {
                        "int64"
                    }
                    .into(),
                    shape: vec![1],
                    names: None,
                    info: None,
                },
            ));
        }
        let info = Info {
            codebase_version: CODEBASE_VERSION.into(),
            robot_type: self.robot_type.clone(),
            total_episodes: self.episodes.len() as u64,
            total_frames,
            total_tasks: self.tasks.len() as u64,
            chunks_size: CHUNKS_SIZE,
            data_files_size_in_mb: DATA_FILES_SIZE_IN_MB,
            video_files_size_in_mb: VIDEO_FILES_SIZE_IN_MB,
            fps: self.fps,
            splits: [("train".to_string(), format!("0:{}", self.episodes.len()))].into(),
            data_path: DATA_PATH.into(),
            video_path: (!self.cameras.is_empty()).then(|| VIDEO_PATH.to_string()),
            features: OrderedFeatures(features),
        };
        let mut stats = serde_json::Map::new();
        for (name, f) in &info.features.0 {
            if let Some(values) = self.totals.get(name) {
                let integer = f.dtype == "int64";
                stats.insert(
                    name.clone(),
                    FeatureStats::compute(values, f.width(), integer).to_json(),
                );
            }
        }
        for c in &self.cameras {
            stats.insert(c.key.clone(), c.hist.to_json());
        }
        write_json(&self.stage.join("meta/stats.json"), &Value::Object(stats))?;
        write_text(&self.stage.join("README.md"), &card(&info, &self.card))?;
        // info.json last: a folder with it is a finished dataset
        write_json(
            &self.stage.join("meta/info.json"),
            &serde_json::to_value(&info).map_err(|e| LeRobotError::Invalid(e.to_string()))?,
        )?;
        self.publish()?;
        Ok(self.root.clone())
    }

    /// Makes the staging folder durable and renames it into place (over an empty root
    /// folder, if one was made), then makes the rename durable and drops the lock.
    fn publish(&mut self) -> Result<()> {
        sync_tree(&self.stage)?;
        std::fs::rename(&self.stage, &self.root).map_err(|e| {
            io_err(
                &self.root,
                &format!(
                    "cannot move the finished dataset from {} into place",
                    self.stage.display()
                ),
                e,
            )
        })?;
        if let Some(parent) = self.stage.parent() {
            sync_dir(parent)?;
        }
        self.finished = true;
        if let Some((path, lock)) = self.lock.take() {
            let _ = std::fs::remove_file(&path);
            drop(lock);
        }
        Ok(())
    }

    fn write_tasks(&self) -> Result<()> {
        let pandas = json!({
            "index_columns": ["task"],
            "column_indexes": [],
            "columns": [
                {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
                {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null}
            ],
            "creator": {"library": "feelforce", "version": env!("CARGO_PKG_VERSION")},
            "pandas_version": "2.2.0"
        });
        let schema = Schema::new(vec![
            Field::new("task_index", DataType::Int64, true),
            Field::new("task", DataType::Utf8, true),
        ])
        .with_metadata([("pandas".to_string(), pandas.to_string())].into());
        let batch = RecordBatch::try_new(
            Arc::new(schema),
            vec![
                Arc::new(Int64Array::from(
                    (0..self.tasks.len() as i64).collect::<Vec<_>>(),
                )),
                Arc::new(StringArray::from(self.tasks.clone())),
            ],
        )?;
        write_parquet(&self.stage.join("meta/tasks.parquet"), &batch)
    }

    fn write_episodes(&self) -> Result<()> {
        let eps = &self.episodes;
        let int_col = |f: &dyn Fn(&EpisodeRow) -> u64| -> ArrayRef {
            Arc::new(Int64Array::from(
                eps.iter().map(|e| f(e) as i64).collect::<Vec<_>>(),
            ))
        };
        let mut fields = vec![Field::new("episode_index", DataType::Int64, true)];
        let mut cols = vec![int_col(&|e| e.index)];
        let mut tasks = ListBuilder::new(StringBuilder::new());
        for e in eps {
            tasks.values().append_value(&e.task);
            tasks.append(true);
        }
        let tasks = tasks.finish();
        fields.push(Field::new("tasks", tasks.data_type().clone(), true));
        cols.push(Arc::new(tasks));
        for (name, f) in [
            (
                "length",
                (&|e: &EpisodeRow| e.length) as &dyn Fn(&EpisodeRow) -> u64,
            ),
            ("data/chunk_index", &|e| e.chunk),
            ("data/file_index", &|e| e.file),
            ("dataset_from_index", &|e| e.from),
            ("dataset_to_index", &|e| e.to),
        ] {
            fields.push(Field::new(name, DataType::Int64, true));
            cols.push(int_col(f));
        }
        let names: Vec<String> = eps[0].stats.iter().map(|(n, _)| n.clone()).collect();
        for (k, name) in names.iter().enumerate() {
            let integer = eps[0].stats[k].1.integer;
            let stat_names = ["min", "max", "mean", "std", "count"]
                .into_iter()
                .chain(QUANTILES.iter().map(|(_, n)| *n));
            for stat in stat_names {
                let as_int = stat == "count" || (integer && (stat == "min" || stat == "max"));
                let get = |s: &FeatureStats| stat_values(s, stat);
                let col: ArrayRef = if as_int {
                    let mut b = ListBuilder::new(arrow::array::Int64Builder::new());
                    for e in eps {
                        for v in get(&e.stats[k].1) {
                            b.values().append_value(v as i64);
                        }
                        b.append(true);
                    }
                    Arc::new(b.finish())
                } else {
                    let mut b = ListBuilder::new(arrow::array::Float64Builder::new());
                    for e in eps {
                        for v in get(&e.stats[k].1) {
                            b.values().append_value(v);
                        }
                        b.append(true);
                    }
                    Arc::new(b.finish())
                };
                fields.push(Field::new(
                    format!("stats/{name}/{stat}"),
                    col.data_type().clone(),
                    true,
                ));
                cols.push(col);
            }
        }
        for (k, c) in self.cameras.iter().enumerate() {
            for (what, int) in [
                ("chunk_index", true),
                ("file_index", true),
                ("from_timestamp", false),
                ("to_timestamp", false),
            ] {
                let col: ArrayRef = if int {
                    int_col(&|e| {
                        if what == "chunk_index" {
                            e.videos[k].chunk
                        } else {
                            e.videos[k].file
                        }
                    })
                } else {
                    Arc::new(arrow::array::Float64Array::from(
                        eps.iter()
                            .map(|e| {
                                if what == "from_timestamp" {
                                    e.videos[k].from_s
                                } else {
                                    e.videos[k].to_s
                                }
                            })
                            .collect::<Vec<_>>(),
                    ))
                };
                fields.push(Field::new(
                    format!("videos/{}/{what}", c.key),
                    col.data_type().clone(),
                    true,
                ));
                cols.push(col);
            }
        }
        for name in ["meta/episodes/chunk_index", "meta/episodes/file_index"] {
            fields.push(Field::new(name, DataType::Int64, true));
            cols.push(int_col(&|_| 0));
        }
        let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols)?;
        write_parquet(&self.stage.join(episodes_file(0, 0)), &batch)
    }
}

/// One statistic of a feature by its stats.json name.
fn stat_values(s: &FeatureStats, stat: &str) -> Vec<f64> {
    match stat {
        "min" => s.min.clone(),
        "max" => s.max.clone(),
        "mean" => s.mean.clone(),
        "std" => s.std.clone(),
        "count" => vec![s.count as f64],
        q => QUANTILES
            .iter()
            .position(|(_, n)| *n == q)
            .map(|i| s.quantiles[i].clone())
            .unwrap_or_default(),
    }
}

fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, "cannot create", e))?;
    }
    let tmp = path.with_extension("parquet.tmp");
    let file = File::create(&tmp).map_err(|e| io_err(&tmp, "cannot create", e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let perr = |source| LeRobotError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(perr)?;
    w.write(batch).map_err(perr)?;
    let file = w.into_inner().map_err(perr)?;
    file.sync_all()
        .map_err(|e| io_err(&tmp, "cannot sync", e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_err(path, "cannot write", e))
}

/// `fsync` of a folder (its entries: new names and renames).
fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| io_err(dir, "cannot sync the folder", e))
}

/// `fsync` of a folder and every folder below it (the files were synced as written).
fn sync_tree(dir: &Path) -> Result<()> {
    for e in std::fs::read_dir(dir).map_err(|e| io_err(dir, "cannot list", e))? {
        let e = e.map_err(|e| io_err(dir, "cannot list", e))?;
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            sync_tree(&e.path())?;
        }
    }
    sync_dir(dir)
}

impl Drop for DatasetWriter {
    /// An unfinished writer (an error, or dropped) removes its staging folder and lock: no
    /// partial dataset is left behind.
    fn drop(&mut self) {
        if !self.finished {
            let _ = std::fs::remove_dir_all(&self.stage);
            if let Some((path, _lock)) = self.lock.take() {
                let _ = std::fs::remove_file(&path);
            }
        }
    }
}

/// The dataset card: Hugging Face's YAML front matter (license, task category, tags, the
/// parquet files as the default config), then what the features are.
fn card(info: &Info, opts: &CardOptions) -> String {
    let yaml_str = |s: &str| serde_json::to_string(s).unwrap_or_default();
    let mut tags = vec!["LeRobot".to_string(), "feelforce".to_string()];
    tags.extend(
        opts.tags
            .iter()
            .filter(|t| !tags.contains(t))
            .cloned()
            .collect::<Vec<_>>(),
    );
    let mut s = String::from("---\n");
    s += &format!("license: {}\n", yaml_str(&opts.license));
    s += "task_categories:\n- robotics\ntags:\n";
    for t in &tags {
        s += &format!("- {}\n", yaml_str(t));
    }
    s += "configs:\n- config_name: default\n  data_files: data/*/*.parquet\n---\n\n";
    s += "This dataset was written by feelforce in the [LeRobot](https://github.com/huggingface/lerobot) v3.0 format.\n\n";
    s += "## Dataset Description\n\n";
    s += &opts.description;
    s += &format!(
        "\n\n- **Robot:** {}\n- **Episodes:** {}\n- **Frames:** {} at {} fps\n- **Tasks:** {}\n- **License:** {}\n\n",
        info.robot_type.as_deref().unwrap_or("unspecified"),
        info.total_episodes,
        info.total_frames,
        info.fps,
        info.total_tasks,
        opts.license
    );
    s += "## Features\n\n| feature | dtype | shape | what |\n| --- | --- | --- | --- |\n";
    for (name, f) in &info.features.0 {
        let what = feature_doc(name, f);
        s += &format!("| `{name}` | {} | {:?} | {what} |\n", f.dtype, f.shape);
    }
    s += "\nPositions are in the robot's base frame, metres. Cameras are H.264 MP4 files (`videos/<feature>/chunk-XXX/file-YYY.mp4`), the episodes of one camera one after another in a file: frame `frame_index` of an episode is at `videos/<feature>/from_timestamp + timestamp` in its file. `meta/stats.json` holds per-feature statistics (cameras: per RGB channel, in [0, 1]).\n\n";
    s += "## Dataset Structure\n\n[meta/info.json](meta/info.json):\n```json\n";
    s += &serde_json::to_string_pretty(info).unwrap_or_default();
    s += "\n```\n";
    s
}

fn feature_doc(name: &str, f: &Feature) -> String {
    let names = |f: &Feature| {
        f.names
            .as_ref()
            .map(|n| {
                if n.len() > 8 {
                    format!(
                        "{}, ..., {}",
                        n[..4].join(", "),
                        n[n.len() - 4..].join(", ")
                    )
                } else {
                    n.join(", ")
                }
            })
            .unwrap_or_default()
    };
    match name {
        "observation.robot_points" => "robot keypoints (xyz per point)".into(),
        "observation.object_points" => "tracked object points (xyz per point)".into(),
        "observation.gripper" => "gripper: 1 closed, -1 open".into(),
        "observation.gripper_width" => "gripper opening, m".into(),
        "observation.force" => "fingertip force (the glove's, retargeted)".into(),
        "observation.ee_pose" => "end effector pose: x, y, z (m), qw, qx, qy, qz".into(),
        "observation.state" => format!("the robot state the policy sees: {}", names(f)),
        "action" => format!(
            "what the policy predicts for the next step (the next frame's state; the last frame holds): {}",
            names(f)
        ),
        "timestamp" => "frame_index / fps, s".into(),
        "frame_index" | "episode_index" | "index" | "task_index" => "LeRobot's index".into(),
        n if f.dtype == "video" => format!(
            "camera {} (RGB video)",
            n.strip_prefix("observation.images.").unwrap_or(n)
        ),
        _ => names(f),
    }
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    let mut f = File::create(path).map_err(|e| io_err(path, "cannot create", e))?;
    std::io::Write::write_all(&mut f, text.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(|e| io_err(path, "cannot write", e))
}

fn write_json(path: &Path, v: &Value) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, "cannot create", e))?;
    }
    let text = serde_json::to_string_pretty(v).map_err(|e| LeRobotError::Invalid(e.to_string()))?;
    let mut f = File::create(path).map_err(|e| io_err(path, "cannot create", e))?;
    std::io::Write::write_all(&mut f, (text + "\n").as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(|e| io_err(path, "cannot write", e))
}
