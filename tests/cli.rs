//! The `feelforce` tool's exit codes and checked choices: a usage error (an unknown flag or
//! choice) exits 2 and lists what is accepted; a command that fails at run time exits 1 and
//! names what went wrong.

use std::process::Command;

use feelforce_tests::{node_bin, text};

fn feelforce(args: &[&str]) -> std::process::Output {
    Command::new(node_bin("feelforce"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_bad_choice_is_a_usage_error_that_lists_the_choices() {
    for (args, choices) in [
        (
            &["train", "ds", "--action-space", "gripper"][..],
            &["ftf", "binary_gripper", "continuous_gripper"][..],
        ),
        (
            &["sim", "demos", "--task", "toast", "--out", "x"][..],
            &["bread", "cups", "egg", "chips", "cap"][..],
        ),
        (
            &[
                "propagate-points",
                "--annotation",
                "a.yml",
                "--features",
                "surf",
                "r.mcap",
            ][..],
            &["sift", "orb"][..],
        ),
    ] {
        let out = feelforce(args);
        let t = text(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {t}");
        for c in choices {
            assert!(t.contains(c), "{args:?}: {c} not listed: {t}");
        }
    }
}

#[test]
fn a_failing_command_exits_1_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-dataset");
    let out = feelforce(&["train", missing.to_str().unwrap(), "--steps", "1"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(text(&out).contains("no-such-dataset"), "{}", text(&out));
}

#[test]
fn the_flags_that_had_no_help_have_it() {
    for (cmd, helps) in [
        (
            "train",
            &["Batch size", "Learning rate", "Seed of the weights"][..],
        ),
        (
            "example-dataset",
            &[
                "Number of demonstrations",
                "Frames per episode",
                "Seed of the synthetic",
            ][..],
        ),
    ] {
        let out = feelforce(&[cmd, "--help"]);
        assert!(out.status.success(), "{}", text(&out));
        let t = text(&out);
        for h in helps {
            assert!(t.contains(h), "{cmd} --help lacks {h:?}:\n{t}");
        }
    }
}

/// `feelforce completions <shell>` prints a completion script that knows the subcommands
/// (clap_complete); an unknown shell is a usage error listing the shells.
#[test]
fn completions_name_the_subcommands() {
    let out = feelforce(&["completions", "bash"]);
    assert!(out.status.success(), "{}", text(&out));
    let script = String::from_utf8(out.stdout).unwrap();
    assert!(script.contains("_feelforce()"), "{script}");
    for sub in [
        "collect",
        "preprocess",
        "train",
        "eval",
        "inspect",
        "completions",
    ] {
        assert!(script.contains(sub), "bash completion lacks {sub}");
    }
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let out = feelforce(&["completions", shell]);
        assert!(out.status.success(), "{shell}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("preprocess"),
            "{shell}"
        );
    }
    let out = feelforce(&["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bash"));
}
