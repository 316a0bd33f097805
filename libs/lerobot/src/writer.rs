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

use crate::indexmap_like::OrderedFeatures;
use crate::stats::{FeatureStats, QUANTILES};
use crate::{
    CHUNKS_SIZE, CODEBASE_VERSION, DATA_FILES_SIZE_IN_MB, DATA_PATH, DEFAULT_FEATURES, Feature,
    Info, LeRobotError, Result, VIDEO_FILES_SIZE_IN_MB, data_file, episodes_file,
};

/// One episode to add: `len` frames, each feature as `len x width` values (frame-major).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeFrames {
    pub len: usize,
    pub task: String,
    pub features: BTreeMap<String, Vec<f32>>,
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
    totals: BTreeMap<String, Vec<f64>>,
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
    /// features.
    pub fn create(
        root: &Path,
        fps: u32,
        robot_type: Option<&str>,
        features: Vec<(String, Feature)>,
    ) -> Result<Self> {
        if fps == 0 {
            return Err(LeRobotError::Invalid("fps must be at least 1".into()));
        }
        for (name, f) in &features {
            check_name(name)?;
            if f.dtype != "float32" || f.shape.len() != 1 || f.shape[0] == 0 {
                return Err(LeRobotError::Invalid(format!(
                    "feature {name}: only float32 vectors (shape [n], n >= 1) are written, got {} {:?}",
                    f.dtype, f.shape
                )));
            }
        }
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
            totals: BTreeMap::new(),
        })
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

    /// Adds one episode. Every declared feature must be present with `len x width` finite values.
    pub fn add_episode(&mut self, ep: &EpisodeFrames) -> Result<()> {
        let index = self.episodes.len() as u64;
        if ep.len == 0 {
            return Err(LeRobotError::Invalid(format!(
                "episode {index} has no frames"
            )));
        }
        for name in ep.features.keys() {
            if !self.features.iter().any(|(n, _)| n == name) {
                return Err(LeRobotError::Invalid(format!(
                    "episode {index}: feature {name} is not declared in the dataset"
                )));
            }
        }
        for (name, f) in &self.features {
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

        let mut stats = Vec::new();
        for (name, f) in &self.features {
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
        });
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        if self.buffer.index.is_empty() {
            return Ok(());
        }
        let b = std::mem::take(&mut self.buffer);
        let mut fields = Vec::new();
        let mut columns: Vec<ArrayRef> = Vec::new();
        for (name, f) in &self.features {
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
        self.flush()?;
        self.write_tasks()?;
        self.write_episodes()?;
        let total_frames = self.episodes.last().map_or(0, |e| e.to);
        let mut features: Vec<(String, Feature)> = self.features.clone();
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
            video_path: None,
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
        write_json(&self.stage.join("meta/stats.json"), &Value::Object(stats))?;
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
