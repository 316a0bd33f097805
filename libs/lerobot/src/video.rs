//! The camera features of a dataset as MP4 files (LeRobot v3's `videos/` layout).
//!
//! One file per camera holds that camera's episodes one after another (LeRobot's layout:
//! an episode's frames start at its `videos/<key>/from_timestamp` in the file); a file is
//! closed and the next begun (`file-001.mp4`, ...) when it passes `video_files_size_in_mb`.
//! Frames are encoded with OpenCV's `VideoWriter` through FFmpeg as H.264 (`avc1`, libx264,
//! yuv420p), which LeRobot decodes with torchcodec and PyAV. Frame `k` of a file has the
//! presentation time `k / fps`, so the parquet rows' `timestamp` (`frame_index / fps`) plus
//! the episode's `from_timestamp` finds it. A file is checked after it is closed: it must
//! open and hold exactly the frames written (a full disk or a failed encoder is an error
//! naming the file, not a short video); then it is `fsync`ed.

use std::fs::File;
use std::path::{Path, PathBuf};

use feelforce_schemas::Image;
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio;

use crate::{LeRobotError, Result};

/// The codec written (FFmpeg's name, as LeRobot's `video.codec` reports it).
pub const VIDEO_CODEC: &str = "h264";
/// The pixel format libx264 is given by OpenCV's FFmpeg writer.
pub const VIDEO_PIX_FMT: &str = "yuv420p";
const FOURCC: [char; 4] = ['a', 'v', 'c', '1'];

fn verr(path: &Path, what: impl std::fmt::Display) -> LeRobotError {
    LeRobotError::file(path, what)
}

/// A camera frame as a BGR `Mat` (any encoding feelforce images have).
pub fn frame_mat(image: &Image) -> Result<Mat> {
    feelforce_vision::convert::mat_from_image(image).map_err(|e| {
        LeRobotError::Invalid(format!(
            "camera {} frame at {} ns: {e}",
            image.header.frame_id, image.header.stamp_ns
        ))
    })
}

/// A raw image as a JPEG (quality 95) to hold many frames in memory (a 640x480 bgr8 frame is
/// 900 KiB, its JPEG about 100 KiB); JPEG images are returned as they are.
pub fn compact(image: Image) -> Result<Image> {
    if image.encoding == feelforce_schemas::ImageEncoding::Jpeg {
        return Ok(image);
    }
    let m = feelforce_vision::convert::mat_view(&image).map_err(|e| {
        LeRobotError::Invalid(format!(
            "camera {} frame at {} ns: {e}",
            image.header.frame_id, image.header.stamp_ns
        ))
    })?;
    let mut buf = opencv::core::Vector::<u8>::new();
    let params =
        opencv::core::Vector::<i32>::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, 95]);
    let ok = opencv::imgcodecs::imencode(".jpg", &*m, &mut buf, &params).map_err(|e| {
        LeRobotError::Invalid(format!(
            "camera {}: cannot encode a JPEG: {e}",
            image.header.frame_id
        ))
    })?;
    if !ok {
        return Err(LeRobotError::Invalid(format!(
            "camera {}: cannot encode a JPEG",
            image.header.frame_id
        )));
    }
    Ok(Image {
        header: image.header,
        encoding: feelforce_schemas::ImageEncoding::Jpeg,
        width: image.width,
        height: image.height,
        data: buf.to_vec().into(),
    })
}

/// Per-channel 256-bin histograms of the frames written (RGB order), for stats.json.
#[derive(Debug, Clone)]
pub(crate) struct ChannelHistogram {
    pub bins: [[u64; 256]; 3],
    pub frames: u64,
}

impl Default for ChannelHistogram {
    fn default() -> Self {
        ChannelHistogram {
            bins: [[0; 256]; 3],
            frames: 0,
        }
    }
}

impl ChannelHistogram {
    /// Adds a BGR frame, every `step`-th pixel.
    fn add(&mut self, bgr: &[u8], step: usize) {
        for px in bgr.chunks_exact(3).step_by(step.max(1)) {
            // stored as RGB (LeRobot's channel order)
            self.bins[0][px[2] as usize] += 1;
            self.bins[1][px[1] as usize] += 1;
            self.bins[2][px[0] as usize] += 1;
        }
        self.frames += 1;
    }

    /// LeRobot's image statistics: per channel, values in [0, 1], each as `[[v]]` (shape
    /// (3, 1, 1)); `count` is the number of frames.
    pub fn to_json(&self) -> serde_json::Value {
        let stat = |f: &dyn Fn(&[u64; 256]) -> f64| -> serde_json::Value {
            serde_json::Value::from(
                self.bins
                    .iter()
                    .map(|h| vec![vec![f(h)]])
                    .collect::<Vec<_>>(),
            )
        };
        let total = |h: &[u64; 256]| h.iter().sum::<u64>().max(1) as f64;
        let mean = |h: &[u64; 256]| {
            h.iter()
                .enumerate()
                .map(|(v, n)| v as f64 * *n as f64)
                .sum::<f64>()
                / total(h)
                / 255.0
        };
        let quantile = |h: &[u64; 256], q: f64| {
            // the value of rank q * (n - 1), as numpy's linear quantile on the sorted pixels
            let n = h.iter().sum::<u64>();
            if n == 0 {
                return 0.0;
            }
            let pos = q * (n - 1) as f64;
            let at = |rank: u64| {
                let mut seen = 0;
                for (v, c) in h.iter().enumerate() {
                    seen += c;
                    if seen > rank {
                        return v as f64;
                    }
                }
                255.0
            };
            let (lo, hi) = (at(pos.floor() as u64), at(pos.ceil() as u64));
            (lo + (hi - lo) * (pos - pos.floor())) / 255.0
        };
        let mut m = serde_json::Map::new();
        m.insert(
            "min".into(),
            stat(&|h| h.iter().position(|&c| c > 0).unwrap_or(0) as f64 / 255.0),
        );
        m.insert(
            "max".into(),
            stat(&|h| h.iter().rposition(|&c| c > 0).unwrap_or(0) as f64 / 255.0),
        );
        m.insert("mean".into(), stat(&mean));
        m.insert(
            "std".into(),
            stat(&|h| {
                let mu = mean(h) * 255.0;
                let var = h
                    .iter()
                    .enumerate()
                    .map(|(v, n)| (v as f64 - mu).powi(2) * *n as f64)
                    .sum::<f64>()
                    / total(h);
                var.sqrt() / 255.0
            }),
        );
        m.insert("count".into(), serde_json::json!([self.frames]));
        for (q, name) in crate::stats::QUANTILES {
            m.insert(name.into(), stat(&|h| quantile(h, q)));
        }
        serde_json::Value::Object(m)
    }
}

/// One open MP4 file of one camera.
pub(crate) struct VideoFile {
    writer: videoio::VideoWriter,
    pub path: PathBuf,
    /// Frames written so far (the next frame's time is `frames / fps`).
    pub frames: u64,
}

impl std::fmt::Debug for VideoFile {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.debug_struct("VideoFile")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish()
    }
}

impl VideoFile {
    /// Opens `path` for `width` x `height` frames at `fps`.
    pub fn create(path: &Path, width: u32, height: u32, fps: u32) -> Result<Self> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| verr(dir, format!("cannot create: {e}")))?;
        }
        let [a, b, c, d] = FOURCC;
        let code = videoio::VideoWriter::fourcc(a, b, c, d)
            .map_err(|e| verr(path, format!("fourcc: {e}")))?;
        let writer = videoio::VideoWriter::new_with_backend(
            path,
            videoio::CAP_FFMPEG,
            code,
            fps as f64,
            Size::new(width as i32, height as i32),
            true,
        )
        .map_err(|e| verr(path, format!("cannot open the video writer: {e}")))?;
        if !writer.is_opened().unwrap_or(false) {
            return Err(verr(
                path,
                format!(
                    "OpenCV's FFmpeg writer cannot write H.264 ({}) {width}x{height} at {fps} fps (is libavcodec built with libx264?)",
                    FOURCC.iter().collect::<String>()
                ),
            ));
        }
        Ok(VideoFile {
            writer,
            path: path.to_path_buf(),
            frames: 0,
        })
    }

    /// Appends one BGR frame; `hist` gets its pixels.
    pub fn write(&mut self, frame: &Mat, hist: &mut ChannelHistogram) -> Result<()> {
        self.writer.write(frame).map_err(|e| {
            verr(
                &self.path,
                format!("cannot write frame {}: {e}", self.frames),
            )
        })?;
        if let Ok(bytes) = frame.data_bytes() {
            let pixels = (frame.rows() * frame.cols()).max(1) as usize;
            // about 10 000 pixels a frame are plenty for the statistics
            hist.add(bytes, pixels / 10_000 + 1);
        }
        self.frames += 1;
        Ok(())
    }

    /// Bytes written so far (the encoder buffers a little).
    pub fn size(&self) -> u64 {
        std::fs::metadata(&self.path).map_or(0, |m| m.len())
    }

    /// Closes the file, checks it holds every frame and syncs it.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.writer
            .release()
            .map_err(|e| verr(&self.path, format!("cannot finish the video: {e}")))?;
        let expected = self.frames;
        let counted = count_frames(&self.path)?;
        if counted != expected {
            return Err(verr(
                &self.path,
                format!(
                    "the video holds {counted} frames, {expected} were written (is the disk full?)"
                ),
            ));
        }
        File::open(&self.path)
            .and_then(|f| f.sync_all())
            .map_err(|e| verr(&self.path, format!("cannot sync: {e}")))?;
        Ok(self.path)
    }
}

/// Frames of a video file, decoded one by one (a file that does not open is an error naming it).
pub fn count_frames(path: &Path) -> Result<u64> {
    let mut cap = open_capture(path)?;
    let mut n = 0;
    let mut m = Mat::default();
    while cap.read(&mut m).unwrap_or(false) {
        n += 1;
    }
    Ok(n)
}

fn open_capture(path: &Path) -> Result<videoio::VideoCapture> {
    let cap = videoio::VideoCapture::from_file(path, videoio::CAP_FFMPEG)
        .map_err(|e| verr(path, format!("cannot open the video: {e}")))?;
    if !cap.is_opened().unwrap_or(false) {
        return Err(verr(
            path,
            "cannot open the video (truncated or not a video: is the disk full?)",
        ));
    }
    Ok(cap)
}

/// Reads frames `from..from + len` of a video file (BGR), in order.
pub struct FrameReader {
    cap: videoio::VideoCapture,
    path: PathBuf,
    next: u64,
}

impl FrameReader {
    /// Opens `path` positioned at frame `from` (frames before are decoded and skipped:
    /// seeking by frame is not exact in every container).
    pub fn open(path: &Path, from: u64) -> Result<Self> {
        let mut r = FrameReader {
            cap: open_capture(path)?,
            path: path.to_path_buf(),
            next: 0,
        };
        while r.next < from {
            if !r.cap.grab().unwrap_or(false) {
                return Err(verr(
                    path,
                    format!("the video ends at frame {}, before frame {from}", r.next),
                ));
            }
            r.next += 1;
        }
        Ok(r)
    }

    /// The next frame.
    pub fn next_frame(&mut self) -> Result<Mat> {
        let mut m = Mat::default();
        if !self.cap.read(&mut m).unwrap_or(false) || m.empty() {
            return Err(verr(
                &self.path,
                format!("the video ends at frame {}", self.next),
            ));
        }
        self.next += 1;
        Ok(m)
    }

    /// The next frame as `(width, height, BGR bytes row by row)`.
    pub fn next_bgr(&mut self) -> Result<(u32, u32, Vec<u8>)> {
        let m = self.next_frame()?;
        let m = if m.is_continuous() {
            m
        } else {
            m.try_clone()
                .map_err(|e| verr(&self.path, format!("frame {}: {e}", self.next - 1)))?
        };
        let bytes = m
            .data_bytes()
            .map_err(|e| verr(&self.path, format!("frame {}: {e}", self.next - 1)))?;
        Ok((m.cols() as u32, m.rows() as u32, bytes.to_vec()))
    }
}
