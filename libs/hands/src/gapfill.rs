//! Offline gap filling of a keypoint stream (preprocessing, as the authors do): detections that
//! jump away from their neighbours are dropped by a sliding-window z-score test, then every
//! missing or dropped sample is filled by linear interpolation in time and flagged
//! `interpolated`.
//!
//! The authors' rule is "sliding window 10, z-score > 1". A plain z-score of the position in a
//! window rejects the first and last samples of any steady motion (they sit at the window's
//! ends) and a third of the samples of a still hand, so here the z-score is taken on the residual
//! from the window's linear trend, and a residual below `min_residual_px` never counts as an
//! outlier. On a still or steadily moving hand nothing is dropped; a detection that jumps to the
//! other hand or a wrong finger is.

use feelforce_schemas::Keypoints2d;

use crate::{HandsError, Result};

/// Gap-filling parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct GapFill {
    /// Samples in the sliding window (authors: 10).
    pub window: usize,
    /// Residual z-score above which a sample is an outlier (authors: 1).
    pub z_max: f64,
    /// Residuals below this many pixels are never outliers.
    pub min_residual_px: f64,
    /// Gaps longer than this many frames stay unfilled (`None`: fill all, as the authors).
    pub max_gap_frames: Option<usize>,
}

impl Default for GapFill {
    fn default() -> Self {
        Self {
            window: 10,
            z_max: 1.0,
            min_residual_px: 3.0,
            max_gap_frames: None,
        }
    }
}

/// What [`fill_gaps`] changed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GapReport {
    /// Observed samples dropped as outliers.
    pub outliers: usize,
    /// Samples filled by interpolation (outliers included).
    pub filled: usize,
    /// Samples left missing (no observation of that point at all, or a gap over the limit).
    pub missing: usize,
}

/// Residual of each window sample from the window's least-squares line in time.
fn residuals(t: &[f64], x: &[f64]) -> Vec<f64> {
    let n = t.len() as f64;
    let mt = t.iter().sum::<f64>() / n;
    let mx = x.iter().sum::<f64>() / n;
    let stt: f64 = t.iter().map(|a| (a - mt).powi(2)).sum();
    let stx: f64 = t.iter().zip(x).map(|(a, b)| (a - mt) * (b - mx)).sum();
    let slope = if stt > 0.0 { stx / stt } else { 0.0 };
    t.iter()
        .zip(x)
        .map(|(a, b)| b - (mx + slope * (a - mt)))
        .collect()
}

/// Fills the gaps of one camera's keypoint stream in place (every message must have the same
/// number of points). Time is the header stamp.
pub fn fill_gaps(frames: &mut [Keypoints2d], cfg: &GapFill) -> Result<GapReport> {
    let z_ok = cfg.z_max.is_finite() && cfg.z_max > 0.0;
    let r_ok = cfg.min_residual_px.is_finite() && cfg.min_residual_px >= 0.0;
    if cfg.window < 3 || !z_ok || !r_ok {
        return Err(HandsError::Config(format!(
            "gap filling needs a window of at least 3 samples and positive thresholds, got {cfg:?}"
        )));
    }
    let Some(first) = frames.first() else {
        return Ok(GapReport::default());
    };
    let n_points = first.points.len();
    if let Some((i, f)) = frames
        .iter()
        .enumerate()
        .find(|(_, f)| f.points.len() != n_points)
    {
        return Err(HandsError::Input(format!(
            "frame {i} has {} keypoints, frame 0 has {n_points}: one stream, one point set",
            f.points.len()
        )));
    }
    let t: Vec<f64> = frames
        .iter()
        .map(|f| f.header.stamp_ns.saturating_sub(frames[0].header.stamp_ns) as f64 * 1e-9)
        .collect();
    let mut report = GapReport::default();
    for k in 0..n_points {
        let observed: Vec<usize> = (0..frames.len())
            .filter(|&i| {
                let p = &frames[i].points[k];
                p.visible && p.u_px.is_finite() && p.v_px.is_finite()
            })
            .collect();
        // outliers among the observed samples
        let mut good = vec![false; frames.len()];
        let half = cfg.window / 2;
        for (j, &i) in observed.iter().enumerate() {
            let lo = j
                .saturating_sub(half)
                .min(observed.len().saturating_sub(cfg.window));
            let hi = (lo + cfg.window).min(observed.len());
            let win = &observed[lo..hi];
            let mut outlier = false;
            if win.len() >= 3 {
                let wt: Vec<f64> = win.iter().map(|&w| t[w]).collect();
                for axis in 0..2 {
                    let wx: Vec<f64> = win
                        .iter()
                        .map(|&w| {
                            let p = &frames[w].points[k];
                            if axis == 0 { p.u_px } else { p.v_px }
                        })
                        .collect();
                    let r = residuals(&wt, &wx);
                    let m = r.iter().sum::<f64>() / r.len() as f64;
                    let sd =
                        (r.iter().map(|a| (a - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
                    let mine = r[j - lo];
                    if mine.abs() > cfg.min_residual_px
                        && sd > 0.0
                        && ((mine - m) / sd).abs() > cfg.z_max
                    {
                        outlier = true;
                    }
                }
            }
            if outlier {
                report.outliers += 1;
            } else {
                good[i] = true;
            }
        }
        let anchors: Vec<usize> = (0..frames.len()).filter(|&i| good[i]).collect();
        for i in 0..frames.len() {
            if good[i] {
                continue;
            }
            // nearest good samples before and after
            let after = anchors.partition_point(|&a| a < i);
            let prev = after.checked_sub(1).map(|a| anchors[a]);
            let next = anchors.get(after).copied();
            let gap = match (prev, next) {
                (Some(p), Some(n)) => n - p - 1,
                (Some(p), None) => frames.len() - p - 1,
                (None, Some(n)) => n,
                (None, None) => usize::MAX,
            };
            if prev.is_none() && next.is_none() || cfg.max_gap_frames.is_some_and(|m| gap > m) {
                frames[i].points[k] = feelforce_schemas::Keypoint2d::MISSING;
                report.missing += 1;
                continue;
            }
            let (u, v, c) = match (prev, next) {
                (Some(p), Some(n)) => {
                    let a = &frames[p].points[k];
                    let b = &frames[n].points[k];
                    let s = if t[n] > t[p] {
                        (t[i] - t[p]) / (t[n] - t[p])
                    } else {
                        0.5
                    };
                    (
                        a.u_px + s * (b.u_px - a.u_px),
                        a.v_px + s * (b.v_px - a.v_px),
                        a.confidence.min(b.confidence),
                    )
                }
                (Some(e), None) | (None, Some(e)) => {
                    let a = &frames[e].points[k];
                    (a.u_px, a.v_px, a.confidence)
                }
                (None, None) => unreachable!("handled above"),
            };
            let p = &mut frames[i].points[k];
            *p = feelforce_schemas::Keypoint2d {
                u_px: u,
                v_px: v,
                confidence: c,
                visible: true,
                interpolated: true,
            };
            report.filled += 1;
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_schemas::{Header, Keypoint2d};

    fn stream(track: &[Option<(f64, f64)>]) -> Vec<Keypoints2d> {
        track
            .iter()
            .enumerate()
            .map(|(i, p)| Keypoints2d {
                header: Header::new(i as i64 * 33_333_333, "cam_1"),
                point_set: "ftf9".into(),
                width: 640,
                height: 480,
                points: vec![match p {
                    Some((u, v)) => Keypoint2d {
                        u_px: *u,
                        v_px: *v,
                        confidence: 0.9,
                        visible: true,
                        interpolated: false,
                    },
                    None => Keypoint2d::MISSING,
                }],
            })
            .collect()
    }

    fn truth(i: usize) -> (f64, f64) {
        (100.0 + 4.0 * i as f64, 200.0 + 0.02 * (i as f64).powi(2))
    }

    #[test]
    fn steady_motion_keeps_every_detection_and_fills_gaps_linearly() {
        let track: Vec<_> = (0..40)
            .map(|i| (!(10..14).contains(&i) && i != 0).then(|| truth(i)))
            .collect();
        let mut s = stream(&track);
        let r = fill_gaps(&mut s, &GapFill::default()).unwrap();
        assert_eq!(r.outliers, 0, "{r:?}");
        assert_eq!(r.filled, 5);
        for (i, f) in s.iter().enumerate() {
            let p = &f.points[0];
            assert!(p.visible);
            assert_eq!(p.interpolated, track[i].is_none(), "frame {i}");
            if (10..14).contains(&i) {
                let (u, v) = truth(i);
                assert!((p.u_px - u).abs() < 1e-9, "frame {i}: {} vs {u}", p.u_px);
                assert!((p.v_px - v).abs() < 1.5, "frame {i}: {} vs {v}", p.v_px);
            }
        }
        // the leading gap holds the first observation
        assert_eq!(s[0].points[0].u_px, truth(1).0);
    }

    #[test]
    fn a_jump_is_dropped_and_refilled() {
        let mut track: Vec<_> = (0..30).map(|i| Some(truth(i))).collect();
        track[15] = Some((400.0, 50.0));
        let mut s = stream(&track);
        let r = fill_gaps(&mut s, &GapFill::default()).unwrap();
        assert_eq!(r.outliers, 1, "{r:?}");
        let p = &s[15].points[0];
        assert!(p.interpolated);
        assert!((p.u_px - truth(15).0).abs() < 1e-6);
    }

    #[test]
    fn limits_and_bad_input() {
        let mut s = stream(&[Some((1.0, 1.0)), None, None, None, Some((5.0, 5.0))]);
        let cfg = GapFill {
            max_gap_frames: Some(2),
            ..GapFill::default()
        };
        let r = fill_gaps(&mut s, &cfg).unwrap();
        assert_eq!((r.filled, r.missing), (0, 3));
        let mut never = stream(&[None, None]);
        assert_eq!(
            fill_gaps(&mut never, &GapFill::default()).unwrap().missing,
            2
        );
        let mut mixed = stream(&[Some((1.0, 1.0)), Some((2.0, 2.0))]);
        let extra = mixed[1].points[0];
        mixed[1].points.push(extra);
        assert!(fill_gaps(&mut mixed, &GapFill::default()).is_err());
        let bad = GapFill {
            window: 1,
            ..GapFill::default()
        };
        assert!(fill_gaps(&mut stream(&[]), &bad).is_err());
    }
}
