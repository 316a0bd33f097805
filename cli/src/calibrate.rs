//! `feelforce calibrate ...` and `feelforce force-calibration`: thin glue over
//! feelforce-vision's calibration and feelforce-anyskin's force fit.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Subcommand, ValueEnum};
use feelforce_geometry::{Calibration, PinholeCamera};
use feelforce_vision::calibrate::{Board, MarkerView, calibrate_extrinsics, calibrate_intrinsics};
use feelforce_vision::opencv::core::Mat;
use feelforce_vision::opencv::prelude::*;
use nalgebra::Isometry3;
use serde::Deserialize;

/// Board kinds on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BoardKind {
    /// A plain checkerboard.
    Checkerboard,
    /// An OpenCV ChArUco board (dictionary 4x4_50).
    Charuco,
}

/// `feelforce calibrate` subcommands.
#[derive(Debug, Subcommand)]
pub enum CalibrateCommand {
    /// Intrinsics (K, distortion) from views of a checkerboard or ChArUco board.
    Intrinsics {
        /// Camera id to write (`camera_1`).
        #[arg(long)]
        camera: String,
        /// Board kind.
        #[arg(long, value_enum, default_value = "checkerboard")]
        board: BoardKind,
        /// Squares across x down, e.g. `9x7` (squares, not inner corners).
        #[arg(long)]
        squares: String,
        /// Side of a square, millimetres.
        #[arg(long)]
        square_mm: f64,
        /// ChArUco: side of a marker, millimetres.
        #[arg(long)]
        marker_mm: Option<f64>,
        /// Refuse a calibration whose RMS reprojection error exceeds this, pixels.
        #[arg(long, default_value_t = 1.0)]
        max_rms_px: f64,
        /// Calibration YAML to create or update (other cameras and this camera's extrinsics kept).
        #[arg(long, default_value = "calibration.yml")]
        out: PathBuf,
        /// Images, or folders of images.
        #[arg(required = true)]
        images: Vec<PathBuf>,
    },
    /// Extrinsics (base_from_camera) from an ArUco marker on the gripper at known robot poses.
    Extrinsics {
        /// Camera id (must have intrinsics in the calibration file).
        #[arg(long)]
        camera: String,
        /// Calibration YAML to update.
        #[arg(long, default_value = "calibration.yml")]
        calibration: PathBuf,
        /// Session YAML: marker id and side, ee_from_marker, and the views (image + base_from_ee).
        #[arg(long)]
        session: PathBuf,
        /// Refuse a result whose RMS reprojection error exceeds this, pixels.
        #[arg(long, default_value_t = 2.0)]
        max_rms_px: f64,
    },
}

fn read_image(path: &Path) -> anyhow::Result<Mat> {
    let m = feelforce_vision::opencv::imgcodecs::imread(
        path,
        feelforce_vision::opencv::imgcodecs::IMREAD_COLOR,
    )?;
    if m.empty() {
        bail!("{}: not an image OpenCV can read", path.display());
    }
    Ok(m)
}

fn expand(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .with_context(|| format!("reading {}", p.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|f| {
                    f.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                        matches!(
                            e.to_ascii_lowercase().as_str(),
                            "png" | "jpg" | "jpeg" | "bmp" | "tif" | "tiff"
                        )
                    })
                })
                .collect();
            v.sort();
            out.extend(v);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            bail!("{}: no such image or folder", p.display());
        }
    }
    if out.is_empty() {
        bail!(
            "no images found in {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(out)
}

fn parse_squares(s: &str) -> anyhow::Result<(u32, u32)> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--squares `{s}`: expected COLSxROWS, e.g. 9x7"))?;
    let (a, b): (u32, u32) = (a.trim().parse()?, b.trim().parse()?);
    if a < 3 || b < 3 {
        bail!("--squares `{s}`: a board needs at least 3x3 squares");
    }
    Ok((a, b))
}

fn load_or_new(path: &Path) -> anyhow::Result<Calibration> {
    if path.exists() {
        Ok(Calibration::load(path)?)
    } else {
        Ok(Calibration {
            frame_id: "base".into(),
            cameras: Default::default(),
        })
    }
}

/// Print the RMS error against its limit; false (with the refusal and `advice` on stderr) when
/// it is above the limit or not a number.
fn within_limit(rms_px: f64, max_rms_px: f64, what: &str, advice: &str) -> bool {
    println!("RMS reprojection error: {rms_px:.3} px (limit {max_rms_px} px)");
    if rms_px.is_nan() || rms_px > max_rms_px {
        eprintln!(
            "feelforce: refusing {what}: RMS {rms_px:.3} px exceeds --max-rms-px {max_rms_px}. {advice}"
        );
        return false;
    }
    true
}

/// Run a calibrate subcommand; `Ok(false)` = refused (threshold exceeded).
pub fn run(cmd: CalibrateCommand) -> anyhow::Result<bool> {
    match cmd {
        CalibrateCommand::Intrinsics {
            camera,
            board,
            squares,
            square_mm,
            marker_mm,
            max_rms_px,
            out,
            images,
        } => {
            let (sx, sy) = parse_squares(&squares)?;
            let board = match board {
                BoardKind::Checkerboard => Board::Checkerboard {
                    squares_x: sx,
                    squares_y: sy,
                    square_m: square_mm / 1000.0,
                },
                BoardKind::Charuco => Board::Charuco {
                    squares_x: sx,
                    squares_y: sy,
                    square_m: square_mm / 1000.0,
                    marker_m: marker_mm.context("--board charuco needs --marker-mm")? / 1000.0,
                },
            };
            let files = expand(&images)?;
            let mats = files
                .iter()
                .map(|f| read_image(f))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let r = calibrate_intrinsics(&mats, board)?;
            println!(
                "camera {camera}: {}x{}, board found in {} of {} images",
                r.width,
                r.height,
                r.per_view_px.len(),
                files.len()
            );
            for i in &r.skipped {
                println!("  skipped (no board found): {}", files[*i].display());
            }
            for (i, e) in &r.per_view_px {
                println!("  {:>8.3} px  {}", e, files[*i].display());
            }
            println!(
                "fx {:.2} fy {:.2} cx {:.2} cy {:.2}  dist [{}]",
                r.k[(0, 0)],
                r.k[(1, 1)],
                r.k[(0, 2)],
                r.k[(1, 2)],
                r.dist
                    .iter()
                    .map(|d| format!("{d:.5}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            if !within_limit(
                r.rms_px,
                max_rms_px,
                "this calibration",
                "Drop the worst views above, keep the board flat and sharp, cover the whole image, and retry.",
            ) {
                return Ok(false);
            }
            let mut cal = load_or_new(&out)?;
            let base_from_camera = cal
                .cameras
                .get(&camera)
                .map(|c| c.base_from_camera)
                .unwrap_or_else(Isometry3::identity);
            let mut cam = PinholeCamera::new(
                camera.clone(),
                r.width,
                r.height,
                r.k,
                &r.dist,
                base_from_camera,
            )?;
            cam.reprojection_error_px = Some(r.rms_px);
            cal.cameras.insert(camera.clone(), cam);
            std::fs::write(&out, cal.to_yaml())
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "wrote {} (camera {camera}; run `feelforce calibrate extrinsics` next if its pose is new)",
                out.display()
            );
            Ok(true)
        }
        CalibrateCommand::Extrinsics {
            camera,
            calibration,
            session,
            max_rms_px,
        } => {
            let mut cal = Calibration::load(&calibration)?;
            let cam = cal.camera(&camera)?.clone();
            let text = std::fs::read_to_string(&session)
                .with_context(|| format!("reading {}", session.display()))?;
            let s: Session = serde_yaml::from_str(&text).with_context(|| {
                format!("{}: not an extrinsics session file", session.display())
            })?;
            let base = session.parent().unwrap_or(Path::new("."));
            let ee_from_marker = iso(&s.ee_from_marker)
                .with_context(|| format!("{}: ee_from_marker", session.display()))?;
            let mut views = Vec::new();
            for (i, v) in s.views.iter().enumerate() {
                views.push(MarkerView {
                    image: read_image(&base.join(&v.image))?,
                    base_from_ee: iso(&v.base_from_ee).with_context(|| {
                        format!("{}: view {i}: base_from_ee", session.display())
                    })?,
                });
            }
            let r =
                calibrate_extrinsics(&cam, &views, s.marker_id, s.marker_side_m, &ee_from_marker)?;
            for i in &r.skipped {
                println!(
                    "  skipped (marker {} not found): {}",
                    s.marker_id,
                    s.views[*i].image.display()
                );
            }
            let t = r.base_from_camera.translation.vector;
            println!(
                "camera {camera}: marker found in {} of {} views",
                r.used.len(),
                views.len()
            );
            println!(
                "base_from_camera translation [{:.4}, {:.4}, {:.4}] m",
                t.x, t.y, t.z
            );
            if !within_limit(
                r.rms_px,
                max_rms_px,
                "these extrinsics",
                "Check ee_from_marker and the marker side, and that the poses match the images.",
            ) {
                return Ok(false);
            }
            let mut updated = cam.clone();
            updated.base_from_camera = r.base_from_camera;
            cal.cameras.insert(camera.clone(), updated);
            std::fs::write(&calibration, cal.to_yaml())
                .with_context(|| format!("writing {}", calibration.display()))?;
            println!("wrote {}", calibration.display());
            Ok(true)
        }
    }
}

/// The extrinsics session file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Session {
    marker_id: i32,
    marker_side_m: f64,
    ee_from_marker: [[f64; 4]; 4],
    views: Vec<SessionView>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SessionView {
    image: PathBuf,
    base_from_ee: [[f64; 4]; 4],
}

fn iso(m: &[[f64; 4]; 4]) -> anyhow::Result<Isometry3<f64>> {
    feelforce_schemas::isometry_from_row_major(m.as_flattened()).map_err(|e| anyhow::anyhow!("{e}"))
}

/// `feelforce force-calibration`: fit sensor norm -> N from a CSV of `sensor_norm,newtons`.
pub fn force_calibration(pairs: &Path, degree: usize, out: &Path) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(pairs).with_context(|| format!("reading {}", pairs.display()))?;
    let mut v = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split([',', '\t', ' ']).filter(|s| !s.is_empty());
        let (Some(a), Some(b), None) = (it.next(), it.next(), it.next()) else {
            bail!(
                "{}:{}: expected `sensor_norm,newtons`",
                pairs.display(),
                n + 1
            );
        };
        match (a.parse::<f64>(), b.parse::<f64>()) {
            (Ok(x), Ok(y)) => v.push((x, y)),
            _ if n == 0 => {} // a header line
            _ => bail!("{}:{}: `{line}` is not two numbers", pairs.display(), n + 1),
        }
    }
    let cal = feelforce_anyskin::calibration::ForceCalibration::fit(&v, degree)?;
    cal.save(out)?;
    println!(
        "wrote {} (degree {degree}, {} pairs, RMS residual {:.4} N, sensor range {:.1}-{:.1})",
        out.display(),
        cal.samples,
        cal.rms_residual_n,
        cal.input_range[0],
        cal.input_range[1]
    );
    Ok(())
}
