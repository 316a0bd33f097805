//! Policy benchmark: training steps/s and inference latency (p50/p99), ONNX Runtime vs candle in
//! the same run, for the paper-sized model on CPU. Prints a markdown table.
//!
//!   cargo bench -p feelforce-policy --bench policy            (after `. ./.env.sh`)
//!   FF_BENCH_QUICK=1 ...                                     fewer iterations

use std::time::Instant;

use candle_core::Device;
use feelforce_policy::data::Windows;
use feelforce_policy::dataset::{FeatureNames, load};
use feelforce_policy::model::obs_batch;
use feelforce_policy::onnx::export;
use feelforce_policy::runtime::{FlatObs, OrtPolicy};
use feelforce_policy::train::{TrainConfig, Trainer, split_episodes};
use feelforce_policy::{ActionSpace, PolicyConfig};
use feelforce_synth::dataset::{ReachGraspSpec, write_reach_grasp};

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn latency<F: FnMut()>(iters: usize, mut f: F) -> (f64, f64) {
    for _ in 0..iters / 10 + 1 {
        f();
    }
    let mut t: Vec<f64> = (0..iters)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    (percentile(&t, 0.5), percentile(&t, 0.99))
}

fn main() {
    let quick = std::env::var_os("FF_BENCH_QUICK").is_some();
    let dir = tempfile::tempdir().expect("temp dir");
    let root = dir.path().join("ds");
    write_reach_grasp(
        &root,
        &ReachGraspSpec {
            episodes: 12,
            ..Default::default()
        },
    )
    .expect("dataset");
    let data = load(&root, &FeatureNames::default(), ActionSpace::Ftf).expect("load");
    let paper = PolicyConfig {
        robot_points: data.robot_points,
        object_points: data.object_points,
        ..PolicyConfig::default()
    };
    let small = paper.small();
    println!(
        "| model | parameters | training steps/s (batch 64) | candle p50 / p99 ms (batch 1) | ort p50 / p99 ms (batch 1) | ort vs candle (p50) |"
    );
    println!("|---|---|---|---|---|---|");
    for (name, cfg) in [
        ("paper (256 wide, 4 layers)", &paper),
        ("small (64 wide, 2 layers)", &small),
    ] {
        let (tr, va) = split_episodes(data.episodes.len(), 0.2);
        let steps = if quick { 3 } else { 10 };
        let tc = TrainConfig {
            steps: steps + 1,
            ..TrainConfig::default()
        };
        let mut trainer = Trainer::new(
            cfg.clone(),
            data.normalization.clone(),
            &data.episodes,
            tr,
            va,
            tc,
        )
        .expect("trainer");
        trainer.step().expect("warm-up step");
        let s = Instant::now();
        while !trainer.done() {
            trainer.step().expect("step");
        }
        let steps_per_s = steps as f64 / s.elapsed().as_secs_f64();

        let onnx = dir.path().join("bench.onnx");
        export(trainer.model(), 0, &onnx).expect("export");
        let mut ort =
            OrtPolicy::load(&onnx, 1).expect("ort session (set ORT_DYLIB_PATH: . ./.env.sh)");
        let windows = Windows::new(cfg, &data.episodes, &[0]).expect("windows");
        let (obs, _) = windows
            .batch(&windows.samples()[..1], &[0], &Device::Cpu)
            .expect("batch");
        let flat = |t: &candle_core::Tensor| {
            t.flatten_all()
                .expect("flat")
                .to_vec1::<f32>()
                .expect("vec")
        };
        let obs_flat = FlatObs {
            batch: 1,
            robot_points: flat(&obs.robot_points),
            object_points: flat(obs.object_points.as_ref().expect("objects")),
            gripper: flat(&obs.gripper),
            force: flat(&obs.force),
        };
        let iters = if quick { 50 } else { 300 };
        let model = trainer.model();
        let (c50, c99) = latency(iters, || {
            let b = obs_batch(
                cfg,
                1,
                obs_flat.robot_points.clone(),
                Some(obs_flat.object_points.clone()),
                obs_flat.gripper.clone(),
                obs_flat.force.clone(),
                &Device::Cpu,
            )
            .expect("batch");
            std::hint::black_box(model.forward(&b).expect("forward"));
        });
        let (o50, o99) = latency(iters, || {
            std::hint::black_box(ort.predict(&obs_flat).expect("ort"));
        });
        println!(
            "| {name} | {} | {steps_per_s:.2} | {c50:.2} / {c99:.2} | {o50:.2} / {o99:.2} | {:.2}x |",
            model.parameter_count(),
            o50 / c50
        );
    }
}
