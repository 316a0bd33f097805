//! Optional learned backends through ONNX Runtime. The paper uses DIFT (diffusion features) to
//! propagate points and CoTracker to track them; their weights cannot be fetched here, so a user
//! supplies exported ONNX files with these interfaces:
//!
//! **Feature extractor** ([`OnnxFeatures`], for propagation): one input `[1, 3, H, W]` float32,
//! RGB in [0, 1]; one output `[1, C, h, w]` float32, a dense feature map (stride `W / w`). `H`
//! and `W` may be fixed (frames are resized to them) or dynamic (frames are fed as they are).
//!
//! **Online tracker** ([`OnnxOnlineTracker`], CoTracker's online interface): inputs `video`
//! `[1, T, 3, H, W]` float32 RGB in [0, 255] and `queries` `[1, N, 3]` float32 rows `(t, x, y)`
//! (frame index in the window, pixel position in the model's input size); outputs `tracks`
//! `[1, T, N, 2]` (x, y) and `visibility` `[1, T, N]` (probability, or a logit: values outside
//! [0, 1] are passed through a sigmoid). The window `T` is the model's fixed size (default 16);
//! each new frame slides it by one, the queries are the points where the window begins, and the
//! last row is the answer. Points the model calls invisible keep their last visible position.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use feelforce_ort::ort::session::Session;
use feelforce_ort::ort::value::TensorRef;
use nalgebra::Point2;
use opencv::core::{Mat, Size};
use opencv::prelude::*;

use crate::track::{PointTracker, TrackedPoint};
use crate::{Result, SceneError};

const HINT: &str = "the learned backends take a model file you export yourself; leave the model unset for the OpenCV default";

/// Resizes (when `size` is given) and converts a BGR/grey frame to planar RGB float, `scale`
/// times the 8-bit value. Returns the planes and the (width, height) fed.
fn planar_rgb(image: &Mat, size: Option<(i32, i32)>, scale: f32) -> Result<(Vec<f32>, i32, i32)> {
    let mut bgr = Mat::default();
    match image.channels() {
        3 => bgr = image.clone(),
        1 => opencv::imgproc::cvt_color_def(image, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR)?,
        c => return Err(SceneError::Input(format!("image with {c} channels"))),
    }
    if let Some((w, h)) = size
        && (w != bgr.cols() || h != bgr.rows())
    {
        let mut r = Mat::default();
        opencv::imgproc::resize(
            &bgr,
            &mut r,
            Size::new(w, h),
            0.0,
            0.0,
            opencv::imgproc::INTER_AREA,
        )?;
        bgr = r;
    }
    let bgr = if bgr.is_continuous() {
        bgr
    } else {
        bgr.try_clone()?
    };
    let (w, h) = (bgr.cols(), bgr.rows());
    let n = (w * h) as usize;
    let bytes = bgr.data_bytes()?;
    let mut out = vec![0.0f32; 3 * n];
    for i in 0..n {
        out[i] = f32::from(bytes[3 * i + 2]) * scale;
        out[n + i] = f32::from(bytes[3 * i + 1]) * scale;
        out[2 * n + i] = f32::from(bytes[3 * i]) * scale;
    }
    Ok((out, w, h))
}

fn fixed(d: i64) -> Option<i32> {
    (d > 0).then_some(d as i32)
}

/// A dense feature extractor (DIFT-style) for propagation.
pub struct OnnxFeatures {
    path: PathBuf,
    session: Session,
    input: String,
    size: Option<(i32, i32)>,
}

struct FeatureMap {
    data: Vec<f32>,
    /// L2 norm of each cell's feature vector (row-major cells).
    norms: Vec<f32>,
    c: usize,
    h: usize,
    w: usize,
    /// Model input pixels per feature cell.
    stride: (f64, f64),
    /// Model input pixels per image pixel.
    scale: (f64, f64),
}

impl FeatureMap {
    fn at(&self, ch: usize, y: usize, x: usize) -> f32 {
        self.data[(ch * self.h + y) * self.w + x]
    }

    /// Image pixel -> feature cell coordinates.
    fn cell(&self, p: Point2<f64>) -> (f64, f64) {
        let (mx, my) = ((p.x + 0.5) * self.scale.0, (p.y + 0.5) * self.scale.1);
        (mx / self.stride.0 - 0.5, my / self.stride.1 - 0.5)
    }

    fn pixel(&self, cx: f64, cy: f64) -> Point2<f64> {
        Point2::new(
            (cx + 0.5) * self.stride.0 / self.scale.0 - 0.5,
            (cy + 0.5) * self.stride.1 / self.scale.1 - 0.5,
        )
    }

    /// Bilinear, L2-normalised descriptor at an image pixel.
    fn descriptor(&self, p: Point2<f64>) -> Vec<f32> {
        let (cx, cy) = self.cell(p);
        let cx = cx.clamp(0.0, (self.w - 1) as f64);
        let cy = cy.clamp(0.0, (self.h - 1) as f64);
        let (x0, y0) = (cx.floor() as usize, cy.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = ((cx - x0 as f64) as f32, (cy - y0 as f64) as f32);
        let mut d: Vec<f32> = (0..self.c)
            .map(|ch| {
                let top = self.at(ch, y0, x0) * (1.0 - fx) + self.at(ch, y0, x1) * fx;
                let bot = self.at(ch, y1, x0) * (1.0 - fx) + self.at(ch, y1, x1) * fx;
                top * (1.0 - fy) + bot * fy
            })
            .collect();
        normalise(&mut d);
        d
    }

    /// Best cosine match of `desc`: pixel position (sub-cell) and similarity.
    fn best(&self, desc: &[f32]) -> (Point2<f64>, f32) {
        let mut sim = vec![0.0f32; self.h * self.w];
        for y in 0..self.h {
            for x in 0..self.w {
                let dot: f32 = desc
                    .iter()
                    .enumerate()
                    .map(|(ch, d)| self.at(ch, y, x) * d)
                    .sum();
                sim[y * self.w + x] = dot / self.norms[y * self.w + x];
            }
        }
        let (mut bi, mut bv) = (0usize, f32::MIN);
        for (i, v) in sim.iter().enumerate() {
            if *v > bv {
                (bi, bv) = (i, *v);
            }
        }
        let (bx, by) = (bi % self.w, bi / self.w);
        let fit = |a: f32, b: f32, c: f32| {
            let d = a - 2.0 * b + c;
            if d.abs() < 1e-9 {
                0.0
            } else {
                f64::from((0.5 * (a - c) / d).clamp(-0.5, 0.5))
            }
        };
        let dx = if bx > 0 && bx + 1 < self.w {
            fit(sim[by * self.w + bx - 1], bv, sim[by * self.w + bx + 1])
        } else {
            0.0
        };
        let dy = if by > 0 && by + 1 < self.h {
            fit(sim[(by - 1) * self.w + bx], bv, sim[(by + 1) * self.w + bx])
        } else {
            0.0
        };
        (self.pixel(bx as f64 + dx, by as f64 + dy), bv)
    }
}

fn normalise(v: &mut [f32]) {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter_mut().for_each(|x| *x /= n);
}

impl OnnxFeatures {
    /// Opens the model and checks its interface.
    pub fn open(path: &Path, threads: usize) -> Result<Self> {
        let session = feelforce_ort::session(path, threads, HINT)?;
        let bad = |reason: String| SceneError::Model {
            path: path.to_path_buf(),
            reason,
        };
        let input_dims = feelforce_ort::tensor_dims(&session, true, 0)
            .ok_or_else(|| bad("no tensor input".into()))?;
        if session.inputs().len() != 1
            || input_dims.len() != 4
            || (input_dims[1] != 3 && input_dims[1] > 0)
        {
            return Err(bad(format!(
                "a feature extractor takes one input [1, 3, H, W]; this model takes {} input(s), the first {:?}",
                session.inputs().len(),
                input_dims
            )));
        }
        let out_dims = feelforce_ort::tensor_dims(&session, false, 0)
            .ok_or_else(|| bad("no tensor output".into()))?;
        if out_dims.len() != 4 {
            return Err(bad(format!(
                "the feature output must be [1, C, h, w], not {out_dims:?}"
            )));
        }
        let size = match (fixed(input_dims[3]), fixed(input_dims[2])) {
            (Some(w), Some(h)) => Some((w, h)),
            _ => None,
        };
        Ok(Self {
            path: path.to_path_buf(),
            input: session.inputs()[0].name().to_string(),
            session,
            size,
        })
    }

    fn run(&mut self, image: &Mat) -> Result<FeatureMap> {
        let (data, w, h) = planar_rgb(image, self.size, 1.0 / 255.0)?;
        let path = self.path.clone();
        let rt = move |e: feelforce_ort::ort::Error| SceneError::Model {
            path: path.clone(),
            reason: e.to_string(),
        };
        let t = TensorRef::from_array_view(([1usize, 3, h as usize, w as usize], data.as_slice()))
            .map_err(rt.clone())?;
        let outputs = self
            .session
            .run(feelforce_ort::ort::inputs![self.input.as_str() => t])
            .map_err(rt.clone())?;
        let (shape, values) = outputs[0].try_extract_tensor::<f32>().map_err(rt)?;
        let s: Vec<i64> = shape.iter().copied().collect();
        if s.len() != 4 || s[0] != 1 || s.iter().any(|&d| d <= 0) {
            return Err(SceneError::Model {
                path: self.path.clone(),
                reason: format!("feature output of shape {s:?}, expected [1, C, h, w]"),
            });
        }
        let (c, fh, fw) = (s[1] as usize, s[2] as usize, s[3] as usize);
        let data = values.to_vec();
        let norms = (0..fh * fw)
            .map(|cell| {
                (0..c)
                    .map(|ch| data[ch * fh * fw + cell].powi(2))
                    .sum::<f32>()
                    .sqrt()
                    .max(1e-12)
            })
            .collect();
        Ok(FeatureMap {
            data,
            norms,
            c,
            h: fh,
            w: fw,
            stride: (f64::from(w) / fw as f64, f64::from(h) / fh as f64),
            scale: (
                f64::from(w) / f64::from(image.cols()),
                f64::from(h) / f64::from(image.rows()),
            ),
        })
    }

    /// For each point of `reference`, its best match in `target` and the cosine similarity.
    pub fn correspond(
        &mut self,
        reference: &Mat,
        points: &[Point2<f64>],
        target: &Mat,
    ) -> Result<Vec<(Point2<f64>, f32)>> {
        let fr = self.run(reference)?;
        let ft = self.run(target)?;
        Ok(points.iter().map(|p| ft.best(&fr.descriptor(*p))).collect())
    }
}

/// An online point tracker with CoTracker's sliding-window interface.
pub struct OnnxOnlineTracker {
    path: PathBuf,
    session: Session,
    window: usize,
    size: Option<(i32, i32)>,
    /// Frames in the window (planar RGB, model size) and the point positions at each.
    frames: VecDeque<(Vec<f32>, Vec<Point2<f64>>)>,
    fed: (i32, i32),
    image: (i32, i32),
    points: Vec<TrackedPoint>,
}

impl OnnxOnlineTracker {
    /// Opens the model, checks its interface, and starts from `first` with `points`.
    pub fn new(path: &Path, threads: usize, first: &Mat, points: &[Point2<f64>]) -> Result<Self> {
        let session = feelforce_ort::session(path, threads, HINT)?;
        let bad = |reason: String| SceneError::Model {
            path: path.to_path_buf(),
            reason,
        };
        let names: Vec<&str> = session.inputs().iter().map(|o| o.name()).collect();
        let outs: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
        let interface = names.contains(&"video")
            && names.contains(&"queries")
            && outs.contains(&"tracks")
            && outs.contains(&"visibility");
        if !interface {
            return Err(bad(format!(
                "an online tracker takes inputs video, queries and gives tracks, visibility; this model has inputs {names:?}, outputs {outs:?}"
            )));
        }
        let vi = names.iter().position(|n| *n == "video").unwrap_or(0);
        let vd = feelforce_ort::tensor_dims(&session, true, vi).unwrap_or_default();
        if vd.len() != 5 {
            return Err(bad(format!(
                "video must be [1, T, 3, H, W], the model declares {vd:?}"
            )));
        }
        let window = fixed(vd[1]).unwrap_or(16).max(1) as usize;
        let size = match (fixed(vd[4]), fixed(vd[3])) {
            (Some(w), Some(h)) => Some((w, h)),
            _ => None,
        };
        let mut me = Self {
            path: path.to_path_buf(),
            session,
            window,
            size,
            frames: VecDeque::new(),
            fed: (first.cols(), first.rows()),
            image: (first.cols(), first.rows()),
            points: points
                .iter()
                .map(|p| TrackedPoint {
                    u_px: p.x,
                    v_px: p.y,
                    visible: true,
                    confidence: 1.0,
                    reacquired: false,
                })
                .collect(),
        };
        me.push(first, points.to_vec())?;
        Ok(me)
    }

    /// Window length in frames.
    pub fn window(&self) -> usize {
        self.window
    }

    fn push(&mut self, image: &Mat, at: Vec<Point2<f64>>) -> Result<()> {
        let (data, w, h) = planar_rgb(image, self.size, 1.0)?;
        self.fed = (w, h);
        self.frames.push_back((data, at));
        while self.frames.len() > self.window {
            self.frames.pop_front();
        }
        Ok(())
    }
}

impl PointTracker for OnnxOnlineTracker {
    fn track(&mut self, image: &Mat) -> Result<Vec<TrackedPoint>> {
        if (image.cols(), image.rows()) != self.image {
            return Err(SceneError::Input(format!(
                "frame of {}x{} after frames of {}x{}",
                image.cols(),
                image.rows(),
                self.image.0,
                self.image.1
            )));
        }
        let last: Vec<Point2<f64>> = self
            .points
            .iter()
            .map(|p| Point2::new(p.u_px, p.v_px))
            .collect();
        self.push(image, last)?;
        let (t, n) = (self.window, self.points.len());
        let (w, h) = self.fed;
        let sx = f64::from(w) / f64::from(self.image.0);
        let sy = f64::from(h) / f64::from(self.image.1);
        let pad = t - self.frames.len();
        let plane = self.frames[0].0.len();
        let mut video = Vec::with_capacity(t * plane);
        for _ in 0..pad {
            video.extend_from_slice(&self.frames[0].0);
        }
        for (f, _) in &self.frames {
            video.extend_from_slice(f);
        }
        let mut queries = Vec::with_capacity(n * 3);
        for p in &self.frames[0].1 {
            queries.extend_from_slice(&[pad as f32, (p.x * sx) as f32, (p.y * sy) as f32]);
        }
        let path = self.path.clone();
        let rt = move |e: feelforce_ort::ort::Error| SceneError::Model {
            path: path.clone(),
            reason: e.to_string(),
        };
        let v =
            TensorRef::from_array_view(([1usize, t, 3, h as usize, w as usize], video.as_slice()))
                .map_err(rt.clone())?;
        let q =
            TensorRef::from_array_view(([1usize, n, 3], queries.as_slice())).map_err(rt.clone())?;
        let outputs = self
            .session
            .run(feelforce_ort::ort::inputs!["video" => v, "queries" => q])
            .map_err(rt.clone())?;
        let (ts, tracks) = outputs["tracks"]
            .try_extract_tensor::<f32>()
            .map_err(rt.clone())?;
        let (vs, vis) = outputs["visibility"]
            .try_extract_tensor::<f32>()
            .map_err(rt)?;
        let want_t: Vec<i64> = vec![1, t as i64, n as i64, 2];
        let want_v: Vec<i64> = vec![1, t as i64, n as i64];
        if ts.iter().copied().collect::<Vec<_>>() != want_t
            || vs.iter().copied().collect::<Vec<_>>() != want_v
        {
            return Err(SceneError::Model {
                path: self.path.clone(),
                reason: format!(
                    "outputs tracks {ts:?} / visibility {vs:?}, expected {want_t:?} / {want_v:?}"
                ),
            });
        }
        let base = (t - 1) * n;
        for (i, p) in self.points.iter_mut().enumerate() {
            let (x, y) = (
                f64::from(tracks[2 * (base + i)]) / sx,
                f64::from(tracks[2 * (base + i) + 1]) / sy,
            );
            let raw = vis[base + i];
            let prob = if (0.0..=1.0).contains(&raw) {
                raw
            } else {
                1.0 / (1.0 + (-raw).exp())
            };
            let was_visible = p.visible;
            p.reacquired = false;
            if prob >= 0.5 && x.is_finite() && y.is_finite() {
                p.u_px = x;
                p.v_px = y;
                p.visible = true;
                p.reacquired = !was_visible;
                p.confidence = prob;
            } else {
                p.visible = false;
                p.confidence = 0.0;
            }
        }
        if let Some(back) = self.frames.back_mut() {
            back.1 = self
                .points
                .iter()
                .map(|p| Point2::new(p.u_px, p.v_px))
                .collect();
        }
        Ok(self.points.clone())
    }

    fn points(&self) -> Vec<TrackedPoint> {
        self.points.clone()
    }
}
