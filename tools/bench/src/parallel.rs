//! `ff-bench parallel`: `feelforce preprocess` on the same demos with 1, 2 and 4 demos at a
//! time (`--jobs`): wall time, recording seconds processed per second, and the speed-up over
//! one job. Every demo is feelforce-synth's two-camera 30 fps recording of a real hand photo
//! (as `ff-bench preprocess`), each in its own file.

use std::path::Path;
use std::process::Command;

use anyhow::Context;

use crate::{bin, run_ok};

fn prepare(d: &Path, demos: usize, seconds: f64) -> anyhow::Result<()> {
    use feelforce_synth::stereo;
    let frames = (seconds * 30.0).round().max(10.0) as usize;
    let motion = crate::hand_motion(frames)?;
    std::fs::create_dir_all(d.join("demos"))?;
    for i in 0..demos {
        stereo::write_demo(&d.join(format!("demos/demo_{i:02}.mcap")), &motion)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    std::fs::write(d.join("calibration.yml"), stereo::calibration().to_yaml())?;
    stereo::write_annotation(d, &motion[0]).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

pub fn parallel_bench(demos: usize, seconds: f64) -> anyhow::Result<()> {
    anyhow::ensure!(
        demos >= 1 && seconds >= 2.0,
        "--demos >= 1 and --seconds >= 2"
    );
    let inputs = tempfile::tempdir()?;
    let d = inputs.path();
    prepare(d, demos, seconds)?;
    let recorded = demos as f64 * (seconds * 30.0).round() / 30.0;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "feelforce preprocess on {demos} demos of {seconds} s (2 cameras, 640x480, 30 fps; {recorded:.0} s of recording), full models, {cores} cores\n"
    );
    println!(
        "| demos at a time (--jobs) | wall s | recording s per wall s | speed-up vs 1 job | per job |"
    );
    println!("|---:|---:|---:|---:|---:|");
    let mut one = None;
    for jobs in [1usize, 2, 4] {
        if jobs > demos {
            continue;
        }
        eprintln!("preprocess --jobs {jobs}");
        let out = d.join(format!("dataset_{jobs}"));
        let t0 = std::time::Instant::now();
        run_ok(
            Command::new(bin("feelforce")?)
                .arg("preprocess")
                .arg(d.join("demos"))
                .arg("--calibration")
                .arg(d.join("calibration.yml"))
                .arg("--annotation")
                .arg(d.join("scene.yml"))
                .arg("--out")
                .arg(&out)
                .arg("--work")
                .arg(d.join(format!("work_{jobs}")))
                .args(["--jobs", &jobs.to_string()]),
            "feelforce preprocess",
        )?;
        let wall = t0.elapsed().as_secs_f64();
        let info = std::fs::read_to_string(out.join("meta/info.json"))
            .context("feelforce preprocess wrote no dataset")?;
        let episodes = serde_json::from_str::<serde_json::Value>(&info)?["total_episodes"]
            .as_u64()
            .unwrap_or(0);
        anyhow::ensure!(
            episodes == demos as u64,
            "--jobs {jobs}: {episodes} of {demos} episodes in the dataset"
        );
        let base = *one.get_or_insert(wall);
        println!(
            "| {jobs} | {wall:.1} | {:.2} | {:.2}x | {:.2} |",
            recorded / wall,
            base / wall,
            base / wall / jobs as f64
        );
    }
    Ok(())
}
