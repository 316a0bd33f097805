//! # feelforce-synth: synthetic recordings
//!
//! Generates the streams of a human demonstration without hardware: two 640x480 cameras
//! (a textured gradient with a moving disc, different per camera), AnySkin frames from the
//! glove (5 magnetometers, the centre one deflected by a smooth press) and the matching force
//! stream (L2 norm of the centre magnetometer minus its rest value). Deterministic for a seed.
//! Used for the bundled example data and as test fixtures, so nothing binary is committed.
#![warn(missing_docs)]

pub mod dataset;
pub mod stereo;

use std::path::Path;

use feelforce_mcap::{LogWriter, WriteOptions};
use feelforce_schemas::{
    AnySkinFrame, ArrowMessage, ForceSample, ForceUnit, Header, Image, ImageEncoding, Magnetometer,
};

/// What to synthesise.
#[derive(Debug, Clone)]
pub struct DemoSpec {
    /// Length in seconds.
    pub seconds: f64,
    /// Camera rate (Hz).
    pub camera_hz: f64,
    /// Camera ids; one image stream each.
    pub cameras: Vec<String>,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// Glove frame rate (Hz).
    pub glove_hz: f64,
    /// Magnetometers per AnySkin frame.
    pub magnetometers: usize,
    /// Seed of the noise.
    pub seed: u64,
    /// Monotonic stamp of the first sample, ns.
    pub start_stamp_ns: i64,
}

impl Default for DemoSpec {
    fn default() -> Self {
        Self {
            seconds: 4.0,
            camera_hz: 30.0,
            cameras: vec!["camera_1".into(), "camera_2".into()],
            width: 640,
            height: 480,
            glove_hz: 100.0,
            magnetometers: 5,
            seed: 7,
            start_stamp_ns: 1_000_000_000,
        }
    }
}

/// A small xorshift generator: deterministic noise without a dependency.
#[derive(Debug, Clone)]
pub struct Noise(u64);

impl Noise {
    /// Seeded generator (seed 0 is replaced by a constant).
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Roughly normal (sum of uniforms), mean 0, std 1.
    pub fn normal(&mut self) -> f64 {
        (0..12).map(|_| self.uniform()).sum::<f64>() - 6.0
    }
}

/// The press profile in raw sensor-norm units at time `t` of a demo `len` seconds long:
/// zero, a smooth rise to ~120 in the middle third, and back.
pub fn press_profile(t: f64, len: f64) -> f64 {
    let (a, b) = (len / 3.0, 2.0 * len / 3.0);
    if t <= a || t >= b {
        return 0.0;
    }
    let x = (t - a) / (b - a);
    120.0 * (std::f64::consts::PI * x).sin().powi(2)
}

/// One synthetic camera frame: a gradient texture plus a disc moving along a circle.
pub fn camera_frame(cam: usize, i: u64, width: u32, height: u32) -> Vec<u8> {
    let (w, h) = (width as usize, height as usize);
    let mut data = vec![0u8; w * h * 3];
    let t = i as f64 / 30.0;
    let cx = w as f64 * (0.5 + 0.3 * (t + cam as f64).cos());
    let cy = h as f64 * (0.5 + 0.3 * (t + cam as f64).sin());
    let r2 = (h as f64 / 10.0).powi(2);
    for y in 0..h {
        let row = &mut data[y * w * 3..(y + 1) * w * 3];
        for x in 0..w {
            let px = &mut row[x * 3..x * 3 + 3];
            let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
            if d2 < r2 {
                px.copy_from_slice(&[40, 40, 230]);
            } else {
                px[0] = (x * 255 / w) as u8;
                px[1] = (y * 255 / h) as u8;
                px[2] = (((x / 32 + y / 32 + cam) % 2) * 60) as u8;
            }
        }
    }
    data
}

/// Rest field of magnetometer `k` (raw units).
fn rest_field(k: usize) -> [f64; 3] {
    let k = k as f64;
    [-150.0 + 40.0 * k, 80.0 - 25.0 * k, -600.0 + 15.0 * k]
}

/// One message of a synthetic demo, in time order.
#[derive(Debug, Clone)]
pub enum DemoMessage {
    /// A camera frame.
    Image(Image),
    /// An AnySkin frame.
    Glove(AnySkinFrame),
    /// A force sample.
    Force(ForceSample),
}

impl DemoMessage {
    /// The topic the recorder would use for it.
    pub fn topic(&self) -> &str {
        match self {
            Self::Image(i) => &i.header.frame_id,
            Self::Glove(_) => "glove",
            Self::Force(_) => "force",
        }
    }

    /// Capture stamp.
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Self::Image(m) => m.header.stamp_ns,
            Self::Glove(m) => m.header.stamp_ns,
            Self::Force(m) => m.header.stamp_ns,
        }
    }

    /// Arrow payload and metadata.
    pub fn to_arrow(
        &self,
    ) -> feelforce_schemas::Result<(arrow::array::ArrayRef, feelforce_schemas::Meta)> {
        match self {
            Self::Image(m) => m.to_arrow(),
            Self::Glove(m) => m.to_arrow(),
            Self::Force(m) => m.to_arrow(),
        }
    }
}

/// All messages of a demo, sorted by stamp (ties: cameras first).
pub fn demo_messages(spec: &DemoSpec) -> Vec<DemoMessage> {
    let mut out = Vec::new();
    let n_cam = (spec.seconds * spec.camera_hz).round() as u64;
    for i in 0..n_cam {
        let stamp = spec.start_stamp_ns + (i as f64 * 1e9 / spec.camera_hz) as i64;
        for (c, cam) in spec.cameras.iter().enumerate() {
            out.push(DemoMessage::Image(Image {
                header: Header::new(stamp, cam.clone()).with_seq(i as i64),
                encoding: ImageEncoding::Bgr8,
                width: spec.width,
                height: spec.height,
                data: camera_frame(c, i, spec.width, spec.height).into(),
            }));
        }
    }
    let mut noise = Noise::new(spec.seed);
    let n_glove = (spec.seconds * spec.glove_hz).round() as u64;
    for i in 0..n_glove {
        let t = i as f64 / spec.glove_hz;
        let stamp = spec.start_stamp_ns + (t * 1e9) as i64;
        let press = press_profile(t, spec.seconds);
        let mut mags = Vec::with_capacity(spec.magnetometers);
        let mut centre_dev = 0.0;
        for k in 0..spec.magnetometers {
            let rest = rest_field(k);
            let gain = if k == 0 { 1.0 } else { 0.15 };
            let dir = [0.2, -0.3, 0.93];
            let v: Vec<f64> = (0..3)
                .map(|a| rest[a] + gain * press * dir[a] + 0.8 * noise.normal())
                .collect();
            if k == 0 {
                centre_dev = (0..3).map(|a| (v[a] - rest[a]).powi(2)).sum::<f64>().sqrt();
            }
            mags.push(Magnetometer {
                temperature_c: 31.5 + 0.1 * k as f32,
                bx: v[0] as f32,
                by: v[1] as f32,
                bz: v[2] as f32,
            });
        }
        out.push(DemoMessage::Glove(AnySkinFrame {
            header: Header::new(stamp, "glove").with_seq(i as i64),
            magnetometers: mags,
            unit: "raw".into(),
        }));
        out.push(DemoMessage::Force(ForceSample {
            header: Header::new(stamp, "glove").with_seq(i as i64),
            force: centre_dev,
            unit: ForceUnit::RawNorm,
        }));
    }
    out.sort_by_key(|m| (m.stamp_ns(), !matches!(m, DemoMessage::Image(_))));
    out
}

/// Writes a demo as a finished MCAP recording (log time = stamp + `log_offset_ns`).
/// Returns the number of messages written.
pub fn write_demo(path: &Path, spec: &DemoSpec, opts: WriteOptions) -> feelforce_mcap::Result<u64> {
    let mut w = LogWriter::create(path, opts)?;
    let mut n = 0;
    for m in demo_messages(spec) {
        let (array, meta) = m
            .to_arrow()
            .map_err(|e| feelforce_mcap::LogError::BadMessage {
                topic: m.topic().to_owned(),
                reason: e.to_string(),
            })?;
        let t = m.stamp_ns() as u64;
        w.write(m.topic(), &array, &meta, t, t)?;
        n += 1;
    }
    w.finish()?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_has_the_rates_it_claims_and_is_sorted() {
        let spec = DemoSpec {
            seconds: 1.0,
            width: 32,
            height: 24,
            ..Default::default()
        };
        let m = demo_messages(&spec);
        let count = |t: &str| m.iter().filter(|x| x.topic() == t).count();
        assert_eq!(count("camera_1"), 30);
        assert_eq!(count("camera_2"), 30);
        assert_eq!(count("glove"), 100);
        assert_eq!(count("force"), 100);
        assert!(m.windows(2).all(|w| w[0].stamp_ns() <= w[1].stamp_ns()));
    }

    #[test]
    fn force_follows_the_press_profile() {
        let spec = DemoSpec {
            seconds: 3.0,
            width: 8,
            height: 8,
            ..Default::default()
        };
        let forces: Vec<f64> = demo_messages(&spec)
            .into_iter()
            .filter_map(|m| match m {
                DemoMessage::Force(f) => Some(f.force),
                _ => None,
            })
            .collect();
        assert!(forces[10] < 6.0, "rest is near zero: {}", forces[10]);
        assert!((forces[150] - 120.0).abs() < 6.0, "peak: {}", forces[150]);
    }
}
