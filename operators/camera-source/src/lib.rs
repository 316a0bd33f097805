//! # camera-source: frames from a camera, a video file or a folder of images
//!
//! [`CameraSource`] opens the source (see `feelforce_vision::capture::SourceSpec`), reads
//! frames, stamps each on the host monotonic clock right after capture, numbers them (`seq`,
//! continuing across loops), counts dropped frames of a live camera from gaps in the stamps,
//! and paces file playback at the file's frame rate (or `fps`, or unpaced). At the end of a
//! file it loops or ends. Two cameras in one dataflow are two nodes; downstream operators match
//! their frames by stamp, never by arrival order.
#![warn(missing_docs)]

use std::time::{Duration, Instant};

use clap::Parser;
use feelforce_node::{Ctx, Flow, Message, Next, Node, NodeDef, NodeError, Port};
use feelforce_schemas::{ArrowMessage, Header, Image, MetaValue};
use feelforce_vision::capture::{Capture, CaptureRequest, DropCounter, SourceSpec};
use feelforce_vision::convert::image_from_mat;
use feelforce_vision::opencv::prelude::*;
use feelforce_vision::{Result, VisionError};

/// Configuration (env `FF_CAMERA_*`).
#[derive(Debug, Clone, Parser)]
#[command(name = "ff-camera-source")]
pub struct Config {
    /// `0` (camera index), `/dev/video2`, a video file, or a folder of images (a relative
    /// file or folder is in the dataflow's folder).
    #[arg(long, env = "FF_CAMERA_SOURCE", value_hint = clap::ValueHint::AnyPath)]
    pub source: String,
    /// Camera id: the images' `frame_id` (the calibration's camera name).
    #[arg(long, env = "FF_CAMERA_ID", default_value = "camera_1")]
    pub camera_id: String,
    /// Requested width of a live camera (0 = its default).
    #[arg(long, env = "FF_CAMERA_WIDTH", default_value_t = 640)]
    pub width: u32,
    /// Requested height of a live camera (0 = its default).
    #[arg(long, env = "FF_CAMERA_HEIGHT", default_value_t = 480)]
    pub height: u32,
    /// Frame rate: requested from a live camera; the playback rate of files and folders
    /// (0 = the file's own rate, 30 for folders).
    #[arg(long, env = "FF_CAMERA_FPS", default_value_t = 0.0)]
    pub fps: f64,
    /// Files and folders: `realtime` (paced at `fps`) or `unpaced` (as fast as read).
    #[arg(long, env = "FF_CAMERA_PACE", default_value = "realtime")]
    pub pace: Pace,
    /// Files and folders: start again at the end instead of ending the node.
    #[arg(long, env = "FF_CAMERA_LOOP", default_value_t = false, action = clap::ArgAction::Set)]
    pub r#loop: bool,
    /// Stop after this many frames (0 = no limit).
    #[arg(long, env = "FF_CAMERA_MAX_FRAMES", default_value_t = 0)]
    pub max_frames: u64,
    /// Output encoding: bgr8 (OpenCV's order), rgb8, or jpeg.
    #[arg(long, env = "FF_CAMERA_ENCODING", default_value = "bgr8")]
    pub encoding: String,
}

impl Config {
    /// Checks every value before the source is opened: an error names the variable, the
    /// value given and the allowed range (an `FF_CAMERA_FPS` of NaN or 1e-300 panicked at
    /// the first frame: a Duration of 1/fps).
    pub fn validate(&self) -> Result<()> {
        use feelforce_node::check;
        check::non_empty("FF_CAMERA_SOURCE", &self.source)
            .and(check::non_empty("FF_CAMERA_ID", &self.camera_id))
            .and(check::int_in_range(
                "FF_CAMERA_WIDTH",
                self.width,
                0,
                16_384,
            ))
            .and(check::int_in_range(
                "FF_CAMERA_HEIGHT",
                self.height,
                0,
                16_384,
            ))
            .and(check::zero_or_in_range(
                "FF_CAMERA_FPS",
                self.fps,
                0.01,
                1000.0,
            ))
            .map_err(VisionError::Capture)?;
        if !matches!(self.encoding.as_str(), "bgr8" | "rgb8" | "jpeg") {
            return Err(VisionError::Capture(format!(
                "FF_CAMERA_ENCODING `{}` (expected bgr8, rgb8 or jpeg)",
                self.encoding
            )));
        }
        Ok(())
    }
}

/// File playback pacing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Pace {
    /// At the frame rate.
    Realtime,
    /// As fast as frames are read.
    Unpaced,
}

impl std::str::FromStr for Pace {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "realtime" => Ok(Self::Realtime),
            "unpaced" => Ok(Self::Unpaced),
            o => Err(format!(
                "FF_CAMERA_PACE `{o}` (expected realtime or unpaced)"
            )),
        }
    }
}

/// One captured frame.
#[derive(Debug)]
pub struct Frame {
    /// The image (stamp, camera id, seq in its header).
    pub image: Image,
    /// Frames the camera dropped just before this one.
    pub dropped_before: u64,
    /// Dropped frames so far.
    pub dropped_total: u64,
}

/// The source with pacing, numbering and drop counting.
pub struct CameraSource {
    cfg: Config,
    capture: Capture,
    period: Option<Duration>,
    next_due: Option<Instant>,
    seq: u64,
    drops: DropCounter,
    loops: u64,
}

impl CameraSource {
    /// Open the configured source.
    pub fn open(cfg: Config) -> Result<Self> {
        cfg.validate()?;
        let spec = SourceSpec::parse(&cfg.source)?;
        let capture = Capture::open(
            &spec,
            CaptureRequest {
                width: cfg.width,
                height: cfg.height,
                fps: cfg.fps,
            },
        )?;
        let rate = if cfg.fps > 0.0 {
            cfg.fps
        } else {
            capture.fps().unwrap_or(30.0)
        };
        let period = (!spec.is_live() && cfg.pace == Pace::Realtime)
            .then(|| Duration::from_secs_f64(1.0 / rate));
        Ok(Self {
            cfg,
            capture,
            period,
            next_due: None,
            seq: 0,
            drops: DropCounter::new(rate),
            loops: 0,
        })
    }

    /// The source being read.
    pub fn spec(&self) -> &SourceSpec {
        self.capture.spec()
    }

    /// Times a file was restarted.
    pub fn loops(&self) -> u64 {
        self.loops
    }

    /// The next frame, waiting for its time when paced; `None` at the end. `clock` gives the
    /// host monotonic time in nanoseconds (the capture stamp).
    pub fn next(&mut self, clock: impl Fn() -> i64) -> Result<Option<Frame>> {
        if self.cfg.max_frames > 0 && self.seq >= self.cfg.max_frames {
            return Ok(None);
        }
        if let (Some(p), Some(due)) = (self.period, self.next_due) {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            self.next_due = Some(due + p);
        } else if let Some(p) = self.period {
            self.next_due = Some(Instant::now() + p);
        }
        // bgr8 frames are decoded straight into the message's buffer; jpeg and rgb8 ones are
        // converted from OpenCV's Mat
        let bgr = self.cfg.encoding == "bgr8";
        let read = |c: &mut Capture| -> Result<Option<Read>> {
            Ok(if bgr {
                c.read_bgr()?.map(Read::Bgr)
            } else {
                c.read()?.map(Read::Mat)
            })
        };
        let frame = match read(&mut self.capture)? {
            Some(f) => f,
            None if self.cfg.r#loop && self.capture.position() > 0 => {
                self.capture.rewind()?;
                self.loops += 1;
                match read(&mut self.capture)? {
                    Some(f) => f,
                    None => return Ok(None),
                }
            }
            None => return Ok(None),
        };
        let stamp_ns = clock();
        let dropped_before = if self.capture.spec().is_live() {
            self.drops.frame(stamp_ns)
        } else {
            0
        };
        let header = Header {
            stamp_ns,
            frame_id: self.cfg.camera_id.clone(),
            seq: Some(self.seq as i64),
        };
        self.seq += 1;
        let mat = match frame {
            Read::Bgr(f) => {
                let image = feelforce_vision::convert::image_from_vec(
                    f.data,
                    f.width,
                    f.height,
                    feelforce_schemas::ImageEncoding::Bgr8,
                    header,
                )?;
                return Ok(Some(Frame {
                    image,
                    dropped_before,
                    dropped_total: self.drops.dropped(),
                }));
            }
            Read::Mat(m) => m,
        };
        let image = match self.cfg.encoding.as_str() {
            "jpeg" => {
                let mut buf = feelforce_vision::opencv::core::Vector::<u8>::new();
                feelforce_vision::opencv::imgcodecs::imencode(
                    ".jpg",
                    &mat,
                    &mut buf,
                    &feelforce_vision::opencv::core::Vector::new(),
                )?;
                Image {
                    header,
                    encoding: feelforce_schemas::ImageEncoding::Jpeg,
                    width: mat.cols() as u32,
                    height: mat.rows() as u32,
                    data: buf.to_vec().into(),
                }
            }
            enc => image_from_mat(&mat, header, enc == "rgb8")?,
        };
        Ok(Some(Frame {
            image,
            dropped_before,
            dropped_total: self.drops.dropped(),
        }))
    }
}

/// A frame as read: bytes of its own (bgr8) or OpenCV's Mat (to convert).
enum Read {
    Bgr(feelforce_vision::capture::BgrFrame),
    Mat(feelforce_vision::opencv::core::Mat),
}

/// The camera as a node: output `image` (metadata `dropped_frames`: the running count of a
/// live camera's dropped frames).
pub struct CameraNode {
    source: CameraSource,
    sent: u64,
}

/// `stop` (a message, or its sender ending) ends the source.
fn stop_on(input: &str) -> Flow {
    if input == "stop" {
        tracing::info!("stop: the camera closes");
        Flow::Stop
    } else {
        Flow::Continue
    }
}

impl Node for CameraNode {
    fn on_input(&mut self, _: &mut Ctx, input: &str, _: &Message) -> feelforce_node::Result<Flow> {
        Ok(stop_on(input))
    }

    fn on_input_closed(&mut self, _: &mut Ctx, input: &str) -> feelforce_node::Result<Flow> {
        Ok(stop_on(input))
    }

    fn produce(&mut self, ctx: &mut Ctx) -> feelforce_node::Result<Next> {
        let clock = ctx.clock();
        let Some(frame) = self
            .source
            .next(move || clock.now_ns())
            .map_err(NodeError::fatal)?
        else {
            return Ok(Next::Done);
        };
        let camera = &self.source.cfg.camera_id;
        if frame.dropped_before > 0 {
            tracing::warn!(%camera, dropped = frame.dropped_before, total = frame.dropped_total, "camera dropped frames");
        }
        let (array, mut meta) = frame
            .image
            .into_arrow()
            .map_err(|source| NodeError::Encode {
                output: "image".into(),
                source,
            })?;
        meta.insert(
            "dropped_frames".into(),
            MetaValue::Int(frame.dropped_total as i64),
        );
        ctx.send_raw("image", array, meta);
        self.sent += 1;
        if self.sent.is_multiple_of(300) {
            tracing::info!(%camera, frames = self.sent, dropped = frame.dropped_total, "camera");
        }
        Ok(Next::Now)
    }

    fn finish(&mut self, _: &mut Ctx) -> feelforce_node::Result<()> {
        tracing::info!(camera = %self.source.cfg.camera_id, frames = self.sent, loops = self.source.loops(), "camera-source done");
        Ok(())
    }
}

impl NodeDef for CameraNode {
    type Config = Config;
    const NAME: &'static str = "ff-camera-source";
    const ABOUT: &'static str =
        "frames from a camera, a video file or a folder of images, stamped at capture and numbered";
    const SOURCE: bool = true;

    fn inputs() -> Vec<Port> {
        vec![Port::any(
            "stop",
            "any message, or its sender ending (a collection session): close the camera and end",
        )]
    }
    fn outputs() -> Vec<Port> {
        vec![Port::of::<Image>(
            "image",
            "frame_id = FF_CAMERA_ID; metadata dropped_frames",
        )]
    }
    fn build(cfg: Config) -> feelforce_node::Result<Self> {
        let source = CameraSource::open(cfg).map_err(|e| NodeError::config(Self::NAME, e))?;
        tracing::info!(source = %source.spec(), camera = %source.cfg.camera_id, "capturing");
        Ok(CameraNode { source, sent: 0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_vision::capture::VideoSink;
    use feelforce_vision::opencv::core::{CV_8UC3, Mat, Scalar};

    fn video(frames: i32) -> (tempfile::TempDir, std::path::PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v.avi");
        let mut sink = VideoSink::create(&path, 64, 48, 25.0, *b"MJPG").unwrap();
        for i in 0..frames {
            sink.write(
                &Mat::new_rows_cols_with_default(48, 64, CV_8UC3, Scalar::all(f64::from(i * 20)))
                    .unwrap(),
            )
            .unwrap();
        }
        sink.finish().unwrap();
        (dir, path)
    }

    fn cfg(path: &std::path::Path, extra: &[&str]) -> Config {
        let mut args = vec![
            "ff-camera-source",
            "--source",
            path.to_str().unwrap(),
            "--pace",
            "unpaced",
        ];
        args.extend_from_slice(extra);
        Config::parse_from(args)
    }

    #[test]
    fn a_file_ends_or_loops_and_seq_continues_across_loops() {
        let (_d, path) = video(5);
        let mut src = CameraSource::open(cfg(&path, &[])).unwrap();
        let mut n = 0;
        while let Some(f) = src.next(|| 42).unwrap() {
            assert_eq!(f.image.header.seq, Some(n));
            assert_eq!((f.image.width, f.image.height), (64, 48));
            assert_eq!(f.dropped_total, 0);
            n += 1;
        }
        assert_eq!(n, 5);
        let mut src =
            CameraSource::open(cfg(&path, &["--loop", "true", "--max-frames", "12"])).unwrap();
        let mut seqs = Vec::new();
        while let Some(f) = src.next(|| 0).unwrap() {
            seqs.push(f.image.header.seq.unwrap());
        }
        assert_eq!(seqs, (0..12).collect::<Vec<_>>());
        assert_eq!(src.loops(), 2);
    }

    /// [`Config::validate`] refuses every value out of range, naming its variable, before
    /// the source is opened.
    #[test]
    fn every_setting_out_of_range_is_an_error_naming_its_variable() {
        for (flag, value, var) in [
            ("--source", "", "FF_CAMERA_SOURCE"),
            ("--camera-id", "", "FF_CAMERA_ID"),
            ("--width", "100000", "FF_CAMERA_WIDTH"),
            ("--height", "100000", "FF_CAMERA_HEIGHT"),
            ("--fps", "nan", "FF_CAMERA_FPS"),
            ("--fps", "1e-300", "FF_CAMERA_FPS"),
            ("--fps", "-30", "FF_CAMERA_FPS"),
            ("--encoding", "yuv", "FF_CAMERA_ENCODING"),
        ] {
            let arg = format!("{flag}={value}");
            let mut args = vec!["x", &arg];
            if flag != "--source" {
                args.extend(["--source", "/nonexistent.avi"]);
            }
            let c = Config::parse_from(args);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(var), "{flag} {value}: {e}");
            let e = CameraSource::open(c).err().unwrap().to_string();
            assert!(e.starts_with(var), "checked before opening: {e}");
        }
    }

    #[test]
    fn realtime_pacing_follows_the_file_rate_and_encodings_convert() {
        let (_d, path) = video(6);
        let mut c = cfg(&path, &["--encoding", "rgb8"]);
        c.pace = Pace::Realtime;
        let mut src = CameraSource::open(c).unwrap();
        let t = Instant::now();
        let mut count = 0;
        while let Some(f) = src.next(|| 0).unwrap() {
            assert_eq!(f.image.encoding, feelforce_schemas::ImageEncoding::Rgb8);
            count += 1;
        }
        assert_eq!(count, 6);
        // 6 frames at 25 fps: 5 periods of 40 ms between the first and the last.
        assert!(
            t.elapsed() >= Duration::from_millis(195),
            "{:?}",
            t.elapsed()
        );
        let mut src = CameraSource::open(cfg(&path, &["--encoding", "jpeg"])).unwrap();
        let f = src.next(|| 0).unwrap().unwrap();
        assert_eq!(&f.image.data[..2], &[0xff, 0xd8]);
        assert!(CameraSource::open(cfg(&path, &["--encoding", "yuv"])).is_err());
    }
}
