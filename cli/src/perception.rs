//! `feelforce sim perception`: how the real perception did on rendered synthetic demos
//! (`feelforce sim demos --rendered`, then `feelforce preprocess --annotation`): the hand
//! detector's hit rate and keypoint error, and the point tracker's error, against the truth
//! the simulator recorded beside the images (`hand_keypoints`, `scene_keypoints`: the drawn
//! MPL hand's landmarks and the objects' points, projected without noise).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use feelforce_mcap::{LogReader, ReadItem};
use feelforce_schemas::{ArrowMessage, Keypoints2d};

#[derive(Debug, clap::Args)]
pub struct PerceptionArgs {
    /// The rendered demos (MCAP recordings of `feelforce sim demos --rendered`).
    #[arg(required = true)]
    pub demos: Vec<PathBuf>,
    /// The work folder of `feelforce preprocess` (each demo's `<stem>/keypoints.mcap`).
    #[arg(long)]
    pub work: PathBuf,
    /// Also write the figures as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Every [`Keypoints2d`] on `topic` of a recording, by (camera, stamp).
pub fn keypoints_on(
    recording: &Path,
    topic: &str,
) -> anyhow::Result<BTreeMap<(String, i64), Keypoints2d>> {
    let bytes =
        std::fs::read(recording).with_context(|| format!("reading {}", recording.display()))?;
    let reader = LogReader::new(&bytes)
        .with_context(|| format!("{} is not an MCAP recording", recording.display()))?;
    let mut out = BTreeMap::new();
    for item in reader {
        let ReadItem::Message(m) = item else { continue };
        if m.channel.topic != topic || m.channel.message_encoding != "arrow.ipc" {
            continue;
        }
        let (array, meta) = feelforce_mcap::codec::decode(&m.channel.topic, &m.data)
            .with_context(|| format!("{}: a message on {topic}", recording.display()))?;
        let k = Keypoints2d::from_arrow(array.as_ref(), &meta)
            .with_context(|| format!("{}: keypoints on {topic}", recording.display()))?;
        out.insert((k.header.frame_id.clone(), k.header.stamp_ns), k);
    }
    Ok(out)
}

/// Sums over frames of one kind of points.
#[derive(Debug, Default, Clone, PartialEq, serde::Serialize)]
pub struct PointStats {
    /// Frames (per camera) where the truth has the points in view.
    pub frames: usize,
    /// Of those, frames where perception gave its own points (not gap-filled).
    pub found: usize,
    /// Points compared (found frames, each point in view in both).
    pub points: usize,
    /// Mean pixel distance of the compared points.
    pub mean_error_px: f64,
    /// 90th percentile of the distance (nearest rank); after [`add`]ing demos, the largest of
    /// their 90th percentiles.
    pub p90_error_px: f64,
    /// Frames whose perceived point set does not match the truth's (another set or count).
    pub mismatched: usize,
    /// Gap-filled frames compared (their points, against the truth).
    pub filled_points: usize,
    /// Mean pixel distance of the gap-filled points.
    pub filled_mean_error_px: f64,
}

fn inside(k: &Keypoints2d, u: f64, v: f64) -> bool {
    u >= 0.0 && v >= 0.0 && u < k.width as f64 && v < k.height as f64
}

/// Compares perceived points with the truth, frame by frame (same camera and stamp). A truth
/// frame counts when at least `min_in_view` of its points are in the image; it is found when
/// perception gave its own points there (`every_point`: each point in view, else any).
pub fn compare(
    truth: &BTreeMap<(String, i64), Keypoints2d>,
    seen: &BTreeMap<(String, i64), Keypoints2d>,
    min_in_view: usize,
    every_point: bool,
) -> PointStats {
    let mut s = PointStats::default();
    let (mut errs, mut filled) = (Vec::new(), Vec::new());
    for (key, t) in truth {
        let in_view = t
            .points
            .iter()
            .filter(|p| p.visible && inside(t, p.u_px, p.v_px))
            .count();
        if in_view < min_in_view.max(1) {
            continue;
        }
        s.frames += 1;
        let Some(k) = seen.get(key) else { continue };
        if k.points.len() != t.points.len() {
            s.mismatched += 1;
            continue;
        }
        let mine = |p: &feelforce_schemas::Keypoint2d| p.visible && !p.interpolated;
        let own = if every_point {
            t.points
                .iter()
                .zip(&k.points)
                .all(|(tp, kp)| !(tp.visible && inside(t, tp.u_px, tp.v_px)) || mine(kp))
        } else {
            k.points.iter().any(mine)
        };
        if own {
            s.found += 1;
        }
        for (tp, kp) in t.points.iter().zip(&k.points) {
            if !(tp.visible && inside(t, tp.u_px, tp.v_px) && kp.visible) {
                continue;
            }
            let d = ((tp.u_px - kp.u_px).powi(2) + (tp.v_px - kp.v_px).powi(2)).sqrt();
            if kp.interpolated {
                filled.push(d);
            } else if own {
                errs.push(d);
            }
        }
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    s.points = errs.len();
    s.mean_error_px = mean(&errs);
    errs.sort_by(f64::total_cmp);
    // nearest rank: the ceil(0.9 n)-th smallest
    s.p90_error_px = errs
        .get(((errs.len() as f64 * 0.9).ceil() as usize).saturating_sub(1))
        .copied()
        .unwrap_or(f64::NAN);
    s.filled_points = filled.len();
    s.filled_mean_error_px = mean(&filled);
    s
}

/// The figures of one run.
#[derive(Debug, Default, Clone, PartialEq, serde::Serialize)]
pub struct Perception {
    /// The hand detector (after the gap filler: its own points and the filled ones).
    pub hand: PointStats,
    /// The point tracker.
    pub scene: PointStats,
    /// The hand detector per camera.
    pub hand_by_camera: BTreeMap<String, PointStats>,
    /// Demos compared.
    pub demos: usize,
}

fn add(a: &mut PointStats, b: &PointStats) {
    let w = |m: f64, n: usize| if n == 0 { 0.0 } else { m * n as f64 };
    let (n, fnn) = (a.points + b.points, a.filled_points + b.filled_points);
    let m = (w(a.mean_error_px, a.points) + w(b.mean_error_px, b.points)) / n.max(1) as f64;
    let fm = (w(a.filled_mean_error_px, a.filled_points)
        + w(b.filled_mean_error_px, b.filled_points))
        / fnn.max(1) as f64;
    a.frames += b.frames;
    a.found += b.found;
    a.mismatched += b.mismatched;
    // the 90th percentile of the whole is not kept: the largest of the demos' is
    a.p90_error_px = if a.p90_error_px.is_nan() {
        b.p90_error_px
    } else {
        a.p90_error_px.max(b.p90_error_px)
    };
    a.points = n;
    a.mean_error_px = if n == 0 { f64::NAN } else { m };
    a.filled_points = fnn;
    a.filled_mean_error_px = if fnn == 0 { f64::NAN } else { fm };
}

pub fn run(a: &PerceptionArgs) -> anyhow::Result<Perception> {
    let mut all = Perception {
        hand: PointStats {
            p90_error_px: f64::NAN,
            ..PointStats::default()
        },
        scene: PointStats {
            p90_error_px: f64::NAN,
            ..PointStats::default()
        },
        hand_by_camera: BTreeMap::new(),
        demos: 0,
    };
    for demo in &a.demos {
        let stem = demo
            .file_stem()
            .with_context(|| format!("{}: no file name", demo.display()))?
            .to_string_lossy()
            .to_string();
        let log = a.work.join(&stem).join("keypoints.mcap");
        if !log.is_file() {
            anyhow::bail!(
                "{}: no {} (run `feelforce preprocess` on it with --work {})",
                demo.display(),
                log.display(),
                a.work.display()
            );
        }
        let hand_truth = keypoints_on(demo, "hand_keypoints")?;
        if hand_truth.is_empty() {
            anyhow::bail!(
                "{}: no hand_keypoints (a recording of `feelforce sim demos --rendered`?)",
                demo.display()
            );
        }
        let hands = keypoints_on(&log, "hands")?;
        if !hand_truth.keys().any(|k| hands.contains_key(k)) {
            anyhow::bail!(
                "{}: no frame of {} has a stamp of the truth's (the demo's hand_keypoints): \
                 was it preprocessed from this recording, and are FF_SIM_KEYPOINT_HZ and \
                 FF_SIM_CAMERA_HZ the same?",
                demo.display(),
                log.display()
            );
        }
        let hand = compare(&hand_truth, &hands, 5, false);
        let cams: std::collections::BTreeSet<String> =
            hand_truth.keys().map(|(c, _)| c.clone()).collect();
        for cam in cams {
            let only: BTreeMap<_, _> = hand_truth
                .iter()
                .filter(|((c, _), _)| *c == cam)
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            let st = compare(&only, &hands, 5, false);
            add(
                all.hand_by_camera.entry(cam).or_insert_with(|| PointStats {
                    p90_error_px: f64::NAN,
                    ..PointStats::default()
                }),
                &st,
            );
        }
        let scene = compare(
            &keypoints_on(demo, "scene_keypoints")?,
            &keypoints_on(&log, "scene")?,
            1,
            true,
        );
        for (what, st) in [("hand", &hand), ("scene", &scene)] {
            if st.mismatched > 0 {
                anyhow::bail!(
                    "{}: {} {what} frames of {} have other points than the truth's (not the \
                     same point set or count: another annotation?)",
                    demo.display(),
                    st.mismatched,
                    log.display()
                );
            }
        }
        add(&mut all.hand, &hand);
        add(&mut all.scene, &scene);
        all.demos += 1;
    }
    print!("{}", table(&all));
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&all)?)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(all)
}

/// The figures as a markdown table.
pub fn table(p: &Perception) -> String {
    let mut s = format!(
        "perception on {} rendered demos (truth: the simulator's projected points)\n\n| stage | frames | found | error px (mean / p90 of a demo) | gap-filled points, error px |\n|---|---:|---:|---:|---:|\n",
        p.demos
    );
    let mut rows = vec![("hand detector (9 points)".to_string(), &p.hand)];
    for (cam, st) in &p.hand_by_camera {
        rows.push((format!("hand detector, {cam}"), st));
    }
    rows.push((
        "point tracker (found: every point in view)".to_string(),
        &p.scene,
    ));
    for (name, st) in rows {
        let _ = writeln!(
            s,
            "| {name} | {} | {} ({:.1}%) | {:.2} / {:.2} | {} , {:.2} |",
            st.frames,
            st.found,
            100.0 * st.found as f64 / st.frames.max(1) as f64,
            st.mean_error_px,
            st.p90_error_px,
            st.filled_points,
            st.filled_mean_error_px
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use feelforce_schemas::{Header, Keypoint2d};

    fn set(cam: &str, stamp: i64, pts: &[(f64, f64, bool, bool)]) -> Keypoints2d {
        Keypoints2d {
            header: Header::new(stamp, cam),
            point_set: "ftf9".into(),
            width: 640,
            height: 480,
            points: pts
                .iter()
                .map(|&(u, v, visible, interpolated)| Keypoint2d {
                    u_px: u,
                    v_px: v,
                    confidence: 1.0,
                    visible,
                    interpolated,
                })
                .collect(),
        }
    }

    #[test]
    fn frames_are_matched_by_camera_and_stamp_and_filled_points_kept_apart() {
        let mut truth = BTreeMap::new();
        let mut seen = BTreeMap::new();
        for (i, cam) in ["camera_1", "camera_2"].iter().enumerate() {
            truth.insert(
                (cam.to_string(), 10),
                set(
                    cam,
                    10,
                    &[(100.0, 100.0, true, false), (200.0, 100.0, true, false)],
                ),
            );
            // camera_1 found (errors 3 and 4 px), camera_2 gap-filled (error 10 px)
            let k = if i == 0 {
                set(
                    cam,
                    10,
                    &[(103.0, 100.0, true, false), (200.0, 104.0, true, false)],
                )
            } else {
                set(
                    cam,
                    10,
                    &[(110.0, 100.0, true, true), (210.0, 100.0, true, true)],
                )
            };
            seen.insert((cam.to_string(), 10), k);
        }
        // a truth frame out of view does not count; one with no perceived frame is a miss
        truth.insert(
            ("camera_1".into(), 20),
            set(
                "camera_1",
                20,
                &[(-5.0, 10.0, true, false), (700.0, 1.0, true, false)],
            ),
        );
        truth.insert(
            ("camera_1".into(), 30),
            set(
                "camera_1",
                30,
                &[(5.0, 10.0, true, false), (7.0, 1.0, true, false)],
            ),
        );
        let s = compare(&truth, &seen, 1, false);
        assert_eq!((s.frames, s.found, s.points, s.filled_points), (3, 1, 2, 2));
        assert_eq!(s.mismatched, 0);
        assert!((s.mean_error_px - 3.5).abs() < 1e-12);
        assert!((s.filled_mean_error_px - 10.0).abs() < 1e-12);
        assert_eq!(s.p90_error_px, 4.0);
        // a perceived set of another size is not compared point by point
        seen.insert(
            ("camera_1".into(), 30),
            set("camera_1", 30, &[(5.0, 10.0, true, false)]),
        );
        let s = compare(&truth, &seen, 1, true);
        assert_eq!((s.mismatched, s.found), (1, 1));
    }
}
