//! `ff-bench`: benchmarks that print markdown tables. Every figure is measured against a
//! baseline run in the same invocation (these machines are noisy), and reported as a ratio.
//!
//! ```text
//! ff-bench recorder --frames 600     # recorder throughput vs a raw two-node dora dataflow
//! ff-bench preprocess --seconds 10   # preprocessing real-time factor vs a replay-only baseline
//! ff-bench cameras --seconds 8       # camera frame -> arm command in the deploy loop, 1/2/4 cameras
//! ff-bench parallel --demos 4        # feelforce preprocess with 1/2/4 demos at a time
//! ff-bench detector                  # the hand detector vs MediaPipe Python, same frames
//! ff-bench training                  # policy training steps/s, paper-sized vs small model
//! ff-bench all                       # everything above but the recorder, then the goals
//! ```
//! Needs `dora` and the node binaries on PATH (`. ./.env.sh`).

mod cameras;
mod detector;
mod parallel;
mod training;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use feelforce_mcap::{LogReader, ReadItem};

#[derive(Debug, Parser)]
#[command(name = "ff-bench")]
struct Cli {
    #[command(subcommand)]
    bench: Bench,
}

#[derive(Debug, Subcommand)]
enum Bench {
    /// Sustained recorder throughput for 640x480x3 frames vs a raw dora sink.
    Recorder {
        /// Frames per run.
        #[arg(long, default_value_t = 600)]
        frames: u64,
        /// Source rate (0 = as fast as dora takes them).
        #[arg(long, default_value_t = 0.0)]
        hz: f64,
        /// Repetitions of each pipeline (the median is reported).
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
    /// Real-time factor of dataflows/preprocess.yml on a 2-camera 30 fps recording of real hand
    /// photos (seconds of recording per second of processing), next to a replay -> recorder
    /// baseline on the same recording.
    Preprocess {
        /// Length of the recording, seconds.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Repetitions of each pipeline (the median is reported).
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
    /// The deploy loop in the simulator: the policy step in process (triangulated points in,
    /// limited pose out; feelforce eval's loop) and dataflows/deploy-sim.yml as dora nodes
    /// (robot state -> policy -> arm command latency, and the rate the policy keeps up when
    /// stepped on every 100 Hz robot state), with the paper-sized model.
    Deploy {
        /// Simulated seconds of the dataflow run.
        #[arg(long, default_value_t = 6.0)]
        seconds: f64,
    },
    /// Transport, deploy loop and preprocessing in one run, then one table of every goal.
    All,
    /// The deploy loop from camera frames as dora nodes (video files paced at 30 fps ->
    /// point tracker -> triangulator -> policy on each observation -> controller + arm) with
    /// 1, 2 and 4 cameras: capture -> command latency and the rate it keeps.
    Cameras {
        /// Seconds of video per camera.
        #[arg(long, default_value_t = 8.0)]
        seconds: f64,
    },
    /// `feelforce preprocess` with 1, 2 and 4 demos at a time (`--jobs`): wall time and
    /// speed-up.
    Parallel {
        /// Demos to preprocess.
        #[arg(long, default_value_t = 4)]
        demos: usize,
        /// Seconds of recording per demo.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
    },
    /// Policy training steps/s on the CPU, the paper-sized model next to the small one.
    Training,
    /// The simulator's two cameras rendered on the CPU: the model's meshes (baseline) next to
    /// the simplified render meshes, and how much the images differ.
    Render {
        /// Frames of each kind.
        #[arg(long, default_value_t = 60)]
        frames: usize,
    },
    /// The force controller next to the paper's bare loop on the same randomised objects
    /// (soft foam to a hard plastic cap), noise and sensor delays: convergence, iterations,
    /// worst true-force overshoot of the ceiling and of the target's band.
    Force {
        /// Randomised objects.
        #[arg(long, default_value_t = 3000)]
        cases: usize,
        /// Seed of the objects.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The hand detector against MediaPipe's own Python pipeline on the same frames
    /// (tracking mode, full and lite models).
    Detector,
    /// How costs grow: the paper-sized policy's inference with 0-10 object points, and the
    /// triangulation of one frame of 9 hand points seen by 2, 3 or 4 cameras.
    Scaling,
    /// Transport through our operators' Arrow conversions (feelforce `Image` and `ForceSample`
    /// encoded, sent, decoded) vs a raw two-node dora dataflow sending the same bytes:
    /// latency p50/p99 at a camera-like rate, and unpaced throughput.
    Transport {
        /// Messages per run.
        #[arg(long, default_value_t = 300)]
        messages: u64,
        /// Rate of the latency runs, Hz.
        #[arg(long, default_value_t = 30.0)]
        hz: f64,
        /// Rounds of every path (interleaved; latencies pooled, median throughput).
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ff-bench: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn bin(name: &str) -> anyhow::Result<PathBuf> {
    let here = std::env::current_exe()?;
    let p = here.parent().context("exe dir")?.join(name);
    if !p.is_file() {
        bail!(
            "{} missing: run `cargo build --workspace --bins`",
            p.display()
        );
    }
    Ok(p)
}

/// One figure against its goal, for `ff-bench all`'s summary.
struct Goal {
    figure: String,
    measured: String,
    goal: &'static str,
    met: bool,
}

struct Measure {
    messages: u64,
    bytes: u64,
    seconds: f64,
}

fn dora_run(dir: &Path, yaml: &str) -> anyhow::Result<()> {
    let file = dir.join("flow.yml");
    std::fs::write(&file, yaml)?;
    let out = Command::new("dora")
        .args(["run"])
        .arg(&file)
        .args(["--stop-after", "300s"])
        .current_dir(dir)
        .output()
        .context("running dora (source ./.env.sh)")?;
    if !out.status.success() {
        bail!("dora run failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(())
}

/// A dataflow of these nodes (built as types, saved as YAML by [`dora_run`]).
fn graph(nodes: Vec<feelforce_graph::NodeDecl>) -> anyhow::Result<String> {
    let mut flow = feelforce_graph::Dataflow::parse("nodes: []\n", Path::new("bench.yml"))?;
    flow.nodes = nodes;
    Ok(flow.to_yaml())
}

fn node(id: &str, binary: &str, outputs: &[&str]) -> anyhow::Result<feelforce_graph::NodeDecl> {
    Ok(feelforce_graph::NodeDecl::new(
        id,
        &bin(binary)?.display().to_string(),
        outputs,
    ))
}

fn source_node(frames: u64, hz: f64) -> anyhow::Result<feelforce_graph::NodeDecl> {
    Ok(node("source", "ff-synthetic-source", &["out"])?
        .with_env("FF_SYNTH_KIND", "image")
        .with_env("FF_SYNTH_HZ", hz.to_string())
        .with_env("FF_SYNTH_COUNT", frames.to_string()))
}

fn baseline(frames: u64, hz: f64) -> anyhow::Result<Measure> {
    let dir = tempfile::tempdir()?;
    let result = dir.path().join("result.json");
    let yaml = graph(vec![
        source_node(frames, hz)?,
        node("sink", "ff-bench-sink", &[])?
            .with_env("FF_BENCH_RESULT", result.display().to_string())
            .with_queued_input("frames", "source/out", 64, "backpressure"),
    ])?;
    dora_run(dir.path(), &yaml)?;
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result)?)?;
    let n = |k: &str| v[k].as_u64().unwrap_or(0);
    Ok(Measure {
        messages: n("messages"),
        bytes: n("bytes"),
        seconds: (n("last_ns") - n("first_ns")) as f64 / 1e9,
    })
}

fn recorder(frames: u64, hz: f64) -> anyhow::Result<Measure> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("bench.mcap");
    let yaml = graph(vec![
        source_node(frames, hz)?,
        node("recorder", "ff-recorder", &[])?
            .with_env("FF_RECORDER_PATH", file.display().to_string())
            .with_queued_input("frames", "source/out", 64, "backpressure"),
    ])?;
    dora_run(dir.path(), &yaml)?;
    let bytes = std::fs::read(&file)?;
    let (mut messages, mut payload, mut first, mut last) = (0u64, 0u64, None, 0u64);
    for item in LogReader::new(&bytes)? {
        if let ReadItem::Message(m) = item {
            messages += 1;
            payload += m.data.len() as u64;
            first.get_or_insert(m.log_time);
            last = m.log_time;
        }
    }
    Ok(Measure {
        messages,
        bytes: payload,
        seconds: (last - first.unwrap_or(last)) as f64 / 1e9,
    })
}

fn median(mut v: Vec<Measure>) -> Measure {
    v.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    v.swap_remove(v.len() / 2)
}

/// `frames` frames of a real hand photo (opencv-doc) moving: the recorded camera of the
/// preprocessing, parallel-demo and camera deploy benchmarks.
fn hand_motion(frames: usize) -> anyhow::Result<Vec<feelforce_vision::opencv::core::Mat>> {
    let photo = feelforce_hands::photos::load_photo(
        &feelforce_hands::photos::photo_dir()?,
        "Back_Projection_Theory2.jpg",
    )?;
    Ok(feelforce_hands::photos::moving_sequence(&photo, frames)?)
}

/// The shipped preprocessing dataflow.
const PREPROCESS: &str = include_str!("../../../dataflows/preprocess.yml");

/// Wall time of `dora run` of `yaml` in `dir`.
fn timed_run(dir: &Path, yaml: &str) -> anyhow::Result<f64> {
    let t0 = std::time::Instant::now();
    dora_run(dir, yaml)?;
    Ok(t0.elapsed().as_secs_f64())
}

fn preprocess_bench(seconds: f64, runs: usize) -> anyhow::Result<Vec<Goal>> {
    use feelforce_synth::stereo;
    let frames = (seconds * 30.0).round().max(10.0) as usize;
    let inputs = tempfile::tempdir()?;
    let motion = hand_motion(frames)?;
    let demo = inputs.path().join("demo.mcap");
    stereo::write_demo(&demo, &motion).map_err(|e| anyhow::anyhow!("{e}"))?;
    std::fs::write(
        inputs.path().join("calibration.yml"),
        stereo::calibration().to_yaml(),
    )?;
    stereo::write_annotation(inputs.path(), &motion[0]).map_err(|e| anyhow::anyhow!("{e}"))?;
    let recorded = frames as f64 / 30.0;
    eprintln!("recording: {frames} frame pairs ({recorded:.1} s at 30 fps)");

    let work = |dir: &Path| -> anyhow::Result<()> {
        for f in [
            "demo.mcap",
            "calibration.yml",
            "scene.yml",
            "scene.camera_1.png",
            "scene.camera_2.png",
        ] {
            std::os::unix::fs::symlink(inputs.path().join(f), dir.join(f))?;
        }
        Ok(())
    };
    // baseline: the same recording replayed into a recorder (decode + transport + write)
    let base_yaml = graph(vec![
        node("replay", "ff-replay", &["camera_1", "camera_2", "force"])?
            .with_env("FF_REPLAY_PATH", "demo.mcap")
            .with_env("FF_REPLAY_SPEED", "0"),
        node("recorder", "ff-recorder", &[])?
            .with_env("FF_RECORDER_PATH", "copy.mcap")
            .with_queued_input("camera_1", "replay/camera_1", 64, "backpressure")
            .with_queued_input("camera_2", "replay/camera_2", 64, "backpressure")
            .with_queued_input("force", "replay/force", 1000, "backpressure"),
    ])?;
    let mut pipelines = vec![(
        "replay -> ff-recorder (baseline: decode, transport, write)".to_string(),
        base_yaml,
    )];
    for (name, extra) in [
        ("dataflows/preprocess.yml, full models", ""),
        ("dataflows/preprocess.yml, lite models", "0"),
    ] {
        let mut flow =
            feelforce_graph::Dataflow::parse(PREPROCESS, Path::new("dataflows/preprocess.yml"))?;
        if !extra.is_empty() {
            flow.set_env("hands", "FF_DETECTOR_COMPLEXITY", extra)?;
        }
        // node binaries of this build, not whatever PATH has
        flow.use_binaries(bin("ff-replay")?.parent().context("bin dir")?);
        let yaml = flow.to_yaml();
        pipelines.push((name.to_string(), yaml));
    }
    // the pipelines interleaved, `runs` times: drift of the machine touches them alike
    let mut walls = vec![Vec::new(); pipelines.len()];
    for run in 0..runs.max(1) {
        for (i, (name, yaml)) in pipelines.iter().enumerate() {
            eprintln!("run {}/{runs}: {name}", run + 1);
            let dir = tempfile::tempdir()?;
            work(dir.path())?;
            walls[i].push(timed_run(dir.path(), yaml)?);
            if i > 0 && !dir.path().join("episode/meta/info.json").is_file() {
                bail!("{name}: the dataflow wrote no episode");
            }
        }
    }
    let rows: Vec<(String, f64)> = pipelines
        .iter()
        .zip(walls)
        .map(|((name, _), w)| (name.clone(), p50_p99(w).0))
        .collect();
    let base = rows[0].1;
    println!(
        "preprocessing speed, {frames} frame pairs (2 cameras, 640x480, 30 fps = {recorded:.1} s), {} cores, median of {runs} runs",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    println!();
    println!(
        "| pipeline | wall s (incl. ~1.5 s dora start/stop) | real-time factor | vs baseline wall |"
    );
    println!("|---|---:|---:|---:|");
    for (name, wall) in &rows {
        println!(
            "| {name} | {wall:.1} | {:.2}x | {:.2} |",
            recorded / wall,
            wall / base
        );
    }
    Ok(rows
        .iter()
        .filter(|(n, _)| n.contains("full models"))
        .map(|(n, wall)| Goal {
            figure: format!("preprocessing real-time factor ({n})"),
            measured: format!("{:.2}x", recorded / wall),
            goal: ">= 2x",
            met: recorded / wall >= 2.0,
        })
        .collect())
}

/// `ff-bench force`: the controller's benchmark (feelforce_control::bench) with the shipped
/// defaults; its goals (issue #25) as rows of the summary.
fn render_bench(frames: usize) -> anyhow::Result<Vec<Goal>> {
    let assets = feelforce_sim::PandaAssets::from_env()?;
    let report =
        feelforce_sim::bench::rendering(&assets, feelforce_sim::DEFAULT_RENDER_MESH_RATIO, frames)?;
    print!("{}", report.table());
    let base = 1e3 / report.rows[0].pair_ms;
    Ok(vec![Goal {
        figure: "simulator: two 640x480 cameras rendered on 2 CPU cores (frame pairs/s)".into(),
        measured: format!(
            "{:.1} pairs/s ({:.2}x the model's meshes, {:.1} pairs/s)",
            report.pairs_s(),
            report.pairs_s() / base,
            base
        ),
        goal: ">= 30",
        met: report.pairs_s() >= 30.0,
    }])
}

fn force_bench(cases: usize, seed: u64) -> anyhow::Result<Vec<Goal>> {
    use feelforce_control::{ControllerConfig, bench};
    let cfg = ControllerConfig::default();
    let objects = bench::cases(cases, seed);
    let report = bench::compare(cfg, &objects, 30.0, cfg.timeout_s + 2.0)?;
    println!(
        "{cases} objects (seed {seed}): stiffness 1 000-100 000 units/m log-uniform, width 1-7 cm, noise sd 0-10, delay 0-4 readings, finger time constant 5-20 ms, targets 20-200; ceiling {}, eps {}, gain {} (authors' units), {} readings per iteration, 200 Hz\n",
        cfg.ceiling, cfg.eps, cfg.kp, cfg.settle_samples
    );
    print!("{}", report.table());
    let over = report.rows[0].worst_over_ceiling;
    Ok(vec![
        Goal {
            figure: "force controller: reachable targets missed where the paper's loop converges"
                .into(),
            measured: format!("{}", report.missed_where_paper_converged.len()),
            goal: "0",
            met: report.missed_where_paper_converged.is_empty(),
        },
        Goal {
            figure: "force controller: worst true force over the ceiling".into(),
            measured: format!("{over:+.1}"),
            goal: "<= eps (5)",
            met: over <= cfg.eps,
        },
        Goal {
            figure: "force controller: unreachable targets not reported".into(),
            measured: format!("{}", report.unreachable_unreported.len()),
            goal: "0",
            met: report.unreachable_unreported.is_empty(),
        },
    ])
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.bench {
        Bench::Preprocess { seconds, runs } => {
            preprocess_bench(seconds, runs)?;
        }
        Bench::Transport { messages, hz, runs } => {
            transport_bench(messages, hz, runs)?;
        }
        Bench::Deploy { seconds } => {
            deploy_bench(seconds)?;
        }
        Bench::Scaling => scaling_bench()?,
        Bench::Training => training::training_bench()?,
        Bench::Render { frames } => {
            render_bench(frames)?;
        }
        Bench::Force { cases, seed } => {
            force_bench(cases, seed)?;
        }
        Bench::Detector => {
            detector::detector_bench()?;
        }
        Bench::Parallel { demos, seconds } => parallel::parallel_bench(demos, seconds)?,
        Bench::Cameras { seconds } => {
            cameras::cameras_bench(seconds)?;
        }
        Bench::All => {
            let mut goals = Vec::new();
            println!("## scaling\n");
            scaling_bench()?;
            println!("## transport\n");
            goals.extend(transport_bench(300, 30.0, 3)?);
            println!("\n## deploy loop\n");
            goals.extend(deploy_bench(6.0)?);
            println!("\n## deploy loop from camera frames\n");
            goals.extend(cameras::cameras_bench(8.0)?);
            println!("\n## preprocessing\n");
            goals.extend(preprocess_bench(10.0, 3)?);
            println!("\n## policy training\n");
            training::training_bench()?;
            println!("\n## hand detector vs MediaPipe\n");
            goals.extend(detector::detector_bench()?);
            println!("\n## demos preprocessed in parallel\n");
            parallel::parallel_bench(4, 5.0)?;
            println!("\n## force controller vs the paper's bare loop\n");
            goals.extend(force_bench(3000, 1)?);
            println!("\n## simulator rendering\n");
            goals.extend(render_bench(60)?);
            println!("\n## summary: each goal measured by this command (issues #10, #23, #25)\n");
            println!("| figure | measured | goal | met |");
            println!("|---|---|---|---|");
            for g in &goals {
                println!(
                    "| {} | {} | {} | {} |",
                    g.figure,
                    g.measured,
                    g.goal,
                    if g.met { "yes" } else { "no" }
                );
            }
            println!(
                "\nNot measured by this command: candle's inference next to ONNX Runtime's (`cargo bench -p feelforce-policy --bench policy`), the detector on static photos and with 2 threads (`cargo bench -p feelforce-hands --bench detector`), the simulator's physics (`cargo bench -p feelforce-sim --bench sim`); see docs/performance.md."
            );
        }
        Bench::Recorder { frames, hz, runs } => {
            let mut base = Vec::new();
            let mut rec = Vec::new();
            for i in 0..runs.max(1) {
                eprintln!("run {}/{runs}: baseline, recorder", i + 1);
                base.push(baseline(frames, hz)?);
                rec.push(recorder(frames, hz)?);
            }
            let (b, r) = (median(base), median(rec));
            let row = |name: &str, m: &Measure, rel: f64| {
                let s = m.seconds.max(1e-9);
                println!(
                    "| {name} | {} / {frames} | {:.1} | {:.1} | {rel:.2} |",
                    m.messages,
                    m.bytes as f64 / 1e6 / s,
                    (m.messages.saturating_sub(1)) as f64 / s
                );
            };
            println!(
                "recorder throughput, 640x480x3 bgr8 frames, source rate {}, median of {runs} runs",
                if hz > 0.0 {
                    format!("{hz} Hz")
                } else {
                    "unpaced".into()
                }
            );
            println!();
            println!("| pipeline | frames received | MB/s | messages/s | vs baseline (msg/s) |");
            println!("|---|---:|---:|---:|---:|");
            let rate = |m: &Measure| m.messages.saturating_sub(1) as f64 / m.seconds.max(1e-9);
            row("raw dora: source -> counting sink", &b, 1.0);
            row("source -> ff-recorder (zstd MCAP)", &r, rate(&r) / rate(&b));
        }
    }
    Ok(())
}

/// One transport run: (latencies ns, receive times ns).
fn transport_run(
    codec: &str,
    payload: &str,
    count: u64,
    hz: f64,
) -> anyhow::Result<(Vec<i64>, Vec<i64>)> {
    let dir = tempfile::tempdir()?;
    let result = dir.path().join("result.json");
    let yaml = graph(vec![
        node("source", "ff-bench-transport", &["out"])?
            .with_env("FF_BENCH_ROLE", "source")
            .with_env("FF_BENCH_CODEC", codec)
            .with_env("FF_BENCH_PAYLOAD", payload)
            .with_env("FF_BENCH_COUNT", count.to_string())
            .with_env("FF_BENCH_HZ", hz.to_string()),
        node("sink", "ff-bench-transport", &[])?
            .with_env("FF_BENCH_ROLE", "sink")
            .with_env("FF_BENCH_CODEC", codec)
            .with_env("FF_BENCH_PAYLOAD", payload)
            .with_env("FF_BENCH_RESULT", result.display().to_string())
            .with_queued_input("data", "source/out", 64, "backpressure"),
    ])?;
    dora_run(dir.path(), &yaml)?;
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&result)?)?;
    let list = |k: &str| -> Vec<i64> {
        v[k].as_array()
            .map(|a| a.iter().filter_map(|x| x.as_i64()).collect())
            .unwrap_or_default()
    };
    let (lat, recv) = (list("latency_ns"), list("recv_ns"));
    if lat.len() as u64 != count {
        bail!(
            "{codec} {payload}: {} of {count} messages arrived",
            lat.len()
        );
    }
    Ok((lat, recv))
}

/// p50 and p99 of samples (nearest rank).
fn p50_p99(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize];
    (at(0.5), at(0.99))
}

fn transport_bench(messages: u64, hz: f64, runs: usize) -> anyhow::Result<Vec<Goal>> {
    let mut goals = Vec::new();
    anyhow::ensure!(messages >= 10 && hz > 0.0, "--messages >= 10 and --hz > 0");
    let runs = runs.max(1);
    println!(
        "transport: {messages} messages per run, {runs} rounds (the paths interleaved; latencies pooled, throughput the median); latency at {hz} Hz, throughput unpaced (backpressure)\n"
    );
    println!(
        "| payload | path | latency p50 (ms) | p99 (ms) | throughput (msg/s) | p50 vs raw | p99 vs raw | throughput vs raw | p50 vs raw, each round |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---|");
    for (payload, what) in [
        ("image", "640x480x3 image"),
        ("small", "force sample (small)"),
    ] {
        let paths: &[(&str, &str)] = if payload == "image" {
            &[
                ("raw", "raw dora (bytes)"),
                ("ff", "feelforce `Image`: send + decode"),
                ("ff-owned", "feelforce `Image`: send_owned (moved) + decode"),
            ]
        } else {
            &[
                ("raw", "raw dora (bytes)"),
                ("ff", "feelforce `ForceSample`: send + decode"),
            ]
        };
        // rounds of every path, so that a slow minute of the machine touches them alike
        let mut lat = vec![Vec::new(); paths.len()];
        let mut round_p50 = vec![Vec::new(); paths.len()];
        let mut tput = vec![Vec::new(); paths.len()];
        for round in 0..runs {
            for (i, &(codec, path)) in paths.iter().enumerate() {
                eprintln!("transport round {}/{runs}: {what}, {path}", round + 1);
                let (l, _) = transport_run(codec, payload, messages, hz)?;
                let ms: Vec<f64> = l.iter().map(|&ns| ns as f64 / 1e6).collect();
                round_p50[i].push(p50_p99(ms.clone()).0);
                lat[i].extend(ms);
                let (_, recv) = transport_run(codec, payload, messages, 0.0)?;
                let secs = (recv[recv.len() - 1] - recv[0]) as f64 / 1e9;
                tput[i].push((recv.len() - 1) as f64 / secs.max(1e-9));
            }
        }
        let mut raw = None;
        for (i, &(codec, path)) in paths.iter().enumerate() {
            let (p50, p99) = p50_p99(lat[i].clone());
            let (t, _) = p50_p99(tput[i].clone());
            let (b50, b99, bt) = *raw.get_or_insert((p50, p99, t));
            let rounds: Vec<f64> = round_p50[i]
                .iter()
                .zip(&round_p50[0])
                .map(|(a, b)| a / b)
                .collect();
            let rounds_text = rounds
                .iter()
                .map(|r| format!("{r:.2}"))
                .collect::<Vec<_>>()
                .join(" / ");
            println!(
                "| {what} | {path} | {p50:.3} | {p99:.3} | {t:.0} | {:.2} | {:.2} | {:.2} | {rounds_text} |",
                p50 / b50,
                p99 / b99,
                t / bt
            );
            let worst = rounds.iter().cloned().fold(0.0, f64::max);
            if payload == "image" && codec != "raw" {
                goals.push(Goal {
                    figure: format!(
                        "transport latency, {what}: {path}, vs raw dora, in each of {runs} interleaved rounds (#23)"
                    ),
                    measured: format!("p50 {rounds_text} (p99 {:.2}x pooled)", p99 / b99),
                    goal: "<= 1.1x in every round",
                    met: worst <= 1.1,
                });
            } else if payload == "small" && codec == "ff" {
                goals.push(Goal {
                    figure: format!("transport latency, {what}: {path}, vs raw dora"),
                    measured: format!("p50 {:.2}x, p99 {:.2}x", p50 / b50, p99 / b99),
                    goal: "<= 1.2x",
                    met: p50 / b50 <= 1.2,
                });
            }
        }
    }
    Ok(goals)
}

fn run_ok(cmd: &mut Command, what: &str) -> anyhow::Result<()> {
    let out = cmd.output().with_context(|| format!("running {what}"))?;
    if !out.status.success() {
        bail!(
            "{what} failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// Inference times (ms) of the ONNX policy at `model` through ONNX Runtime (one thread, as
/// ff-policy) on a constant full observation window: 200 calls after 20 warm-up calls.
fn inference_ms(model: &Path) -> anyhow::Result<Vec<f64>> {
    let mut ort = feelforce_policy::runtime::OrtPolicy::load(model, 1)?;
    let m = ort.card().model.clone();
    let mut hist = feelforce_policy::runtime::ObservationHistory::new(m.history);
    for _ in 0..m.history {
        hist.push(
            vec![0.3; 3 * m.robot_points],
            vec![0.4; 3 * m.object_points],
            -1.0,
            0.0,
        );
    }
    let window = hist.window().context("observation window")?;
    let mut t = Vec::new();
    for i in 0..220 {
        let s0 = std::time::Instant::now();
        std::hint::black_box(ort.predict(&window)?);
        if i >= 20 {
            t.push(s0.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(t)
}

fn deploy_bench(seconds: f64) -> anyhow::Result<Vec<Goal>> {
    use feelforce_schemas::{ArrowMessage, EePose, RobotState};
    anyhow::ensure!(seconds >= 2.0, "--seconds must be at least 2");
    let dir = tempfile::tempdir()?;
    let d = dir.path();
    // a policy of the paper's size (its weights barely trained: the cost does not depend on them)
    let ff = bin("feelforce")?;
    run_ok(
        Command::new(&ff)
            .args([
                "sim", "demos", "--task", "bread", "--count", "3", "--robot", "--out",
            ])
            .arg(d.join("ds")),
        "feelforce sim demos --robot",
    )?;
    run_ok(
        Command::new(&ff)
            .arg("train")
            .arg(d.join("ds"))
            .args(["--steps", "1", "--batch", "4", "--out"])
            .arg(d.join("policy")),
        "feelforce train",
    )?;
    let model = d.join("policy/policy.onnx");
    // the policy alone, through ONNX Runtime (one thread, as ff-policy)
    let infer = inference_ms(&model)?;
    // in process: feelforce eval's loop
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let registry = feelforce_nodes::Nodes;
    let specs = |n: &str| feelforce_graph::Registry::spec(&registry, n);
    let shipped = feelforce_graph::Dataflow::load(&root.join("dataflows/deploy-sim.yml"))?;
    let mut steps = Vec::new();
    for seed in 0..3 {
        let trial = d.join(format!("trial{seed}"));
        std::fs::create_dir_all(&trial)?;
        let r = feelforce_eval::run_trial(
            &shipped,
            &registry,
            &model,
            &feelforce_eval::TrialSpec {
                duration_s: 8.0,
                ..feelforce_eval::TrialSpec::new(feelforce_sim::Task::Bread, 1000 + seed)
            },
            &trial,
        )?;
        steps.extend(r.step_ms);
    }
    let (s50, s99) = p50_p99(steps);
    let (i50, i99) = p50_p99(infer);
    // as dora nodes: the policy stepped on every robot state (100 Hz); the shipped file
    // edited as types, its paths made absolute
    let mut flow = shipped.clone();
    flow.resolve_paths(&specs);
    flow.strip_build();
    flow.set_env("policy", "FF_POLICY_TRIGGER", "robot_state")?;
    flow.set_env("policy", "FF_POLICY_MODEL", model.display().to_string())?;
    flow.set_env("sim", "FF_SIM_DURATION_S", seconds.to_string())?;
    std::fs::create_dir_all(d.join("out"))?;
    flow.set_env(
        "recorder",
        "FF_RECORDER_PATH",
        d.join("out/deploy-sim.mcap").display().to_string(),
    )?;
    flow.set_env(
        "sim",
        "FF_SIM_OUTCOME_FILE",
        d.join("out/outcome.json").display().to_string(),
    )?;
    let bins = bin("ff-sim")?.parent().context("bin dir")?.to_path_buf();
    for n in flow.nodes.clone() {
        if let Some(b) = n.binary() {
            flow.set_path(&n.id, bins.join(b).display().to_string())?;
        }
    }
    dora_run(d, &flow.to_yaml())?;
    let bytes = std::fs::read(d.join("out/deploy-sim.mcap"))?;
    let mut state_at: std::collections::HashMap<i64, u64> = Default::default();
    let mut poses: Vec<(i64, u64)> = Vec::new();
    let (mut states, mut t_first, mut t_last) = (0u64, u64::MAX, 0u64);
    for item in LogReader::new(&bytes)? {
        let ReadItem::Message(m) = item else { continue };
        let topic = m.channel.topic.as_str();
        if topic != "robot_state" && topic != "ee_pose" {
            continue;
        }
        let (array, meta) = feelforce_mcap::codec::decode(topic, &m.data)?;
        if topic == "robot_state" {
            let s = RobotState::from_arrow(array.as_ref(), &meta)?;
            state_at.insert(s.header.stamp_ns, m.log_time);
            states += 1;
        } else {
            let p = EePose::from_arrow(array.as_ref(), &meta)?;
            poses.push((p.header.stamp_ns, m.log_time));
            t_first = t_first.min(m.log_time);
            t_last = t_last.max(m.log_time);
        }
    }
    let lat: Vec<f64> = poses
        .iter()
        .filter_map(|(stamp, t)| state_at.get(stamp).map(|s| (*t as f64 - *s as f64) / 1e6))
        .collect();
    anyhow::ensure!(!lat.is_empty(), "no arm commands matched a robot state");
    let (l50, l99) = p50_p99(lat);
    let rate = (poses.len() as f64 - 1.0) / ((t_last - t_first) as f64 / 1e9).max(1e-9);
    let state_rate = states as f64 / seconds;
    println!(
        "deploy loop, paper-sized policy (width 256, 4 layers, history 10, chunk 20), bread task\n"
    );
    println!(
        "| path | p50 (ms) | p99 (ms) | rate (Hz) | vs 30 Hz camera rate | vs the paper's 6 Hz |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    println!(
        "| the policy alone (ONNX Runtime, 1 thread) | {i50:.2} | {i99:.2} | {:.0} (compute bound) | {:.1}x | {:.1}x |",
        1000.0 / i50,
        1000.0 / i50 / 30.0,
        1000.0 / i50 / 6.0
    );
    println!(
        "| in process: triangulation + policy + aggregation + rigid fit + limits, per step | {s50:.2} | {s99:.2} | {:.0} (compute bound) | {:.1}x | {:.1}x |",
        1000.0 / s50,
        1000.0 / s50 / 30.0,
        1000.0 / s50 / 6.0
    );
    println!(
        "| deploy-sim.yml: robot state -> ff-policy -> arm command (recorder receive times), policy on every state | {l50:.2} | {l99:.2} | {rate:.1} of {state_rate:.0} states/s | {:.1}x | {:.1}x |",
        rate / 30.0,
        rate / 6.0
    );
    Ok(vec![
        Goal {
            figure: "policy inference, paper-sized model, ONNX Runtime".into(),
            measured: format!("p50 {i50:.2} ms, p99 {i99:.2} ms"),
            goal: "<= 2 ms",
            met: i50 <= 2.0,
        },
        Goal {
            figure: "deploy loop rate in deploy-sim.yml (policy on every robot state)".into(),
            measured: format!("{rate:.0} Hz (state -> command p50 {l50:.1} ms, p99 {l99:.1} ms)"),
            goal: ">= 30 Hz",
            met: rate >= 30.0,
        },
    ])
}

fn scaling_bench() -> anyhow::Result<()> {
    use feelforce_geometry::triangulate::{Observation, TriangulateOptions, triangulate};
    use feelforce_geometry::{PinholeCamera, base_from_camera_looking_at};
    use feelforce_policy::config::{Normalization, PolicyConfig};
    use nalgebra::{Matrix3, Point3, Vector3};
    let dir = tempfile::tempdir()?;
    println!(
        "policy inference vs object points (paper-sized model, untrained weights, ONNX Runtime, 1 thread)\n"
    );
    println!("| object points | tokens | p50 (ms) | p99 (ms) | p50 vs 2 points |");
    println!("|---:|---:|---:|---:|---:|");
    let mut base = None;
    for n in [0usize, 2, 5, 10] {
        let cfg = PolicyConfig {
            object_points: n,
            ..PolicyConfig::default()
        };
        let model = match feelforce_policy::model::PolicyModel::new(
            cfg.clone(),
            Normalization::unit(&cfg),
            1,
        ) {
            Ok(m) => m,
            Err(e) => {
                println!("| {n} | - | - | - | not supported: {e} |");
                continue;
            }
        };
        let path = dir.path().join(format!("p{n}.onnx"));
        feelforce_policy::onnx::export(&model, 0, &path)?;
        let (p50, p99) = p50_p99(inference_ms(&path)?);
        if n == 2 {
            base = Some(p50);
        }
        let rel = base.map_or("-".to_string(), |b| format!("{:.2}", p50 / b));
        println!(
            "| {n} | {} | {p50:.2} | {p99:.2} | {rel} |",
            cfg.robot_points + n + 2
        );
    }
    println!("\ntriangulation of one frame (9 hand points, DLT + refinement) vs cameras\n");
    println!("| cameras | us/frame p50 | vs 2 cameras |");
    println!("|---:|---:|---:|");
    let k = Matrix3::new(600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0);
    let target = Point3::new(0.5, 0.0, 0.1);
    let all: Vec<PinholeCamera> = (0..4)
        .map(|i| {
            let a = i as f64 * std::f64::consts::FRAC_PI_2 * 0.6 - 0.9;
            let eye = Point3::new(0.5 + 1.2 * a.cos(), 1.2 * a.sin(), 0.8);
            PinholeCamera::new(
                format!("camera_{}", i + 1),
                640,
                480,
                k,
                &[],
                base_from_camera_looking_at(eye, target, Vector3::z()),
            )
        })
        .collect::<Result<_, _>>()?;
    let pts: Vec<Point3<f64>> = (0..9)
        .map(|j| {
            Point3::new(
                0.45 + 0.01 * j as f64,
                -0.03 + 0.007 * j as f64,
                0.08 + 0.005 * j as f64,
            )
        })
        .collect();
    let mut two = None;
    for n in [2usize, 3, 4] {
        let cams = &all[..n];
        let px: Vec<Vec<nalgebra::Point2<f64>>> = pts
            .iter()
            .map(|p| {
                cams.iter()
                    .map(|c| c.project(p).expect("in view"))
                    .collect()
            })
            .collect();
        let mut t = Vec::new();
        for _ in 0..300 {
            let s0 = std::time::Instant::now();
            for views in &px {
                let obs: Vec<Observation<'_>> = cams
                    .iter()
                    .zip(views)
                    .map(|(c, p)| Observation {
                        camera: c,
                        pixel: *p,
                        weight: 1.0,
                    })
                    .collect();
                std::hint::black_box(triangulate(&obs, TriangulateOptions::default())?);
            }
            t.push(s0.elapsed().as_secs_f64() * 1e6);
        }
        let (p50, _) = p50_p99(t);
        let b = *two.get_or_insert(p50);
        println!("| {n} | {p50:.1} | {:.2} |", p50 / b);
    }
    Ok(())
}
