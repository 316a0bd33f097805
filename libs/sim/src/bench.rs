//! The rendering benchmark (`cargo bench -p feelforce-sim --bench sim`, `ff-bench render`): the
//! simulator's cameras on a task scene with the robot moving, full meshes (the baseline) next to
//! the simplified render meshes, in the same run, and how much the images change.

use std::time::Instant;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::render::Channels;
use crate::tasks::{Task, TaskSetup};
use crate::{HandCommand, PandaAssets, Result, Sim};

/// One configuration's figures.
#[derive(Debug, Clone)]
pub struct RenderRow {
    /// What was rendered.
    pub what: String,
    /// Scene load and the first frame (context, shader compilation), seconds.
    pub first_s: f64,
    /// Milliseconds per frame of one camera.
    pub one_ms: f64,
    /// Milliseconds per frame pair (both cameras).
    pub pair_ms: f64,
}

/// The benchmark's result.
#[derive(Debug, Clone)]
pub struct RenderReport {
    /// Image size.
    pub image_px: (u32, u32),
    /// The simplified meshes' share of triangles.
    pub ratio: f32,
    /// Full meshes (baseline), then simplified.
    pub rows: Vec<RenderRow>,
    /// Frame pairs per second when nothing moves between frames (each camera's last frame
    /// given again).
    pub still_pairs_s: f64,
    /// Mean absolute difference between the full and the simplified images, 0-255 levels.
    pub mean_abs_diff: f64,
    /// Share of pixels whose largest channel difference exceeds 40 levels, percent.
    pub changed_pct: f64,
}

impl RenderReport {
    /// Frame pairs per second with the simplified meshes.
    pub fn pairs_s(&self) -> f64 {
        1e3 / self.rows[1].pair_ms
    }

    /// The markdown table.
    pub fn table(&self) -> String {
        let (w, h) = self.image_px;
        let base = self.rows[0].pair_ms;
        let mut s = format!(
            "two {w}x{h} cameras of the bread task's scene (Panda, human hand, table, bread, plate), the arm moving between frames; llvmpipe on the CPU\n\n"
        );
        s += "| meshes | scene load + first frame (s) | ms per frame, 1 camera | ms per frame pair | frame pairs/s | vs full meshes |\n";
        s += "|---|---:|---:|---:|---:|---:|\n";
        for r in &self.rows {
            s += &format!(
                "| {} | {:.2} | {:.1} | {:.1} | {:.1} | {:.2}x |\n",
                r.what,
                r.first_s,
                r.one_ms,
                r.pair_ms,
                1e3 / r.pair_ms,
                base / r.pair_ms
            );
        }
        s += &format!(
            "| simplified, nothing moved between frames (each camera's last frame given again) | | | {:.4} | {:.0} | - |\n",
            1e3 / self.still_pairs_s,
            self.still_pairs_s
        );
        s += &format!(
            "\nimages, simplified vs full meshes, same pose: mean absolute difference {:.2} levels of 255, {:.2}% of pixels differ by more than 40 levels (edges of the arm's links)\n",
            self.mean_abs_diff, self.changed_pct
        );
        s
    }
}

fn timed_sim(assets: &PandaAssets, ratio: f32, frames: usize) -> Result<(RenderRow, Sim)> {
    let setup = TaskSetup::new(Task::Bread, 1);
    let mut spec = setup.scene(true);
    spec.render_mesh_ratio = ratio;
    let t0 = Instant::now();
    let mut sim = Sim::new(assets, &spec)?;
    sim.render_all(Channels::Bgr)?;
    let first_s = t0.elapsed().as_secs_f64();
    let down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    sim.set_hand(HandCommand::Width(0.04));
    let step = |sim: &mut Sim| {
        let a = sim.time_s();
        let p = Vector3::new(0.5 + 0.1 * a.cos(), 0.1 * a.sin(), 0.6);
        sim.set_tcp_target(&Isometry3::from_parts(Translation3::from(p), down));
        sim.advance(1.0 / 30.0);
    };
    let cams = sim.camera_names();
    let mut one = 0.0;
    for _ in 0..frames {
        step(&mut sim);
        let t = Instant::now();
        std::hint::black_box(sim.render(&cams[0])?);
        one += t.elapsed().as_secs_f64();
    }
    let mut pair = 0.0;
    for _ in 0..frames {
        step(&mut sim);
        let t = Instant::now();
        std::hint::black_box(sim.render_all(Channels::Bgr)?);
        pair += t.elapsed().as_secs_f64();
    }
    let what = if ratio >= 1.0 {
        "full (the model's meshes, 133 000 triangles for the Panda; baseline)".to_string()
    } else {
        format!("simplified to {:.0}% of the triangles", ratio * 100.0)
    };
    Ok((
        RenderRow {
            what,
            first_s,
            one_ms: one * 1e3 / frames as f64,
            pair_ms: pair * 1e3 / frames as f64,
        },
        sim,
    ))
}

/// Runs the benchmark: `frames` frames of each kind.
pub fn rendering(assets: &PandaAssets, ratio: f32, frames: usize) -> Result<RenderReport> {
    let (full_row, mut full) = timed_sim(assets, 1.0, frames)?;
    let (small_row, mut small) = timed_sim(assets, ratio, frames)?;
    let t = Instant::now();
    for _ in 0..frames {
        std::hint::black_box(small.render_all(Channels::Bgr)?);
    }
    let still_pairs_s = frames as f64 / t.elapsed().as_secs_f64();
    // the same pose in both: both simulations ran the same commands for the same time
    let a = full.render_all(Channels::Rgb)?;
    let b = small.render_all(Channels::Rgb)?;
    let (mut sum, mut changed, mut n) = (0u64, 0u64, 0u64);
    for (fa, fb) in a.iter().zip(&b) {
        for (pa, pb) in fa.chunks_exact(3).zip(fb.chunks_exact(3)) {
            let d = (0..3).map(|k| pa[k].abs_diff(pb[k])).collect::<Vec<u8>>();
            sum += d.iter().map(|&x| x as u64).sum::<u64>();
            changed += u64::from(d.iter().any(|&x| x > 40));
            n += 1;
        }
    }
    Ok(RenderReport {
        image_px: small.image_px(),
        ratio,
        rows: vec![full_row, small_row],
        still_pairs_s,
        mean_abs_diff: sum as f64 / (3 * n.max(1)) as f64,
        changed_pct: 100.0 * changed as f64 / n.max(1) as f64,
    })
}
