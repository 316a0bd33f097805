//! Reading a LeRobotDataset v3.0 (ours or LeRobot's own): the parquet data and metadata, and
//! where each episode's video frames are (the videos are not decoded here).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow::array::{Array, AsArray, FixedSizeListArray, Int64Array, ListArray, RecordBatch};
use arrow::datatypes::{DataType, Float32Type, Float64Type, Int32Type, Int64Type};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::Value;

use crate::{CODEBASE_VERSION, Info, LeRobotError, Result, data_file};

/// One row of the episodes metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeInfo {
    pub index: u64,
    pub tasks: Vec<String>,
    pub length: u64,
    pub data_chunk: u64,
    pub data_file: u64,
    pub from: u64,
    pub to: u64,
    /// Per video feature: where the episode's frames are.
    pub videos: BTreeMap<String, VideoSpan>,
}

/// Where an episode's frames of one camera are: file `chunk`/`file`, from `from_s` to `to_s`
/// (seconds in the file).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoSpan {
    pub chunk: u64,
    pub file: u64,
    pub from_s: f64,
    pub to_s: f64,
}

/// An opened dataset: metadata plus the frames of the data files, column by column.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub root: PathBuf,
    pub info: Info,
    pub stats: BTreeMap<String, Value>,
    pub tasks: Vec<String>,
    pub episodes: Vec<EpisodeInfo>,
    columns: BTreeMap<String, Vec<f64>>,
}

/// A video key and its episodes' chunk, file, from and to timestamp columns.
type SpanColumns = (String, Vec<i64>, Vec<i64>, Vec<f64>, Vec<f64>);

fn read_batches(path: &Path) -> Result<Vec<RecordBatch>> {
    let file =
        File::open(path).map_err(|e| LeRobotError::file(path, format!("cannot open: {e}")))?;
    let perr = |source| LeRobotError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(perr)?
        .build()
        .map_err(perr)?;
    reader
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| LeRobotError::file(path, format!("corrupt parquet data: {e}")))
}

fn bad(path: &Path, what: impl std::fmt::Display) -> LeRobotError {
    LeRobotError::file(path, what)
}

/// Any numeric column (scalar, fixed-size list or list) as flat f64 values and its width.
fn numeric(col: &dyn Array, path: &Path, name: &str) -> Result<(Vec<f64>, usize)> {
    let flat = |a: &dyn Array| -> Result<Vec<f64>> {
        Ok(match a.data_type() {
            DataType::Float32 => a
                .as_primitive::<Float32Type>()
                .values()
                .iter()
                .map(|&v| v as f64)
                .collect(),
            DataType::Float64 => a.as_primitive::<Float64Type>().values().to_vec(),
            DataType::Int64 => a
                .as_primitive::<Int64Type>()
                .values()
                .iter()
                .map(|&v| v as f64)
                .collect(),
            DataType::Int32 => a
                .as_primitive::<Int32Type>()
                .values()
                .iter()
                .map(|&v| v as f64)
                .collect(),
            other => {
                return Err(bad(
                    path,
                    format!("column {name}: unsupported element type {other}"),
                ));
            }
        })
    };
    if col.null_count() > 0 {
        return Err(bad(
            path,
            format!("column {name} has {} null rows", col.null_count()),
        ));
    }
    match col.data_type() {
        DataType::FixedSizeList(_, n) => {
            let l = col
                .as_any()
                .downcast_ref::<FixedSizeListArray>()
                .ok_or_else(|| bad(path, name))?;
            let values = l
                .values()
                .slice(l.offset() * *n as usize, l.len() * *n as usize);
            Ok((flat(values.as_ref())?, *n as usize))
        }
        DataType::List(_) => {
            let l = col
                .as_any()
                .downcast_ref::<ListArray>()
                .ok_or_else(|| bad(path, name))?;
            let offsets = l.value_offsets();
            let width = if l.is_empty() {
                0
            } else {
                (offsets[1] - offsets[0]) as usize
            };
            if offsets.windows(2).any(|w| (w[1] - w[0]) as usize != width) {
                return Err(bad(
                    path,
                    format!("column {name}: rows of different lengths"),
                ));
            }
            let start = offsets[0] as usize;
            let values = l.values().slice(start, l.len() * width);
            Ok((flat(values.as_ref())?, width))
        }
        _ => Ok((flat(col)?, 1)),
    }
}

fn int_column(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<i64>> {
    let col = batch
        .column_by_name(name)
        .ok_or_else(|| bad(path, format!("column {name} is missing")))?;
    match col.data_type() {
        DataType::Int64 => Ok(col
            .as_any()
            .downcast_ref::<Int64Array>()
            .map(|a| a.values().to_vec())
            .unwrap_or_default()),
        _ => Ok(numeric(col.as_ref(), path, name)?
            .0
            .into_iter()
            .map(|v| v as i64)
            .collect()),
    }
}

impl Dataset {
    /// Opens the dataset in `root`, validating the layout.
    pub fn open(root: &Path) -> Result<Self> {
        let info_path = root.join("meta/info.json");
        let text = std::fs::read_to_string(&info_path).map_err(|e| {
            LeRobotError::file(
                &info_path,
                format!(
                    "cannot read: {e} (is {} a LeRobot v3 dataset?)",
                    root.display()
                ),
            )
        })?;
        let raw: Value =
            serde_json::from_str(&text).map_err(|e| bad(&info_path, format!("not JSON: {e}")))?;
        let version = raw
            .get("codebase_version")
            .and_then(|v| v.as_str())
            .unwrap_or("");
        if !version.starts_with("v3.") {
            return Err(bad(
                &info_path,
                format!(
                    "codebase_version {version:?}: only LeRobot {CODEBASE_VERSION} datasets are read (convert older ones with LeRobot's converter)"
                ),
            ));
        }
        let info: Info = serde_json::from_value(raw)
            .map_err(|e| bad(&info_path, format!("bad info.json: {e}")))?;

        let stats_path = root.join("meta/stats.json");
        let stats: BTreeMap<String, Value> = match std::fs::read_to_string(&stats_path) {
            Ok(t) => serde_json::from_str(&t)
                .map_err(|e| bad(&stats_path, format!("bad stats.json: {e}")))?,
            Err(_) => BTreeMap::new(),
        };

        let tasks_path = root.join("meta/tasks.parquet");
        let mut tasks = Vec::new();
        for b in read_batches(&tasks_path)? {
            let idx = int_column(&b, "task_index", &tasks_path)?;
            let names = b
                .column_by_name("task")
                .or_else(|| b.column_by_name("__index_level_0__"))
                .ok_or_else(|| {
                    bad(
                        &tasks_path,
                        "no task column (task strings are the pandas index `task`)",
                    )
                })?;
            let names = names
                .as_string_opt::<i32>()
                .ok_or_else(|| bad(&tasks_path, "task column is not a string column"))?;
            for (i, k) in idx.iter().enumerate() {
                if *k as usize != tasks.len() {
                    return Err(bad(&tasks_path, format!("task_index {k} out of order")));
                }
                tasks.push(names.value(i).to_string());
            }
        }

        let mut episodes = Vec::new();
        let ep_dir = root.join("meta/episodes");
        let mut ep_files = Vec::new();
        collect_parquet(&ep_dir, &mut ep_files)?;
        ep_files.sort();
        if ep_files.is_empty() {
            return Err(bad(&ep_dir, "no episodes metadata files"));
        }
        for path in &ep_files {
            for b in read_batches(path)? {
                let col = |n: &str| int_column(&b, n, path);
                let (index, length, chunk, file, from, to) = (
                    col("episode_index")?,
                    col("length")?,
                    col("data/chunk_index")?,
                    col("data/file_index")?,
                    col("dataset_from_index")?,
                    col("dataset_to_index")?,
                );
                let video_keys: Vec<&String> = info
                    .features
                    .0
                    .iter()
                    .filter(|(_, f)| f.dtype == "video")
                    .map(|(n, _)| n)
                    .collect();
                let mut spans: Vec<SpanColumns> = Vec::new();
                for key in video_keys {
                    let float = |what: &str| -> Result<Vec<f64>> {
                        let n = format!("videos/{key}/{what}");
                        let c = b
                            .column_by_name(&n)
                            .ok_or_else(|| bad(path, format!("column {n} is missing")))?;
                        Ok(numeric(c.as_ref(), path, &n)?.0)
                    };
                    spans.push((
                        key.clone(),
                        col(&format!("videos/{key}/chunk_index"))?,
                        col(&format!("videos/{key}/file_index"))?,
                        float("from_timestamp")?,
                        float("to_timestamp")?,
                    ));
                }
                let task_lists = b
                    .column_by_name("tasks")
                    .and_then(|c| c.as_list_opt::<i32>().cloned());
                for i in 0..b.num_rows() {
                    let tasks = task_lists
                        .as_ref()
                        .map(|l| {
                            let v = l.value(i);
                            v.as_string_opt::<i32>()
                                .map(|s| (0..s.len()).map(|k| s.value(k).to_string()).collect())
                                .unwrap_or_default()
                        })
                        .unwrap_or_default();
                    episodes.push(EpisodeInfo {
                        index: index[i] as u64,
                        tasks,
                        length: length[i] as u64,
                        data_chunk: chunk[i] as u64,
                        data_file: file[i] as u64,
                        from: from[i] as u64,
                        to: to[i] as u64,
                        videos: spans
                            .iter()
                            .map(|(k, c, f, a, z)| {
                                (
                                    k.clone(),
                                    VideoSpan {
                                        chunk: c[i] as u64,
                                        file: f[i] as u64,
                                        from_s: a[i],
                                        to_s: z[i],
                                    },
                                )
                            })
                            .collect(),
                    });
                }
            }
        }
        episodes.sort_by_key(|e| e.index);
        for (i, e) in episodes.iter().enumerate() {
            if e.index != i as u64 || e.to < e.from || e.to - e.from != e.length {
                return Err(bad(
                    &ep_dir,
                    format!("episode row {i} is inconsistent: {e:?}"),
                ));
            }
        }
        if episodes.len() as u64 != info.total_episodes {
            return Err(bad(
                &info_path,
                format!(
                    "total_episodes {} but {} episode rows",
                    info.total_episodes,
                    episodes.len()
                ),
            ));
        }

        let mut files: Vec<(u64, u64)> = episodes
            .iter()
            .map(|e| (e.data_chunk, e.data_file))
            .collect();
        files.dedup();
        let mut columns: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for (chunk, file) in files {
            let path = root.join(data_file(chunk, file));
            for b in read_batches(&path)? {
                for (name, f) in &info.features.0 {
                    if f.dtype == "video" || f.dtype == "image" || f.dtype == "string" {
                        continue;
                    }
                    let col = b.column_by_name(name).ok_or_else(|| {
                        bad(&path, format!("feature {name} of info.json has no column"))
                    })?;
                    let (values, width) = numeric(col.as_ref(), &path, name)?;
                    if width != f.width() {
                        return Err(bad(
                            &path,
                            format!(
                                "column {name} has {width} values per frame, info.json says {:?}",
                                f.shape
                            ),
                        ));
                    }
                    columns.entry(name.clone()).or_default().extend(values);
                }
            }
        }
        let ds = Dataset {
            root: root.to_path_buf(),
            info,
            stats,
            tasks,
            episodes,
            columns,
        };
        let index = ds.column("index")?.to_vec();
        if index.len() as u64 != ds.info.total_frames {
            return Err(bad(
                root,
                format!(
                    "total_frames {} but {} data rows",
                    ds.info.total_frames,
                    index.len()
                ),
            ));
        }
        if index.iter().enumerate().any(|(i, &v)| v as usize != i) {
            return Err(bad(
                root,
                "the index column is not 0, 1, 2, ... in file order",
            ));
        }
        Ok(ds)
    }

    /// All frames of a feature, flat (`total_frames x width`).
    pub fn column(&self, name: &str) -> Result<&[f64]> {
        self.columns
            .get(name)
            .map(|v| v.as_slice())
            .ok_or_else(|| LeRobotError::Invalid(format!("the dataset has no feature {name}")))
    }

    /// The frames of one feature in one episode.
    pub fn episode_column(&self, episode: usize, name: &str) -> Result<&[f64]> {
        let e = self
            .episodes
            .get(episode)
            .ok_or_else(|| LeRobotError::Invalid(format!("no episode {episode}")))?;
        let width = self
            .info
            .features
            .get(name)
            .ok_or_else(|| LeRobotError::Invalid(format!("the dataset has no feature {name}")))?
            .width();
        Ok(&self.column(name)?[e.from as usize * width..e.to as usize * width])
    }

    /// The video features (cameras), in info.json's order.
    pub fn video_keys(&self) -> Vec<&str> {
        self.info
            .features
            .0
            .iter()
            .filter(|(_, f)| f.dtype == "video")
            .map(|(n, _)| n.as_str())
            .collect()
    }

    /// The video file holding episode `episode`'s frames of `key`, and the frame of the file
    /// its first frame is (`from_timestamp x fps`, rounded).
    pub fn episode_video(&self, episode: usize, key: &str) -> Result<(PathBuf, u64)> {
        let e = self
            .episodes
            .get(episode)
            .ok_or_else(|| LeRobotError::Invalid(format!("no episode {episode}")))?;
        let span = e.videos.get(key).ok_or_else(|| {
            LeRobotError::Invalid(format!("episode {episode} has no video {key}"))
        })?;
        Ok((
            self.root
                .join(crate::video_file(key, span.chunk, span.file)),
            (span.from_s * self.info.fps as f64).round() as u64,
        ))
    }

    /// `(min, max)` of a feature from stats.json.
    pub fn min_max(&self, name: &str) -> Option<(Vec<f64>, Vec<f64>)> {
        crate::stats::FeatureStats::from_json(self.stats.get(name)?)
    }
}

fn collect_parquet(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) => return Err(LeRobotError::file(dir, format!("cannot read: {e}"))),
    };
    for entry in rd.flatten() {
        let p = entry.path();
        if p.is_dir() {
            collect_parquet(&p, out)?;
        } else if p.extension().is_some_and(|e| e == "parquet") {
            out.push(p);
        }
    }
    Ok(())
}
