//! `ff-bench training`: policy training steps/s on this machine's CPU, the paper-sized model
//! next to the small one (the baseline: `examples/policy-small.yml`), on feelforce-synth's
//! reach-and-grasp dataset (12 episodes; 9 robot points, 1 object point), batch 64. The same
//! figures as `cargo bench -p feelforce-policy --bench policy`, here for the one table.

use std::time::Instant;

use feelforce_policy::dataset::{FeatureNames, load};
use feelforce_policy::train::{TrainConfig, Trainer, split_episodes};
use feelforce_policy::{ActionSpace, PolicyConfig};
use feelforce_synth::dataset::{ReachGraspSpec, write_reach_grasp};

pub fn training_bench() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let root = dir.path().join("ds");
    write_reach_grasp(
        &root,
        &ReachGraspSpec {
            episodes: 12,
            ..Default::default()
        },
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let data = load(&root, &FeatureNames::default(), ActionSpace::Ftf)?;
    let paper = PolicyConfig {
        robot_points: data.robot_points,
        object_points: data.object_points,
        ..PolicyConfig::default()
    };
    let small = paper.small();
    println!("policy training on the CPU (candle), batch 64, after one warm-up step\n");
    println!("| model | parameters | steps timed | training steps/s | vs small |");
    println!("|---|---:|---:|---:|---:|");
    let mut base = None;
    for (name, cfg, steps) in [
        ("small (64 wide, 2 layers)", &small, 20u64),
        ("paper (256 wide, 4 layers)", &paper, 5),
    ] {
        eprintln!("training: {name}");
        let (tr, va) = split_episodes(data.episodes.len(), 0.2);
        let mut trainer = Trainer::new(
            cfg.clone(),
            data.normalization.clone(),
            &data.episodes,
            tr,
            va,
            TrainConfig {
                steps: steps + 1,
                ..TrainConfig::default()
            },
        )?;
        trainer.step()?;
        let t0 = Instant::now();
        while !trainer.done() {
            trainer.step()?;
        }
        let rate = steps as f64 / t0.elapsed().as_secs_f64();
        let b = *base.get_or_insert(rate);
        println!(
            "| {name} | {} | {steps} | {rate:.2} | {:.3} |",
            trainer.model().parameter_count(),
            rate / b
        );
    }
    Ok(())
}
