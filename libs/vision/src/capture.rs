//! Frames from a camera (index or device path), a video file, or a folder of images.
//!
//! [`SourceSpec::parse`] decides which from the text a user writes: `0` (a camera index),
//! `/dev/video2` (a device), a folder (its images in name order: png, jpg, jpeg, bmp, tif,
//! tiff), or a video file (anything OpenCV's FFmpeg backend reads). [`Capture`] opens it and
//! reads BGR frames; a missing or busy device, an unreadable file or an empty folder is an
//! error that names it.

use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};

use crate::{Result, VisionError};

/// Where frames come from.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceSpec {
    /// A camera by index (`/dev/video<N>` through V4L2).
    Index(i32),
    /// A camera by device path.
    Device(PathBuf),
    /// A video file.
    Video(PathBuf),
    /// A folder of images, read in file-name order.
    Folder(PathBuf),
}

const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff"];

impl SourceSpec {
    /// Interpret `text`; a path that exists nowhere is an error naming it.
    pub fn parse(text: &str) -> Result<Self> {
        let t = text.trim();
        if let Ok(i) = t.parse::<i32>() {
            return if i >= 0 {
                Ok(Self::Index(i))
            } else {
                Err(VisionError::Capture(format!(
                    "camera index {i}: must be 0 or more"
                )))
            };
        }
        let p = PathBuf::from(t);
        if t.starts_with("/dev/") {
            return Ok(Self::Device(p));
        }
        if p.is_dir() {
            return Ok(Self::Folder(p));
        }
        if p.is_file() {
            return Ok(Self::Video(p));
        }
        Err(VisionError::Capture(format!(
            "camera source `{t}`: not a camera index, a /dev/video device, a video file or a folder of images \
             (relative paths are resolved against the dataflow's folder)"
        )))
    }

    /// Whether the source is a live device (frames can be dropped, no end).
    pub fn is_live(&self) -> bool {
        matches!(self, Self::Index(_) | Self::Device(_))
    }
}

impl std::fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Index(i) => write!(f, "camera {i} (/dev/video{i})"),
            Self::Device(p) => write!(f, "camera {}", p.display()),
            Self::Video(p) => write!(f, "video file {}", p.display()),
            Self::Folder(p) => write!(f, "image folder {}", p.display()),
        }
    }
}

/// What to ask a live camera for; zeros leave the device's default.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CaptureRequest {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Frame rate.
    pub fps: f64,
}

enum Backend {
    Video(VideoCapture),
    Folder { files: Vec<PathBuf>, next: usize },
}

/// An open source.
pub struct Capture {
    spec: SourceSpec,
    backend: Backend,
    /// Frames read since open (or since the last rewind for files).
    position: u64,
    /// The size of the last BGR video frame (cols, rows): the next is read into a buffer of it.
    last_px: Option<(i32, i32)>,
    /// Frames OpenCV decoded straight into the message buffer, and frames copied once into it.
    direct: u64,
    copied: u64,
}

/// A BGR frame whose bytes are a `Vec` of its own (rows top first, 3 bytes per pixel).
#[derive(Debug, Clone)]
pub struct BgrFrame {
    /// Pixel bytes.
    pub data: Vec<u8>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

fn video_devices() -> String {
    let mut v: Vec<String> = std::fs::read_dir("/dev")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with("video"))
                .map(|n| format!("/dev/{n}"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

impl Capture {
    /// Open `spec`.
    pub fn open(spec: &SourceSpec, request: CaptureRequest) -> Result<Self> {
        let backend = match spec {
            SourceSpec::Index(_) | SourceSpec::Device(_) => {
                let mut cap = match spec {
                    SourceSpec::Index(i) => VideoCapture::new(*i, videoio::CAP_V4L2)?,
                    SourceSpec::Device(p) => {
                        VideoCapture::from_file(p.as_path(), videoio::CAP_V4L2)?
                    }
                    _ => unreachable!(),
                };
                if !cap.is_opened()? {
                    return Err(VisionError::Capture(format!(
                        "cannot open {spec}: missing or busy (another program may hold it). Video devices present: {}. \
                         Set FF_CAMERA_SOURCE to one of them.",
                        video_devices()
                    )));
                }
                if request.width > 0 {
                    cap.set(videoio::CAP_PROP_FRAME_WIDTH, f64::from(request.width))?;
                }
                if request.height > 0 {
                    cap.set(videoio::CAP_PROP_FRAME_HEIGHT, f64::from(request.height))?;
                }
                if request.fps > 0.0 {
                    cap.set(videoio::CAP_PROP_FPS, request.fps)?;
                }
                Backend::Video(cap)
            }
            SourceSpec::Video(p) => {
                let cap = VideoCapture::from_file(p.as_path(), videoio::CAP_ANY)?;
                if !cap.is_opened()? {
                    return Err(VisionError::Capture(format!(
                        "cannot open {spec}: not a video OpenCV can decode (AVI/MP4/MKV with a codec FFmpeg knows)"
                    )));
                }
                Backend::Video(cap)
            }
            SourceSpec::Folder(dir) => {
                let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
                    .map_err(|source| VisionError::Io {
                        path: dir.clone(),
                        source,
                    })?
                    .flatten()
                    .map(|e| e.path())
                    .filter(|p| {
                        p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                            IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str())
                        })
                    })
                    .collect();
                files.sort();
                if files.is_empty() {
                    return Err(VisionError::Capture(format!(
                        "{spec}: no images ({}) in it",
                        IMAGE_EXTENSIONS.join(", ")
                    )));
                }
                Backend::Folder { files, next: 0 }
            }
        };
        Ok(Self {
            spec: spec.clone(),
            backend,
            position: 0,
            last_px: None,
            direct: 0,
            copied: 0,
        })
    }

    /// The source.
    pub fn spec(&self) -> &SourceSpec {
        &self.spec
    }

    /// Frame rate the source reports (the file's, or the device's), if it reports one.
    pub fn fps(&self) -> Option<f64> {
        match &self.backend {
            Backend::Video(c) => c
                .get(videoio::CAP_PROP_FPS)
                .ok()
                .filter(|f| f.is_finite() && *f > 0.0),
            Backend::Folder { .. } => None,
        }
    }

    /// Frames in a file or folder, when known.
    pub fn frame_count(&self) -> Option<u64> {
        match &self.backend {
            Backend::Video(c) if !self.spec.is_live() => c
                .get(videoio::CAP_PROP_FRAME_COUNT)
                .ok()
                .filter(|n| *n >= 1.0)
                .map(|n| n as u64),
            Backend::Folder { files, .. } => Some(files.len() as u64),
            Backend::Video(_) => None,
        }
    }

    /// Frames read since open or the last rewind.
    pub fn position(&self) -> u64 {
        self.position
    }

    /// The next frame (BGR), or `None` at the end of a file or folder. A live camera that
    /// stops delivering is an error.
    pub fn read(&mut self) -> Result<Option<Mat>> {
        let frame = match &mut self.backend {
            Backend::Video(cap) => {
                let mut m = Mat::default();
                if !cap.read(&mut m)? || m.empty() {
                    return self.ended();
                }
                m
            }
            Backend::Folder { files, next } => {
                let Some(path) = files.get(*next) else {
                    return Ok(None);
                };
                *next += 1;
                let m = opencv::imgcodecs::imread(path.as_path(), opencv::imgcodecs::IMREAD_COLOR)?;
                if m.empty() {
                    return Err(VisionError::Capture(format!(
                        "{}: not an image OpenCV can read",
                        path.display()
                    )));
                }
                m
            }
        };
        self.position += 1;
        Ok(Some(frame))
    }

    /// The next frame as bytes of its own, or `None` at the end of a file or folder: a video
    /// frame of the same size as the last one is written by OpenCV straight into a new buffer
    /// that becomes the frame (no copy after the decoder's own); the first frame, a frame of a
    /// new size and image files are copied once out of OpenCV's `Mat`.
    pub fn read_bgr(&mut self) -> Result<Option<BgrFrame>> {
        if let (Backend::Video(cap), Some((w, h))) = (&mut self.backend, self.last_px) {
            let mut data = vec![0u8; w as usize * h as usize * 3];
            let ptr = data.as_ptr();
            enum Got {
                End,
                Direct,
                Reallocated(Mat),
            }
            let got = {
                let mut m =
                    Mat::new_rows_cols_with_bytes_mut::<opencv::core::Vec3b>(h, w, &mut data)?;
                if !cap.read(&mut m)? || m.empty() {
                    Got::End
                } else if m.data() == ptr && m.cols() == w && m.rows() == h {
                    Got::Direct
                } else {
                    // OpenCV reallocated the Mat: the frame's size or type changed
                    Got::Reallocated(m.try_clone()?)
                }
            };
            return match got {
                Got::End => self.ended(),
                Got::Direct => {
                    self.position += 1;
                    self.direct += 1;
                    Ok(Some(BgrFrame {
                        data,
                        width: w as u32,
                        height: h as u32,
                    }))
                }
                Got::Reallocated(m) => {
                    self.position += 1;
                    self.frame_of(&m).map(Some)
                }
            };
        }
        match self.read()? {
            Some(m) => self.frame_of(&m).map(Some),
            None => Ok(None),
        }
    }

    /// A video that gave no frame: the end of a file, an error for a live camera.
    fn ended<T>(&self) -> Result<Option<T>> {
        if self.spec.is_live() {
            return Err(VisionError::Capture(format!(
                "{}: the device stopped delivering frames (unplugged?)",
                self.spec
            )));
        }
        Ok(None)
    }

    /// (frames decoded straight into their buffer, frames copied once) by [`Capture::read_bgr`].
    pub fn read_counts(&self) -> (u64, u64) {
        (self.direct, self.copied)
    }

    fn frame_of(&mut self, m: &Mat) -> Result<BgrFrame> {
        if m.typ() != opencv::core::CV_8UC3 {
            return Err(VisionError::Capture(format!(
                "{}: a frame of OpenCV type {} (expected 8-bit BGR)",
                self.spec,
                m.typ()
            )));
        }
        self.last_px =
            Some((m.cols(), m.rows())).filter(|_| matches!(self.backend, Backend::Video(_)));
        self.copied += 1;
        let owned;
        let m = if m.is_continuous() {
            m
        } else {
            owned = m.try_clone()?;
            &owned
        };
        Ok(BgrFrame {
            data: m.data_bytes()?.to_vec(),
            width: m.cols() as u32,
            height: m.rows() as u32,
        })
    }

    /// Back to the first frame (files and folders); errors for a live camera.
    pub fn rewind(&mut self) -> Result<()> {
        match &mut self.backend {
            Backend::Video(_) if self.spec.is_live() => {
                return Err(VisionError::Capture(format!(
                    "{}: a live camera cannot rewind",
                    self.spec
                )));
            }
            Backend::Video(cap) => {
                // Reopen: seeking is unreliable for some codecs; reopening always starts at 0.
                let SourceSpec::Video(p) = &self.spec else {
                    unreachable!()
                };
                *cap = VideoCapture::from_file(p.as_path(), videoio::CAP_ANY)?;
            }
            Backend::Folder { next, .. } => *next = 0,
        }
        self.position = 0;
        Ok(())
    }
}

/// Counts frames a live camera dropped, from gaps in the capture stamps.
#[derive(Debug, Clone)]
pub struct DropCounter {
    period_ns: f64,
    last: Option<i64>,
    dropped: u64,
}

impl DropCounter {
    /// For a camera running at `fps`.
    pub fn new(fps: f64) -> Self {
        Self {
            period_ns: 1.0e9 / fps.max(1e-3),
            last: None,
            dropped: 0,
        }
    }

    /// Note a frame captured at `stamp_ns`; returns the frames missed just before it.
    pub fn frame(&mut self, stamp_ns: i64) -> u64 {
        let missed = match self.last {
            Some(last) if stamp_ns > last => {
                let gaps = (stamp_ns - last) as f64 / self.period_ns;
                if gaps > 1.5 {
                    (gaps.round() as u64).saturating_sub(1)
                } else {
                    0
                }
            }
            _ => 0,
        };
        self.last = Some(stamp_ns);
        self.dropped += missed;
        missed
    }

    /// Total dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

/// Write BGR frames to a video file (MJPG in AVI by default: what the example data uses).
pub struct VideoSink {
    writer: videoio::VideoWriter,
    path: PathBuf,
}

impl VideoSink {
    /// Create `path` for `width` x `height` frames at `fps`; `fourcc` like `*b"MJPG"`, `*b"XVID"`.
    pub fn create(path: &Path, width: u32, height: u32, fps: f64, fourcc: [u8; 4]) -> Result<Self> {
        let [a, b, c, d] = fourcc.map(char::from);
        let code = videoio::VideoWriter::fourcc(a, b, c, d)?;
        let size = opencv::core::Size::new(width as i32, height as i32);
        let writer = videoio::VideoWriter::new(path, code, fps, size, true)?;
        if !writer.is_opened()? {
            return Err(VisionError::Capture(format!(
                "cannot write video {} with codec {}",
                path.display(),
                String::from_utf8_lossy(&fourcc)
            )));
        }
        Ok(Self {
            writer,
            path: path.to_owned(),
        })
    }

    /// Append a frame.
    pub fn write(&mut self, frame: &Mat) -> Result<()> {
        self.writer.write(frame)?;
        Ok(())
    }

    /// Finish the file.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.writer.release()?;
        Ok(self.path)
    }
}
