//! Online point tracking through a video.
//!
//! [`LkTracker`]: pyramidal Lucas-Kanade from the previous frame, kept only when
//! - both directions converge and the forward-backward error is below `fb_max_px`,
//! - the patch at the new position still looks like the point (NCC against its anchor patch
//!   >= `min_ncc`, and the patch is not flat).
//!
//! A point that fails is *lost*: it keeps its last good position, is reported `visible: false`
//! with confidence 0, and is not moved again until it is re-acquired: each frame its anchor patch
//! is searched within `search_px` of the last good position (growing by `search_growth_px` per
//! lost frame, up to `search_max_px`), and accepted when the NCC reaches `reacquire_ncc`. The
//! anchor is refreshed whenever a tracked patch still matches it closely (`refresh_ncc`), so
//! slow changes of view are followed. Lost points are flagged, never drifted.

use nalgebra::Point2;
use opencv::core::{Mat, Point2f, Size, TermCriteria, Vector};
use opencv::prelude::*;

use crate::patch::{contrast, ncc, patch_at, search, to_gray};
use crate::{Result, SceneError};

/// One point after a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedPoint {
    /// Column, pixels (the last good one when lost).
    pub u_px: f64,
    /// Row, pixels.
    pub v_px: f64,
    /// Seen in this frame.
    pub visible: bool,
    /// In [0, 1]; 0 when lost.
    pub confidence: f32,
    /// Found again in this frame after being lost.
    pub reacquired: bool,
}

/// A tracker of a fixed set of points through consecutive frames of one camera.
pub trait PointTracker: Send {
    /// Moves the points into `image`, the next frame (same size as the first).
    fn track(&mut self, image: &Mat) -> Result<Vec<TrackedPoint>>;
    /// The points now, without a new frame.
    fn points(&self) -> Vec<TrackedPoint>;
}

/// Settings of [`LkTracker`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// Lucas-Kanade window side, pixels (odd).
    pub window_px: i32,
    /// Pyramid levels above the image (0 = none).
    pub pyramid_levels: i32,
    /// Largest forward-backward error of a kept track, pixels.
    pub fb_max_px: f64,
    /// Side of the appearance patch, pixels (odd).
    pub patch_px: i32,
    /// Smallest NCC of the patch against its anchor to keep a track.
    pub min_ncc: f64,
    /// Refresh the anchor when the NCC is at least this.
    pub refresh_ncc: f64,
    /// Smallest NCC to re-acquire a lost point.
    pub reacquire_ncc: f64,
    /// Patches flatter than this (grey-level standard deviation) are not trusted.
    pub min_contrast: f64,
    /// First search radius for a lost point, pixels.
    pub search_px: i32,
    /// Growth of the search radius per lost frame, pixels.
    pub search_growth_px: i32,
    /// Largest search radius, pixels.
    pub search_max_px: i32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            window_px: 21,
            pyramid_levels: 3,
            fb_max_px: 0.75,
            patch_px: 15,
            min_ncc: 0.6,
            refresh_ncc: 0.92,
            reacquire_ncc: 0.85,
            min_contrast: 4.0,
            search_px: 24,
            search_growth_px: 4,
            search_max_px: 96,
        }
    }
}

impl TrackerConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        let odd = |v: i32| v >= 5 && v % 2 == 1;
        let bad = |what: &str| Err(SceneError::Config(format!("tracker: {what}")));
        if !odd(self.window_px) {
            return bad(&format!(
                "window_px {} must be odd and >= 5",
                self.window_px
            ));
        }
        if !odd(self.patch_px) {
            return bad(&format!("patch_px {} must be odd and >= 5", self.patch_px));
        }
        if !(0..=8).contains(&self.pyramid_levels) {
            return bad(&format!(
                "pyramid_levels {} must be 0..=8",
                self.pyramid_levels
            ));
        }
        if self.fb_max_px.is_nan() || self.fb_max_px <= 0.0 {
            return bad(&format!("fb_max_px {} must be > 0", self.fb_max_px));
        }
        for (name, v) in [
            ("min_ncc", self.min_ncc),
            ("refresh_ncc", self.refresh_ncc),
            ("reacquire_ncc", self.reacquire_ncc),
        ] {
            if !(-1.0..=1.0).contains(&v) {
                return bad(&format!("{name} {v} must be in [-1, 1]"));
            }
        }
        if self.search_px < 1 || self.search_max_px < self.search_px || self.search_growth_px < 0 {
            return bad("search radii must satisfy 1 <= search_px <= search_max_px, growth >= 0");
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
struct Track {
    pos: Point2<f64>,
    visible: bool,
    confidence: f32,
    reacquired: bool,
    anchor: Option<Mat>,
    lost_for: i32,
}

/// Pyramidal Lucas-Kanade with forward-backward and appearance checks and re-acquisition.
pub struct LkTracker {
    cfg: TrackerConfig,
    prev: Mat,
    tracks: Vec<Track>,
}

// SAFETY-free: opencv's Mat is Send; the tracker owns its Mats.

impl LkTracker {
    /// Starts tracking `points` (pixels) from `first`, the frame they were placed on.
    pub fn new(cfg: TrackerConfig, first: &Mat, points: &[Point2<f64>]) -> Result<Self> {
        cfg.validate()?;
        let gray = to_gray(first)?;
        let mut tracks = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(SceneError::Input(format!(
                    "point {i} has non-finite coordinates"
                )));
            }
            let inside = p.x >= 0.0
                && p.y >= 0.0
                && p.x <= f64::from(gray.cols() - 1)
                && p.y <= f64::from(gray.rows() - 1);
            let anchor = patch_at(&gray, *p, cfg.patch_px)?;
            let textured = match &anchor {
                Some(a) => contrast(a)? >= cfg.min_contrast,
                None => false,
            };
            tracks.push(Track {
                pos: *p,
                visible: inside,
                confidence: if inside { 1.0 } else { 0.0 },
                reacquired: false,
                anchor: if textured { anchor } else { None },
                lost_for: 0,
            });
        }
        Ok(Self {
            cfg,
            prev: gray,
            tracks,
        })
    }

    fn lost(t: &mut Track) {
        t.visible = false;
        t.confidence = 0.0;
        t.lost_for = 1;
    }

    fn lk(&self, gray: &Mat, idx: &[usize]) -> Result<Vec<Option<Point2<f64>>>> {
        let prev_pts: Vector<Point2f> = idx
            .iter()
            .map(|&i| Point2f::new(self.tracks[i].pos.x as f32, self.tracks[i].pos.y as f32))
            .collect();
        let win = Size::new(self.cfg.window_px, self.cfg.window_px);
        let crit = TermCriteria::new(
            opencv::core::TermCriteria_COUNT + opencv::core::TermCriteria_EPS,
            40,
            0.005,
        )?;
        let flow =
            |a: &Mat, b: &Mat, from: &Vector<Point2f>| -> Result<(Vector<Point2f>, Vector<u8>)> {
                let mut to = Vector::<Point2f>::new();
                let mut status = Vector::<u8>::new();
                let mut err = Vector::<f32>::new();
                opencv::video::calc_optical_flow_pyr_lk(
                    a,
                    b,
                    from,
                    &mut to,
                    &mut status,
                    &mut err,
                    win,
                    self.cfg.pyramid_levels,
                    crit,
                    0,
                    1e-4,
                )?;
                Ok((to, status))
            };
        let (fwd, st_f) = flow(&self.prev, gray, &prev_pts)?;
        let (back, st_b) = flow(gray, &self.prev, &fwd)?;
        let (w, h) = (f64::from(gray.cols()), f64::from(gray.rows()));
        let mut out = Vec::with_capacity(idx.len());
        for k in 0..idx.len() {
            let (p0, p1, pb) = (prev_pts.get(k)?, fwd.get(k)?, back.get(k)?);
            let fb = (f64::from(pb.x - p0.x)).hypot(f64::from(pb.y - p0.y));
            let p = Point2::new(f64::from(p1.x), f64::from(p1.y));
            let ok = st_f.get(k)? == 1
                && st_b.get(k)? == 1
                && fb <= self.cfg.fb_max_px
                && p.x >= 0.0
                && p.y >= 0.0
                && p.x <= w - 1.0
                && p.y <= h - 1.0;
            out.push(ok.then_some(p));
        }
        Ok(out)
    }
}

impl PointTracker for LkTracker {
    fn track(&mut self, image: &Mat) -> Result<Vec<TrackedPoint>> {
        let gray = to_gray(image)?;
        if gray.cols() != self.prev.cols() || gray.rows() != self.prev.rows() {
            return Err(SceneError::Input(format!(
                "frame of {}x{} after frames of {}x{}: a tracker follows one camera at one size",
                gray.cols(),
                gray.rows(),
                self.prev.cols(),
                self.prev.rows()
            )));
        }
        for t in &mut self.tracks {
            t.reacquired = false;
        }
        let idx: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].visible)
            .collect();
        let moved = if idx.is_empty() {
            Vec::new()
        } else {
            self.lk(&gray, &idx)?
        };
        for (k, &i) in idx.iter().enumerate() {
            let cfg = &self.cfg;
            let t = &mut self.tracks[i];
            let Some(p) = moved[k] else {
                Self::lost(t);
                continue;
            };
            let Some(anchor) = &t.anchor else {
                // Untextured or border point: Lucas-Kanade alone decides.
                t.pos = p;
                t.confidence = 0.5;
                continue;
            };
            let Some(patch) = patch_at(&gray, p, cfg.patch_px)? else {
                Self::lost(t);
                continue;
            };
            let score = ncc(&patch, anchor)?;
            if score < cfg.min_ncc || contrast(&patch)? < cfg.min_contrast {
                Self::lost(t);
                continue;
            }
            t.pos = p;
            t.confidence = score.clamp(0.0, 1.0) as f32;
            if score >= cfg.refresh_ncc {
                t.anchor = Some(patch);
            }
        }
        for t in self.tracks.iter_mut().filter(|t| !t.visible) {
            let Some(anchor) = &t.anchor else { continue };
            let cfg = &self.cfg;
            let radius =
                (cfg.search_px + cfg.search_growth_px * (t.lost_for - 1)).min(cfg.search_max_px);
            if let Some((p, score)) = search(&gray, anchor, t.pos, radius)?
                && score >= cfg.reacquire_ncc
            {
                t.pos = p;
                t.visible = true;
                t.reacquired = true;
                t.confidence = score.clamp(0.0, 1.0) as f32;
                t.lost_for = 0;
            } else {
                t.lost_for += 1;
            }
        }
        self.prev = gray;
        Ok(self.points())
    }

    fn points(&self) -> Vec<TrackedPoint> {
        self.tracks
            .iter()
            .map(|t| TrackedPoint {
                u_px: t.pos.x,
                v_px: t.pos.y,
                visible: t.visible,
                confidence: t.confidence,
                reacquired: t.reacquired,
            })
            .collect()
    }
}
