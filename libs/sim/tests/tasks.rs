//! The five task scenes: the scripted demonstrator succeeds with a careful grip, with the
//! Panda and with the synthetic human hand; a hard grip fails the way the paper's binary
//! gripper does (crushed, the stack lifted); layouts are seeded.

use feelforce_sim::scene::HUMAN_MAX_WIDTH_M;
use feelforce_sim::{
    Grip, HandCommand, MAX_WIDTH_M, Monitor, Outcome, PandaAssets, Script, Sim, Style, Task,
    TaskSetup,
};

fn assets() -> PandaAssets {
    PandaAssets::from_env().expect("FF_PANDA_ASSETS (run scripts/setup.sh, . ./.env.sh)")
}

/// Runs the demonstrator's script on the Panda (or the human hand) and returns the outcome and
/// the largest finger force.
fn run(task: Task, seed: u64, style: Style, human: bool) -> (Outcome, f64) {
    let setup = TaskSetup::new(task, seed);
    let spec = setup.scene(human);
    let mut sim = Sim::new(&assets(), &spec).unwrap();
    let start = sim.tcp_pose();
    let script = Script::demonstrate(&setup, &start, style, seed);
    let mut monitor = Monitor::new(&setup, &sim).unwrap();
    let end = script.duration_s() + 1.0;
    while sim.time_s() < end {
        let (pose, grip) = script.at(sim.time_s());
        if human {
            sim.set_human_target(&pose).unwrap();
            sim.set_human_hand(match grip {
                Grip::Open => HandCommand::Width(HUMAN_MAX_WIDTH_M),
                Grip::Squeeze(f) => HandCommand::Squeeze(f),
            })
            .unwrap();
        } else {
            sim.set_tcp_target(&pose);
            sim.set_hand(match grip {
                Grip::Open => HandCommand::Width(MAX_WIDTH_M),
                Grip::Squeeze(f) => HandCommand::Squeeze(f),
            });
        }
        sim.advance(0.01);
        monitor.observe(&mut sim).unwrap();
    }
    (monitor.outcome(&sim).unwrap(), monitor.max_force_n())
}

#[test]
fn careful_grip_succeeds_on_every_task() {
    for task in Task::ALL {
        for seed in 1..=5 {
            let (o, f) = run(task, seed, Style::default(), false);
            eprintln!("robot {task} seed {seed}: {o:?} max {f:.1} N");
            assert_eq!(
                o,
                Outcome::Success,
                "{task} seed {seed} (max force {f:.1} N)"
            );
        }
    }
}

#[test]
fn the_human_hand_succeeds_on_every_task() {
    for task in Task::ALL {
        for seed in 6..=8 {
            let (o, f) = run(task, seed, Style::default(), true);
            eprintln!("human {task} seed {seed}: {o:?} max {f:.1} N");
            assert_eq!(
                o,
                Outcome::Success,
                "{task} seed {seed} (max force {f:.1} N)"
            );
        }
    }
}

#[test]
fn a_hard_grip_fails_like_the_binary_gripper() {
    let hard = Style {
        force_n: Some(60.0),
        ..Style::default()
    };
    for (task, want) in [
        (Task::Bread, Outcome::Crushed),
        (Task::Egg, Outcome::Crushed),
        (Task::Chips, Outcome::Crushed),
        (Task::Cups, Outcome::LiftedStack),
        (Task::Cap, Outcome::Success),
    ] {
        let (o, f) = run(task, 4, hard, false);
        assert_eq!(o, want, "{task} with 60 N (max force {f:.1} N)");
    }
}

#[test]
fn a_weak_grip_cannot_twist_the_cap() {
    let weak = Style {
        force_n: Some(0.3),
        ..Style::default()
    };
    let (o, _) = run(Task::Cap, 5, weak, false);
    assert_ne!(o, Outcome::Success);
}

#[test]
fn layouts_are_seeded() {
    for task in Task::ALL {
        assert_eq!(TaskSetup::new(task, 7), TaskSetup::new(task, 7));
        assert_ne!(
            TaskSetup::new(task, 7).object_xy,
            TaskSetup::new(task, 8).object_xy
        );
    }
    assert!(
        Task::parse("toast")
            .unwrap_err()
            .to_string()
            .contains("bread, cups")
    );
}
