//! Moving annotated points from the annotated frame to the first frame of another demo.
//!
//! Default (OpenCV only): SIFT (or ORB) features of both frames and ratio-test matches, split
//! into motion groups by sequential RANSAC (objects move independently between demos, so one
//! global transform is not enough). For each point, the groups among its nearest matches (and a
//! global homography) each give a prior, an affine transform fitted to that group's matches near
//! the point; the prior whose refined patch matches best wins.
//! The prior is then refined by searching the reference patch, warped by that local transform,
//! around the prior (normalised cross-correlation, sub-pixel peak). The confidence combines the
//! patch score and the support of the local fit; below `min_confidence` a point is flagged
//! `needs_review` with the reason, for a person to fix in `feelforce annotate`.
//!
//! With `model` set, an ONNX feature extractor (DIFT-style, see [`crate::onnx`]) gives the
//! prior instead: the best cosine match of the point's feature vector, then the same refinement.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Point2, Vector3};
use opencv::core::{DMatch, KeyPoint, Mat, Point2f, Scalar, Size, Vector};
use opencv::features2d::{BFMatcher, ORB, SIFT};
use opencv::prelude::*;

use crate::annotation::{AnnotatedPoint, Annotation};
use crate::onnx::OnnxFeatures;
use crate::patch::{contrast, search, to_gray};
use crate::{Result, SceneError};

/// Which local features give the matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureKind {
    /// SIFT (scale and rotation invariant, float descriptors).
    Sift,
    /// ORB (faster, binary descriptors).
    Orb,
}

impl std::str::FromStr for FeatureKind {
    type Err = SceneError;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "sift" => Ok(Self::Sift),
            "orb" => Ok(Self::Orb),
            _ => Err(SceneError::Config(format!(
                "features {s:?}: use sift or orb"
            ))),
        }
    }
}

/// Settings of [`Propagator`].
#[derive(Debug, Clone, PartialEq)]
pub struct PropagateConfig {
    /// Feature type.
    pub features: FeatureKind,
    /// Most features per frame.
    pub max_features: i32,
    /// Lowe's ratio test threshold.
    pub ratio: f64,
    /// RANSAC inlier threshold, pixels.
    pub ransac_px: f64,
    /// Matches within this distance of a point fit its local transform, pixels.
    pub neighbourhood_px: f64,
    /// Fewest inliers for a local fit to count.
    pub min_inliers: usize,
    /// Side of the refinement patch, pixels (odd).
    pub patch_px: i32,
    /// Search radius of the refinement around the prior, pixels.
    pub refine_px: i32,
    /// Radius of a second, wider search, pixels, when the first one's best match lies at its
    /// edge or scores below `min_confidence`: the point's object may have moved without enough features of its own for its motion to be
    /// fitted (a small object placed anew), so the prior is another object's motion or the
    /// global one. Its match must clear `min_confidence` and lie inside this window too
    /// (0: no second search).
    pub wide_refine_px: i32,
    /// Below this confidence a point is flagged for review.
    pub min_confidence: f32,
    /// Optional ONNX feature extractor.
    pub model: Option<PathBuf>,
    /// Intra-op threads of the ONNX session (0: ONNX Runtime's choice).
    pub threads: usize,
}

impl Default for PropagateConfig {
    fn default() -> Self {
        Self {
            features: FeatureKind::Sift,
            max_features: 4000,
            ratio: 0.75,
            ransac_px: 3.0,
            neighbourhood_px: 90.0,
            min_inliers: 6,
            patch_px: 31,
            refine_px: 10,
            wide_refine_px: 48,
            min_confidence: 0.7,
            model: None,
            threads: 0,
        }
    }
}

/// One propagated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Propagated {
    /// Column, pixels.
    pub u_px: f64,
    /// Row, pixels.
    pub v_px: f64,
    /// In [0, 1].
    pub confidence: f32,
    /// Doubtful: a person should check it.
    pub needs_review: bool,
    /// Why it is doubtful.
    pub reason: Option<String>,
}

/// A 3x3 transform reference -> target (affine or homography), with its support.
#[derive(Debug, Clone, Copy)]
struct Prior {
    h: Matrix3<f64>,
    inliers: usize,
}

impl Prior {
    fn apply(&self, p: Point2<f64>) -> Point2<f64> {
        let q = self.h * Vector3::new(p.x, p.y, 1.0);
        Point2::new(q.x / q.z, q.y / q.z)
    }
}

struct Features {
    points: Vec<Point2<f64>>,
    descriptors: Mat,
}

/// Finds annotated points in other frames.
pub struct Propagator {
    cfg: PropagateConfig,
    onnx: Option<OnnxFeatures>,
}

/// The reference and target sides of the matches `idx`, as OpenCV point vectors.
fn point_vectors(
    matches: &[(Point2<f64>, Point2<f64>)],
    idx: &[usize],
) -> (Vector<Point2f>, Vector<Point2f>) {
    let cv = |p: &Point2<f64>| Point2f::new(p.x as f32, p.y as f32);
    (
        idx.iter().map(|&i| cv(&matches[i].0)).collect(),
        idx.iter().map(|&i| cv(&matches[i].1)).collect(),
    )
}

fn mat3_from_cv(m: &Mat) -> Result<Option<Matrix3<f64>>> {
    if m.empty() {
        return Ok(None);
    }
    let mut h = Matrix3::identity();
    for r in 0..m.rows() {
        for c in 0..3 {
            h[(r as usize, c as usize)] = *m.at_2d::<f64>(r, c)?;
        }
    }
    Ok(h.iter().all(|v| v.is_finite()).then_some(h))
}

impl Propagator {
    /// Checks the settings and opens the ONNX model when one is named.
    pub fn new(cfg: PropagateConfig) -> Result<Self> {
        if cfg.patch_px < 7 || cfg.patch_px % 2 == 0 {
            return Err(SceneError::Config(format!(
                "propagation: patch_px {} must be odd and >= 7",
                cfg.patch_px
            )));
        }
        let ratio_ok = cfg.ratio > 0.0 && cfg.ratio < 1.0;
        let ransac_ok = cfg.ransac_px > 0.0;
        if !ratio_ok || !ransac_ok || cfg.refine_px < 1 {
            return Err(SceneError::Config(
                "propagation: ratio must be in (0, 1), ransac_px > 0, refine_px >= 1".into(),
            ));
        }
        let onnx = match &cfg.model {
            Some(path) => Some(OnnxFeatures::open(path, cfg.threads)?),
            None => None,
        };
        Ok(Self { cfg, onnx })
    }

    fn features(&self, gray: &Mat) -> Result<Features> {
        let mut kps = Vector::<KeyPoint>::new();
        let mut desc = Mat::default();
        match self.cfg.features {
            FeatureKind::Sift => {
                let mut d = SIFT::create(self.cfg.max_features, 3, 0.04, 10.0, 1.6)?;
                d.detect_and_compute(gray, &opencv::core::no_array(), &mut kps, &mut desc, false)?;
            }
            FeatureKind::Orb => {
                let mut d = ORB::create_def()?;
                d.set_max_features(self.cfg.max_features)?;
                d.detect_and_compute(gray, &opencv::core::no_array(), &mut kps, &mut desc, false)?;
            }
        }
        let points = kps
            .iter()
            .map(|k| Point2::new(f64::from(k.pt().x), f64::from(k.pt().y)))
            .collect();
        Ok(Features {
            points,
            descriptors: desc,
        })
    }

    fn matches(&self, a: &Features, b: &Features) -> Result<Vec<(Point2<f64>, Point2<f64>)>> {
        if a.points.len() < 2 || b.points.len() < 2 {
            return Ok(Vec::new());
        }
        let norm = match self.cfg.features {
            FeatureKind::Sift => opencv::core::NORM_L2,
            FeatureKind::Orb => opencv::core::NORM_HAMMING,
        };
        let matcher = BFMatcher::new(norm, false)?;
        let mut knn = Vector::<Vector<DMatch>>::new();
        matcher.knn_train_match_def(&a.descriptors, &b.descriptors, &mut knn, 2)?;
        let mut out = Vec::new();
        for m in knn.iter() {
            if m.len() < 2 {
                continue;
            }
            let (m0, m1) = (m.get(0)?, m.get(1)?);
            if f64::from(m0.distance) < self.cfg.ratio * f64::from(m1.distance) {
                out.push((
                    a.points[m0.query_idx as usize],
                    b.points[m0.train_idx as usize],
                ));
            }
        }
        Ok(out)
    }

    /// Splits the matches into motion groups by sequential RANSAC (similarity transforms):
    /// the largest consistent group first (usually the table), then the next, and so on.
    fn motion_groups(&self, matches: &[(Point2<f64>, Point2<f64>)]) -> Result<Vec<Option<usize>>> {
        let mut group = vec![None; matches.len()];
        let mut next = 0usize;
        loop {
            let free: Vec<usize> = (0..matches.len()).filter(|&i| group[i].is_none()).collect();
            if free.len() < self.cfg.min_inliers || next >= 16 {
                break;
            }
            let (from, to) = point_vectors(matches, &free);
            let mut inl = Mat::default();
            let a = opencv::calib3d::estimate_affine_partial_2d(
                &from,
                &to,
                &mut inl,
                opencv::calib3d::RANSAC,
                self.cfg.ransac_px,
                4000,
                0.999,
                10,
            )?;
            if a.empty() || inl.empty() {
                break;
            }
            let members: Vec<usize> = (0..free.len())
                .filter(|&k| inl.at::<u8>(k as i32).map(|v| *v != 0).unwrap_or(false))
                .map(|k| free[k])
                .collect();
            if members.len() < self.cfg.min_inliers {
                break;
            }
            for i in members {
                group[i] = Some(next);
            }
            next += 1;
        }
        Ok(group)
    }

    /// The motion groups among the point's nearest grouped matches, most votes first.
    fn candidate_groups(
        &self,
        p: Point2<f64>,
        matches: &[(Point2<f64>, Point2<f64>)],
        groups: &[Option<usize>],
    ) -> Vec<usize> {
        let mut near: Vec<(f64, usize)> = matches
            .iter()
            .enumerate()
            .filter(|(i, _)| groups[*i].is_some())
            .map(|(i, (a, _))| ((a - p).norm(), i))
            .collect();
        near.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut votes = std::collections::BTreeMap::<usize, f64>::new();
        for &(d, i) in near.iter().take(16) {
            if let Some(g) = groups[i] {
                *votes.entry(g).or_default() += 1.0 / (1.0 + d / 20.0);
            }
        }
        let mut v: Vec<(usize, f64)> = votes.into_iter().collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v.into_iter().map(|(g, _)| g).take(4).collect()
    }

    /// The transform of group `g` near the point: a full affine fitted to the group's matches
    /// within `neighbourhood_px` (or its nearest 40).
    fn local_prior(
        &self,
        p: Point2<f64>,
        matches: &[(Point2<f64>, Point2<f64>)],
        groups: &[Option<usize>],
        g: usize,
    ) -> Result<Option<Prior>> {
        let mut near: Vec<(f64, usize)> = matches
            .iter()
            .enumerate()
            .filter(|(i, _)| groups[*i] == Some(g))
            .map(|(i, (a, _))| ((a - p).norm(), i))
            .collect();
        near.sort_by(|x, y| x.0.total_cmp(&y.0));
        let members: Vec<usize> = near
            .iter()
            .filter(|&&(d, _)| d <= self.cfg.neighbourhood_px)
            .map(|&(_, i)| i)
            .take(40)
            .collect();
        let members = if members.len() >= self.cfg.min_inliers {
            members
        } else {
            near.iter().map(|&(_, i)| i).take(40).collect()
        };
        if members.len() < self.cfg.min_inliers {
            return Ok(None);
        }
        let (from, to) = point_vectors(matches, &members);
        let mut inl = Mat::default();
        let a = opencv::calib3d::estimate_affine_2d(
            &from,
            &to,
            &mut inl,
            opencv::calib3d::RANSAC,
            self.cfg.ransac_px,
            2000,
            0.995,
            10,
        )?;
        let Some(h) = mat3_from_cv(&a)? else {
            return Ok(None);
        };
        let inliers = opencv::core::count_non_zero(&inl)? as usize;
        Ok((inliers >= self.cfg.min_inliers).then_some(Prior { h, inliers }))
    }

    fn global_prior(&self, matches: &[(Point2<f64>, Point2<f64>)]) -> Result<Option<Prior>> {
        if matches.len() < 8 {
            return Ok(None);
        }
        let from: Vector<Point2f> = matches
            .iter()
            .map(|(a, _)| Point2f::new(a.x as f32, a.y as f32))
            .collect();
        let to: Vector<Point2f> = matches
            .iter()
            .map(|(_, b)| Point2f::new(b.x as f32, b.y as f32))
            .collect();
        let mut inl = Mat::default();
        let h = opencv::calib3d::find_homography(
            &from,
            &to,
            &mut inl,
            opencv::calib3d::RANSAC,
            self.cfg.ransac_px,
        )?;
        let Some(h) = mat3_from_cv(&h)? else {
            return Ok(None);
        };
        let inliers = opencv::core::count_non_zero(&inl)? as usize;
        Ok((inliers >= 8).then_some(Prior { h, inliers }))
    }

    /// The reference patch around `p` as it should look at `prior.apply(p)` in the target.
    fn warped_template(&self, ref_gray: &Mat, prior: &Prior, at: Point2<f64>) -> Result<Mat> {
        let half = f64::from(self.cfg.patch_px - 1) / 2.0;
        let shift = Matrix3::new(1.0, 0.0, half - at.x, 0.0, 1.0, half - at.y, 0.0, 0.0, 1.0);
        let m = shift * prior.h;
        let cv = Mat::from_slice_2d(&[
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ])?;
        let mut patch = Mat::default();
        opencv::imgproc::warp_perspective(
            ref_gray,
            &mut patch,
            &cv,
            Size::new(self.cfg.patch_px, self.cfg.patch_px),
            opencv::imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        let mut f = Mat::default();
        patch.convert_to(&mut f, opencv::core::CV_32F, 1.0, 0.0)?;
        Ok(f)
    }

    fn refine(
        &self,
        ref_gray: &Mat,
        tgt_gray: &Mat,
        p: Point2<f64>,
        prior: &Prior,
    ) -> Result<Propagated> {
        let guess = prior.apply(p);
        let review = |u: f64, v: f64, conf: f32, why: String| Propagated {
            u_px: u,
            v_px: v,
            confidence: conf,
            needs_review: true,
            reason: Some(why),
        };
        let (w, h) = (f64::from(tgt_gray.cols()), f64::from(tgt_gray.rows()));
        if !(guess.x >= 0.0 && guess.y >= 0.0 && guess.x <= w - 1.0 && guess.y <= h - 1.0) {
            let (u, v) = (guess.x.clamp(0.0, w - 1.0), guess.y.clamp(0.0, h - 1.0));
            return Ok(review(
                u,
                v,
                0.0,
                "the point maps outside the target frame".into(),
            ));
        }
        let template = self.warped_template(ref_gray, prior, guess)?;
        if contrast(&template)? < 3.0 {
            return Ok(review(
                guess.x,
                guess.y,
                0.2,
                "the annotated point lies on a texture-less area; its placement is only the feature prior".into(),
            ));
        }
        let Some((found, score)) = search(tgt_gray, &template, guess, self.cfg.refine_px)? else {
            return Ok(review(
                guess.x,
                guess.y,
                0.0,
                "the refinement window leaves the frame".into(),
            ));
        };
        let support = (prior.inliers as f32 / self.cfg.min_inliers as f32).min(1.0);
        let mut conf = (score.clamp(0.0, 1.0) as f32) * support;
        let at_edge = |found: Point2<f64>, radius: i32| {
            let d = found - guess;
            d.x.abs().max(d.y.abs()) >= f64::from(radius) - 0.5
        };
        let mut edge = at_edge(found, self.cfg.refine_px);
        let mut found = found;
        let mut score = score;
        if (edge || conf < self.cfg.min_confidence) && self.cfg.wide_refine_px > self.cfg.refine_px
        {
            // the point moved farther than its prior says: look again, wider
            if let Some((f, sc)) = search(tgt_gray, &template, guess, self.cfg.wide_refine_px)? {
                let c = (sc.clamp(0.0, 1.0) as f32) * support;
                if !at_edge(f, self.cfg.wide_refine_px) && c >= self.cfg.min_confidence {
                    (found, score, conf, edge) = (f, sc, c, false);
                }
            }
        }
        if conf < self.cfg.min_confidence || edge {
            let why = if edge {
                format!(
                    "the best patch match lies at the edge of the search ({:.1} px from the prior)",
                    (found - guess).norm()
                )
            } else {
                format!(
                    "patch score {score:.2} with {} supporting matches (occluded or changed?)",
                    prior.inliers
                )
            };
            return Ok(review(found.x, found.y, conf, why));
        }
        Ok(Propagated {
            u_px: found.x,
            v_px: found.y,
            confidence: conf,
            needs_review: false,
            reason: None,
        })
    }

    /// Finds `points` (placed on `reference`) in `target`.
    pub fn propagate(
        &mut self,
        reference: &Mat,
        points: &[Point2<f64>],
        target: &Mat,
    ) -> Result<Vec<Propagated>> {
        let (rg, tg) = (to_gray(reference)?, to_gray(target)?);
        if points.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(onnx) = &mut self.onnx {
            let priors = onnx.correspond(reference, points, target)?;
            let mut out = Vec::with_capacity(points.len());
            for (p, (q, sim)) in points.iter().zip(priors) {
                // Translation prior from the learned match; full support, scored by similarity.
                let h = Matrix3::new(1.0, 0.0, q.x - p.x, 0.0, 1.0, q.y - p.y, 0.0, 0.0, 1.0);
                let prior = Prior {
                    h,
                    inliers: self.cfg.min_inliers,
                };
                let mut r = self.refine(&rg, &tg, *p, &prior)?;
                r.confidence = r.confidence.min(sim.clamp(0.0, 1.0));
                if r.confidence < self.cfg.min_confidence && !r.needs_review {
                    r.needs_review = true;
                    r.reason = Some(format!("feature similarity {sim:.2}"));
                }
                out.push(r);
            }
            return Ok(out);
        }
        let (fa, fb) = (self.features(&rg)?, self.features(&tg)?);
        let matches = self.matches(&fa, &fb)?;
        let global = self.global_prior(&matches)?;
        let groups = self.motion_groups(&matches)?;
        let mut out = Vec::with_capacity(points.len());
        for p in points {
            // Each candidate motion (the objects near the point, then the global fit) is tried;
            // the one whose warped patch matches best wins.
            let mut priors = Vec::new();
            for g in self.candidate_groups(*p, &matches, &groups) {
                if let Some(l) = self.local_prior(*p, &matches, &groups, g)? {
                    priors.push(l);
                }
            }
            priors.extend(global);
            let mut best: Option<Propagated> = None;
            for prior in &priors {
                let r = self.refine(&rg, &tg, *p, prior)?;
                let better = match &best {
                    None => true,
                    Some(b) => (r.needs_review, -r.confidence) < (b.needs_review, -b.confidence),
                };
                if better {
                    best = Some(r);
                }
            }
            match best {
                Some(r) => out.push(r),
                None => out.push(Propagated {
                    u_px: p.x,
                    v_px: p.y,
                    confidence: 0.0,
                    needs_review: true,
                    reason: Some(format!(
                        "only {} feature matches between the frames: not enough to place the point",
                        matches.len()
                    )),
                }),
            }
        }
        Ok(out)
    }

    /// Propagates a whole annotation (its frames loaded beside `annotation_path`) to the frames
    /// `targets` (camera id -> first frame of the other demo). The result carries confidences
    /// and review flags, and no image (the caller saves the target frames if it wants them).
    pub fn propagate_annotation(
        &mut self,
        annotation: &Annotation,
        annotation_path: &Path,
        targets: &BTreeMap<String, Mat>,
    ) -> Result<Annotation> {
        let mut out = annotation.clone();
        for (cam, ca) in out.cameras.iter_mut() {
            let Some(target) = targets.get(cam) else {
                return Err(SceneError::Input(format!(
                    "camera {cam} of the annotation has no frame in the target demo"
                )));
            };
            if target.cols() as u32 != ca.width || target.rows() as u32 != ca.height {
                return Err(SceneError::Input(format!(
                    "camera {cam}: target frame {}x{}, annotation {}x{}",
                    target.cols(),
                    target.rows(),
                    ca.width,
                    ca.height
                )));
            }
            let Some(reference) = annotation.load_image(annotation_path, cam)? else {
                return Err(SceneError::Annotation {
                    path: annotation_path.to_path_buf(),
                    reason: format!(
                        "camera {cam} has no `image:`; propagation needs the annotated frame"
                    ),
                });
            };
            let pts: Vec<Point2<f64>> = ca
                .points
                .iter()
                .map(|p| Point2::new(p.u_px, p.v_px))
                .collect();
            let found = self.propagate(&reference, &pts, target)?;
            ca.points = ca
                .points
                .iter()
                .zip(found)
                .map(|(p, f)| AnnotatedPoint {
                    name: p.name.clone(),
                    u_px: f.u_px,
                    v_px: f.v_px,
                    confidence: Some(f.confidence),
                    needs_review: f.needs_review,
                })
                .collect();
            ca.image = None;
            ca.stamp_ns = None;
        }
        Ok(out)
    }
}
