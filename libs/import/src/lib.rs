//! # feelforce-import: the authors' recording folders -> feelforce MCAP recordings
//!
//! The authors' collector (Franka-Teach) writes, per demonstration folder:
//!
//! | file | content |
//! |---|---|
//! | `cam_<n>_rgb_video.avi` | the camera's frames (XVID, 640x480, 30 fps) |
//! | `cam_<n>_rgb_video.metadata` | a pickled dict; `timestamps` = one stamp per frame (unix time) |
//! | `reskin_sensor_values.h5` | datasets `timestamp` (f64, unix seconds) and `sensor_values` (f32, frames x values) |
//!
//! [`import_demo`] turns one folder into the layout the collection dataflow records: topics
//! `camera_<n>` (`image`, bgr8), `glove` (`anyskin_frame`) and `force` (`force`, raw norm: the
//! same baseline + norm rule as glove-source), all stamped on the unix clock (nanoseconds),
//! written in stamp order. Stamp units are recognised by magnitude (seconds, milliseconds,
//! microseconds or nanoseconds since 1970; valid for dates 1973-2286). `sensor_values` rows
//! hold `3 x magnetometers` values (x, y, z each: the authors filter temperature out; the frames'
//! `temperature_c` is then NaN, meaning "not recorded") or `4 x magnetometers` (t, x, y, z).
//!
//! Nothing is dropped silently: a video with more or fewer frames than its timestamps, or stamps
//! that go backwards, are counted in the file's `feelforce.import` metadata and in the returned
//! [`ImportReport`].
#![warn(missing_docs)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use feelforce_anyskin::force::ForceEstimator;
use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{AnySkinFrame, ArrowMessage, ForceSample, ForceUnit, Header, Magnetometer};
use feelforce_vision::capture::{Capture, CaptureRequest, SourceSpec};
use feelforce_vision::convert::image_from_mat;

/// Errors of the importer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImportError {
    /// The folder does not look like one of the authors' demonstrations.
    #[error("{dir}: {why}")]
    Layout {
        /// The folder.
        dir: PathBuf,
        /// What is missing or wrong.
        why: String,
    },
    /// A file in it is unreadable or malformed.
    #[error("{file}: {why}")]
    File {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// Writing the recording failed.
    #[error(transparent)]
    Write(#[from] feelforce_mcap::LogError),
    /// Video decoding failed.
    #[error(transparent)]
    Vision(#[from] feelforce_vision::VisionError),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, ImportError>;

/// Import settings.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Magnetometers per AnySkin frame.
    pub magnetometers: usize,
    /// Magnetometer whose norm is the force (0 = centre).
    pub force_magnetometer: usize,
    /// Frames averaged into the force baseline.
    pub baseline_frames: usize,
    /// Sensor name of the glove topic's frames.
    pub sensor: String,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            magnetometers: 5,
            force_magnetometer: 0,
            baseline_frames: 5,
            sensor: "glove".into(),
        }
    }
}

/// What an import did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportReport {
    /// Frames written per camera topic.
    pub frames: BTreeMap<String, u64>,
    /// Per camera: timestamps without a frame, or frames without a timestamp (not written).
    pub unmatched: BTreeMap<String, i64>,
    /// AnySkin frames written.
    pub glove_frames: u64,
    /// Force samples written.
    pub force_samples: u64,
    /// Stamps that went backwards (kept, in file order).
    pub backwards_stamps: u64,
}

/// Unix time in any of s / ms / us / ns -> ns.
pub fn unix_ns(t: f64) -> Option<i64> {
    if !t.is_finite() || t <= 0.0 {
        return None;
    }
    let ns = if t > 1e17 {
        t
    } else if t > 1e14 {
        t * 1e3
    } else if t > 1e11 {
        t * 1e6
    } else if t > 1e8 {
        t * 1e9
    } else {
        return None;
    };
    Some(ns.round() as i64)
}

fn find_cameras(dir: &Path) -> Result<Vec<(u32, PathBuf, PathBuf)>> {
    let entries = std::fs::read_dir(dir).map_err(|e| ImportError::Layout {
        dir: dir.to_owned(),
        why: e.to_string(),
    })?;
    let mut cams = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(n) = name
            .strip_prefix("cam_")
            .and_then(|r| r.strip_suffix("_rgb_video.avi"))
        else {
            continue;
        };
        let Ok(n) = n.parse::<u32>() else { continue };
        let meta = dir.join(format!("cam_{n}_rgb_video.metadata"));
        if !meta.exists() {
            return Err(ImportError::Layout {
                dir: dir.to_owned(),
                why: format!("{name} has no timestamps file cam_{n}_rgb_video.metadata beside it"),
            });
        }
        cams.push((n, e.path(), meta));
    }
    cams.sort();
    if cams.is_empty() {
        return Err(ImportError::Layout {
            dir: dir.to_owned(),
            why: "no cam_<n>_rgb_video.avi in it: not one of the authors' demonstration folders"
                .into(),
        });
    }
    Ok(cams)
}

/// Per-frame stamps from a `.metadata` pickle (a dict with `timestamps`, or a bare list).
pub fn read_timestamps(path: &Path) -> Result<Vec<i64>> {
    let bad = |why: String| ImportError::File {
        file: path.to_owned(),
        why,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    let v = feelforce_pickle::unpickle(&bytes)
        .map_err(|e| bad(format!("not a readable pickle: {e}")))?;
    let list = v.get("timestamps").unwrap_or(&v);
    let raw = list
        .as_f64_list()
        .ok_or_else(|| bad("no `timestamps` list of numbers in it".into()))?;
    raw.iter()
        .enumerate()
        .map(|(i, t)| {
            unix_ns(*t).ok_or_else(|| bad(format!("timestamp {i} = {t} is not a unix time")))
        })
        .collect()
}

/// The most values read from one HDF5 dataset: 2^28 (1 GiB of f32). A 20-value glove at 100 Hz
/// makes 7.2 M an hour; the authors' demos are minutes long.
pub const MAX_H5_VALUES: usize = 1 << 28;

/// The glove frames and their stamps from `reskin_sensor_values.h5`.
pub fn read_reskin(path: &Path, magnetometers: usize) -> Result<Vec<(i64, Vec<Magnetometer>)>> {
    let bad = |why: String| ImportError::File {
        file: path.to_owned(),
        why,
    };
    let file = hdf5::File::open(path).map_err(|e| bad(format!("not an HDF5 file: {e}")))?;
    // a dataset is read whole, at the size the file declares: checked before it is allocated
    let sized = |name: &str, d: hdf5::Dataset| -> Result<hdf5::Dataset> {
        let n = d.size();
        if n > MAX_H5_VALUES {
            return Err(bad(format!(
                "dataset `{name}` declares {n} values (shape {:?}); at most {MAX_H5_VALUES} are read",
                d.shape()
            )));
        }
        Ok(d)
    };
    let ts = file
        .dataset("timestamp")
        .map_err(|e| bad(format!("dataset `timestamp` (f64): {e}")))
        .and_then(|d| sized("timestamp", d))?
        .read_raw::<f64>()
        .map_err(|e| bad(format!("dataset `timestamp` (f64): {e}")))?;
    let ds = file
        .dataset("sensor_values")
        .map_err(|e| bad(format!("dataset `sensor_values`: {e}")))
        .and_then(|d| sized("sensor_values", d))?;
    let shape = ds.shape();
    let values = ds
        .read_raw::<f32>()
        .map_err(|e| bad(format!("dataset `sensor_values` (f32): {e}")))?;
    let (rows, cols) = match shape[..] {
        [r, c] => (r, c),
        _ => {
            return Err(bad(format!(
                "`sensor_values` has shape {shape:?}, expected (frames, values)"
            )));
        }
    };
    if rows != ts.len() {
        return Err(bad(format!(
            "{} timestamps but {rows} sensor rows",
            ts.len()
        )));
    }
    let with_temperature = if cols == 4 * magnetometers {
        true
    } else if cols == 3 * magnetometers {
        false
    } else {
        return Err(bad(format!(
            "{cols} values per row: expected {} (x,y,z per magnetometer) or {} (t,x,y,z) for {magnetometers} magnetometers",
            3 * magnetometers,
            4 * magnetometers
        )));
    };
    let mut out = Vec::with_capacity(rows);
    for (r, t) in ts.iter().enumerate() {
        let stamp =
            unix_ns(*t).ok_or_else(|| bad(format!("timestamp {r} = {t} is not a unix time")))?;
        let row = &values[r * cols..(r + 1) * cols];
        let mags = if with_temperature {
            row.chunks_exact(4)
                .map(|c| Magnetometer {
                    temperature_c: c[0],
                    bx: c[1],
                    by: c[2],
                    bz: c[3],
                })
                .collect()
        } else {
            row.chunks_exact(3)
                .map(|c| Magnetometer {
                    temperature_c: f32::NAN,
                    bx: c[0],
                    by: c[1],
                    bz: c[2],
                })
                .collect()
        };
        out.push((stamp, mags));
    }
    Ok(out)
}

enum Pending {
    Camera(usize),
    Glove,
}

/// Import one demonstration folder into `out` (an MCAP file).
pub fn import_demo(dir: &Path, out: &Path, opts: &ImportOptions) -> Result<ImportReport> {
    let cams = find_cameras(dir)?;
    let h5 = dir.join("reskin_sensor_values.h5");
    let glove = if h5.exists() {
        read_reskin(&h5, opts.magnetometers)?
    } else {
        Vec::new()
    };
    let mut report = ImportReport::default();
    struct Cam {
        topic: String,
        capture: Capture,
        stamps: Vec<i64>,
        next: usize,
        frame: Option<feelforce_vision::opencv::core::Mat>,
    }
    let mut cs = Vec::new();
    for (n, video, meta) in &cams {
        let stamps = read_timestamps(meta)?;
        let capture = Capture::open(&SourceSpec::Video(video.clone()), CaptureRequest::default())?;
        cs.push(Cam {
            topic: format!("camera_{n}"),
            capture,
            stamps,
            next: 0,
            frame: None,
        });
    }
    let mut w = LogWriter::create(out, WriteOptions::default())?;
    let mut estimator = ForceEstimator::new(opts.force_magnetometer, opts.baseline_frames)
        .map_err(|e| ImportError::Layout {
            dir: dir.to_owned(),
            why: e.to_string(),
        })?;
    let mut gi = 0usize;
    let mut last_stamp = i64::MIN;
    let (mut glove_seq, mut force_seq) = (0i64, 0i64);
    // Prime each camera with its first frame.
    for c in cs.iter_mut() {
        c.frame = if c.next < c.stamps.len() {
            c.capture.read()?
        } else {
            None
        };
    }
    loop {
        // The earliest pending message.
        let mut best: Option<(i64, Pending)> = None;
        for (k, c) in cs.iter().enumerate() {
            if c.frame.is_some() {
                let t = c.stamps[c.next];
                if best.as_ref().is_none_or(|(bt, _)| t < *bt) {
                    best = Some((t, Pending::Camera(k)));
                }
            }
        }
        if let Some((t, _)) = glove.get(gi)
            && best.as_ref().is_none_or(|(bt, _)| *t < *bt)
        {
            best = Some((*t, Pending::Glove));
        }
        let Some((t, which)) = best else { break };
        if t < last_stamp {
            report.backwards_stamps += 1;
        }
        last_stamp = last_stamp.max(t);
        match which {
            Pending::Camera(k) => {
                let c = &mut cs[k];
                let mat = c.frame.take().expect("pending frame");
                let header = Header {
                    stamp_ns: t,
                    frame_id: c.topic.clone(),
                    seq: Some(c.next as i64),
                };
                let image = image_from_mat(&mat, header, false)?;
                write(&mut w, &c.topic, &image, t)?;
                *report.frames.entry(c.topic.clone()).or_default() += 1;
                c.next += 1;
                c.frame = if c.next < c.stamps.len() {
                    c.capture.read()?
                } else {
                    None
                };
            }
            Pending::Glove => {
                let (stamp, mags) = &glove[gi];
                gi += 1;
                let header = Header {
                    stamp_ns: *stamp,
                    frame_id: opts.sensor.clone(),
                    seq: Some(glove_seq),
                };
                glove_seq += 1;
                write(
                    &mut w,
                    "glove",
                    &AnySkinFrame {
                        header: header.clone(),
                        magnetometers: mags.clone(),
                        unit: "raw".into(),
                    },
                    *stamp,
                )?;
                report.glove_frames += 1;
                if let Ok(Some(f)) = estimator.push(mags) {
                    let fh = Header {
                        seq: Some(force_seq),
                        ..header
                    };
                    force_seq += 1;
                    write(
                        &mut w,
                        "force",
                        &ForceSample {
                            header: fh,
                            force: f,
                            unit: ForceUnit::RawNorm,
                        },
                        *stamp,
                    )?;
                    report.force_samples += 1;
                }
            }
        }
        w.maybe_flush()?;
    }
    // Frames left in a video after its last timestamp, or stamps without frames.
    for c in cs.iter_mut() {
        let written = c.next as i64;
        let mut extra = 0i64;
        while c.capture.read()?.is_some() {
            extra += 1;
        }
        let diff = if extra > 0 {
            extra
        } else {
            written - c.stamps.len() as i64
        };
        report.unmatched.insert(c.topic.clone(), diff);
    }
    let mut meta = BTreeMap::new();
    meta.insert("source".into(), dir.display().to_string());
    meta.insert("clock".into(), "unix".into());
    for (topic, n) in &report.frames {
        meta.insert(format!("{topic}.frames"), n.to_string());
    }
    for (topic, n) in &report.unmatched {
        meta.insert(format!("{topic}.unmatched"), n.to_string());
    }
    meta.insert("glove.frames".into(), report.glove_frames.to_string());
    meta.insert("force.samples".into(), report.force_samples.to_string());
    meta.insert(
        "backwards_stamps".into(),
        report.backwards_stamps.to_string(),
    );
    meta.insert(
        "note".into(),
        "imported from the authors' layout; glove temperature_c is NaN when the file did not record it".into(),
    );
    w.write_metadata("feelforce.import", meta)?;
    w.finish()?;
    Ok(report)
}

fn write<M: ArrowMessage>(w: &mut LogWriter, topic: &str, m: &M, stamp_ns: i64) -> Result<()> {
    let (array, meta) = m
        .to_arrow()
        .map_err(|e| feelforce_mcap::LogError::BadMessage {
            topic: topic.into(),
            reason: e.to_string(),
        })?;
    let t = stamp_ns.max(0) as u64;
    w.write(topic, &array, &meta, t, t)?;
    Ok(())
}
