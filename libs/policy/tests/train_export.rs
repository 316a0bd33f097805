//! Training on a small synthetic LeRobot dataset (feelforce-synth's reach-and-grasp demos: the
//! end effector reaches a random object, closes, and the force ramps to a level set by the
//! object's height), held-out reproduction, exact resume, and ONNX
//! parity (candle vs ONNX Runtime) on random and real inputs.

use std::path::Path;

use candle_core::Device;
use feelforce_policy::data::{Sample, Windows};
use feelforce_policy::dataset::{FeatureNames, load};
use feelforce_policy::model::obs_batch;
use feelforce_policy::onnx::{export, read_card};
use feelforce_policy::optim::AdamWConfig;
use feelforce_policy::rng::Rng;
use feelforce_policy::runtime::{FlatObs, OrtPolicy};
use feelforce_policy::train::{TrainConfig, Trainer, split_episodes};
use feelforce_policy::{ActionSpace, PolicyConfig};
use feelforce_synth::dataset::{ReachGraspSpec, write_reach_grasp};

const ROBOT: usize = 9;

fn write_dataset(root: &Path, episodes: usize, seed: u64) {
    let spec = ReachGraspSpec {
        episodes,
        seed,
        ..ReachGraspSpec::default()
    };
    write_reach_grasp(root, &spec).unwrap();
}

fn small_config(robot: usize, object: usize) -> PolicyConfig {
    PolicyConfig {
        history: 4,
        chunk: 5,
        robot_points: robot,
        object_points: object,
        width: 64,
        layers: 2,
        heads: 2,
        projector_hidden: 64,
        head_hidden: 64,
        mlp_ratio: 2,
        dropout: 0.0,
        ..PolicyConfig::default()
    }
}

fn train_config(steps: u64) -> TrainConfig {
    TrainConfig {
        steps,
        batch: 32,
        optimizer: AdamWConfig {
            lr: 2e-3,
            ..AdamWConfig::default()
        },
        seed: 11,
        validation_samples: 256,
        ..TrainConfig::default()
    }
}

#[test]
fn training_reproduces_held_out_demos_and_onnx_matches_candle() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    write_dataset(&root, 24, 5);
    let data = load(&root, &FeatureNames::default(), ActionSpace::Ftf).unwrap();
    assert_eq!((data.robot_points, data.object_points), (ROBOT, 1));
    let cfg = small_config(data.robot_points, data.object_points);
    let (train_eps, val_eps) = split_episodes(data.episodes.len(), 0.2);
    assert_eq!(val_eps.len(), 5);
    let mut trainer = Trainer::new(
        cfg.clone(),
        data.normalization.clone(),
        &data.episodes,
        train_eps,
        val_eps,
        train_config(1500),
    )
    .unwrap();
    let before = trainer.validate().unwrap().unwrap();
    let eval_before = trainer.evaluate().unwrap().unwrap();
    while !trainer.done() {
        trainer.step().unwrap();
    }
    let after = trainer.validate().unwrap().unwrap();
    let eval = trainer.evaluate().unwrap().unwrap();
    eprintln!("validation loss {before:.4} -> {after:.4}; {eval_before:?} -> {eval:?}");
    assert!(after < 0.1 * before, "validation loss {before} -> {after}");
    // held-out trajectories within 2 cm (5% of the ~40 cm reach) over the whole 5-step chunk,
    // the gripper right on >= 95% of the steps, the force within 1 unit (targets 4-8)
    assert!(eval.points_mean_error_m < 0.02, "{eval:?}");
    assert!(eval.gripper > 0.95, "{eval:?}");
    assert!(eval.force_mean_abs_error < 1.0, "{eval:?}");

    // checkpoint + ONNX export; the card travels inside the model
    let ckpt = dir.path().join("ckpt");
    trainer.save(&ckpt).unwrap();
    let onnx = ckpt.join("policy.onnx");
    export(trainer.model(), trainer.state().step, &onnx).unwrap();
    let card = read_card(&onnx).unwrap();
    assert_eq!(card.model, cfg);
    assert_eq!(card.step, 1500);

    let mut ort = OrtPolicy::load(&onnx, 1).unwrap();
    let model = trainer.model();
    // random inputs (inside and outside the training range) and real windows
    let mut rng = Rng::new(3);
    let h = cfg.history;
    let b = 7;
    let rand = |rng: &mut Rng, n: usize, lo: f64, hi: f64| {
        (0..n)
            .map(|_| (lo + (hi - lo) * rng.uniform()) as f32)
            .collect::<Vec<f32>>()
    };
    let random = FlatObs {
        batch: b,
        robot_points: rand(&mut rng, b * h * ROBOT * 3, -0.5, 1.0),
        object_points: rand(&mut rng, b * h * 3, -0.5, 1.0),
        gripper: rand(&mut rng, b * h, -1.0, 1.0),
        force: rand(&mut rng, b * h, 0.0, 20.0),
    };
    let windows = Windows::new(&cfg, &data.episodes, &[20, 21, 22]).unwrap();
    let picks: Vec<Sample> = windows.samples().iter().step_by(9).copied().collect();
    let (real, _) = windows
        .batch(&picks, &vec![0; picks.len()], &Device::Cpu)
        .unwrap();
    let flat = |t: &candle_core::Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let real = FlatObs {
        batch: picks.len(),
        robot_points: flat(&real.robot_points),
        object_points: flat(real.object_points.as_ref().unwrap()),
        gripper: flat(&real.gripper),
        force: flat(&real.force),
    };
    for (what, obs) in [("random", &random), ("real", &real)] {
        let got = ort.predict(obs).unwrap();
        let batch = obs_batch(
            &cfg,
            obs.batch,
            obs.robot_points.clone(),
            Some(obs.object_points.clone()),
            obs.gripper.clone(),
            obs.force.clone(),
            &Device::Cpu,
        )
        .unwrap();
        let want = model.forward(&batch).unwrap();
        for (name, a, w) in [
            ("robot_points", &got.robot_points, flat(&want.robot_points)),
            ("gripper", &got.gripper, flat(&want.gripper)),
            ("force", &got.force, flat(&want.force)),
        ] {
            assert_eq!(a.len(), w.len());
            let worst = a
                .iter()
                .zip(&w)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(
                worst <= 1e-4,
                "{what} {name}: candle and ort differ by {worst}"
            );
        }
    }
    // bad input is an error, not a panic
    let mut short = real.clone();
    short.gripper.pop();
    assert!(
        ort.predict(&short)
            .unwrap_err()
            .to_string()
            .contains("gripper")
    );
    let mut nan = real.clone();
    nan.force[0] = f32::NAN;
    assert!(ort.predict(&nan).is_err());
}

#[test]
fn resume_continues_exactly_and_baselines_train() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("ds");
    write_dataset(&root, 6, 9);
    for space in [
        ActionSpace::Ftf,
        ActionSpace::BinaryGripper,
        ActionSpace::ContinuousGripper,
    ] {
        let data = load(&root, &FeatureNames::default(), space).unwrap();
        let cfg = PolicyConfig {
            action_space: space,
            dropout: 0.1,
            ..small_config(ROBOT, 1)
        };
        let (tr, va) = split_episodes(data.episodes.len(), 0.2);
        let mut straight = Trainer::new(
            cfg.clone(),
            data.normalization.clone(),
            &data.episodes,
            tr.clone(),
            va.clone(),
            train_config(12),
        )
        .unwrap();
        while !straight.done() {
            straight.step().unwrap();
        }
        let mut first = Trainer::new(
            cfg.clone(),
            data.normalization.clone(),
            &data.episodes,
            tr,
            va,
            train_config(12),
        )
        .unwrap();
        for _ in 0..5 {
            first.step().unwrap();
        }
        let ckpt = dir.path().join(format!("ckpt-{}", space.name()));
        first.save(&ckpt).unwrap();
        drop(first);
        let mut resumed = Trainer::resume(&ckpt, &data.episodes, None).unwrap();
        assert_eq!(resumed.state().step, 5);
        while !resumed.done() {
            resumed.step().unwrap();
        }
        assert_eq!(
            resumed.state().train_loss,
            straight.state().train_loss,
            "{space:?}: losses after resume"
        );
        for (name, v) in straight.model().params() {
            let a = v
                .as_tensor()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let b = resumed.model().params()[name]
                .as_tensor()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            assert_eq!(a, b, "{space:?}: parameter {name} after resume");
        }
    }
    // a checkpoint folder that is not one
    let err = Trainer::resume(dir.path(), &[], None)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("policy.yaml"), "{err}");
}
